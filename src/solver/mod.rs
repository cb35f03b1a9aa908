//! Equilibrium: minimise gamma * total film length with every bubble area fixed, by Newton's
//! method on the full KKT system (positions, arc shapes and pressures together).
pub mod assemble;
pub mod dofs;
pub mod kkt;

use crate::network::Network;
use crate::topology;
use assemble::Evaluation;
use dofs::{DofMap, Pin, State};
use kkt::KktPattern;
use serde::Serialize;

/// Tolerances and limits of a relaxation.
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Stop when the largest gradient component of the Lagrangian is below this (units of gamma).
    pub force_tolerance: f64,
    /// Stop when every |area - target| is below this times the mean bubble area.
    pub area_tolerance: f64,
    /// Give up after this many Newton steps in one relaxation (T1s included).
    pub max_newton_steps: usize,
    /// A film shorter than this undergoes a T1 (neighbour swap); 0 disables T1s.
    pub t1_length: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions { force_tolerance: 1e-10, area_tolerance: 1e-13, max_newton_steps: 500, t1_length: 1e-3 }
    }
}

/// What a relaxation reached.
#[derive(Clone, Debug, Serialize)]
pub struct RelaxReport {
    pub newton_steps: usize,
    pub t1_count: usize,
    /// gamma * total film length.
    pub energy: f64,
    /// Bubble pressures (Lagrange multipliers), shifted to mean zero; index = bubble index.
    pub pressures: Vec<f64>,
    /// Largest |gradient of the Lagrangian| component at the end.
    pub force_residual: f64,
    /// Largest |area - target| / mean area at the end.
    pub area_residual: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error(
        "no convergence after {steps} Newton steps (force residual {force_residual:.3e}, area residual {area_residual:.3e})"
    )]
    NoConvergence { steps: usize, force_residual: f64, area_residual: f64 },
    #[error("the network is invalid: {0}")]
    Invalid(#[from] crate::network::InvalidNetwork),
    #[error("the line search cannot find an acceptable step (step {step}): {reason}")]
    LineSearch { step: usize, reason: String },
    #[error("a non-finite number appeared at Newton step {step}")]
    NotFinite { step: usize },
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
}

/// Largest |phi| a step may reach: arcs beyond about 0.95 pi are nearly closed circles whose
/// chords are ill-conditioned; a foam at equilibrium is far from it.
const PHI_LIMIT: f64 = 3.0;
/// A step may shrink no film's chord below this fraction of its length (nor turn it by more than
/// 90 degrees): films never invert; they shrink over several steps and then undergo a T1.
const CHORD_SHRINK_LIMIT: f64 = 0.2;
const ARMIJO: f64 = 1e-4;

/// Relax `net` to equilibrium in place. On error the network is left at its last valid state.
pub fn relax(net: &mut Network, opts: &SolverOptions) -> Result<RelaxReport, SolverError> {
    net.validate()?;
    let pin = Pin { x: true, y: net.domain.is_periodic_y() };
    let mut p = vec![0.0; net.bubbles.len()];
    let mut steps = 0usize;
    let mut t1_count = 0usize;
    let mean_area = net.domain.area() / net.bubbles.len() as f64;
    let mut ev = Evaluation::new();
    let mut grad = Vec::new();
    loop {
        // One topology: analyse once, then Newton steps until converged or a film is too short.
        let dofs = DofMap::new(net, pin);
        let mut pattern: Option<KktPattern> = None;
        let mut merit_weight = 0.0f64;
        let mut shift = 0.0f64;
        loop {
            ev.evaluate(net, &dofs, &p);
            ev.lagrangian_gradient(&p, &mut grad);
            let force_residual = force_residual(net, &dofs, &grad);
            let area_residual = ev.area_error.iter().fold(0.0f64, |m, e| m.max(e.abs())) / mean_area;
            if !(force_residual.is_finite() && area_residual.is_finite()) {
                return Err(SolverError::NotFinite { step: steps });
            }
            if force_residual <= opts.force_tolerance && area_residual <= opts.area_tolerance {
                let mut pressures = p.clone();
                let mean = pressures.iter().sum::<f64>() / pressures.len() as f64;
                pressures.iter_mut().for_each(|x| *x -= mean);
                net.wrap_into_cell();
                return Ok(RelaxReport {
                    newton_steps: steps,
                    t1_count,
                    energy: ev.energy,
                    pressures,
                    force_residual,
                    area_residual,
                });
            }
            if steps >= opts.max_newton_steps {
                return Err(SolverError::NoConvergence { steps, force_residual, area_residual });
            }
            steps += 1;
            let pat = match &mut pattern {
                Some(p) => p,
                None => pattern.insert(
                    KktPattern::new(dofs.n, dofs.n_primal, &ev.entries)
                        .map_err(|e| SolverError::Factorisation(e.to_string()))?,
                ),
            };
            // Inertia control: shift the primal block until the factorisation shows a minimum.
            let scale = diagonal_scale(&ev, dofs.n_primal);
            let eps = 1e-13 * scale;
            shift *= 0.1;
            if shift < 1e-10 * scale {
                shift = 0.0;
            }
            loop {
                let f = pat.factorise(&ev.values, shift, eps).map_err(|e| SolverError::Factorisation(e.to_string()))?;
                if f.wrong_pivots == 0 {
                    break;
                }
                shift = if shift == 0.0 { 1e-8 * scale } else { shift * 10.0 };
                if shift > 1e8 * scale {
                    return Err(SolverError::Factorisation(format!(
                        "no positive-definite shift found (step {steps}, {} wrong pivots)",
                        f.wrong_pivots
                    )));
                }
            }
            let mut x = vec![0.0; dofs.n];
            for i in 0..dofs.n_primal {
                x[i] = -ev.grad_energy[i];
            }
            for (b, d) in dofs.dual.iter().enumerate() {
                if let Some(d) = d {
                    x[*d] = -ev.area_error[b];
                }
            }
            pat.solve_refined(&mut x, 2);
            let dz = &x[..dofs.n_primal];
            let mut p_new = vec![0.0; p.len()];
            for (b, d) in dofs.dual.iter().enumerate() {
                if let Some(d) = d {
                    p_new[b] = -x[*d];
                }
            }
            // l1 merit: E + mu * sum |area error|, mu above the largest pressure.
            let pmax = p_new.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            merit_weight = merit_weight.max(2.0 * pmax + 1e-3 * net.gamma);
            let violation: f64 =
                dofs.dual.iter().enumerate().filter(|(_, d)| d.is_some()).map(|(b, _)| ev.area_error[b].abs()).sum();
            let merit0 = ev.energy + merit_weight * violation;
            let slope: f64 = ev.grad_energy.iter().zip(dz).map(|(g, d)| g * d).sum::<f64>() - merit_weight * violation;
            let base = State::save(net);
            let mut alpha = 1.0;
            let accepted = loop {
                dofs.apply(net, &base, dz, alpha);
                if step_is_safe(net, &base) {
                    let (e, viol) = energy_and_violation(net, &dofs);
                    let merit = e + merit_weight * viol;
                    // At round-off level the merit cannot decrease measurably: accept full steps.
                    let noise = 1e-14 * (ev.energy.abs() + merit_weight * mean_area);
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
                return Err(SolverError::LineSearch {
                    step: steps,
                    reason: format!("no decrease of the merit along the Newton direction (slope {slope:.3e})"),
                });
            }
            if std::env::var_os("FOAMFLOW_TRACE").is_some() {
                let (lmin, fmin) = (0..net.films.len())
                    .map(|f| (net.film_length(f), f))
                    .fold((f64::MAX, 0), |a, b| if b.0 < a.0 { b } else { a });
                let fm = net.films[fmin];
                let contacts: Vec<f64> = net
                    .bubbles
                    .iter()
                    .flat_map(|b| {
                        b.sides.iter().filter_map(|s| {
                            if let crate::network::Side::Contact { .. } = s {
                                let d = net.side(*s);
                                Some(
                                    (net.vertices[d.to].pos + net.domain.offset(d.shift) - net.vertices[d.from].pos)
                                        .norm(),
                                )
                            } else {
                                None
                            }
                        })
                    })
                    .collect();
                let cmin = contacts.iter().cloned().fold(f64::MAX, f64::min);
                eprintln!(
                    "  shortest film {lmin:.3e} ({:?} {:?}) phi {:.3} contact min {cmin:.3e}",
                    net.vertices[fm.ends[0]].anchor, net.vertices[fm.ends[1]].anchor, fm.phi
                );
                eprintln!(
                    "step {steps} E {:.12} force {force_residual:.3e} area {area_residual:.3e} alpha {alpha:.3e} shift {shift:.3e} n {}",
                    ev.energy, dofs.n
                );
            }
            for (pb, pn) in p.iter_mut().zip(&p_new) {
                *pb += alpha * (pn - *pb);
            }
            if opts.t1_length > 0.0 {
                let n = topology::t1_pass(net, opts.t1_length).total();
                if n > 0 {
                    t1_count += n;
                    net.validate()?;
                    break;
                }
            }
        }
    }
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

fn diagonal_scale(ev: &Evaluation, n_primal: usize) -> f64 {
    let mut diag = vec![0.0; n_primal];
    for (&(r, c), &v) in ev.entries.iter().zip(&ev.values) {
        if r == c && r < n_primal {
            diag[r] += v;
        }
    }
    diag.iter().map(|d| d.abs()).sum::<f64>() / n_primal.max(1) as f64
}

fn energy_and_violation(net: &Network, dofs: &DofMap) -> (f64, f64) {
    let e = net.energy();
    let v = dofs
        .dual
        .iter()
        .enumerate()
        .filter(|(_, d)| d.is_some())
        .map(|(b, _)| (net.area(b) - net.bubbles[b].target_area).abs())
        .sum();
    (e, v)
}

/// No film inverts, collapses or closes into a circle, and every bubble keeps a positive area.
fn step_is_safe(net: &Network, base: &State) -> bool {
    for (fi, f) in net.films.iter().enumerate() {
        if !(f.phi.abs() < PHI_LIMIT) {
            return false;
        }
        let old = base.pos[f.ends[1]] + net.domain.offset(f.shift) - base.pos[f.ends[0]];
        let new = net.chord(fi);
        if !(new.dot(&old) > 0.0) || new.norm() < CHORD_SHRINK_LIMIT * old.norm() {
            return false;
        }
    }
    (0..net.bubbles.len()).all(|b| net.area(b) > 0.0)
}
