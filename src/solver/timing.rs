//! Timing of Newton steps by stage, for the benchmark command (`foamflow bench`), read from the
//! stage counters of real relaxations ([`crate::counters`]), the same counters every recorded
//! iteration carries.
//!
//! A step is: evaluate the exact gradient and Hessian, factorise the KKT matrix, solve (with
//! refinement), and search along the step. The symbolic analysis (fill ordering and structure)
//! happens once per topology and is reported on its own, as is its redoing after a real T1:
//! kept (the new entries lie in the factor's structure, see [`super::kkt`]) or redone.
use super::dofs::{DofMap, Pin};
use super::kkt::Reanalysis;
use super::{SolverError, SolverOptions, Workspace, relax_in};
use crate::counters::StageCounters;
use crate::network::{Anchor, Network};
use crate::topology;
use serde::Serialize;

/// How many of the shortest films are tried as T1s for the re-analysis timing.
const T1_SAMPLES: usize = 8;

/// Median wall times (milliseconds) of the stages of one Newton step.
#[derive(Clone, Debug, Serialize)]
pub struct StepTimes {
    pub unknowns: usize,
    /// Fill-reducing order plus symbolic factorisation (a new topology).
    pub symbolic_ms: f64,
    /// Symbolic factorisation redone in the kept order after a T1 whose entries fall outside
    /// the factor's structure; `None` when no sampled T1 needed it.
    pub symbolic_reused_order_ms: Option<f64>,
    /// T1s sampled (the shortest films that can swap) and how many of them keep the symbolic
    /// factorisation (every new entry inside the factor's structure).
    pub t1_sampled: usize,
    pub t1_covered: usize,
    /// Re-analysis after a covered T1 that widened the pattern (`Extended`); `None` when none did.
    pub t1_extend_ms: Option<f64>,
    /// Re-analysis after a covered T1 whose entries the stored pattern already held (`Mapped`),
    /// as when going back to the topology before it; `None` when none did.
    pub t1_remap_ms: Option<f64>,
    /// Re-analysis after an uncovered T1 (the failed attempt to keep the factor, then a fresh
    /// analysis, in the same order or a new one); `None` when every sampled T1 was covered.
    pub t1_fresh_ms: Option<f64>,
    pub evaluate_ms: f64,
    pub factorise_ms: f64,
    pub solve_ms: f64,
    /// The line search of a step (its trial states and their gradient evaluations).
    pub trial_ms: f64,
    /// evaluate + factorise + solve + line search: the cost of a Newton step within a topology.
    pub step_ms: f64,
}

/// Time `repeats` real Newton steps (median of each stage, from the counters) from the
/// network's current state, without changing it: each repetition relaxes a copy for one Newton
/// step with a fresh analysis; then T1s on the shortest films of the stepped state are each
/// followed by one Newton step reusing the analysis, to time the re-analysis after a T1.
pub fn time_newton_step(net: &Network, repeats: usize) -> Result<StepTimes, SolverError> {
    let opts = SolverOptions { max_newton_steps: 1, push: None, ..SolverOptions::default() };
    let unknowns = DofMap::new(net, Pin { x: true, y: net.domain.is_periodic_y() }).n;
    let mut samples: Vec<StageCounters> = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let mut ws = Workspace::default();
        let mut stepped = net.clone();
        one_step(&mut stepped, &opts, &mut ws)?;
        samples.push(ws.counters().clone());
        last = Some((stepped, ws));
    }
    let (stepped, mut ws) = last.expect("at least one repetition");
    let per = |get: &dyn Fn(&StageCounters) -> f64| {
        median(&samples.iter().map(get).collect::<Vec<_>>()).expect("at least one repetition")
    };
    let symbolic_ms = per(&|c| c.symbolic.seconds() * 1e3);
    let evaluate_ms = per(&|c| c.evaluate.mean_ms());
    let factorise_ms = per(&|c| c.factorise.mean_ms());
    let solve_ms = per(&|c| c.solve.mean_ms());
    let trial_ms = per(&|c| c.line_search.mean_ms());
    let t1 = time_t1_reanalysis(&stepped, &opts, &mut ws)?;
    Ok(StepTimes {
        unknowns,
        symbolic_ms,
        symbolic_reused_order_ms: t1.reused_order_ms,
        t1_sampled: t1.sampled,
        t1_covered: t1.covered,
        t1_extend_ms: t1.extend_ms,
        t1_remap_ms: t1.remap_ms,
        t1_fresh_ms: t1.fresh_ms,
        evaluate_ms,
        factorise_ms,
        solve_ms,
        trial_ms,
        step_ms: evaluate_ms + factorise_ms + solve_ms + trial_ms,
    })
}

/// One Newton step of a relaxation of `net` in `ws` (a relaxation limited to one step ends
/// with `NoConvergence`, which is what is wanted here).
fn one_step(net: &mut Network, opts: &SolverOptions, ws: &mut Workspace) -> Result<(), SolverError> {
    match relax_in(net, opts, None, ws) {
        Ok(_) | Err(SolverError::NoConvergence { .. }) => Ok(()),
        Err(e) => Err(e),
    }
}

struct T1Times {
    sampled: usize,
    covered: usize,
    extend_ms: Option<f64>,
    remap_ms: Option<f64>,
    fresh_ms: Option<f64>,
    reused_order_ms: Option<f64>,
}

/// T1s on the shortest films of `net` (one at a time, on copies), each followed by one Newton
/// step in `ws` after one on `net` itself (so that the analysis is `net`'s): the symbolic time
/// of that step is the re-analysis after the T1, sorted by what it had to do.
fn time_t1_reanalysis(net: &Network, opts: &SolverOptions, ws: &mut Workspace) -> Result<T1Times, SolverError> {
    let free = |v: usize| net.vertices[v].anchor == Anchor::Free;
    let mut films: Vec<usize> = (0..net.films.len()).filter(|&f| net.films[f].ends.iter().all(|&v| free(v))).collect();
    films.sort_by(|&a, &b| net.film_length(a).total_cmp(&net.film_length(b)));
    let new_length = topology::NEW_FILM_FACTOR * opts.t1_length;
    let (mut sampled, mut covered) = (0, 0);
    let (mut extend, mut remap, mut fresh, mut reused) = (vec![], vec![], vec![], vec![]);
    for &f in &films {
        if sampled == T1_SAMPLES {
            break;
        }
        let Some(plan) = topology::plan_t1(net, f) else { continue };
        one_step(&mut net.clone(), opts, ws)?;
        let mut swapped = net.clone();
        topology::apply_t1(&mut swapped, &plan, new_length);
        if swapped.validate().is_err() {
            continue;
        }
        let before = ws.last_analysis();
        one_step(&mut swapped, opts, ws)?;
        let c = ws.counters();
        if c.symbolic.count() == 0 {
            continue;
        }
        sampled += 1;
        let ms = c.symbolic.seconds() * 1e3;
        match ws.last_analysis().filter(|_| before.is_some()) {
            Some(Reanalysis::Extended) => {
                covered += 1;
                extend.push(ms);
            }
            Some(Reanalysis::Mapped) => {
                covered += 1;
                remap.push(ms);
            }
            Some(Reanalysis::ReusedOrder) => {
                reused.push(ms);
                fresh.push(ms);
            }
            _ => fresh.push(ms),
        }
    }
    Ok(T1Times {
        sampled,
        covered,
        extend_ms: median(&extend),
        remap_ms: median(&remap),
        fresh_ms: median(&fresh),
        reused_order_ms: median(&reused),
    })
}

/// The median of `values` (the upper one of an even count); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied()
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn the_median_is_the_upper_middle_value_and_none_of_nothing() {
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[3.0]), Some(3.0));
        assert_eq!(median(&[4.0, 1.0, 3.0]), Some(3.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(3.0));
    }
}
