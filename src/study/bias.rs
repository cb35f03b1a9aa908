//! Bias separated from noise: the difference of a setting's mean from the finest setting's, with
//! its error propagated, and the verdict a user reads.
//!
//! Two estimates `m_a ± s_a` and `m_r ± s_r` (means with their standard errors):
//!
//! - **Independent** (different runs: another `run.area_step`, another `topology.t1_length`):
//!   `d = m_a - m_r`, `s_d = sqrt(s_a^2 + s_r^2)`.
//! - **Nested** (the reference contains the setting's data: the first `n` of `N` foams, the first
//!   `n` of `N` averaged iterations; `f = n / N`). With the same variance per unit (foam, or
//!   stretch of iterations), `m_r = f m_a + (1 - f) m_b` where `m_b` is the rest, so
//!   `d = (1 - f)(m_a - m_b)` and `Var(d) = sigma^2 (1/n - 1/N) = s_r^2 (1/f - 1)`, with `sigma^2`
//!   estimated from the reference, the larger sample: the error is `s_r sqrt(1/f - 1)`. Adding the
//!   variances as if independent would overstate it; `s_a^2 - s_r^2` (the same in expectation)
//!   can come out negative when the subset is too short to show its own correlations.
//!
//! A difference is *resolved* when it exceeds [`RESOLVED_SIGMAS`] of its own error: below that it
//! is indistinguishable from noise, and the setting is reported as within `|d| + s_d` of the
//! reference.
use serde::Serialize;

/// A difference counts as a bias when it is larger than this many of its standard errors (two:
/// a pure-noise difference exceeds it about 5 % of the time).
pub const RESOLVED_SIGMAS: f64 = 2.0;

/// A mean with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub stderr: f64,
}

/// How two estimates share their data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Relation {
    /// From different runs.
    Independent,
    /// The reference holds the setting's data and more: the setting's share `fraction` of it
    /// (in (0, 1]).
    Nested { fraction: f64 },
}

/// The difference of a setting's estimate from the reference's, with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Difference {
    /// Setting minus reference.
    pub value: f64,
    /// Its standard error, propagated as [`Relation`] says.
    pub error: f64,
}

impl Difference {
    /// `setting - reference` with its error; `None` if a number is not finite, an error is
    /// negative or a nested fraction is outside (0, 1].
    pub fn of(setting: Estimate, reference: Estimate, relation: Relation) -> Option<Difference> {
        let finite = [setting.mean, setting.stderr, reference.mean, reference.stderr].iter().all(|x| x.is_finite());
        if !finite || setting.stderr < 0.0 || reference.stderr < 0.0 {
            return None;
        }
        let value = setting.mean - reference.mean;
        let error = match relation {
            Relation::Independent => setting.stderr.hypot(reference.stderr),
            Relation::Nested { fraction } if fraction > 0.0 && fraction <= 1.0 => {
                reference.stderr * (1.0 / fraction - 1.0).sqrt()
            }
            Relation::Nested { .. } => return None,
        };
        Some(Difference { value, error })
    }

    /// Whether the difference is larger than [`RESOLVED_SIGMAS`] of its error (a bias, not noise).
    pub fn resolved(&self) -> bool {
        self.value.abs() > RESOLVED_SIGMAS * self.error
    }

    /// The size of the error this setting makes, bias and noise together: `sqrt(d^2 + s_d^2)`.
    pub fn total(&self) -> f64 {
        self.value.hypot(self.error)
    }
}

/// A number for a verdict: 2 significant digits.
pub fn short(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e4).contains(&a) {
        let decimals = (1 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.1e}")
    }
}

/// The one-line verdict on a setting: `"<label>: drag within 0.05 ± 0.08 of <finest>"` when the
/// difference is not resolved, `"... differs from ... by 0.3 ± 0.05 (6 sigma)"` when it is.
pub fn verdict_of(label: &str, quantity: &str, reference: &str, d: &Difference) -> String {
    if d.resolved() {
        let sigmas = if d.error > 0.0 { format!(" ({:.0} sigma)", d.value.abs() / d.error) } else { String::new() };
        format!("{label}: {quantity} differs from {reference} by {} ± {}{sigmas}", short(d.value), short(d.error))
    } else {
        format!(
            "{label}: {quantity} within {} ± {} of {reference} (no bias resolved)",
            short(d.value.abs()),
            short(d.error)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::statistics::Stat;

    /// xorshift64* with Box-Muller: normal deviates, deterministic.
    struct Normal(u64);
    impl Normal {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn next(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// A correlated series (AR(1), `phi = 0.8`, unit innovations) around `mean`: like a run's
    /// drag, whose successive iterations are correlated.
    fn series(rng: &mut Normal, n: usize, mean: f64) -> Vec<f64> {
        let phi: f64 = 0.8;
        let mut x = rng.next() / (1.0 - phi * phi).sqrt();
        (0..n)
            .map(|_| {
                x = phi * x + rng.next();
                mean + x
            })
            .collect()
    }

    fn estimate(values: &[f64]) -> Estimate {
        let s = Stat::of(values);
        Estimate { mean: s.mean, stderr: s.stderr.unwrap() }
    }

    /// The AR(1) series' true standard error of a mean of n: `sigma_x sqrt((1 + phi) / (1 - phi) / n)`,
    /// `sigma_x^2 = 1 / (1 - phi^2)`.
    fn true_stderr(n: usize) -> f64 {
        let phi: f64 = 0.8;
        ((1.0 + phi) / (1.0 - phi) / (1.0 - phi * phi) / n as f64).sqrt()
    }

    #[test]
    fn independent_differences_recover_a_known_bias_and_its_noise() {
        // 400 pairs of runs of 2048 iterations: the setting biased by 0.3, the reference not.
        // Expected: the mean recovered difference is 0.3 within 4 of its standard errors over the
        // pairs; the propagated error matches the true one (sqrt 2 times the true stderr) within
        // 15 % (blocking's own scatter at 2048 values is a few percent, and the plateau is read
        // conservatively, up to one level high); and about 68 % of the pairs fall within one error
        // (between 60 and 76 %: the binomial scatter over 400 pairs is 2.3 %).
        let (bias, n, pairs) = (0.3, 2048, 400);
        let mut rng = Normal(7);
        let (mut values, mut errors, mut within) = (Vec::new(), Vec::new(), 0);
        for _ in 0..pairs {
            let setting = estimate(&series(&mut rng, n, 2.0 + bias));
            let reference = estimate(&series(&mut rng, n, 2.0));
            let d = Difference::of(setting, reference, Relation::Independent).unwrap();
            within += usize::from((d.value - bias).abs() <= d.error);
            values.push(d.value);
            errors.push(d.error);
        }
        let mean = values.iter().sum::<f64>() / pairs as f64;
        let expected = true_stderr(n) * 2f64.sqrt();
        assert!((mean - bias).abs() < 4.0 * expected / (pairs as f64).sqrt(), "mean difference {mean}");
        let error = errors.iter().sum::<f64>() / pairs as f64;
        assert!((error / expected - 1.0).abs() < 0.15, "propagated error {error}, true {expected}");
        let fraction = within as f64 / pairs as f64;
        assert!((0.60..=0.76).contains(&fraction), "{fraction} of the pairs within one error");
    }

    #[test]
    fn the_verdict_separates_bias_from_noise() {
        let mut rng = Normal(11);
        // A bias of 10 true standard errors is resolved; no bias is not (at this seed; in general
        // 95 % of the time).
        let n = 4096;
        let big = 10.0 * true_stderr(n) * 2f64.sqrt();
        let biased = Difference::of(
            estimate(&series(&mut rng, n, 1.0 + big)),
            estimate(&series(&mut rng, n, 1.0)),
            Relation::Independent,
        )
        .unwrap();
        assert!(biased.resolved(), "{biased:?}");
        let v = verdict_of("dA = 1e-3", "drag", "dA = 2.5e-4", &biased);
        assert!(v.starts_with("dA = 1e-3: drag differs from dA = 2.5e-4 by ") && v.ends_with(" sigma)"), "{v}");
        let unbiased = Difference::of(
            estimate(&series(&mut rng, n, 1.0)),
            estimate(&series(&mut rng, n, 1.0)),
            Relation::Independent,
        )
        .unwrap();
        assert!(!unbiased.resolved(), "{unbiased:?}");
        let v = verdict_of("dA = 5e-4", "drag", "dA = 2.5e-4", &unbiased);
        assert!(v.contains("drag within ") && v.ends_with("(no bias resolved)"), "{v}");
    }

    #[test]
    fn nested_differences_have_the_error_of_the_part_left_out() {
        // The first quarter of a series against the whole: the difference's true scatter over
        // many series is sigma sqrt(4/n - 1/n) = true_stderr(n) sqrt(3). Both the measured scatter
        // over 300 series and the mean propagated error are checked against it within 15 % (the
        // scatter of a standard deviation estimated from 300 values is 4 %, blocking's own a few
        // percent more, read conservatively).
        let (n, reps) = (4096, 300);
        let mut rng = Normal(3);
        let (mut sq, mut errors, mut biased) = (0.0, 0.0, 0);
        for _ in 0..reps {
            let x = series(&mut rng, n, 0.0);
            let d = Difference::of(estimate(&x[..n / 4]), estimate(&x), Relation::Nested { fraction: 0.25 }).unwrap();
            sq += d.value * d.value;
            errors += d.error;
            biased += usize::from(d.resolved());
        }
        let scatter = (sq / reps as f64).sqrt();
        let expected = true_stderr(n) * 3f64.sqrt();
        assert!((scatter / expected - 1.0).abs() < 0.15, "scatter {scatter}, expected {expected}");
        let error = errors / reps as f64;
        assert!((error / expected - 1.0).abs() < 0.15, "propagated {error}, expected {expected}");
        // Without bias, a difference beyond 2 errors is rare: 5 % expected, at most 10 % allowed.
        assert!(biased <= reps / 10, "{biased} of {reps} flagged as biased");
        // The formula itself; independent propagation would claim more.
        let a = Estimate { mean: 1.0, stderr: 0.2 };
        let r = Estimate { mean: 1.1, stderr: 0.1 };
        let nested = Difference::of(a, r, Relation::Nested { fraction: 0.25 }).unwrap();
        assert!((nested.error - 0.1 * 3f64.sqrt()).abs() < 1e-15 && (nested.value + 0.1).abs() < 1e-15);
        assert!((Difference::of(a, r, Relation::Independent).unwrap().error - 0.05f64.sqrt()).abs() < 1e-15);
        // The whole against itself has no error; a fraction outside (0, 1] is refused.
        assert_eq!(Difference::of(r, r, Relation::Nested { fraction: 1.0 }).unwrap().error, 0.0);
        for fraction in [0.0, -0.5, 1.5, f64::NAN] {
            assert!(Difference::of(a, r, Relation::Nested { fraction }).is_none(), "{fraction}");
        }
    }

    #[test]
    fn a_drifting_start_is_a_resolved_bias_of_the_short_average() {
        // The first quarter drifts (a transient left in: +1 on average over it), the rest is
        // stationary: the quarter's difference from the whole is 0.75 and is resolved.
        let n = 4096;
        let mut rng = Normal(5);
        let mut x = series(&mut rng, n, 0.0);
        x[..n / 4].iter_mut().enumerate().for_each(|(i, v)| *v += 2.0 * (1.0 - i as f64 / (n / 4) as f64));
        let d = Difference::of(estimate(&x[..n / 4]), estimate(&x), Relation::Nested { fraction: 0.25 }).unwrap();
        assert!(d.resolved() && (d.value - 0.75).abs() < 4.0 * d.error, "{d:?}");
    }

    #[test]
    fn non_finite_inputs_give_no_difference() {
        let ok = Estimate { mean: 1.0, stderr: 0.1 };
        for bad in [f64::NAN, f64::INFINITY] {
            assert!(Difference::of(Estimate { mean: bad, stderr: 0.1 }, ok, Relation::Independent).is_none());
            assert!(
                Difference::of(ok, Estimate { mean: 1.0, stderr: bad }, Relation::Nested { fraction: 0.5 }).is_none()
            );
        }
        assert!(Difference::of(ok, Estimate { mean: 1.0, stderr: -1.0 }, Relation::Independent).is_none());
    }

    #[test]
    fn short_numbers() {
        assert_eq!(short(0.0), "0");
        assert_eq!(short(0.0512), "0.051");
        assert_eq!(short(-1.234), "-1.2");
        assert_eq!(short(12.34), "12");
        assert_eq!(short(3.2e-5), "3.2e-5");
    }
}
