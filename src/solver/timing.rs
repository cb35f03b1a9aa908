//! Timing of one Newton step by stage, for the benchmark command (`foamflow bench`).
//!
//! A step is: evaluate the exact gradient and Hessian, factorise the KKT matrix, solve (with
//! refinement), and evaluate one trial point of the line search. The symbolic analysis (fill
//! ordering and structure) happens once per topology and is reported on its own.
use super::assemble::Evaluation;
use super::dofs::{DofMap, Pin, State};
use super::kkt::KktPattern;
use super::{REFINEMENT_SWEEPS, SolverError};
use crate::network::Network;
use serde::Serialize;
use std::time::Instant;

/// Median wall times (milliseconds) of the stages of one Newton step.
#[derive(Clone, Debug, Serialize)]
pub struct StepTimes {
    pub unknowns: usize,
    /// Fill-reducing order plus symbolic factorisation (a new topology).
    pub symbolic_ms: f64,
    /// Symbolic factorisation reusing the order (a topology after a T1).
    pub symbolic_reused_order_ms: f64,
    pub evaluate_ms: f64,
    pub factorise_ms: f64,
    pub solve_ms: f64,
    pub trial_ms: f64,
    /// evaluate + factorise + solve + one trial: the cost of a Newton step within a topology.
    pub step_ms: f64,
}

/// Time `repeats` Newton steps (median of each stage) at the network's current state, without
/// changing it.
pub fn time_newton_step(net: &Network, repeats: usize) -> Result<StepTimes, SolverError> {
    let mut work = net.clone();
    let pin = Pin { x: true, y: net.domain.is_periodic_y() };
    let dofs = DofMap::new(&work, pin);
    let p = vec![0.0; work.bubbles.len()];
    let mut ev = Evaluation::new();
    ev.evaluate(&work, &dofs, &p);
    let factorisation = |reason: String| SolverError::Factorisation { step: 0, reason };
    let t = Instant::now();
    let mut pattern =
        KktPattern::new(dofs.n, dofs.n_primal, &ev.entries, None).map_err(|e| factorisation(e.to_string()))?;
    let symbolic_ms = ms(t);
    let t = Instant::now();
    let order = pattern.ordering().to_vec();
    pattern =
        KktPattern::new(dofs.n, dofs.n_primal, &ev.entries, Some(&order)).map_err(|e| factorisation(e.to_string()))?;
    let symbolic_reused_order_ms = ms(t);
    let (mut evaluate, mut factorise, mut solve, mut trial) = (vec![], vec![], vec![], vec![]);
    let base = State::save(&work);
    let mut rhs = Vec::new();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        ev.evaluate(&work, &dofs, &p);
        evaluate.push(ms(t));
        let t = Instant::now();
        pattern.scatter(&ev.values);
        pattern.factorise(0.0).map_err(|e| factorisation(e.to_string()))?;
        factorise.push(ms(t));
        rhs.clear();
        rhs.extend(ev.grad_energy.iter().map(|g| -g));
        rhs.extend(dofs.dual.iter().enumerate().filter(|(_, d)| d.is_some()).map(|(b, _)| -ev.area_error[b]));
        let t = Instant::now();
        pattern.solve_refined(&mut rhs, REFINEMENT_SWEEPS);
        solve.push(ms(t));
        let t = Instant::now();
        dofs.apply(&mut work, &base, &rhs[..dofs.n_primal], 1e-3);
        let e = work.energy() + (0..work.bubbles.len()).map(|b| work.area(b)).sum::<f64>();
        std::hint::black_box(e);
        trial.push(ms(t));
        base.restore(&mut work);
    }
    let (evaluate_ms, factorise_ms, solve_ms, trial_ms) =
        (median(&mut evaluate), median(&mut factorise), median(&mut solve), median(&mut trial));
    Ok(StepTimes {
        unknowns: dofs.n,
        symbolic_ms,
        symbolic_reused_order_ms,
        evaluate_ms,
        factorise_ms,
        solve_ms,
        trial_ms,
        step_ms: evaluate_ms + factorise_ms + solve_ms + trial_ms,
    })
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
