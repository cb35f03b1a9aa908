//! Equilibrium: minimise gamma * total film length with every bubble area fixed, by Newton's
//! method on the full KKT system (positions, arc shapes and pressures together).
//!
//! One Newton step: evaluate the Lagrangian's exact gradient and Hessian ([`assemble`]),
//! factorise the KKT matrix with inertia control ([`kkt`]), solve, and search along the step with
//! an l1 merit function. Steps never invert a film: when the Newton step wants a short film to
//! pass through zero length, that film undergoes its T1 first ([`crate::topology`]).
pub mod assemble;
pub mod dofs;
pub mod kkt;
pub mod moment;
pub mod timing;

use crate::network::{Anchor, Boundary, FilmId, Network, Side};
use crate::topology::{self, PassCounts};
use assemble::Evaluation;
use dofs::{DofMap, Pin, State};
use kkt::{KktPattern, Reanalysis};
use serde::Serialize;

/// Tolerances and limits of a relaxation.
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Stop when the largest gradient component of the Lagrangian is below this (units of gamma).
    pub force_tolerance: f64,
    /// Stop when every |area - target| / target is below this (or below the round-off floor of
    /// the coordinates, see [`area_floor`], whichever is larger).
    pub area_tolerance: f64,
    /// Give up after this many Newton steps in one relaxation.
    pub max_newton_steps: usize,
    /// A film (or boundary contact) shorter than this undergoes a T1 (or contact change); 0
    /// disables topological changes.
    pub t1_length: f64,
    /// An optional push: a constraint on the x-moment of a fundamental domain (REFERENCE section
    /// 6, "the push without an explicit line"). `None`: no push.
    pub push: Option<PushConstraint>,
}

/// The push constraint `x_moment(net, offsets) = target` ([`moment::x_moment`]). It fixes the
/// rigid x translation of the foam (a shift dx changes M by A_total dx), so the x pin is dropped.
/// The offsets are carried through topological changes and wraps during the relaxation
/// ([`moment::follow_offsets`]); the carried offsets are reported in
/// [`RelaxReport::push_offsets`] and are the ones to use afterwards.
#[derive(Clone, Debug)]
pub struct PushConstraint {
    /// Per-bubble period offsets of the fundamental domain.
    pub offsets: Vec<i32>,
    /// Target of the domain's x-moment.
    pub target: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            force_tolerance: 1e-10,
            area_tolerance: 1e-13,
            max_newton_steps: 500,
            t1_length: 1e-3,
            push: None,
        }
    }
}

/// What a relaxation reached.
#[derive(Clone, Debug, Serialize)]
pub struct RelaxReport {
    pub newton_steps: usize,
    /// Topological changes done during the relaxation.
    pub topology: PassCounts,
    /// gamma * total film length.
    pub energy: f64,
    /// Bubble pressures (Lagrange multipliers), shifted to mean zero; index = bubble index.
    pub pressures: Vec<f64>,
    /// Largest |gradient of the Lagrangian| component at the end (units of gamma).
    pub force_residual: f64,
    /// Largest |area - target| / target at the end (and, with a push, |M - target| / (lx A_total)),
    /// the last bubble's (whose constraint is implied by the others) divided by sqrt(bubbles).
    pub area_residual: f64,
    /// The push constraint's multiplier mu (`dE / d target`), when pushed.
    pub push_multiplier: Option<f64>,
    /// `lx * mu`: the jump of the physical pressure across the seam, when pushed. A film with
    /// period jump `j` ([`moment::film_period_jumps`]) between bubbles `left` and `right` has
    /// Laplace pressure difference `p_left - p_right + j * push_pressure_jump`.
    pub push_pressure_jump: Option<f64>,
    /// The push offsets carried to the final network (after its topological changes and wrap).
    pub push_offsets: Option<Vec<i32>>,
}

impl RelaxReport {
    /// T1s plus contact changes.
    pub fn t1_count(&self) -> usize {
        self.topology.total()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error(
        "no convergence after {steps} Newton steps (force residual {force_residual:.3e}, area residual {area_residual:.3e})"
    )]
    NoConvergence { steps: usize, force_residual: f64, area_residual: f64 },
    #[error("the network is invalid: {0}")]
    Invalid(#[from] crate::network::InvalidNetwork),
    #[error("the line search cannot find an acceptable step (Newton step {step}): {reason}")]
    LineSearch { step: usize, reason: String },
    #[error("a non-finite number appeared at Newton step {step}")]
    NotFinite { step: usize },
    #[error("sparse factorisation failed at Newton step {step}: {reason}")]
    Factorisation { step: usize, reason: String },
}

/// Largest |phi| a step may reach: arcs beyond about 0.95 pi are nearly closed circles whose
/// chords are ill-conditioned; a foam at equilibrium is far from it.
const PHI_LIMIT: f64 = 3.0;
/// A step may shrink no film's chord below this fraction of its length (nor turn it by more than
/// 90 degrees): films never invert; they shrink over several steps and then undergo a T1.
const CHORD_SHRINK_LIMIT: f64 = 0.2;
/// A film shorter than this many T1 lengths that blocks the line search by turning inside out is
/// swapped (the Newton step asks for the T1; refusing it stalls the search).
const INVERSION_T1_FACTOR: f64 = 4.0;
/// Below this step length a line search blocked by inverting short films does their T1s instead.
const INVERSION_STALL: f64 = 1.0 / 16.0;
const ARMIJO: f64 = 1e-4;
/// Largest relative change of any target area within one stage of a relaxation (see [`relax`]).
pub const STAGE_AREA_STEP: f64 = 1.0;
/// Steps without halving the area residual after which it counts as round-off...
const STALE_STEPS: usize = 3;
/// ...if it is within this factor of the area tolerance.
const ROUNDOFF_MARGIN: f64 = 10.0;
/// How many topologies in a row may reuse one fill-reducing order.
const ORDERING_REUSES: usize = 8;
/// Below these residuals (force, relative area) a Newton step reuses the last factorisation
/// (a chord step within a topology, a preconditioner across relaxations).
const CHORD_FORCE: f64 = 1e-3;
const CHORD_AREA: f64 = 1e-6;
/// Most refinement sweeps of a solve preconditioned by a kept factorisation (about the cost of a
/// factorisation), the least accuracy it must reach (relative to the residual it removes), and
/// the slowest reduction per solve that it accepts (see [`newton`]).
const PRECONDITIONED_SWEEPS: usize = 5;
const PRECONDITIONED_ACCURACY: f64 = 1e-3;
const PRECONDITIONED_RATE: f64 = 0.1;
/// A preconditioned solve that takes this many solves is the kept factorisation's last: the next
/// relaxation factorises afresh (cheaper, measured, than an attempt that would fail).
const PRECONDITIONED_RENEW: usize = 4;
/// Refinement sweeps after each KKT solve.
pub(crate) const REFINEMENT_SWEEPS: usize = 2;
/// Accuracy of a Newton step's solve relative to the residual it removes (see
/// [`KktPattern::solve_increment`]).
const INCREMENT_ACCURACY: f64 = 1e-10;

/// The relative area accuracy that the coordinates can carry: an area computed from corners at
/// distance X from the origin has round-off about eps * X * perimeter, i.e. relative
/// 4 eps X / sqrt(A) for a bubble of area A (observed: 0.4 to 0.7 of that). Twice that is the
/// floor of `area_tolerance`.
pub fn area_floor(net: &Network) -> f64 {
    let extent = net.domain.lx.max(net.domain.height());
    let smallest = net.bubbles.iter().map(|b| b.target_area).fold(f64::INFINITY, f64::min);
    8.0 * f64::EPSILON * extent / smallest.sqrt()
}

/// Relax `net` to equilibrium in place. On error the network is left at its last valid state
/// (with its own target areas).
///
/// A start far from its targets (a raw Voronoi foam can have cells five times their target) is
/// relaxed in stages: the targets move from the current areas towards the real ones by a common
/// fraction, at most [`STAGE_AREA_STEP`] of a target per stage, each stage relaxed loosely; the
/// last stage is the real problem at full tolerance. The targets keep adding up to the available
/// area at every stage, so the dropped constraint stays implied.
pub fn relax(net: &mut Network, opts: &SolverOptions) -> Result<RelaxReport, SolverError> {
    relax_from(net, opts, None)
}

/// [`relax`] with starting estimates of the multipliers: the bubble pressures, then (with a push)
/// the push multiplier, e.g. from the previous equilibrium of a quasistatic sequence. Good
/// estimates make the first Newton step's Hessian right, saving steps.
pub fn relax_from(
    net: &mut Network,
    opts: &SolverOptions,
    multipliers: Option<&[f64]>,
) -> Result<RelaxReport, SolverError> {
    relax_in(net, opts, multipliers, &mut Workspace::default())
}

/// What a sequence of relaxations can share to skip work: the buffers of a Newton step and the
/// KKT analysis, kept while the matrix pattern (the topology) stays the same.
#[derive(Default)]
pub struct Workspace {
    ev: Evaluation,
    grad: Vec<f64>,
    rhs: Vec<f64>,
    p_new: Vec<f64>,
    base: State,
    kkt: Option<KktPattern>,
    /// The KKT entries and number of primal unknowns `kkt` was last analysed or updated for.
    entries: Vec<(usize, usize)>,
    analysed_primal: usize,
    /// Re-analyses in a row in the same elimination order.
    ordering_reuses: usize,
    /// Whether `kkt` holds a numeric factorisation of a matrix with the pattern `entries`, made
    /// without shift (so with the inertia of a minimum): a later relaxation of the same topology
    /// can use it to precondition its first solve instead of factorising.
    factor_kept: bool,
}

/// [`relax_from`] reusing `ws` from earlier relaxations (of this or any network).
pub fn relax_in(
    net: &mut Network,
    opts: &SolverOptions,
    multipliers: Option<&[f64]>,
    ws: &mut Workspace,
) -> Result<RelaxReport, SolverError> {
    // The areas are needed below anyway: checked here rather than in `validate`.
    net.validate_structure()?;
    let mut areas: Vec<f64> = (0..net.bubbles.len()).map(|b| net.area(b)).collect();
    if let Some(bubble) = areas.iter().position(|a| !(*a > 0.0)) {
        return Err(crate::network::InvalidNetwork::NonPositiveArea { bubble, area: areas[bubble] }.into());
    }
    let targets: Vec<f64> = net.bubbles.iter().map(|b| b.target_area).collect();
    let mut push = opts.push.clone();
    if let Some(push) = &push {
        assert_eq!(push.offsets.len(), net.bubbles.len(), "one push offset per bubble");
    }
    let n_mult = net.bubbles.len() + push.is_some() as usize;
    let mut p = match multipliers {
        Some(m) if m.len() == n_mult && m.iter().all(|x| x.is_finite()) => m.to_vec(),
        _ => vec![0.0; n_mult],
    };
    // Pressures are defined up to a constant, but the solver's are those with the last (dropped)
    // bubble at 0: its constraint row is absent, so any other choice would show up as a force.
    if let Some(&last) = p[..net.bubbles.len()].last() {
        p[..net.bubbles.len()].iter_mut().for_each(|x| *x -= last);
    }
    let mut steps = 0usize;
    let mut counts = PassCounts::default();
    let stage_opts = SolverOptions { force_tolerance: 1e-6, area_tolerance: 1e-9, ..opts.clone() };
    loop {
        let worst = areas.iter().zip(&targets).map(|(a, t)| (t - a).abs() / t).fold(0.0f64, f64::max);
        if worst <= STAGE_AREA_STEP {
            break;
        }
        let s = STAGE_AREA_STEP / worst;
        for ((bubble, &a), &target) in net.bubbles.iter_mut().zip(&areas).zip(&targets) {
            bubble.target_area = a + s * (target - a);
        }
        let stage = newton(net, &stage_opts, &mut p, &mut push, opts.max_newton_steps.saturating_sub(steps), ws);
        for (b, t) in net.bubbles.iter_mut().zip(&targets) {
            b.target_area = *t;
        }
        let stage = stage?;
        steps += stage.newton_steps;
        counts.add(stage.topology);
        areas.clear();
        areas.extend((0..net.bubbles.len()).map(|b| net.area(b)));
    }
    let mut report =
        newton(net, opts, &mut p, &mut push, opts.max_newton_steps.saturating_sub(steps), ws).map_err(|e| match e {
            SolverError::NoConvergence { steps: s, force_residual, area_residual } => {
                SolverError::NoConvergence { steps: s + steps, force_residual, area_residual }
            }
            other => other,
        })?;
    report.newton_steps += steps;
    report.topology.add(counts);
    Ok(report)
}

/// Newton iterations (with topological changes) from the current state and pressure estimates
/// `p` to the targets in the network, within `max_steps`. With a push, `p` ends with its
/// multiplier and `push.offsets` is carried through every change of the network.
fn newton(
    net: &mut Network,
    opts: &SolverOptions,
    p: &mut [f64],
    push: &mut Option<PushConstraint>,
    max_steps: usize,
    ws: &mut Workspace,
) -> Result<RelaxReport, SolverError> {
    let trace = std::env::var_os("FOAMFLOW_TRACE").is_some();
    let nb = net.bubbles.len();
    // The push fixes the rigid x translation itself, an obstacle both.
    let free = net.obstacle.is_none();
    let pin = Pin { x: free && push.is_none(), y: free && net.domain.is_periodic_y() };
    let moment_scale = net.domain.lx * net.bubbles.iter().map(|b| b.target_area).sum::<f64>();
    let area_tolerance = opts.area_tolerance.max(area_floor(net));
    let mut steps = 0usize;
    let mut counts = PassCounts::default();
    let (mut best_area, mut stale) = (f64::INFINITY, 0usize);
    // Forced T1s (films the Newton step wants to invert) are bounded, so that no pair of films
    // can swap back and forth for ever.
    let mut forced_budget = 16 + net.films.len() / 4;
    let Workspace { ev, grad, rhs, p_new, base, kkt, entries, analysed_primal, ordering_reuses, factor_kept } = ws;
    loop {
        // One topology: analyse once, then Newton steps until converged or the topology changes.
        let mut dofs = DofMap::with_push(net, pin, push.is_some());
        let mut analysed = false;
        // Whether the factorisation in `kkt` is this topology's and still worth reusing, and the
        // force residual when it was last used.
        let mut fresh_factor = false;
        let mut last_force = f64::INFINITY;
        let mut merit_weight = 0.0f64;
        let mut shift = 0.0f64;
        ev.forget_push_constant_if_changed(net, push.as_ref().map(|c| &c.offsets[..]));
        // Whether `ev` holds the accepted line-search trial's evaluation of the current state
        // (no KKT entries): the next step starts from it, and only a factorisation needs more.
        let mut at_trial = false;
        loop {
            let push_target = push.as_ref().map(|c| (&c.offsets[..], c.target));
            if !at_trial {
                dofs.refresh(net);
                ev.evaluate_with_push(net, &dofs, p, push_target);
            }
            let assembled = !at_trial;
            ev.lagrangian_gradient(p, grad);
            let force_residual = force_residual(net, &dofs, grad);
            // The dropped bubble's area is implied by all the others, so its error collects the
            // round-off of every area sum: it is held to the tolerance times sqrt(number of
            // bubbles) (independent roundings add in quadrature).
            let relative = |b: usize| ev.area_error[b].abs() / net.bubbles[b].target_area;
            let area_residual =
                (0..nb.saturating_sub(1)).fold((ev.push_error / moment_scale).abs(), |m, b| m.max(relative(b)));
            let area_residual = if nb > 0 { area_residual.max(relative(nb - 1) / (nb as f64).sqrt()) } else { 0.0 };
            if !(force_residual.is_finite() && area_residual.is_finite() && ev.energy.is_finite()) {
                return Err(SolverError::NotFinite { step: steps });
            }
            // Newton's last digits of the areas can sit in the round-off of the solve: a residual
            // within ten times the tolerance that has stopped improving counts as converged.
            if area_residual < 0.5 * best_area {
                best_area = area_residual;
                stale = 0;
            } else {
                stale += 1;
            }
            let areas_done = area_residual <= area_tolerance
                || (stale >= STALE_STEPS && area_residual <= ROUNDOFF_MARGIN * area_tolerance);
            if force_residual <= opts.force_tolerance && areas_done {
                let mean = p[..nb].iter().sum::<f64>() / nb as f64;
                let pressures = p[..nb].iter().map(|x| x - mean).collect();
                follow(net, push, |net| net.wrap_into_cell());
                let mu = push.as_ref().map(|_| p[nb]);
                return Ok(RelaxReport {
                    newton_steps: steps,
                    topology: counts,
                    energy: ev.energy,
                    pressures,
                    force_residual,
                    area_residual,
                    push_multiplier: mu,
                    push_pressure_jump: mu.map(|m| net.domain.lx * m),
                    push_offsets: push.as_ref().map(|c| c.offsets.clone()),
                });
            }
            if steps >= max_steps {
                return Err(SolverError::NoConvergence { steps, force_residual, area_residual });
            }
            steps += 1;
            let factorisation = |reason: String| SolverError::Factorisation { step: steps, reason };
            // Near convergence the last factorisation still describes the KKT matrix to the size
            // of the last step: one chord step with it (right-hand side: the Lagrangian's
            // gradient, dual part an increment of the multipliers) converges as fast as a Newton
            // step would at that point, without factorising again.
            // Chord steps go on while each cuts the force residual tenfold (the old matrix is
            // still close); otherwise factorise again.
            let chord = fresh_factor
                && shift == 0.0
                && force_residual < CHORD_FORCE
                && area_residual < CHORD_AREA
                && force_residual < 0.1 * last_force;
            last_force = force_residual;
            if !chord {
                if !assembled {
                    ev.evaluate_with_push(net, &dofs, p, push_target);
                }
                // The KKT analysis survives topological changes and relaxations (`KktPattern::update`):
                // an unchanged pattern (a quasistatic sequence repeats it until its topology changes)
                // needs nothing; after a T1 (same unknowns, a few entries moved) the symbolic
                // factorisation is kept when the new entries lie in its structure; otherwise it is
                // redone in the same elimination order, at most ORDERING_REUSES times in a row and
                // while the fill stays close to the fresh order's (it grows with each swap), and in a
                // new order when the unknowns change (contact changes).
                let same = || kkt.is_some() && *analysed_primal == dofs.n_primal && *entries == ev.entries;
                if !analysed && !same() {
                    let done = match kkt.as_mut() {
                        Some(k) => k
                            .update(dofs.n, dofs.n_primal, &ev.entries, *ordering_reuses < ORDERING_REUSES)
                            .map_err(|e| factorisation(e.to_string()))?,
                        None => {
                            let k = KktPattern::new(dofs.n, dofs.n_primal, &ev.entries, None)
                                .map_err(|e| factorisation(e.to_string()))?;
                            *kkt = Some(k);
                            Reanalysis::Fresh
                        }
                    };
                    *ordering_reuses = match done {
                        Reanalysis::Mapped | Reanalysis::Extended => *ordering_reuses,
                        Reanalysis::ReusedOrder => *ordering_reuses + 1,
                        Reanalysis::Fresh => 0,
                    };
                    entries.clone_from(&ev.entries);
                    *analysed_primal = dofs.n_primal;
                    *factor_kept = false;
                    if trace {
                        let size = kkt.as_ref().map_or(0, KktPattern::factor_len);
                        eprintln!("step {steps}: KKT analysis {done:?}, factor of {size} values");
                    }
                }
                analysed = true;
            }
            let pat = kkt.as_mut().expect("analysed above");
            // Increment form: the right-hand side is the current residual, the solution the step
            // and minus the change of the multipliers, so that the solve's relative error is
            // relative to the residual (which the step removes), not to the gradient and the
            // pressures themselves.
            let fill_rhs = |rhs: &mut Vec<f64>| {
                rhs.clear();
                rhs.extend(grad.iter().map(|g| -g));
                rhs.extend(dofs.dual.iter().enumerate().filter(|(_, d)| d.is_some()).map(|(b, _)| -ev.area_error[b]));
                if dofs.push.is_some() {
                    rhs.push(-ev.push_error);
                }
            };
            fill_rhs(rhs);
            // Near an equilibrium of an unchanged topology (a quasistatic iteration without
            // T1s), the kept factorisation of an earlier matrix preconditions the solve with
            // the new one: refinement sweeps against the new matrix replace the factorisation.
            // It is accepted only while each solve cuts the error to PRECONDITIONED_RATE of what
            // it was or less, i.e. while the old factor's inverse times the new matrix is close
            // to the identity; then no eigenvalue of the matrices between the two crosses zero, and the
            // new matrix has the old one's inertia, that of a minimum.
            let mut preconditioned = false;
            if !chord && *factor_kept && force_residual < CHORD_FORCE && area_residual < CHORD_AREA {
                pat.scatter(&ev.values);
                // What the step must remove of each residual for the next check to pass: a
                // tenth of the tolerance, as a fraction of the residual now (at least
                // INCREMENT_ACCURACY, at most PRECONDITIONED_ACCURACY).
                let needed = |tolerance: f64, residual: f64| {
                    (0.1 * tolerance / residual).clamp(INCREMENT_ACCURACY, PRECONDITIONED_ACCURACY)
                };
                let accuracy = [needed(opts.force_tolerance, force_residual), needed(area_tolerance, area_residual)];
                let solves = pat.solve_preconditioned(rhs, PRECONDITIONED_SWEEPS, accuracy, PRECONDITIONED_RATE);
                preconditioned = solves.is_some();
                if preconditioned {
                    fresh_factor = true;
                    // The factor ages with each iteration: once it needs this many solves, the
                    // next attempt would likely fail, so the next step factorises instead.
                    if solves.is_some_and(|k| k >= PRECONDITIONED_RENEW) {
                        *factor_kept = false;
                    }
                } else {
                    *factor_kept = false;
                    fill_rhs(rhs);
                }
                if trace {
                    eprintln!("step {steps}: kept factorisation as preconditioner: {solves:?} solves");
                }
            }
            if !chord && !preconditioned {
                // Inertia control: shift the primal block until the factorisation shows a
                // minimum; start each step from a tenth of the last shift that worked.
                pat.scatter(&ev.values);
                let scale = pat.primal_diagonal_scale();
                shift = if shift * 0.1 < 1e-10 * scale { 0.0 } else { shift * 0.1 };
                loop {
                    let wrong = pat.factorise(shift).map_err(|e| factorisation(e.to_string()))?;
                    if trace && wrong > 0 {
                        eprintln!("step {steps}: shift {shift:.3e} leaves {wrong} wrong pivots");
                    }
                    if wrong == 0 {
                        break;
                    }
                    shift = if shift == 0.0 { 1e-8 * scale } else { shift * 10.0 };
                    if shift > 1e8 * scale {
                        return Err(factorisation(format!(
                            "no shift makes the KKT inertia that of a minimum ({wrong} wrong pivots)"
                        )));
                    }
                }
                fresh_factor = true;
                *factor_kept = shift == 0.0;
            }
            if !preconditioned {
                pat.solve_increment(rhs, REFINEMENT_SWEEPS, INCREMENT_ACCURACY);
            }
            let dz = &rhs[..dofs.n_primal];
            p_new.clear();
            p_new.extend(dofs.dual.iter().enumerate().map(|(b, d)| d.map_or(0.0, |d| p[b] - rhs[d])));
            if let Some(row) = dofs.push {
                p_new.push(p[nb] - rhs[row]);
            }
            base.save_from(net);
            // l1 merit: E + mu * sum |area error|, mu above the largest pressure.
            let pmax = p_new.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            merit_weight = merit_weight.max(2.0 * pmax + 1e-3 * net.gamma);
            let violation = constraint_violation(&dofs, &ev.area_error) + ev.push_error.abs();
            let merit0 = ev.energy + merit_weight * violation;
            let slope = ev.grad_energy.iter().zip(dz).map(|(g, d)| g * d).sum::<f64>() - merit_weight * violation;
            // At round-off level the merit cannot decrease measurably: a full step within the
            // noise is accepted.
            let noise = 1e-14 * (ev.energy.abs() + merit_weight * violation.max(net.domain.area() / p.len() as f64));
            let mut alpha = 1.0;
            let mut blockers = Blockers::default();
            let short_film = INVERSION_T1_FACTOR * opts.t1_length;
            let base_trace = trace.then(|| trace_line(net, ev, moment_scale));
            let accepted = loop {
                dofs.apply(net, base, dz, alpha);
                if !step_is_safe(net, base, short_film, &mut blockers.films) {
                    alpha *= 0.5;
                    if alpha < 1e-12 {
                        break false;
                    }
                    continue;
                }
                // Each trial is evaluated with first derivatives, so that the accepted one is
                // the next step's evaluation.
                dofs.refresh(net);
                ev.evaluate_gradient_with_push(net, &dofs, p, push_target);
                let areas_positive = ev.area_error.iter().zip(&net.bubbles).all(|(e, b)| e + b.target_area > 0.0);
                if areas_positive && contacts_are_safe(net, base, short_film, &mut blockers) {
                    let violation = constraint_violation(&dofs, &ev.area_error) + ev.push_error.abs();
                    let merit = ev.energy + merit_weight * violation;
                    if merit <= merit0 + ARMIJO * alpha * slope.min(0.0) || (alpha == 1.0 && merit - merit0 <= noise) {
                        break true;
                    }
                }
                alpha *= 0.5;
                if alpha < 1e-12 {
                    break false;
                }
            };
            if !accepted {
                base.restore(net);
                if trace {
                    eprintln!(
                        "step {steps}: line search failed; blockers: films {:?}, contacts {:?}",
                        blockers.films, blockers.contacts
                    );
                }
                // Blocked by short films or contacts the step would push through zero or into
                // the obstacle: change their topology instead and carry on.
                if forced(net, push, &mut blockers, opts.t1_length, &mut forced_budget, &mut counts)? {
                    if trace {
                        eprintln!("step {steps}: line search blocked; topological changes instead");
                    }
                    break;
                }
                return Err(SolverError::LineSearch {
                    step: steps,
                    reason: format!("no decrease of the merit function along the Newton direction (slope {slope:.3e})"),
                });
            }
            at_trial = true;
            if let Some(line) = base_trace {
                let kind = if chord { " (chord)" } else { "" };
                eprintln!(
                    "step {steps}: {line} force {force_residual:.3e} area {area_residual:.3e} alpha {alpha:.3e} shift {shift:.3e}{kind}"
                );
            }
            for (pb, pn) in p.iter_mut().zip(p_new.iter()) {
                *pb += alpha * (pn - *pb);
            }
            // A step cut to a sliver by short films that it would turn inside out: the Newton
            // step asks for their T1s, so do them now rather than crawl towards zero length.
            if alpha < INVERSION_STALL
                && forced(net, push, &mut blockers, opts.t1_length, &mut forced_budget, &mut counts)?
            {
                if trace {
                    eprintln!("step {steps}: changes of films the step would invert");
                }
                break;
            }
            if opts.t1_length > 0.0 && has_short_sides(net, opts.t1_length) {
                let done = follow(net, push, |net| topology::t1_pass(net, opts.t1_length));
                if done.total() > 0 {
                    counts.add(done);
                    net.validate()?;
                    break;
                }
            }
        }
    }
}

/// Whether some film or boundary contact has a chord shorter than `t1_length`: otherwise a T1
/// pass has nothing to do (an arc is never shorter than its chord), and the carrying of the push
/// offsets around it (two walks of every bubble) is skipped.
fn has_short_sides(net: &Network, t1_length: f64) -> bool {
    let short = |v: crate::geometry::Vec2| v.norm() < t1_length;
    (0..net.films.len()).any(|f| short(net.chord(f)))
        || net.bubbles.iter().flat_map(|b| &b.sides).any(|&side| {
            let d = net.side(side);
            matches!(side, Side::Contact { .. })
                && short(net.vertices[d.to].pos + net.domain.offset(d.shift) - net.vertices[d.from].pos)
        })
}

/// The trace's energy and worst area error of an evaluation.
fn trace_line(net: &Network, ev: &Evaluation, moment_scale: f64) -> String {
    let push = (ev.push_error / moment_scale).abs();
    let worst = ev
        .area_error
        .iter()
        .zip(&net.bubbles)
        .map(|(e, b)| e.abs() / b.target_area)
        .enumerate()
        .fold((usize::MAX, push), |m, (i, x)| if x > m.1 { (i, x) } else { m });
    format!("E {:.15} (worst area: bubble {}, push {push:.1e})", ev.energy, worst.0 as isize)
}

/// Largest Lagrangian gradient component, in force units (gamma): shape components are divided
/// by their film's chord length.
fn force_residual(net: &Network, dofs: &DofMap, grad: &[f64]) -> f64 {
    let mut r = 0.0f64;
    for vd in &dofs.vertex {
        for k in 0..vd.count {
            r = r.max(grad[vd.start + k].abs());
        }
    }
    for (fi, &k) in dofs.film.iter().enumerate() {
        r = r.max(grad[k].abs() / net.chord(fi).norm());
    }
    r
}

/// Sum of |area error| over the constrained bubbles.
fn constraint_violation(dofs: &DofMap, area_error: &[f64]) -> f64 {
    dofs.dual.iter().zip(area_error).filter(|(d, _)| d.is_some()).map(|(_, e)| e.abs()).sum()
}

/// Whether moving from the saved state `base` to the network's current state is a step the
/// solver would take: no film inverts, collapses or closes up, no contact passes through zero,
/// nothing enters the obstacle, every area stays positive. For predictors outside the solver.
pub fn move_is_safe(net: &Network, base: &State) -> bool {
    step_is_safe(net, base, 0.0, &mut Vec::new())
        && (0..net.bubbles.len()).all(|b| net.area(b) > 0.0)
        && contacts_are_safe(net, base, 0.0, &mut Blockers::default())
}

/// What blocks a line search and can be removed by a topological change: a short film (T1 or
/// foot on), or a short boundary contact (foot off), given as (bubble, side).
#[derive(Default)]
struct Blockers {
    films: Vec<FilmId>,
    contacts: Vec<(usize, usize)>,
}

impl Blockers {
    fn is_empty(&self) -> bool {
        self.films.is_empty() && self.contacts.is_empty()
    }
}

/// No boundary contact passes through zero length or shrinks below [`CHORD_SHRINK_LIMIT`] of its
/// length in one step, and no free vertex or film midpoint enters the obstacle. What blocks the
/// step and could change topology instead is noted: contacts shorter than `short` that would
/// pass through zero, and films shorter than `short` at a vertex (or of a film) entering the
/// obstacle.
fn contacts_are_safe(net: &Network, base: &State, short: f64, blockers: &mut Blockers) -> bool {
    let mut safe = true;
    for (bi, b) in net.bubbles.iter().enumerate() {
        for (k, &side) in b.sides.iter().enumerate() {
            let Side::Contact { boundary, from, to, shift } = side else { continue };
            let off = net.domain.offset(shift);
            let old_chord = (base.pos[to] + off - base.pos[from]).norm();
            let ok = match boundary {
                Boundary::Obstacle => {
                    let outline = net.obstacle.as_ref().expect("obstacle contacts need the obstacle");
                    let per = outline.perimeter();
                    // The contact is the ccw stretch from `to` to `from`.
                    let len = |s_from: f64, s_to: f64| (s_from - s_to).rem_euclid(per);
                    let new = len(
                        net.vertices[from].anchor.obstacle_s().unwrap_or(0.0),
                        net.vertices[to].anchor.obstacle_s().unwrap_or(0.0),
                    );
                    let old = len(base.s[from], base.s[to]);
                    new > CHORD_SHRINK_LIMIT * old && new < old + 0.5 * per
                }
                Boundary::Wall(_) => {
                    let new = net.vertices[to].pos + off - net.vertices[from].pos;
                    let old = base.pos[to] + off - base.pos[from];
                    new.dot(&old) > 0.0 && new.norm() > CHORD_SHRINK_LIMIT * old.norm()
                }
            };
            if !ok {
                safe = false;
                if old_chord < short {
                    blockers.contacts.push((bi, k));
                }
            }
        }
    }
    let Some(outline) = &net.obstacle else { return safe };
    let (lo, hi) = outline.bounds();
    let near = |p: crate::geometry::Vec2| p.x > lo.x && p.x < hi.x && p.y > lo.y && p.y < hi.y;
    let inside: Vec<usize> = (0..net.vertices.len())
        .filter(|&v| net.vertices[v].anchor == Anchor::Free && near(net.vertices[v].pos))
        .filter(|&v| outline.contains(net.vertices[v].pos))
        .collect();
    let film_is_short = |fi: usize| {
        let f = &net.films[fi];
        (base.pos[f.ends[1]] + net.domain.offset(f.shift) - base.pos[f.ends[0]]).norm() < short
    };
    for (fi, f) in net.films.iter().enumerate() {
        let mid = net.vertices[f.ends[0]].pos + crate::geometry::arc::point_at(net.chord(fi), f.phi, 0.5);
        let at_inside = f.ends.iter().any(|v| inside.contains(v));
        if at_inside || (near(mid) && outline.contains(mid)) {
            safe = false;
            if film_is_short(fi) {
                blockers.films.push(fi);
            }
        }
    }
    safe
}

/// The forced changes of a blocked step ([`force_changes`]) while the budget lasts (forced
/// changes are bounded so that no pair of films can swap back and forth for ever): whether any
/// was made.
fn forced(
    net: &mut Network,
    push: &mut Option<PushConstraint>,
    blockers: &mut Blockers,
    t1_length: f64,
    budget: &mut usize,
    counts: &mut PassCounts,
) -> Result<bool, SolverError> {
    if blockers.is_empty() || *budget == 0 {
        return Ok(false);
    }
    let done = force_changes(net, push, blockers, t1_length);
    if done.total() == 0 {
        return Ok(false);
    }
    *budget = budget.saturating_sub(done.total());
    counts.add(done);
    net.validate()?;
    Ok(true)
}

/// The topological changes of the blocking films and contacts (deduplicated), at most one per
/// bubble, films first.
fn force_changes(
    net: &mut Network,
    push: &mut Option<PushConstraint>,
    blockers: &mut Blockers,
    t1_length: f64,
) -> PassCounts {
    blockers.films.sort_unstable();
    blockers.films.dedup();
    blockers.contacts.sort_unstable();
    blockers.contacts.dedup();
    let mut done = follow(net, push, |net| topology::change_films(net, &blockers.films, t1_length));
    if done.total() == 0 {
        done = follow(net, push, |net| topology::change_contacts(net, &blockers.contacts, t1_length));
    }
    done
}

/// Run `change` on the network and carry the push offsets across it (a wrap or a topological
/// change can move a bubble's first corner by a period), so that M is unchanged by it.
fn follow<T>(net: &mut Network, push: &mut Option<PushConstraint>, change: impl FnOnce(&mut Network) -> T) -> T {
    let before = push.as_ref().map(|c| moment::unwrapped_centroids_x(net, &c.offsets));
    let out = change(net);
    if let (Some(c), Some(before)) = (push.as_mut(), before) {
        c.offsets = moment::follow_offsets(net, &before);
    }
    out
}

/// No film inverts, collapses or closes into a circle (the bubbles' areas are checked apart).
/// Films shorter than `short_film` that the trial state turns by more than 90 degrees (through
/// zero length) are noted in `blockers`.
fn step_is_safe(net: &Network, base: &State, short_film: f64, blockers: &mut Vec<FilmId>) -> bool {
    let mut safe = true;
    for (fi, f) in net.films.iter().enumerate() {
        if !(f.phi.abs() < PHI_LIMIT) {
            safe = false;
            continue;
        }
        let old = base.pos[f.ends[1]] + net.domain.offset(f.shift) - base.pos[f.ends[0]];
        let new = net.chord(fi);
        if !(new.dot(&old) > 0.0) {
            safe = false;
            if old.norm() < short_film {
                blockers.push(fi);
            }
        } else if new.norm() < CHORD_SHRINK_LIMIT * old.norm() {
            safe = false;
        }
    }
    safe
}
