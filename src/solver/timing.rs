//! Timing of one Newton step by stage, for the benchmark command (`foamflow bench`).
//!
//! A step is: evaluate the exact gradient and Hessian, factorise the KKT matrix, solve (with
//! refinement), and evaluate one trial point of the line search. The symbolic analysis (fill
//! ordering and structure) happens once per topology and is reported on its own, as is its
//! redoing after a T1: kept (the new entries lie in the factor's structure, see
//! [`super::kkt`]) or fresh in the same order.
use super::assemble::Evaluation;
use super::dofs::{DofMap, Pin, State};
use super::kkt::KktPattern;
use super::{REFINEMENT_SWEEPS, SolverError, SolverOptions};
use crate::network::{Anchor, Network};
use crate::topology;
use serde::Serialize;
use std::time::Instant;

/// How many of the shortest films are tried as T1s for the re-analysis timing.
const T1_SAMPLES: usize = 16;

/// Median wall times (milliseconds) of the stages of one Newton step.
#[derive(Clone, Debug, Serialize)]
pub struct StepTimes {
    pub unknowns: usize,
    /// Fill-reducing order plus symbolic factorisation (a new topology).
    pub symbolic_ms: f64,
    /// Symbolic factorisation reusing the order (a topology after a T1).
    pub symbolic_reused_order_ms: f64,
    /// T1s sampled (the shortest films that can swap) and how many of them keep the symbolic
    /// factorisation (every new entry inside the factor's structure).
    pub t1_sampled: usize,
    pub t1_covered: usize,
    /// [`KktPattern::update`] after a covered T1, first time: the pattern is widened
    /// (`Extended`); `None` when no sampled T1 was covered.
    pub t1_extend_ms: Option<f64>,
    /// [`KktPattern::update`] going back and forth between the topologies before and after a
    /// T1 when the stored pattern holds both (`Mapped`): after a covered T1, or else with the
    /// pattern analysed on both entry lists (as padding with the T1's entries would give).
    pub t1_remap_ms: Option<f64>,
    /// [`KktPattern::update`] after an uncovered T1: the failed attempt to keep the factor, then
    /// a fresh analysis in the same order (in a new one if that one's fill has grown too much);
    /// `None` when every sampled T1 was covered.
    pub t1_fresh_ms: Option<f64>,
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
    let analyse = |order: Option<&[usize]>| {
        KktPattern::new(dofs.n, dofs.n_primal, &ev.entries, order).map_err(|e| factorisation(e.to_string()))
    };
    let (mut fresh, mut reused) = (vec![], vec![]);
    let mut pattern = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let p = analyse(None)?;
        fresh.push(ms(t));
        let t = Instant::now();
        let p = analyse(Some(p.ordering()))?;
        reused.push(ms(t));
        pattern = Some(p);
    }
    let mut pattern = pattern.expect("at least one repetition");
    let (symbolic_ms, symbolic_reused_order_ms) = (median(&mut fresh), median(&mut reused));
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
    let t1 = time_t1_reanalysis(&work, pin, &mut pattern, repeats)?;
    Ok(StepTimes {
        unknowns: dofs.n,
        symbolic_ms,
        symbolic_reused_order_ms,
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

struct T1Times {
    sampled: usize,
    covered: usize,
    extend_ms: Option<f64>,
    remap_ms: Option<f64>,
    fresh_ms: Option<f64>,
}

/// Try T1s on the shortest films of `net` (one at a time, on copies) against `pattern`, the
/// analysis of `net`'s KKT matrix, and time [`KktPattern::update`] for a covered one and for an
/// uncovered one. `pattern` ends analysed for some other topology.
fn time_t1_reanalysis(
    net: &Network,
    pin: Pin,
    pattern: &mut KktPattern,
    repeats: usize,
) -> Result<T1Times, SolverError> {
    let factorisation = |reason: String| SolverError::Factorisation { step: 0, reason };
    let free = |v: usize| net.vertices[v].anchor == Anchor::Free;
    let mut films: Vec<usize> = (0..net.films.len()).filter(|&f| net.films[f].ends.iter().all(|&v| free(v))).collect();
    films.sort_by(|&a, &b| net.film_length(a).total_cmp(&net.film_length(b)));
    let new_length = topology::NEW_FILM_FACTOR * SolverOptions::default().t1_length;
    let p = vec![0.0; net.bubbles.len()];
    let mut ev = Evaluation::new();
    let (mut sampled, mut covered_entries, mut uncovered_entries) = (0, None, None);
    let mut covered = 0;
    for &f in &films {
        if sampled == T1_SAMPLES {
            break;
        }
        let Some(plan) = topology::plan_t1(net, f) else { continue };
        let mut swapped = net.clone();
        topology::apply_t1(&mut swapped, &plan, new_length);
        let dofs = DofMap::new(&swapped, pin);
        ev.evaluate(&swapped, &dofs, &p);
        sampled += 1;
        let entries = (dofs.n, dofs.n_primal, std::mem::take(&mut ev.entries));
        let slot = if pattern.covers(dofs.n, dofs.n_primal, &entries.2) {
            covered += 1;
            &mut covered_entries
        } else {
            &mut uncovered_entries
        };
        if slot.is_none() {
            *slot = Some(entries);
        }
    }
    let dofs = DofMap::new(net, pin);
    ev.evaluate(net, &dofs, &p);
    let original = (dofs.n, dofs.n_primal, std::mem::take(&mut ev.entries));
    let update = |pattern: &mut KktPattern, (n, n_primal, entries): &(usize, usize, Vec<(usize, usize)>)| {
        let t = Instant::now();
        pattern.update(*n, *n_primal, entries, true).map_err(|e| factorisation(e.to_string()))?;
        Ok::<_, SolverError>(ms(t))
    };
    let order = pattern.ordering().to_vec();
    let analyse = |entries: &[(usize, usize)]| {
        KktPattern::new(original.0, original.1, entries, Some(&order)).map_err(|e| factorisation(e.to_string()))
    };
    // A covered T1 widens the pattern the first time. Without one, the pattern is analysed on
    // both topologies' entries, as padding would have it, to time the covered path all the same.
    let mut extend_ms = None;
    let kept = match (&covered_entries, &uncovered_entries) {
        (Some(swapped), _) => {
            extend_ms = Some(update(pattern, swapped)?);
            Some(swapped)
        }
        (None, Some(swapped)) => {
            *pattern = analyse(&[&original.2[..], &swapped.2[..]].concat())?;
            Some(swapped)
        }
        (None, None) => None,
    };
    // Going back and forth between the two topologies, all of whose entries the pattern holds.
    let mut remap_ms = None;
    if let Some(swapped) = kept {
        let mut times = Vec::new();
        for _ in 0..repeats.max(1) {
            for entries in [&original, swapped] {
                times.push(update(pattern, entries)?);
            }
        }
        remap_ms = Some(median(&mut times));
    }
    // An uncovered T1 from the analysis of `net`: the failed attempt to keep the factor, then a
    // fresh analysis in the same order (going back to `net` re-analyses too, untimed).
    let mut fresh_ms = None;
    if let Some(swapped) = &uncovered_entries {
        *pattern = analyse(&original.2)?;
        let mut times = Vec::new();
        for _ in 0..repeats.max(1) {
            update(pattern, &original)?;
            times.push(update(pattern, swapped)?);
        }
        fresh_ms = Some(median(&mut times));
    }
    Ok(T1Times { sampled, covered, extend_ms, remap_ms, fresh_ms })
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
