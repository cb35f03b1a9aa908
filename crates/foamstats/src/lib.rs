//! Means with error bars that survive correlated data, for foamflow's run summaries and
//! foamreplay's statistics of a recording (one implementation, so the two agree exactly; a crate
//! of its own, so that foamreplay does not link the simulator).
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
use serde::Serialize;

pub mod ensemble;
pub mod number;
pub mod stationarity;
pub use ensemble::Ensemble;

/// Fewest blocks a blocking level may have: with fewer, the estimate's own relative error
/// (`1 / sqrt(2 (n - 1))`) is above 18 % and it says little.
pub const MIN_BLOCKS: usize = 16;

/// Mean, spread and standard error of one quantity over the averaged iterations. With a single
/// value there is no spread and no error bar (`None`, null in JSON), rather than a zero that
/// would claim an exact mean; `foamflow run` never averages fewer than two.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// Number of values.
    pub count: usize,
    pub mean: f64,
    /// Sample standard deviation (divisor `count - 1`): the size of the fluctuations, the paper's
    /// error bars.
    pub std: Option<f64>,
    /// Standard error of the mean assuming independent values, `std / sqrt(count)`: too small
    /// when successive iterations are correlated.
    pub stderr_naive: Option<f64>,
    /// Standard error of the mean by blocking: read at `block_size`.
    pub stderr: Option<f64>,
    /// Block length (in iterations) at which `stderr` was read.
    pub block_size: usize,
    /// Whether the blocking estimates reached a plateau. When false the run is too short for its
    /// correlation time and `stderr` (the largest estimate seen) may still be too small.
    pub plateau: bool,
}

impl Stat {
    /// Statistics of `values` (at least 1, all finite; the caller checks).
    pub fn of(values: &[f64]) -> Stat {
        let n = values.len();
        let mean = mean(values);
        if n < 2 {
            return Stat { count: n, mean, std: None, stderr_naive: None, stderr: None, block_size: 1, plateau: false };
        }
        let std = (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
        let stderr_naive = std / (n as f64).sqrt();
        let (stderr, block_size, plateau) = blocking(values).unwrap_or((stderr_naive, 1, false));
        Stat {
            count: n,
            mean,
            std: Some(std),
            stderr_naive: Some(stderr_naive),
            stderr: Some(stderr),
            block_size,
            plateau,
        }
    }

    /// Whether every number is finite (values too large overflow the sums).
    pub fn is_finite(&self) -> bool {
        self.mean.is_finite() && [self.std, self.stderr_naive, self.stderr].iter().flatten().all(|x| x.is_finite())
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Small deterministic generator (xorshift64*): uniform in (0, 1), and normal by Box-Muller.
    pub(crate) struct Rng(pub(crate) u64);
    impl Rng {
        pub(crate) fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        pub(crate) fn normal(&mut self) -> f64 {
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

    #[test]
    fn known_mean_and_standard_deviation() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let s = Stat::of(&x);
        assert_eq!(s.count, 8);
        assert!((s.mean - 5.0).abs() < 1e-15);
        // Sum of squared deviations 32, divisor 7.
        let std = s.std.unwrap();
        assert!((std - (32.0f64 / 7.0).sqrt()).abs() < 1e-15);
        assert!((s.stderr_naive.unwrap() - std / 8f64.sqrt()).abs() < 1e-15);
        // Fewer values than MIN_BLOCKS: no blocking, the naive error, no plateau claimed.
        assert_eq!((s.stderr, s.block_size, s.plateau), (s.stderr_naive, 1, false));
        // A constant series: zero spread, a plateau at once.
        let s = Stat::of(&[3.0; 64]);
        assert_eq!((s.mean, s.std, s.stderr, s.plateau), (3.0, Some(0.0), Some(0.0), true));
        // One value: a mean, no spread and no error bar (not a zero one).
        let s = Stat::of(&[2.5]);
        assert_eq!((s.count, s.mean, s.std, s.stderr_naive, s.stderr), (1, 2.5, None, None, None));
        assert!(!s.plateau && s.is_finite());
        assert!(serde_json::to_value(&s).unwrap()["stderr"].is_null());
    }

    #[test]
    fn blocking_agrees_with_naive_on_independent_values() {
        let x = ar1(1 << 14, 0.0, 7);
        let s = Stat::of(&x);
        assert!(s.plateau);
        let ratio = s.stderr.unwrap() / s.stderr_naive.unwrap();
        assert!((0.9..1.25).contains(&ratio), "ratio {ratio}, block {}", s.block_size);
        // The true standard error is 1 / sqrt(n).
        assert!((s.stderr.unwrap() * (x.len() as f64).sqrt() - 1.0).abs() < 0.2, "{s:?}");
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
        let (stderr, naive) = (s.stderr.unwrap(), s.stderr_naive.unwrap());
        assert!(stderr > 3.0 * naive, "{s:?}");
        assert!((stderr / exact - 1.0).abs() < 0.15, "blocked {stderr} vs exact {exact}");
        assert!(s.block_size >= 32, "{s:?}");
        // A run far shorter than the correlation time reaches no plateau.
        let short = Stat::of(&ar1(64, 0.999, 3));
        assert!(!short.plateau, "{short:?}");
    }

    #[test]
    fn blocking_of_uncorrelated_values_stays_near_naive() {
        // A deterministic, uncorrelated-looking sequence (a multiplicative hash).
        let x: Vec<f64> = (0..4096u64).map(|i| ((i.wrapping_mul(2654435761) % 1000) as f64) / 1000.0).collect();
        let s = Stat::of(&x);
        assert!(s.plateau);
        assert!(s.stderr.unwrap() / s.stderr_naive.unwrap() < 1.5, "{s:?}");
    }

    #[test]
    fn blocking_of_correlated_values_exceeds_naive() {
        // Runs of 32 equal values: 32 iterations per independent sample.
        let x: Vec<f64> = (0..4096u64).map(|i| (((i / 32).wrapping_mul(2654435761) % 1000) as f64) / 1000.0).collect();
        let s = Stat::of(&x);
        let ratio = (s.stderr.unwrap() / s.stderr_naive.unwrap()).powi(2);
        assert!(ratio > 16.0 && ratio < 64.0, "{s:?} ratio {ratio}");
        assert!(s.block_size >= 16);
    }
}
