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
pub mod timing;

pub use crate::push::{Multipliers, PushConstraint, moment};

use crate::counters::StageCounters;
use crate::geometry::Vec2;
use crate::network::{Anchor, Boundary, FilmId, Network, Side};
use crate::push::follow;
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
    /// An optional push: a constraint on the x-moment of a fundamental domain ([`crate::push`]).
    /// `None`: no push.
    pub push: Option<PushConstraint>,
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
    /// Largest |area - target| / target at the end (and, with a push, |M - target| / (lx A_total));
    /// the dropped bubble's constraint is implied by the others, so its error is that of the total
    /// area and counts relative to the total area.
    pub area_residual: f64,
    /// Whether the area residual stopped improving above the tolerance, at the round-off floor of
    /// the solve (within [`ROUNDOFF_MARGIN`] times the tolerance), and was accepted there:
    /// `area_residual` is then that floor.
    pub area_at_floor: bool,
    /// The push constraint's multiplier mu (`dE / d target`), when pushed.
    pub push_multiplier: Option<f64>,
    /// `lx * mu`: the jump of the physical pressure across the seam, when pushed. A film with
    /// period jump `j` ([`moment::film_period_jumps`]) between bubbles `left` and `right` has
    /// Laplace pressure difference `p_left - p_right + j * push_pressure_jump`.
    pub push_pressure_jump: Option<f64>,
    /// The push offsets carried to the final network (after its topological changes and wrap).
    pub push_offsets: Option<Vec<i32>>,
    /// Wall time of the relaxation by stage (`relax` and the Newton work; the other stages are
    /// the flow's).
    pub counters: StageCounters,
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
    #[error(
        "film {film} between bubbles {} and {} at ({:.6}, {:.6}) must vanish (its length is down to \
         {length:.3e}), but T1s are disabled (topology.t1_length = 0): the model cannot continue \
         without a T1 (Newton step {step})",
        bubbles[0], bubbles[1], position.x, position.y
    )]
    FilmMustVanish { step: usize, film: FilmId, bubbles: [crate::network::BubbleId; 2], position: Vec2, length: f64 },
    #[error(
        "the residuals stopped improving at force {force_residual:.3e} and area {area_residual:.3e} \
         (tolerances {force_tolerance:.1e} and {area_tolerance:.1e}) over {stale} Newton steps in a row \
         (Newton step {step}): the round-off floor of this foam lies above the tolerances (raise \
         solver.force_tolerance or solver.area_tolerance)"
    )]
    Stagnated {
        step: usize,
        stale: usize,
        force_residual: f64,
        area_residual: f64,
        force_tolerance: f64,
        area_tolerance: f64,
    },
    #[error("a non-finite number appeared at Newton step {step}")]
    NotFinite { step: usize },
    #[error(
        "the starting areas are too far from their targets: after {stages} stages of relaxation towards \
         them ({steps} Newton steps) a bubble is still off its target by {worst:.3e} of it (each stage \
         moves the targets by at most {STAGE_AREA_STEP} of a target)"
    )]
    Staging { stages: usize, steps: usize, worst: f64 },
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
/// Most stages of a staged relaxation. Each stage moves the targets by at most
/// [`STAGE_AREA_STEP`] of a target, so the worst relative error falls by about that much per
/// stage; one that falls by less than half of it, or a relaxation that has used its Newton steps,
/// ends the staging too (a bidisperse foam of ratio 100 starts about 20 off and takes about 20).
const MAX_STAGES: usize = 1000;
/// Steps without halving the area residual after which it counts as round-off...
const STALE_STEPS: usize = 3;
/// ...if it is within this factor of the area tolerance.
pub const ROUNDOFF_MARGIN: f64 = 10.0;
/// Full Newton steps in a row within one topology that do not halve the residuals (relative to
/// their tolerances) after which a relaxation stops as stagnated: Newton's full steps converge
/// quadratically, so so many without progress mean the residuals are the round-off of the
/// evaluation, which more steps cannot remove.
pub const STAGNATION_STEPS: usize = 8;
/// How far above its tolerance a stuck area residual is accepted as the floor after
/// [`STAGNATION_STEPS`] stale steps: the floor of [`area_floor`] is that of the coordinates, but
/// the solve's own round-off on large foams (10,000 bubbles and up) has been seen 40 times above
/// it (8.1e-12 against 2.0e-13, forces at 2.4e-13), which a relative area error of 1e-11 leaves
/// far below any physical effect (the drag's statistical error is 1e-3 relative).
pub const STAGNATION_MARGIN: f64 = 100.0;
/// Changes among the same bubbles by one relaxation's passes after which its passes make them no
/// more: an element changed back and forth so often flips at the T1 length (a contact with a thin
/// obstacle, say) instead of settling, and is left shorter than the T1 length until the next
/// relaxation. A lower limit stops T1s that a foam far from equilibrium undoes and redoes a few
/// times while it settles (the jittered brick foam of tests/evolver_crosscheck.rs).
const FLIP_LIMIT: usize = 8;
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
/// The first and the largest shift (relative to the primal diagonal's mean) of a Newton step
/// that is solved again, shifted, after its line search found no acceptable step (see
/// `Newton::rescue`); each retry shifts ten times more.
const RESCUE_SHIFT_START: f64 = 1e-2;
const RESCUE_SHIFT_LIMIT: f64 = 1e4;
/// A step cut below this is short; so many short steps in a row crawl, and are rescued as a
/// failed search is. A settling foam can cut its steps for a stretch while films shrink to their
/// T1s (the jittered brick foam of tests/evolver_crosscheck.rs does, and a rescue after 16 such
/// steps kept it from converging); the crawls at a fold last hundreds of steps.
const SHORT_STEP: f64 = 1e-2;
const CRAWL_STEPS: usize = 50;
/// While rescued, a step cut below this (two halvings) means the shift is too small for the
/// merit to accept its steps (see `Newton::adapt_rescue`).
const RESCUE_CUT: f64 = 0.25;
/// Rescues of one relaxation. The folds at the obstacle's corners take two to four; a relaxation
/// that needs more is left to fail as before, and the run's own retries (smaller pushes, a
/// pinch-off) take over rather than the relaxation spending its Newton steps in rescues.
const RESCUE_BUDGET: usize = 8;
/// Refinement sweeps after each KKT solve.
pub(crate) const REFINEMENT_SWEEPS: usize = 2;
/// Accuracy of a Newton step's solve relative to the residual it removes (see
/// [`KktPattern::solve_increment`]).
const INCREMENT_ACCURACY: f64 = 1e-10;

/// What a relaxation whose residuals have stopped improving for `stale` Newton steps in a row
/// in the round-off band comes to (see `Newton::progress`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Fewer than [`STAGNATION_STEPS`] stale steps: step on.
    Continue,
    /// Converged at the round-off floor: the forces meet their tolerance and the area residual,
    /// stuck, is within [`STAGNATION_MARGIN`] times its tolerance.
    AtFloor,
    /// The residuals are stuck above what the floor can explain: the stagnation error.
    Stagnated,
}

/// The round-off floor rule. After [`STALE_STEPS`] evaluations without halving the area
/// residual, one within [`ROUNDOFF_MARGIN`] times the area tolerance (with the forces met)
/// is accepted at once (`Newton::converged`). After [`STAGNATION_STEPS`] Newton steps in a row in
/// the round-off band (force below 1e-3, relative area below 1e-6) that do not halve the
/// residual ratio (the larger of force and area over their tolerances), with the forces met, an
/// area residual within [`STAGNATION_MARGIN`] times its tolerance is accepted as the floor;
/// otherwise (forces not met, or areas further off) the relaxation fails as stagnated. Either way
/// a relaxation stuck at round-off ends within `STAGNATION_STEPS` steps of reaching it.
pub fn stagnation_verdict(force: f64, area: f64, force_tolerance: f64, area_tolerance: f64, stale: usize) -> Verdict {
    if stale < STAGNATION_STEPS {
        Verdict::Continue
    } else if force <= force_tolerance && area <= STAGNATION_MARGIN * area_tolerance {
        Verdict::AtFloor
    } else {
        Verdict::Stagnated
    }
}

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
    multipliers: Option<&Multipliers>,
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
    /// A second-order correction of a trial step and the corrected step (see
    /// [`Newton::line_search`]).
    correction: Vec<f64>,
    corrected: Vec<f64>,
    base: State,
    kkt: KktState,
    /// Wall time of the last relaxation by stage.
    counters: StageCounters,
}

impl Workspace {
    /// Wall time by stage of the last relaxation in this workspace, finished or failed.
    pub fn counters(&self) -> &StageCounters {
        &self.counters
    }

    /// How the KKT pattern was last analysed (`None` before any analysis).
    pub(crate) fn last_analysis(&self) -> Option<Reanalysis> {
        self.kkt.last
    }
}

/// The KKT analysis a workspace keeps across Newton steps, topologies and relaxations.
#[derive(Default)]
struct KktState {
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
    /// How the last analysis went.
    last: Option<Reanalysis>,
}

/// [`relax_from`] reusing `ws` from earlier relaxations (of this or any network). The report's
/// counters (and [`Workspace::counters`], also after a failure) time its stages.
pub fn relax_in(
    net: &mut Network,
    opts: &SolverOptions,
    multipliers: Option<&Multipliers>,
    ws: &mut Workspace,
) -> Result<RelaxReport, SolverError> {
    ws.counters = StageCounters::default();
    ws.counters.relax.start();
    let out = relax_in_stages(net, opts, multipliers, ws);
    ws.counters.relax.pause();
    out.map(|report| RelaxReport { counters: ws.counters.clone(), ..report })
}

/// [`relax_in`] without its timing: the stages towards far targets, then the real problem.
fn relax_in_stages(
    net: &mut Network,
    opts: &SolverOptions,
    multipliers: Option<&Multipliers>,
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
        Some(m) if m.len() == n_mult && m.values().iter().all(|x| x.is_finite()) => m.values().to_vec(),
        _ => vec![0.0; n_mult],
    };
    // Pressures are defined up to a constant, but the solver's are those with the dropped
    // bubble at 0: its constraint row is absent, so any other choice would show up as a force.
    if let Some(d) = dofs::dropped_bubble(net) {
        let reference = p[d];
        p[..net.bubbles.len()].iter_mut().for_each(|x| *x -= reference);
    }
    let mut steps = 0usize;
    let mut counts = PassCounts::default();
    let stage_opts = SolverOptions { force_tolerance: 1e-6, area_tolerance: 1e-9, ..opts.clone() };
    let with_stage_steps = |e: SolverError, steps: usize| match e {
        SolverError::NoConvergence { steps: s, force_residual, area_residual } => {
            SolverError::NoConvergence { steps: s + steps, force_residual, area_residual }
        }
        other => other,
    };
    let mut last_worst = f64::INFINITY;
    for stages in 0.. {
        let worst = areas.iter().zip(&targets).map(|(a, t)| (t - a).abs() / t).fold(0.0f64, f64::max);
        if worst <= STAGE_AREA_STEP {
            break;
        }
        let stalled = !(worst <= last_worst - 0.5 * STAGE_AREA_STEP);
        if stages >= MAX_STAGES || steps >= opts.max_newton_steps || stalled {
            return Err(SolverError::Staging { stages, steps, worst });
        }
        last_worst = worst;
        let s = STAGE_AREA_STEP / worst;
        for ((bubble, &a), &target) in net.bubbles.iter_mut().zip(&areas).zip(&targets) {
            bubble.target_area = a + s * (target - a);
        }
        let stage = newton(net, &stage_opts, &mut p, &mut push, opts.max_newton_steps.saturating_sub(steps), ws);
        for (b, t) in net.bubbles.iter_mut().zip(&targets) {
            b.target_area = *t;
        }
        let stage = stage.map_err(|e| with_stage_steps(e, steps))?;
        steps += stage.newton_steps;
        counts.add(stage.topology);
        areas.clear();
        areas.extend((0..net.bubbles.len()).map(|b| net.area(b)));
    }
    let mut report = newton(net, opts, &mut p, &mut push, opts.max_newton_steps.saturating_sub(steps), ws)
        .map_err(|e| with_stage_steps(e, steps))?;
    report.newton_steps += steps;
    report.topology.add(counts);
    Ok(report)
}

/// Progress lines on stderr, one per Newton event, when `FOAMFLOW_TRACE` is set; nothing
/// otherwise (the lines are not even formatted).
struct Trace {
    on: bool,
}

impl Trace {
    fn from_env() -> Trace {
        Trace { on: std::env::var_os("FOAMFLOW_TRACE").is_some() }
    }

    /// `step {step}: {line}`.
    fn line(&self, step: usize, line: impl FnOnce() -> String) {
        if self.on {
            eprintln!("step {step}: {}", line());
        }
    }

    /// A part of a later line that must be computed now.
    fn capture(&self, part: impl FnOnce() -> String) -> Option<String> {
        self.on.then(part)
    }
}

/// The residuals of a Newton iterate: largest force (units of gamma) and relative area error.
#[derive(Clone, Copy)]
struct Residuals {
    force: f64,
    area: f64,
}

/// What the Newton steps of one topology share: its unknowns and the state of its analysis.
struct TopologySteps {
    dofs: DofMap,
    /// Whether this topology's KKT pattern has been analysed (or found unchanged).
    analysed: bool,
    /// Whether the factorisation in the workspace is this topology's and still worth reusing.
    fresh_factor: bool,
    /// The force residual when the factorisation was last used.
    last_force: f64,
    /// Weight of the constraint violation in the l1 merit function (never decreases).
    merit_weight: f64,
    /// Last diagonal shift of the primal block that gave a minimum's inertia.
    shift: f64,
    /// Whether the evaluation holds the accepted line-search trial's evaluation of the current
    /// state (no KKT entries): the next step starts from it, and only a factorisation needs more.
    at_trial: bool,
    /// The smallest residual ratio (largest of force and area over their tolerances) after a
    /// step, and the steps in a row in the round-off band since it last halved.
    best_ratio: f64,
    stale_steps: usize,
    /// The least shift of the next factorisation: nonzero while a step is solved again after
    /// its line search failed (see `Newton::rescue`).
    rescue_shift: f64,
    /// Accepted steps in a row cut below [`SHORT_STEP`].
    short_steps: usize,
}

/// What the merit of a line search's trial point needs besides the point itself.
struct Trial<'a> {
    base: &'a State,
    p: &'a [f64],
    push_target: Option<(&'a [i32], f64)>,
    /// Films shorter than this must not invert (see [`step_is_safe`]).
    short_film: f64,
    merit_weight: f64,
}

impl Trial<'_> {
    /// The l1 merit of the network's trial point, evaluated with first derivatives into `ev`
    /// (so that an accepted trial is the next step's evaluation), or `None` when the trial is
    /// unsafe: a film inverted, a bubble's area not positive, a contact unsafe (their films and
    /// contacts go to `blockers`).
    fn merit(&self, net: &Network, dofs: &mut DofMap, ev: &mut Evaluation, blockers: &mut Blockers) -> Option<f64> {
        if !step_is_safe(net, self.base, self.short_film, &mut blockers.films) {
            return None;
        }
        dofs.refresh(net);
        ev.evaluate_gradient_with_push(net, dofs, self.p, self.push_target);
        let areas_positive = ev.area_error.iter().zip(&net.bubbles).all(|(e, b)| e + b.target_area > 0.0);
        if !(areas_positive && contacts_are_safe(net, self.base, self.short_film, blockers)) {
            return None;
        }
        let violation = constraint_violation(dofs, &ev.area_error) + ev.push_error.abs();
        Some(ev.energy + self.merit_weight * violation)
    }
}

/// How a line search ended.
struct LineSearch {
    accepted: bool,
    alpha: f64,
    slope: f64,
    /// What blocked it and can change topology instead.
    blockers: Blockers,
    /// Whether its shortest trial was refused as unsafe (a film or vertex entering the
    /// obstacle, a film inverting), not for its merit: the run's pinch-off answers that, not a
    /// rescue.
    blocked: bool,
    /// The trace's energy and worst area error before the step.
    base_trace: Option<String>,
    /// Trials refused before the accepted (or last) one: as unsafe, and for their merit. Traced,
    /// to tell whether a cut step is cut by a film it would invert or by the merit.
    refused: Refusals,
}

#[derive(Clone, Copy, Debug, Default)]
struct Refusals {
    unsafe_trials: usize,
    merit_trials: usize,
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
    let nb = net.bubbles.len();
    // The push fixes the rigid x translation itself, an obstacle both.
    let free = net.obstacle.is_none();
    let mut newton = Newton {
        trace: Trace::from_env(),
        nb,
        pin: Pin { x: free && push.is_none(), y: free && net.domain.is_periodic_y() },
        moment_scale: net.domain.lx * net.bubbles.iter().map(|b| b.target_area).sum::<f64>(),
        total_target: net.bubbles.iter().map(|b| b.target_area).sum::<f64>(),
        area_tolerance: opts.area_tolerance.max(area_floor(net)),
        max_steps,
        steps: 0,
        counts: PassCounts::default(),
        best_area: f64::INFINITY,
        stale: 0,
        at_floor: false,
        pass_sets: Vec::new(),
        // Forced T1s (films the Newton step wants to invert) are bounded, so that no pair of
        // films can swap back and forth for ever.
        forced_budget: 16 + net.films.len() / 4,
        rescue_budget: RESCUE_BUDGET,
        net,
        opts,
        p,
        push,
        ws,
    };
    loop {
        if let Some(report) = newton.one_topology()? {
            return Ok(report);
        }
    }
}

/// A Newton run: the problem, the workspace, and what is carried from one topology to the next.
struct Newton<'a> {
    net: &'a mut Network,
    opts: &'a SolverOptions,
    p: &'a mut [f64],
    push: &'a mut Option<PushConstraint>,
    ws: &'a mut Workspace,
    trace: Trace,
    nb: usize,
    pin: Pin,
    moment_scale: f64,
    /// Sum of the target areas.
    total_target: f64,
    area_tolerance: f64,
    max_steps: usize,
    steps: usize,
    counts: PassCounts,
    /// Best area residual so far, and the steps since it last halved.
    best_area: f64,
    stale: usize,
    /// Whether the last convergence test accepted the areas at their round-off floor.
    at_floor: bool,
    /// The bubble sets of the changes made by the passes over short films and contacts (not the
    /// forced ones), in order.
    pass_sets: Vec<Vec<u64>>,
    forced_budget: usize,
    /// Rescues left to this relaxation (see `Newton::rescue`).
    rescue_budget: usize,
}

impl Newton<'_> {
    /// One topology: analyse once, then Newton steps until converged (the report) or until a
    /// topological change ends the topology (`None`).
    fn one_topology(&mut self) -> Result<Option<RelaxReport>, SolverError> {
        let mut t = TopologySteps {
            dofs: DofMap::with_push(self.net, self.pin, self.push.is_some()),
            analysed: false,
            fresh_factor: false,
            last_force: f64::INFINITY,
            merit_weight: 0.0,
            shift: 0.0,
            at_trial: false,
            best_ratio: f64::INFINITY,
            stale_steps: 0,
            rescue_shift: 0.0,
            short_steps: 0,
        };
        let mut alpha_last = 0.0;
        self.ws.ev.forget_push_constant_if_changed(self.net, self.push.as_ref().map(|c| &c.offsets[..]));
        loop {
            if !t.at_trial {
                self.ws.counters.evaluate.start();
                t.dofs.refresh(self.net);
                self.ws.ev.evaluate_with_push(self.net, &t.dofs, self.p, push_target(self.push));
                self.ws.counters.evaluate.pause();
            }
            let assembled = !t.at_trial;
            let r = self.residuals(&t.dofs)?;
            if self.converged(r) {
                return Ok(Some(self.report(r)));
            }
            if t.at_trial && self.progress(&mut t, r, alpha_last)? {
                self.at_floor = true;
                return Ok(Some(self.report(r)));
            }
            if self.steps >= self.max_steps {
                return Err(SolverError::NoConvergence {
                    steps: self.steps,
                    force_residual: r.force,
                    area_residual: r.area,
                });
            }
            self.steps += 1;
            let chord = self.direction(&mut t, r, assembled)?;
            let mut search = self.line_search(&mut t);
            let steps = self.steps;
            if !search.accepted {
                self.ws.base.restore(self.net);
                self.trace.line(steps, || {
                    format!(
                        "line search failed; blockers: films {:?}, contacts {:?}",
                        search.blockers.films, search.blockers.contacts
                    )
                });
                // Blocked by short films or contacts the step would push through zero or into
                // the obstacle: change their topology instead and carry on.
                if self.forced(&mut search.blockers)? {
                    self.trace.line(steps, || "line search blocked; topological changes instead".into());
                    return Ok(None);
                }
                // Without T1s a film squeezed to nothing stalls the steps until none is found:
                // that is the model's limit, not the solver's, so say which film.
                if !(self.opts.t1_length > 0.0)
                    && let Some(e) = vanishing_film(self.net, steps)
                {
                    return Err(e);
                }
                if !search.blocked && self.rescue(&mut t) {
                    continue;
                }
                return Err(SolverError::LineSearch {
                    step: steps,
                    reason: format!(
                        "no decrease of the merit function along the Newton direction (slope {:.3e})",
                        search.slope
                    ),
                });
            }
            t.at_trial = true;
            let alpha = search.alpha;
            alpha_last = alpha;
            self.adapt_rescue(&mut t, alpha);
            if let Some(line) = &search.base_trace {
                let kind = if chord { " (chord)" } else { "" };
                let (force_residual, area_residual, shift) = (r.force, r.area, t.shift);
                let Refusals { unsafe_trials, merit_trials } = search.refused;
                let refused = if unsafe_trials + merit_trials > 0 {
                    format!(" (refused: {unsafe_trials} unsafe, {merit_trials} for the merit)")
                } else {
                    String::new()
                };
                self.trace.line(steps, || {
                    format!(
                        "{line} force {force_residual:.3e} area {area_residual:.3e} alpha {alpha:.3e}{refused} shift {shift:.3e}{kind}"
                    )
                });
            }
            for (pb, pn) in self.p.iter_mut().zip(self.ws.p_new.iter()) {
                *pb += alpha * (pn - *pb);
            }
            if self.topology_changes(alpha, &mut search.blockers)? {
                return Ok(None);
            }
        }
    }

    /// The Lagrangian's gradient (into the workspace) and the residuals of the evaluated state.
    fn residuals(&mut self, dofs: &DofMap) -> Result<Residuals, SolverError> {
        let (net, ev, nb) = (&*self.net, &self.ws.ev, self.nb);
        ev.lagrangian_gradient(self.p, &mut self.ws.grad);
        let force_residual = force_residual(net, dofs, &self.ws.grad);
        // The dropped bubble's area is implied by all the others: its error is that of the total
        // area, the round-off of a sum of every bubble's area (which, measured, grows with the
        // number of bubbles faster than in quadrature), so it counts relative to the total area.
        let relative = |b: usize| match dofs.dual[b] {
            Some(_) => ev.area_error[b].abs() / net.bubbles[b].target_area,
            None => ev.area_error[b].abs() / self.total_target,
        };
        let area_residual = (0..nb).fold((ev.push_error / self.moment_scale).abs(), |m, b| m.max(relative(b)));
        if !(force_residual.is_finite() && area_residual.is_finite() && ev.energy.is_finite()) {
            return Err(SolverError::NotFinite { step: self.steps });
        }
        Ok(Residuals { force: force_residual, area: area_residual })
    }

    /// Whether the residuals meet the tolerances. Newton's last digits of the areas can sit in
    /// the round-off of the solve: a residual within ten times the tolerance that has stopped
    /// improving counts as converged.
    fn converged(&mut self, r: Residuals) -> bool {
        if r.area < 0.5 * self.best_area {
            self.best_area = r.area;
            self.stale = 0;
        } else {
            self.stale += 1;
        }
        let within = r.area <= self.area_tolerance;
        self.at_floor = !within && self.stale >= STALE_STEPS && r.area <= ROUNDOFF_MARGIN * self.area_tolerance;
        r.force <= self.opts.force_tolerance && (within || self.at_floor)
    }

    /// Count the Newton steps in a row in the round-off band (residuals below those of chord
    /// steps) that do not halve the topology's best residual ratio so far (`r`, after the step), full
    /// or not: near a minimum a damped or shifted step that gains nothing is
    /// the line search fighting round-off, as much as a full one. At [`STAGNATION_STEPS`] the
    /// relaxation ends (see [`stagnation_verdict`]): converged at its floor (`Ok(true)`) or the
    /// stagnation error.
    fn progress(&mut self, t: &mut TopologySteps, r: Residuals, alpha: f64) -> Result<bool, SolverError> {
        let ratio = (r.force / self.opts.force_tolerance).max(r.area / self.area_tolerance);
        // Only full, unshifted steps count: a step that the line search cut or a shift damped
        // says nothing about round-off (an iteration of the rounded square at a_r = 5 on foam 1
        // was stopped as stagnated at force 1.6e-4 when cut steps counted).
        let band = alpha == 1.0 && t.shift == 0.0 && r.force < CHORD_FORCE && r.area < CHORD_AREA;
        if !band || ratio < 0.5 * t.best_ratio {
            t.best_ratio = t.best_ratio.min(ratio);
            t.stale_steps = 0;
            return Ok(false);
        }
        t.stale_steps += 1;
        match stagnation_verdict(r.force, r.area, self.opts.force_tolerance, self.area_tolerance, t.stale_steps) {
            Verdict::Continue => Ok(false),
            Verdict::AtFloor => Ok(true),
            Verdict::Stagnated => Err(SolverError::Stagnated {
                step: self.steps,
                stale: t.stale_steps,
                force_residual: r.force,
                area_residual: r.area,
                force_tolerance: self.opts.force_tolerance,
                area_tolerance: self.area_tolerance,
            }),
        }
    }

    /// The report of a converged relaxation (the network wrapped into the cell).
    fn report(&mut self, r: Residuals) -> RelaxReport {
        let (p, nb) = (&*self.p, self.nb);
        let mean = p[..nb].iter().sum::<f64>() / nb as f64;
        let pressures = p[..nb].iter().map(|x| x - mean).collect();
        follow(self.net, self.push, |net| net.wrap_into_cell());
        let mu = self.push.as_ref().map(|_| p[nb]);
        RelaxReport {
            newton_steps: self.steps,
            topology: std::mem::take(&mut self.counts),
            energy: self.ws.ev.energy,
            pressures,
            force_residual: r.force,
            area_residual: r.area,
            area_at_floor: self.at_floor,
            push_multiplier: mu,
            push_pressure_jump: mu.map(|m| self.net.domain.lx * m),
            push_offsets: self.push.as_ref().map(|c| c.offsets.clone()),
            counters: StageCounters::default(),
        }
    }

    /// The Newton step of the evaluated state into `ws.rhs` (the primal step, then minus the
    /// change of the multipliers): a chord step with the last factorisation, a solve
    /// preconditioned by a kept one, or a fresh factorisation with inertia control. Whether it
    /// is a chord step.
    fn direction(&mut self, t: &mut TopologySteps, r: Residuals, assembled: bool) -> Result<bool, SolverError> {
        let (force_residual, area_residual) = (r.force, r.area);
        // Near convergence the last factorisation still describes the KKT matrix to the size
        // of the last step: one chord step with it (right-hand side: the Lagrangian's
        // gradient, dual part an increment of the multipliers) converges as fast as a Newton
        // step would at that point, without factorising again.
        // Chord steps go on while each cuts the force residual tenfold (the old matrix is
        // still close); otherwise factorise again.
        let chord = t.fresh_factor
            && t.shift == 0.0
            && t.rescue_shift == 0.0
            && force_residual < CHORD_FORCE
            && area_residual < CHORD_AREA
            && force_residual < 0.1 * t.last_force;
        t.last_force = force_residual;
        if !chord {
            if !assembled {
                self.ws.counters.evaluate.start();
                self.ws.ev.evaluate_with_push(self.net, &t.dofs, self.p, push_target(self.push));
                self.ws.counters.evaluate.pause();
            }
            if !t.analysed {
                self.ws.counters.symbolic.start();
                let done = self.analyse(&t.dofs);
                self.ws.counters.symbolic.pause();
                done?;
            }
            t.analysed = true;
        }
        let Workspace { ev, grad, rhs, kkt: state, .. } = &mut *self.ws;
        fill_rhs(rhs, grad, &t.dofs, ev);
        let preconditioned = !chord
            && t.rescue_shift == 0.0
            && state.factor_kept
            && force_residual < CHORD_FORCE
            && area_residual < CHORD_AREA
            && self.precondition(t, r);
        if chord {
            self.solve();
        } else if !preconditioned {
            self.factorise(t)?;
            self.solve();
        }
        Ok(chord)
    }

    /// After a line search that found no acceptable step and nothing to change, or after
    /// [`CRAWL_STEPS`] short steps in a row: whether to solve the steps with the primal block
    /// shifted (ten times more each time, within [`RESCUE_SHIFT_LIMIT`]). The foam is then at a fold, where its equilibrium branch ends (a
    /// contact change at a corner of the obstacle can leave it there): the KKT matrix is nearly
    /// singular, and the Newton step is the solve's round-off along the soft mode, along which
    /// the merit rises however short the step. A shifted step (Levenberg-Marquardt) descends
    /// along that mode in bounded steps instead; the films shorten and change topology where the
    /// foam gives way, and the shift adapts over the next steps ([`Newton::adapt_rescue`]). Runs whose searches succeed
    /// never come here, so their results are unchanged.
    fn rescue(&mut self, t: &mut TopologySteps) -> bool {
        let scale = self.ws.kkt.kkt.as_ref().map_or(0.0, KktPattern::primal_diagonal_scale);
        let least = (10.0 * t.shift).max(RESCUE_SHIFT_START * scale);
        if !(least <= RESCUE_SHIFT_LIMIT * scale) || self.rescue_budget == 0 {
            return false;
        }
        self.rescue_budget -= 1;
        t.rescue_shift = least;
        t.at_trial = false;
        t.fresh_factor = false;
        let steps = self.steps;
        self.trace.line(steps, || format!("rescue: the next steps shifted by at least {least:.3e}"));
        true
    }

    /// After a step accepted at `alpha` while rescued: the shift adapts as Levenberg-Marquardt's
    /// does. A full step relaxes it tenfold (it ends below [`RESCUE_SHIFT_START`] / 1e4 of the
    /// primal diagonal, where it no longer damps anything); a step cut below [`RESCUE_CUT`] by its
    /// merit stiffens it threefold from the shift that factorised (within
    /// [`RESCUE_SHIFT_LIMIT`]); others keep it. The least shift that gives a minimum's inertia
    /// still leaves the soft mode nearly singular: its steps crawl at 1e-6. A shift kept while
    /// every step is cut to 1/16 crawls too: past a fold where the foam snaps to another
    /// minimum without any topological change (`diamond`, `a_r = 2`, seed 1, iteration 416 of
    /// `sweeps/fig3.toml`), that took 500 steps and more, and 288 with the threefold rule (116
    /// with the second-order correction of [`Newton::line_search`] as well); a tenfold one
    /// overshoots to steps that are full but ten times too short.
    fn adapt_rescue(&mut self, t: &mut TopologySteps, alpha: f64) {
        t.short_steps = if alpha < SHORT_STEP { t.short_steps + 1 } else { 0 };
        if t.rescue_shift == 0.0 {
            // Steps that crawl along a soft mode: the fold again, with a search that still
            // finds its slivers of steps.
            if t.short_steps >= CRAWL_STEPS && self.rescue(t) {
                t.at_trial = true;
                t.short_steps = 0;
            }
            return;
        }
        let scale = self.ws.kkt.kkt.as_ref().map_or(0.0, KktPattern::primal_diagonal_scale);
        if alpha == 1.0 {
            t.rescue_shift *= 0.1;
            if t.rescue_shift < 1e-4 * RESCUE_SHIFT_START * scale {
                t.rescue_shift = 0.0;
            }
        } else if alpha < RESCUE_CUT {
            t.rescue_shift = (3.0 * t.rescue_shift.max(t.shift)).min(RESCUE_SHIFT_LIMIT * scale);
        }
    }

    /// The solve of `ws.rhs` with the current factorisation, in place.
    fn solve(&mut self) {
        let Workspace { rhs, kkt: state, counters, .. } = &mut *self.ws;
        counters.solve.start();
        state.kkt.as_mut().expect("analysed above").solve_increment(rhs, REFINEMENT_SWEEPS, INCREMENT_ACCURACY);
        counters.solve.pause();
    }

    /// Near an equilibrium of an unchanged topology (a quasistatic iteration without T1s), the
    /// kept factorisation of an earlier matrix preconditions the solve with the new one:
    /// refinement sweeps against the new matrix replace the factorisation. It is accepted only
    /// while each solve cuts the error to PRECONDITIONED_RATE of what it was or less, i.e. while
    /// the old factor's inverse times the new matrix is close to the identity; then no
    /// eigenvalue of the matrices between the two crosses zero, and the new matrix has the old
    /// one's inertia, that of a minimum. Whether it was accepted (else `ws.rhs` is filled again
    /// for a factorisation).
    fn precondition(&mut self, t: &mut TopologySteps, r: Residuals) -> bool {
        let Workspace { ev, grad, rhs, kkt: state, counters, .. } = &mut *self.ws;
        let pat = state.kkt.as_mut().expect("analysed above");
        counters.solve.start();
        pat.scatter(&ev.values);
        // What the step must remove of each residual for the next check to pass: a tenth of
        // the tolerance, as a fraction of the residual now (at least INCREMENT_ACCURACY, at most
        // PRECONDITIONED_ACCURACY).
        let needed = |tolerance: f64, residual: f64| {
            (0.1 * tolerance / residual).clamp(INCREMENT_ACCURACY, PRECONDITIONED_ACCURACY)
        };
        let accuracy = [needed(self.opts.force_tolerance, r.force), needed(self.area_tolerance, r.area)];
        let solves = pat.solve_preconditioned(rhs, PRECONDITIONED_SWEEPS, accuracy, PRECONDITIONED_RATE);
        let preconditioned = solves.is_some();
        if preconditioned {
            t.fresh_factor = true;
            // The factor ages with each iteration: once it needs this many solves, the next
            // attempt would likely fail, so the next step factorises instead.
            if solves.is_some_and(|k| k >= PRECONDITIONED_RENEW) {
                state.factor_kept = false;
            }
        } else {
            state.factor_kept = false;
            fill_rhs(rhs, grad, &t.dofs, ev);
        }
        counters.solve.pause();
        self.trace.line(self.steps, || format!("kept factorisation as preconditioner: {solves:?} solves"));
        preconditioned
    }

    /// Factorise the KKT matrix with inertia control: shift the primal block until the
    /// factorisation shows a minimum; start each step from a tenth of the last shift that worked
    /// (or from the rescue's shift, when larger).
    fn factorise(&mut self, t: &mut TopologySteps) -> Result<(), SolverError> {
        let steps = self.steps;
        let factorisation = |reason: String| SolverError::Factorisation { step: steps, reason };
        let Workspace { ev, kkt: state, counters, .. } = &mut *self.ws;
        let pat = state.kkt.as_mut().expect("analysed above");
        counters.factorise.start();
        pat.scatter(&ev.values);
        let scale = pat.primal_diagonal_scale();
        let mut shift = if t.shift * 0.1 < 1e-10 * scale { 0.0 } else { t.shift * 0.1 }.max(t.rescue_shift);
        // Timed per numeric factorisation (a shifted retry is one more), so that the counter's
        // mean is the cost of one factorisation.
        let done = loop {
            let factorised = pat.factorise(shift);
            counters.factorise.pause();
            let wrong = match factorised {
                Ok(wrong) => wrong,
                Err(e) => break Err(factorisation(e.to_string())),
            };
            if wrong > 0 {
                self.trace.line(steps, || format!("shift {shift:.3e} leaves {wrong} wrong pivots"));
            }
            if wrong == 0 {
                break Ok(());
            }
            shift = if shift == 0.0 { 1e-8 * scale } else { shift * 10.0 };
            if shift > 1e8 * scale {
                break Err(factorisation(format!(
                    "no shift makes the KKT inertia that of a minimum ({wrong} wrong pivots)"
                )));
            }
            counters.factorise.start();
        };
        t.shift = shift;
        done?;
        t.fresh_factor = true;
        state.factor_kept = shift == 0.0;
        Ok(())
    }

    /// The symbolic analysis of the current KKT pattern. It survives topological changes and
    /// relaxations (`KktPattern::update`): an unchanged pattern (a quasistatic sequence repeats
    /// it until its topology changes) needs nothing; after a T1 (same unknowns, a few entries
    /// moved) the symbolic factorisation is kept when the new entries lie in its structure;
    /// otherwise it is redone in the same elimination order, at most ORDERING_REUSES times in a
    /// row and while the fill stays close to the fresh order's (it grows with each swap), and in
    /// a new order when the unknowns change (contact changes).
    fn analyse(&mut self, dofs: &DofMap) -> Result<(), SolverError> {
        let steps = self.steps;
        let factorisation = |reason: String| SolverError::Factorisation { step: steps, reason };
        let Workspace { ev, kkt: state, .. } = &mut *self.ws;
        let same = state.kkt.is_some() && state.analysed_primal == dofs.n_primal && state.entries == ev.entries;
        if same {
            return Ok(());
        }
        let done = match state.kkt.as_mut() {
            Some(k) => k
                .update(dofs.n, dofs.n_primal, &ev.entries, state.ordering_reuses < ORDERING_REUSES)
                .map_err(|e| factorisation(e.to_string()))?,
            None => {
                let k = KktPattern::new(dofs.n, dofs.n_primal, &ev.entries, None)
                    .map_err(|e| factorisation(e.to_string()))?;
                state.kkt = Some(k);
                Reanalysis::Fresh
            }
        };
        state.ordering_reuses = match done {
            Reanalysis::Mapped | Reanalysis::Extended => state.ordering_reuses,
            Reanalysis::ReusedOrder => state.ordering_reuses + 1,
            Reanalysis::Fresh => 0,
        };
        state.entries.clone_from(&ev.entries);
        state.analysed_primal = dofs.n_primal;
        state.factor_kept = false;
        state.last = Some(done);
        let size = state.kkt.as_ref().map_or(0, KktPattern::factor_len);
        self.trace.line(steps, || format!("KKT analysis {done:?}, factor of {size} values"));
        Ok(())
    }

    /// Search along the step in `ws.rhs` with the l1 merit function; the new multipliers go to
    /// `ws.p_new`, the accepted trial's evaluation stays in `ws.ev`.
    fn line_search(&mut self, t: &mut TopologySteps) -> LineSearch {
        self.ws.counters.line_search.start();
        let (net, p, nb) = (&mut *self.net, &*self.p, self.nb);
        let push_target = push_target(self.push);
        let Workspace { ev, rhs, p_new, base, correction, corrected, kkt: state, .. } = &mut *self.ws;
        let dofs = &mut t.dofs;
        // Only rescued steps are corrected: searches that succeed never take a correction, so
        // their results are unchanged (correcting every refused trial sends the default foam's
        // relaxation through another T1 to another minimum).
        let correct = t.rescue_shift > 0.0;
        let dz = &rhs[..dofs.n_primal];
        p_new.clear();
        p_new.extend(dofs.dual.iter().enumerate().map(|(b, d)| d.map_or(0.0, |d| p[b] - rhs[d])));
        if let Some(row) = dofs.push {
            p_new.push(p[nb] - rhs[row]);
        }
        base.save_from(net);
        // l1 merit: E + mu * sum |area error|, mu above the largest pressure.
        let pmax = p_new.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        t.merit_weight = t.merit_weight.max(2.0 * pmax + 1e-3 * net.gamma);
        let merit_weight = t.merit_weight;
        let violation = constraint_violation(dofs, &ev.area_error) + ev.push_error.abs();
        let merit0 = ev.energy + merit_weight * violation;
        let slope = ev.grad_energy.iter().zip(dz).map(|(g, d)| g * d).sum::<f64>() - merit_weight * violation;
        // At round-off level the merit cannot decrease measurably: a full step within the
        // noise is accepted.
        let noise = 1e-14 * (ev.energy.abs() + merit_weight * violation.max(net.domain.area() / p.len() as f64));
        let mut alpha = 1.0;
        let mut blockers = Blockers::default();
        let short_film = INVERSION_T1_FACTOR * self.opts.t1_length;
        let base_trace = self.trace.capture(|| trace_line(net, ev, self.moment_scale));
        let trial = Trial { base, p, push_target, short_film, merit_weight };
        // Whether the last trial refused was refused as unsafe (not for its merit).
        let mut unsafe_last;
        let mut refused = Refusals::default();
        let accepted = loop {
            dofs.apply(net, base, dz, alpha);
            let merit = trial.merit(net, dofs, ev, &mut blockers);
            unsafe_last = merit.is_none();
            if let Some(merit) = merit {
                if merit <= merit0 + ARMIJO * alpha * slope.min(0.0) || (alpha == 1.0 && merit - merit0 <= noise) {
                    break true;
                }
                if correct {
                    // The second-order correction: the least change (in the step's metric) that
                    // removes the trial's area errors to first order, solved with the step's own
                    // factorisation. A step along a soft mode bends the films, and their areas
                    // err to second order in its length; the l1 merit then refuses all but a
                    // sliver of the step (the Maratos effect): at the fold of iteration 549 of
                    // the run of `adapt_rescue`, every step was cut to 1/4 with the violation's
                    // rise four times the energy's fall, for 500 steps (76 with the correction).
                    correction.clear();
                    correction.resize(dofs.n_primal, 0.0);
                    extend_with_constraint_errors(correction, dofs, ev);
                    let kkt = state.kkt.as_mut().expect("a step is solved before its search");
                    kkt.solve_increment(correction, REFINEMENT_SWEEPS, INCREMENT_ACCURACY);
                    corrected.clear();
                    corrected.extend(dz.iter().zip(&correction[..dofs.n_primal]).map(|(d, c)| alpha * d + c));
                    dofs.apply(net, base, corrected, 1.0);
                    // Its blockers are not the step's: a film it would invert is not one to change.
                    let merit = trial.merit(net, dofs, ev, &mut Blockers::default());
                    if merit.is_some_and(|merit| merit <= merit0 + ARMIJO * alpha * slope.min(0.0)) {
                        break true;
                    }
                }
            }
            if unsafe_last {
                refused.unsafe_trials += 1;
            } else {
                refused.merit_trials += 1;
            }
            alpha *= 0.5;
            if alpha < 1e-12 {
                break false;
            }
        };
        self.ws.counters.line_search.pause();
        LineSearch { accepted, alpha, slope, blockers, base_trace, blocked: unsafe_last, refused }
    }

    /// The topological changes after an accepted step: whether any was made (which ends the
    /// topology). A step cut to a sliver by short films that it would turn inside out: the
    /// Newton step asks for their T1s, so do them now rather than crawl towards zero length.
    /// Otherwise the T1s and contact changes of films and contacts shorter than the T1 length.
    fn topology_changes(&mut self, alpha: f64, blockers: &mut Blockers) -> Result<bool, SolverError> {
        let steps = self.steps;
        if alpha < INVERSION_STALL && self.forced(blockers)? {
            return Ok(true);
        }
        let t1_length = self.opts.t1_length;
        if t1_length > 0.0 {
            self.ws.counters.topology.start();
            let done = if has_short_sides(self.net, t1_length) {
                let frozen = self.flipping();
                follow(self.net, self.push, |net| topology::t1_pass_except(net, t1_length, &frozen))
            } else {
                PassCounts::default()
            };
            self.pass_sets.extend(done.events.iter().map(|e| e.bubble_set()));
            self.trace_changes(steps, "changes of short films and contacts", &done);
            return self.count_changes(done);
        }
        Ok(false)
    }

    /// The bubble sets whose changes this relaxation's passes have made [`FLIP_LIMIT`] times
    /// (forced changes, of films a step would invert, have their own bound).
    fn flipping(&self) -> Vec<Vec<u64>> {
        // Nothing to sort (and no allocation) until some set can have reached the limit.
        if self.pass_sets.len() < FLIP_LIMIT {
            return Vec::new();
        }
        let mut sets = self.pass_sets.clone();
        sets.sort_unstable();
        sets.chunk_by(|a, b| a == b).filter(|run| run.len() >= FLIP_LIMIT).map(|run| run[0].clone()).collect()
    }

    /// Count the changes of a topology stage (timed since `counters.topology.start()`) and check
    /// the network they left: whether any was made.
    fn count_changes(&mut self, done: PassCounts) -> Result<bool, SolverError> {
        let changed = done.total() > 0;
        let valid = if changed {
            self.counts.add(done);
            self.net.validate()
        } else {
            Ok(())
        };
        self.ws.counters.topology.pause();
        valid?;
        Ok(changed)
    }

    /// The forced changes of a blocked step ([`force_changes`]) while the budget lasts (forced
    /// changes are bounded so that no pair of films can swap back and forth for ever): whether
    /// any was made.
    fn forced(&mut self, blockers: &mut Blockers) -> Result<bool, SolverError> {
        if blockers.is_empty() || self.forced_budget == 0 {
            return Ok(false);
        }
        self.ws.counters.topology.start();
        let done = force_changes(self.net, self.push, blockers, self.opts.t1_length);
        self.forced_budget = self.forced_budget.saturating_sub(done.total());
        self.trace_changes(self.steps, "changes of films the step would invert", &done);
        self.count_changes(done)
    }

    /// The trace line of topological changes: kind, bubbles (ids) and place of each.
    fn trace_changes(&self, step: usize, what: &str, done: &PassCounts) {
        if done.events.is_empty() {
            return;
        }
        self.trace.line(step, || {
            let events: Vec<String> =
                done.events.iter().map(|e| format!("{:?} {:?} at {:.4?}", e.kind, e.bubbles, e.position)).collect();
            format!("{what}: {}", events.join("; "))
        });
    }
}

/// The right-hand side of a Newton step in increment form: the current residual (the
/// Lagrangian's gradient, then the constraints' errors), so that the solution is the step and
/// minus the change of the multipliers, and the solve's relative error is relative to the
/// residual (which the step removes), not to the gradient and the pressures themselves.
fn fill_rhs(rhs: &mut Vec<f64>, grad: &[f64], dofs: &DofMap, ev: &Evaluation) {
    rhs.clear();
    rhs.extend(grad.iter().map(|g| -g));
    extend_with_constraint_errors(rhs, dofs, ev);
}

/// The constraints' rows of a right-hand side: minus each constrained bubble's area error, then
/// minus the push's error when the push is a constraint.
fn extend_with_constraint_errors(out: &mut Vec<f64>, dofs: &DofMap, ev: &Evaluation) {
    out.extend(dofs.dual.iter().enumerate().filter(|(_, d)| d.is_some()).map(|(b, _)| -ev.area_error[b]));
    if dofs.push.is_some() {
        out.push(-ev.push_error);
    }
}

/// The push's offsets and target, as the assembly takes them.
fn push_target(push: &Option<PushConstraint>) -> Option<(&[i32], f64)> {
    push.as_ref().map(|c| (&c.offsets[..], c.target))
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
/// length in one step, and no free vertex or point of a film (sampled:
/// [`Network::film_enters_obstacle`]) enters the obstacle. What blocks the step and could change
/// topology instead is noted: contacts shorter than `short` that would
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
        let at_inside = f.ends.iter().any(|v| inside.contains(v));
        if at_inside || net.film_enters_obstacle(fi) {
            safe = false;
            if film_is_short(fi) {
                blockers.films.push(fi);
            }
        }
    }
    safe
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

/// The shortest film, if it is far shorter than the films around (below 1e-6 of their mean length):
/// the film that a relaxation without T1s cannot get past.
fn vanishing_film(net: &Network, step: usize) -> Option<SolverError> {
    let lengths: Vec<f64> = (0..net.films.len()).map(|f| net.chord(f).norm()).collect();
    let mean = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
    let (film, &length) = lengths.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    if !(length < 1e-6 * mean) {
        return None;
    }
    let f = &net.films[film];
    let position = net.vertices[f.ends[0]].pos + 0.5 * net.chord(film);
    Some(SolverError::FilmMustVanish { step, film, bubbles: f.bubbles, position, length })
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
