//! Averages of a run's iterations, with error bars that survive correlated data: each quantity
//! is a [`Stat`] (the crate `foamstats`, shared with foamreplay: mean, spread, and the blocked
//! standard error of the mean).
//!
//! The paper's error bars are the standard deviation of the fluctuations ([`Stat::std`]): the
//! spread of the force, not the uncertainty of its mean.
use crate::flow::IterationRecord;
pub use foamstats::Stat;
pub use foamstats::stationarity::{self, Stationarity};
use serde::Serialize;

/// Why a summary cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatisticsError {
    #[error(
        "too few iterations to average: {records} done, of which the first {transient} are the transient \
         (run.transient); need at least 2 after it"
    )]
    TooFew { records: usize, transient: usize },
    #[error("iteration {iteration}: {quantity} is not finite ({value})")]
    NonFinite { iteration: usize, quantity: &'static str, value: f64 },
    #[error("iteration {iteration} has no {quantity}, but iteration {first} has")]
    Inconsistent { iteration: usize, first: usize, quantity: &'static str },
    #[error("the statistics of the {quantity} overflow (values too large)")]
    Overflow { quantity: &'static str },
}

/// The forces on the obstacle, component by component (gamma units).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForceSummary {
    /// Network force, x: `gamma * sum n_x` over the film feet.
    pub network_drag: Stat,
    /// Network force, y.
    pub network_lift: Stat,
    /// Exact pressure force, x (integral of `-p n` over the contacts).
    pub pressure_drag: Stat,
    /// Exact pressure force, y.
    pub pressure_lift: Stat,
    /// The paper's pressure force (chord length times the normal at the chord's midpoint), x.
    pub pressure_drag_paper: Stat,
    /// The paper's pressure force, y.
    pub pressure_lift_paper: Stat,
    /// Network plus exact pressure force, x.
    pub drag: Stat,
    /// Network plus exact pressure force, y (positive up).
    pub lift: Stat,
    /// Network plus the paper's pressure force, x: the paper's drag.
    pub drag_paper: Stat,
    /// Network plus the paper's pressure force, y: the paper's lift.
    pub lift_paper: Stat,
    /// Torque about the obstacle's centre, counter-clockwise positive.
    pub torque: Stat,
}

/// The momentum check `W * push_pressure_jump - drag`, which vanishes at every equilibrium.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MomentumSummary {
    /// Largest |residual| over the averaged iterations.
    pub max_abs: f64,
    pub residual: Stat,
}

/// Topological changes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TopologySummary {
    /// T1s over the whole run (transient included).
    pub t1: usize,
    /// Films that slid on to a wall or the obstacle, whole run.
    pub foot_on: usize,
    /// Contacts that came off a wall or the obstacle, whole run.
    pub foot_off: usize,
    /// Thin bubbles cut in two between a film and the obstacle, whole run (each adds a bubble).
    pub pinch_off: usize,
    /// T1s per iteration over the averaged iterations (its mean is the T1 rate).
    pub t1_per_iteration: Stat,
}

/// Everything `foamflow run` reports about a run's iterations.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Iterations given.
    pub iterations: usize,
    /// Leading iterations left out of the averages.
    pub transient: usize,
    /// Iterations averaged: `iterations - transient`.
    pub averaged: usize,
    /// Absent without obstacle.
    pub forces: Option<ForceSummary>,
    /// Absent without obstacle or in a y-periodic channel.
    pub momentum: Option<MomentumSummary>,
    /// Pressure jump across the push seam, upstream minus downstream.
    pub push_pressure_jump: Stat,
    /// gamma times the total film length.
    pub energy: Stat,
    pub topology: TopologySummary,
    /// Newton steps per iteration.
    pub newton_steps: Stat,
    /// Wall-clock seconds per iteration.
    pub seconds: Stat,
    /// Whether the drag (the energy without obstacle) still drifts over the averaged iterations:
    /// the test of `foamreplay stats` (`foamstats::stationarity`); absent with fewer than 20.
    pub stationarity: Option<Stationarity>,
    /// Set when the run is not steady or too short to tell, in the words of `foamreplay stats`.
    pub stationarity_warning: Option<String>,
}

/// Every number of `record` is finite, or the first that is not, named.
pub fn check_record(record: &IterationRecord) -> Result<(), StatisticsError> {
    let r = record;
    let mut numbers = vec![
        ("push pressure jump", r.push_pressure_jump),
        ("energy", r.energy),
        ("force residual", r.force_residual),
        ("area residual", r.area_residual),
        ("wall time", r.seconds),
    ];
    if let Some(m) = r.momentum_residual {
        numbers.push(("momentum residual", m));
    }
    if let Some(f) = &r.forces {
        numbers.extend([
            ("network drag", f.network[0]),
            ("network lift", f.network[1]),
            ("pressure drag", f.pressure_exact[0]),
            ("pressure lift", f.pressure_exact[1]),
            ("pressure drag (paper)", f.pressure_paper[0]),
            ("pressure lift (paper)", f.pressure_paper[1]),
            ("drag", f.drag),
            ("lift", f.lift),
            ("drag (paper)", f.drag_paper),
            ("lift (paper)", f.lift_paper),
            ("torque", f.torque),
            ("network torque", f.torque_network),
            ("pressure torque", f.torque_pressure),
        ]);
    }
    match numbers.into_iter().find(|(_, x)| !x.is_finite()) {
        Some((quantity, value)) => Err(StatisticsError::NonFinite { iteration: r.iteration, quantity, value }),
        None => Ok(()),
    }
}

/// The transient to leave out of the averages: the scene's, or half the iterations done when too
/// few were done to average anything after it (a short `--iterations`, or a run stopped early).
pub fn effective_transient(transient: usize, done: usize) -> usize {
    if done >= transient.saturating_add(2) { transient } else { done / 2 }
}

/// Values of an optional quantity over `records`: all present or all absent (else an error
/// naming the first record without it).
fn optional_series<T: Copy>(
    records: &[IterationRecord],
    quantity: &'static str,
    get: impl Fn(&IterationRecord) -> Option<T>,
) -> Result<Option<Vec<T>>, StatisticsError> {
    let values: Vec<Option<T>> = records.iter().map(&get).collect();
    match (values.iter().position(Option::is_some), values.iter().position(Option::is_none)) {
        (None, _) => Ok(None),
        (Some(_), None) => Ok(Some(values.into_iter().flatten().collect())),
        (Some(first), Some(missing)) => Err(StatisticsError::Inconsistent {
            iteration: records[missing].iteration,
            first: records[first].iteration,
            quantity,
        }),
    }
}

impl Summary {
    /// Summary of `records` (one per iteration, in order), averaging those after the first
    /// `transient`. Needs at least 2 records after the transient and every number finite.
    pub fn of(records: &[IterationRecord], transient: usize) -> Result<Summary, StatisticsError> {
        if records.len() < transient.saturating_add(2) {
            return Err(StatisticsError::TooFew { records: records.len(), transient });
        }
        records.iter().try_for_each(check_record)?;
        let kept = &records[transient..];
        let stat = |get: &dyn Fn(&IterationRecord) -> f64| Stat::of(&kept.iter().map(get).collect::<Vec<_>>());

        let forces = optional_series(kept, "forces", |r| r.forces)?.map(|f| {
            let of =
                |get: &dyn Fn(&crate::forces::ObstacleForces) -> f64| Stat::of(&f.iter().map(get).collect::<Vec<_>>());
            ForceSummary {
                network_drag: of(&|f| f.network[0]),
                network_lift: of(&|f| f.network[1]),
                pressure_drag: of(&|f| f.pressure_exact[0]),
                pressure_lift: of(&|f| f.pressure_exact[1]),
                pressure_drag_paper: of(&|f| f.pressure_paper[0]),
                pressure_lift_paper: of(&|f| f.pressure_paper[1]),
                drag: of(&|f| f.drag),
                lift: of(&|f| f.lift),
                drag_paper: of(&|f| f.drag_paper),
                lift_paper: of(&|f| f.lift_paper),
                torque: of(&|f| f.torque),
            }
        });
        let momentum = optional_series(kept, "momentum residual", |r| r.momentum_residual)?.map(|m| MomentumSummary {
            max_abs: m.iter().fold(0.0, |a: f64, x| a.max(x.abs())),
            residual: Stat::of(&m),
        });
        // Counts only: the events are not summarised.
        let totals = records.iter().fold(crate::topology::PassCounts::default(), |mut t, r| {
            let c = &r.topology;
            t.add(crate::topology::PassCounts {
                t1: c.t1,
                foot_on: c.foot_on,
                foot_off: c.foot_off,
                pinch_off: c.pinch_off,
                events: Vec::new(),
            });
            t
        });
        let (tested, series): (&str, Vec<f64>) = match &forces {
            Some(_) => ("drag", kept.iter().filter_map(|r| r.forces.map(|f| f.drag)).collect()),
            None => ("energy", kept.iter().map(|r| r.energy).collect()),
        };
        // The records are consecutive iterations (numbered from 1), so the blocks' middles are
        // iterations, as in `foamreplay stats`.
        let stationarity = stationarity::test(tested, kept[0].iteration as u32, &series);
        let stationarity_warning = stationarity::warning(tested, stationarity.as_ref(), kept.len());
        let summary = Summary {
            iterations: records.len(),
            transient,
            averaged: kept.len(),
            forces,
            momentum,
            push_pressure_jump: stat(&|r| r.push_pressure_jump),
            energy: stat(&|r| r.energy),
            topology: TopologySummary {
                t1: totals.t1,
                foot_on: totals.foot_on,
                foot_off: totals.foot_off,
                pinch_off: totals.pinch_off,
                t1_per_iteration: stat(&|r| r.topology.t1 as f64),
            },
            newton_steps: stat(&|r| r.newton_steps as f64),
            seconds: stat(&|r| r.seconds),
            stationarity,
            stationarity_warning,
        };
        // Finite inputs can still overflow in a sum of squares; report that rather than print it.
        if let Some((quantity, _)) = summary.stats().into_iter().find(|(_, s)| !s.is_finite()) {
            return Err(StatisticsError::Overflow { quantity });
        }
        Ok(summary)
    }

    /// Every statistic with a readable name, in report order.
    pub fn stats(&self) -> Vec<(&'static str, &Stat)> {
        let mut out = Vec::new();
        if let Some(f) = &self.forces {
            out.extend([
                ("drag", &f.drag),
                ("lift", &f.lift),
                ("network drag", &f.network_drag),
                ("network lift", &f.network_lift),
                ("pressure drag", &f.pressure_drag),
                ("pressure lift", &f.pressure_lift),
                ("drag (paper)", &f.drag_paper),
                ("lift (paper)", &f.lift_paper),
                ("pressure drag (paper)", &f.pressure_drag_paper),
                ("pressure lift (paper)", &f.pressure_lift_paper),
                ("torque", &f.torque),
            ]);
        }
        if let Some(m) = &self.momentum {
            out.push(("momentum residual", &m.residual));
        }
        out.extend([
            ("push pressure jump", &self.push_pressure_jump),
            ("energy", &self.energy),
            ("T1s per iteration", &self.topology.t1_per_iteration),
            ("Newton steps", &self.newton_steps),
            ("seconds per iteration", &self.seconds),
        ]);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::ObstacleForces;
    use crate::topology::PassCounts;

    #[test]
    fn short_runs_average_their_second_half() {
        assert_eq!(effective_transient(600, 1500), 600);
        assert_eq!(effective_transient(600, 602), 600);
        assert_eq!(effective_transient(600, 601), 300);
        assert_eq!(effective_transient(20, 5), 2);
        assert_eq!(effective_transient(0, 1), 0);
        assert_eq!(effective_transient(usize::MAX, 3), 1);
    }

    fn record(iteration: usize, drag: f64, lift: f64) -> IterationRecord {
        IterationRecord {
            iteration,
            forces: Some(ObstacleForces {
                network: [0.75 * drag, 0.5 * lift],
                pressure_paper: [0.25 * drag + 1e-3, 0.5 * lift],
                pressure_exact: [0.25 * drag, 0.5 * lift],
                drag,
                lift,
                drag_paper: drag + 1e-3,
                lift_paper: lift,
                torque_network: 0.0,
                torque_pressure: 0.1,
                torque: 0.1,
            }),
            push_pressure_jump: drag / 0.8,
            momentum_residual: Some(if iteration.is_multiple_of(2) { 1e-12 } else { -3e-12 }),
            topology: PassCounts { t1: iteration % 3, foot_on: 1, foot_off: 0, pinch_off: 0, events: Vec::new() },
            pieces: 1,
            newton_steps: 4,
            energy: 45.0,
            force_residual: 1e-11,
            area_residual: 1e-14,
            seconds: 0.05,
            ..Default::default()
        }
    }

    #[test]
    fn summary_of_synthetic_records() {
        // Drag alternates 1, 3 after a transient of 5 wild iterations; lift is -0.5 throughout.
        let records: Vec<IterationRecord> = (1..=25)
            .map(|i| {
                record(
                    i,
                    if i <= 5 {
                        100.0
                    } else if i % 2 == 0 {
                        1.0
                    } else {
                        3.0
                    },
                    -0.5,
                )
            })
            .collect();
        let s = Summary::of(&records, 5).unwrap();
        assert_eq!((s.iterations, s.transient, s.averaged), (25, 5, 20));
        let f = s.forces.as_ref().unwrap();
        assert_eq!(f.drag.count, 20);
        assert!((f.drag.mean - 2.0).abs() < 1e-14);
        assert!((f.drag.std.unwrap() - (20.0f64 / 19.0).sqrt()).abs() < 1e-14);
        assert!((f.network_drag.mean - 1.5).abs() < 1e-14 && (f.pressure_drag.mean - 0.5).abs() < 1e-14);
        assert!((f.pressure_drag_paper.mean - 0.501).abs() < 1e-14 && (f.drag_paper.mean - 2.001).abs() < 1e-14);
        assert!((f.lift.mean + 0.5).abs() < 1e-15 && f.lift.std == Some(0.0));
        assert!((f.network_lift.mean + 0.25).abs() < 1e-15 && (f.pressure_lift_paper.mean + 0.25).abs() < 1e-15);
        assert!((f.torque.mean - 0.1).abs() < 1e-15);
        let m = s.momentum.as_ref().unwrap();
        assert_eq!(m.max_abs, 3e-12);
        assert_eq!(m.residual.count, 20);
        assert!((s.push_pressure_jump.mean - 2.5).abs() < 1e-14);
        // T1 totals over the whole run; the rate over the averaged iterations 6..=25.
        assert_eq!((s.topology.t1, s.topology.foot_on, s.topology.foot_off), ((1..=25).map(|i| i % 3).sum(), 25, 0));
        let rate = (6..=25).map(|i| (i % 3) as f64).sum::<f64>() / 20.0;
        assert!((s.topology.t1_per_iteration.mean - rate).abs() < 1e-14);
        assert_eq!(s.newton_steps.mean, 4.0);
        assert!(s.stats().iter().all(|(_, st)| st.count == 20));
        // The JSON has every part.
        let v = serde_json::to_value(&s).unwrap();
        for key in ["forces", "momentum", "topology", "push_pressure_jump", "energy", "seconds"] {
            assert!(!v[key].is_null(), "{key}");
        }
        assert!(v["forces"]["drag"]["stderr"].is_f64());
    }

    #[test]
    fn without_obstacle_there_are_no_forces() {
        let records: Vec<IterationRecord> = (1..=10)
            .map(|i| IterationRecord { forces: None, momentum_residual: None, ..record(i, 1.0, 0.0) })
            .collect();
        let s = Summary::of(&records, 2).unwrap();
        assert!(s.forces.is_none() && s.momentum.is_none());
        assert_eq!(s.stats().len(), 5);
        // Some records with forces and some without is an error naming one of each.
        let mut mixed = records.clone();
        mixed[5] = record(6, 1.0, 0.0);
        let e = Summary::of(&mixed, 2).unwrap_err();
        assert!(e.to_string().contains("iteration 3 has no forces, but iteration 6 has"), "{e}");
    }

    #[test]
    fn too_few_records_or_non_finite_values_are_clear_errors() {
        let records: Vec<IterationRecord> = (1..=5).map(|i| record(i, 1.0, 0.0)).collect();
        for transient in [4, 5, 6, usize::MAX] {
            let e = Summary::of(&records, transient).unwrap_err();
            assert_eq!(e, StatisticsError::TooFew { records: 5, transient });
            assert!(e.to_string().contains("need at least 2 after it"), "{e}");
        }
        assert!(Summary::of(&[], 0).is_err());
        assert!(Summary::of(&records, 3).is_ok());

        let mut bad = records.clone();
        bad[2].forces.as_mut().unwrap().lift = f64::NAN;
        let e = Summary::of(&bad, 0).unwrap_err();
        assert_eq!(e.to_string(), "iteration 3: lift is not finite (NaN)");
        // Also inside the transient: a NaN anywhere means something went wrong.
        assert!(Summary::of(&bad, 3).is_err());
        let mut bad = records;
        bad[4].energy = f64::INFINITY;
        assert_eq!(check_record(&bad[4]).unwrap_err().to_string(), "iteration 5: energy is not finite (inf)");
        // Finite values whose sum overflows.
        let huge: Vec<IterationRecord> =
            (1..=4).map(|i| IterationRecord { energy: 1e308, ..record(i, 1.0, 0.0) }).collect();
        assert_eq!(Summary::of(&huge, 0).unwrap_err(), StatisticsError::Overflow { quantity: "energy" });
    }
}
