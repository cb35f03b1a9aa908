//! Averages of a run's iterations, with error bars that survive correlated data.
//!
//! Successive iterations of a quasistatic flow are strongly correlated (elastic loading over many
//! iterations, then an avalanche of T1s), so the naive standard error of a mean, `std / sqrt(n)`,
//! is too small. [`Stat::of`] also gives the blocking estimate of Flyvbjerg & Petersen (J. Chem.
//! Phys. 91, 461, 1989): average neighbouring pairs again and again; the standard error computed
//! from the block means rises with the block length until the blocks are longer than the
//! correlation time, then stays on a plateau, and the plateau is the true standard error.
//!
//! The paper's error bars are the standard deviation of the fluctuations ([`Stat::std`]): the
//! spread of the force, not the uncertainty of its mean.
use crate::flow::IterationRecord;
use serde::Serialize;

/// Fewest blocks a blocking level may have: with fewer, the estimate's own relative error
/// (`1 / sqrt(2 (n - 1))`) is above 18 % and it says little.
pub const MIN_BLOCKS: usize = 16;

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

/// Mean, spread and standard error of one quantity over the averaged iterations.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// Number of values.
    pub count: usize,
    pub mean: f64,
    /// Sample standard deviation (divisor `count - 1`): the size of the fluctuations, the paper's
    /// error bars.
    pub std: f64,
    /// Standard error of the mean assuming independent values, `std / sqrt(count)`: too small
    /// when successive iterations are correlated.
    pub stderr_naive: f64,
    /// Standard error of the mean by blocking: read at `block_size`.
    pub stderr: f64,
    /// Block length (in iterations) at which `stderr` was read.
    pub block_size: usize,
    /// Whether the blocking estimates reached a plateau. When false the run is too short for its
    /// correlation time and `stderr` (the largest estimate seen) may still be too small.
    pub plateau: bool,
}

impl Stat {
    /// Statistics of `values` (at least 2, all finite; the caller checks).
    pub fn of(values: &[f64]) -> Stat {
        let n = values.len();
        let mean = mean(values);
        let std = (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0).max(1.0)).sqrt();
        let stderr_naive = std / (n as f64).sqrt();
        let (stderr, block_size, plateau) = blocking(values).unwrap_or((stderr_naive, 1, false));
        Stat { count: n, mean, std, stderr_naive, stderr, block_size, plateau }
    }

    fn is_finite(&self) -> bool {
        [self.mean, self.std, self.stderr_naive, self.stderr].iter().all(|x| x.is_finite())
    }
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Flyvbjerg-Petersen blocking: `(stderr, block size, plateau)`, or `None` with fewer than
/// [`MIN_BLOCKS`] values.
///
/// At level k the data are means of blocks of 2^k values (an odd last one dropped); with n_k
/// blocks of variance s_k^2 (divisor n_k), the estimate is `e_k = sqrt(s_k^2 / (n_k - 1))` and its
/// own standard error `e_k / sqrt(2 (n_k - 1))`. The plateau is the first level whose next
/// estimate rises by less than that error bar; the larger of the two is reported (conservative).
/// Without a plateau, the largest estimate is reported.
fn blocking(values: &[f64]) -> Option<(f64, usize, bool)> {
    let mut levels: Vec<(f64, f64, usize)> = Vec::new(); // (estimate, its error, block size)
    let mut x = values.to_vec();
    let mut size = 1;
    while x.len() >= MIN_BLOCKS {
        let n = x.len() as f64;
        let m = mean(&x);
        let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
        let e = (var / (n - 1.0)).sqrt();
        levels.push((e, e / (2.0 * (n - 1.0)).sqrt(), size));
        x = x.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        size *= 2;
    }
    for k in 0..levels.len().saturating_sub(1) {
        let ((e, err, size), (next, _, next_size)) = (levels[k], levels[k + 1]);
        if next <= e + err {
            return Some(if next > e { (next, next_size, true) } else { (e, size, true) });
        }
    }
    levels.iter().copied().max_by(|a, b| a.0.total_cmp(&b.0)).map(|(e, _, size)| (e, size, false))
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

    /// Small deterministic generator (xorshift64*): uniform in (0, 1), and normal by Box-Muller.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// An AR(1) series `x_k = phi x_(k-1) + e_k` with unit-variance noise, started in its
    /// stationary distribution.
    fn ar1(n: usize, phi: f64, seed: u64) -> Vec<f64> {
        let mut rng = Rng(seed);
        let mut x = rng.normal() / (1.0 - phi * phi).sqrt();
        (0..n)
            .map(|_| {
                x = phi * x + rng.normal();
                x
            })
            .collect()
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
        }
    }

    #[test]
    fn known_mean_and_standard_deviation() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let s = Stat::of(&x);
        assert_eq!(s.count, 8);
        assert!((s.mean - 5.0).abs() < 1e-15);
        // Sum of squared deviations 32, divisor 7.
        assert!((s.std - (32.0f64 / 7.0).sqrt()).abs() < 1e-15);
        assert!((s.stderr_naive - s.std / 8f64.sqrt()).abs() < 1e-15);
        // Fewer values than MIN_BLOCKS: no blocking, the naive error, no plateau claimed.
        assert_eq!((s.stderr, s.block_size, s.plateau), (s.stderr_naive, 1, false));
        // A constant series: zero spread, a plateau at once.
        let s = Stat::of(&[3.0; 64]);
        assert_eq!((s.mean, s.std, s.stderr, s.plateau), (3.0, 0.0, 0.0, true));
    }

    #[test]
    fn blocking_agrees_with_naive_on_independent_values() {
        let x = ar1(1 << 14, 0.0, 7);
        let s = Stat::of(&x);
        assert!(s.plateau);
        let ratio = s.stderr / s.stderr_naive;
        assert!((0.9..1.25).contains(&ratio), "ratio {ratio}, block {}", s.block_size);
        // The true standard error is 1 / sqrt(n).
        assert!((s.stderr * (x.len() as f64).sqrt() - 1.0).abs() < 0.2, "{s:?}");
    }

    #[test]
    fn blocking_finds_the_correlated_standard_error() {
        // AR(1), phi = 0.9: the standard error of the mean is sigma_x sqrt((1 + phi) / ((1 - phi) n)),
        // sqrt(19) = 4.4 times the naive one.
        let (n, phi) = (1 << 16, 0.9);
        let x = ar1(n, phi, 11);
        let s = Stat::of(&x);
        let sigma_x = 1.0 / (1.0f64 - phi * phi).sqrt();
        let exact = sigma_x * ((1.0 + phi) / ((1.0 - phi) * n as f64)).sqrt();
        assert!(s.plateau, "{s:?}");
        assert!(s.stderr > 3.0 * s.stderr_naive, "{s:?}");
        assert!((s.stderr / exact - 1.0).abs() < 0.15, "blocked {} vs exact {exact}", s.stderr);
        assert!(s.block_size >= 32, "{s:?}");
        // A run far shorter than the correlation time reaches no plateau.
        let short = Stat::of(&ar1(64, 0.999, 3));
        assert!(!short.plateau, "{short:?}");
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
        assert!((f.drag.std - (20.0f64 / 19.0).sqrt()).abs() < 1e-14);
        assert!((f.network_drag.mean - 1.5).abs() < 1e-14 && (f.pressure_drag.mean - 0.5).abs() < 1e-14);
        assert!((f.pressure_drag_paper.mean - 0.501).abs() < 1e-14 && (f.drag_paper.mean - 2.001).abs() < 1e-14);
        assert!((f.lift.mean + 0.5).abs() < 1e-15 && f.lift.std == 0.0);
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
