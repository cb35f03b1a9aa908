//! The mean over an ensemble of foams (runs of one scene that differ only in the seed of the
//! foam), with an error bar that holds both the foam-to-foam spread and each run's own noise.
//!
//! Model: run i measures `m_i = mu + f_i + e_i`, where `f_i` is its foam's deviation (variance
//! `sigma_f^2`, the same for every foam) and `e_i` the noise of its finite run, of known standard
//! error `s_i` (the blocked standard error of the run's mean). With `n` foams the ensemble mean
//! `M = mean(m_i)` has the variance `Var(M) = sigma_f^2 / n + sum(s_i^2) / n^2`. The sample
//! variance of the run means `S^2 = sum (m_i - M)^2 / (n - 1)` has the expectation `sigma_f^2 +
//! sum(s_i^2) / n`, so `S^2 / n` is an unbiased estimate of `Var(M)`: the between-foam spread
//! already contains the within-run noise, which must not be added again. But with the few foams
//! of a sweep (3 to 8) `S^2` scatters widely, and `Var(M)` can never be below the within-run
//! part `sum(s_i^2) / n^2` (the case `sigma_f = 0`), so the error reported is
//! `sqrt(max(S^2 / n, sum(s_i^2) / n^2))`. With one foam nothing is known of the spread between
//! foams: the error is that run's own `s_1`, and it understates the uncertainty of the scene's
//! mean (see [`Ensemble::one_foam`]).
use serde::Serialize;

/// The ensemble mean of one quantity over `foams` runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ensemble {
    /// Number of runs (foams) averaged.
    pub foams: usize,
    /// Mean of the runs' means.
    pub mean: f64,
    /// Sample standard deviation of the runs' means (divisor `foams - 1`): the spread between
    /// foams. `None` with one foam.
    pub spread: Option<f64>,
    /// Standard error of the ensemble mean: `sqrt(max(spread^2 / n, sum(s_i^2) / n^2))`, or the
    /// run's own standard error with one foam.
    pub stderr: f64,
    /// The within-run part alone, `sqrt(sum(s_i^2)) / n`: a lower bound of `stderr`.
    pub within_stderr: f64,
    /// Whether `stderr` is the within-run bound (the runs agree better than their own noise
    /// allows, or there is one foam).
    pub within_bound: bool,
}

impl Ensemble {
    /// The ensemble of runs given as `(mean, standard error of the mean)`; `None` without runs
    /// or with a non-finite input.
    pub fn of(runs: &[(f64, f64)]) -> Option<Ensemble> {
        if runs.is_empty() || runs.iter().any(|(m, s)| !m.is_finite() || !s.is_finite() || *s < 0.0) {
            return None;
        }
        let n = runs.len() as f64;
        let mean = runs.iter().map(|r| r.0).sum::<f64>() / n;
        let within_stderr = runs.iter().map(|r| r.1 * r.1).sum::<f64>().sqrt() / n;
        if runs.len() == 1 {
            return Some(Ensemble {
                foams: 1,
                mean,
                spread: None,
                stderr: runs[0].1,
                within_stderr,
                within_bound: true,
            });
        }
        let spread = (runs.iter().map(|r| (r.0 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let between = spread / n.sqrt();
        let within_bound = within_stderr > between;
        Some(Ensemble {
            foams: runs.len(),
            mean,
            spread: Some(spread),
            stderr: between.max(within_stderr),
            within_stderr,
            within_bound,
        })
    }

    /// Whether the ensemble has a single foam: its error is that run's alone.
    pub fn one_foam(&self) -> bool {
        self.foams == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::Rng;

    #[test]
    fn a_hand_computation() {
        // Means 4, 5, 6 with errors 0.3, 0.4, 0.0: M = 5, S^2 = (1 + 0 + 1) / 2 = 1, S = 1,
        // S / sqrt(3) = 0.57735; within = sqrt(0.09 + 0.16) / 3 = 0.5 / 3 = 0.16667.
        let e = Ensemble::of(&[(4.0, 0.3), (5.0, 0.4), (6.0, 0.0)]).unwrap();
        assert_eq!(e.foams, 3);
        assert!((e.mean - 5.0).abs() < 1e-15);
        assert!((e.spread.unwrap() - 1.0).abs() < 1e-15);
        assert!((e.stderr - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert!((e.within_stderr - 0.5 / 3.0).abs() < 1e-15);
        assert!(!e.within_bound);
        // Runs that agree better than their noise: the within-run bound. Means 1.0, 1.1 with
        // errors 0.6, 0.8: S = 0.070711, S / sqrt(2) = 0.05; within = sqrt(0.36 + 0.64) / 2 = 0.5.
        let e = Ensemble::of(&[(1.0, 0.6), (1.1, 0.8)]).unwrap();
        assert!((e.mean - 1.05).abs() < 1e-15);
        assert!((e.spread.unwrap() - 0.1 / 2f64.sqrt()).abs() < 1e-15);
        assert!((e.stderr - 0.5).abs() < 1e-15 && e.within_bound);
        // One foam: its own error, no spread.
        let e = Ensemble::of(&[(2.5, 0.2)]).unwrap();
        assert_eq!((e.mean, e.spread, e.stderr, e.foams), (2.5, None, 0.2, 1));
        assert!(e.one_foam() && e.within_bound);
        assert!(Ensemble::of(&[]).is_none());
        assert!(Ensemble::of(&[(f64::NAN, 0.1)]).is_none());
    }

    /// Monte Carlo of the definition: `trials` ensembles of foams `m_i = f_i + e_i`, `f_i` of
    /// standard deviation `sigma_f`, `e_i` of `s_i`. Returns the observed standard deviation of
    /// the ensemble mean, the root mean square of the reported error, and the root mean square of
    /// the unbiased `S^2 / n` alone.
    fn simulate(sigma_f: f64, s: &[f64], trials: usize, seed: u64) -> (f64, f64, f64) {
        let mut rng = Rng(seed);
        let (mut sum, mut sum2, mut reported2, mut unbiased2) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..trials {
            let runs: Vec<(f64, f64)> = s.iter().map(|&si| (sigma_f * rng.normal() + si * rng.normal(), si)).collect();
            let e = Ensemble::of(&runs).unwrap();
            sum += e.mean;
            sum2 += e.mean * e.mean;
            reported2 += e.stderr * e.stderr;
            unbiased2 += e.spread.unwrap().powi(2) / s.len() as f64;
        }
        let t = trials as f64;
        let observed = (sum2 / t - (sum / t).powi(2)).sqrt();
        (observed, (reported2 / t).sqrt(), (unbiased2 / t).sqrt())
    }

    #[test]
    fn the_combined_error_matches_a_simulation_of_its_definition() {
        let s = [0.12, 0.2, 0.08, 0.15];
        let n = s.len() as f64;
        for (sigma_f, seed) in [(0.7, 1), (0.15, 2), (0.0, 3)] {
            let (observed, reported, unbiased) = simulate(sigma_f, &s, 200_000, seed);
            let exact = (sigma_f * sigma_f / n + s.iter().map(|x| x * x).sum::<f64>() / (n * n)).sqrt();
            // The simulation reproduces the variance formula, and S^2 / n estimates it without bias.
            assert!((observed / exact - 1.0).abs() < 0.01, "sigma_f {sigma_f}: observed {observed}, exact {exact}");
            assert!((unbiased / exact - 1.0).abs() < 0.01, "sigma_f {sigma_f}: unbiased {unbiased}, exact {exact}");
            // The reported error never falls below the within-run bound, and is conservative by
            // at most 30 % in root mean square (at sigma_f = 0, where the bound is the truth).
            let ratio = reported / exact;
            assert!((1.0..1.3).contains(&ratio), "sigma_f {sigma_f}: reported {reported}, exact {exact}");
        }
    }
}
