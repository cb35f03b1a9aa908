//! Is the run steady after its transient? The averaged iterations are cut into ten equal blocks
//! (the first few iterations left out so that the blocks end at the last one); a straight line
//! is fitted to the block means against the blocks' middle iterations, and its slope is compared
//! with its standard error (from the scatter of the block means about the line, 8 degrees of
//! freedom). Blocks of a tenth of the window are much longer than the forces' correlation time
//! in a run long enough to average (tens of iterations), so their means are close to
//! independent. A slope beyond three standard errors (about a 2 % false alarm for a steady run,
//! Student's t with 8 degrees of freedom) means the quantity still drifts: the run is too short,
//! or its transient is.
//!
//! One implementation for `foamflow run`'s summary and `foamreplay stats`, so that the two give
//! the same verdict, in the same words ([`warning`]), on the same series.

use serde::Serialize;

pub const BLOCKS: usize = 10;
/// |slope| / stderr beyond which the run is called not steady.
pub const THRESHOLD: f64 = 3.0;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stationarity {
    /// The quantity tested (`drag` with an obstacle, else `energy`).
    pub quantity: String,
    pub blocks: usize,
    /// Iterations per block.
    pub block_iterations: usize,
    /// Slope of the block means per iteration, and its standard error.
    pub slope: f64,
    pub slope_stderr: f64,
    /// The slope times the span between the first and last block's middle: how far the
    /// quantity moved over the window, and its standard error.
    pub drift: f64,
    pub drift_stderr: f64,
    /// |slope| <= 3 standard errors.
    pub steady: bool,
}

/// The test of `values` at consecutive iterations `first, first + 1, ...`; `None` with fewer
/// than two values a block.
pub fn test(quantity: &str, first: u32, values: &[f64]) -> Option<Stationarity> {
    let per = values.len() / BLOCKS;
    if per < 2 {
        return None;
    }
    let skip = values.len() - per * BLOCKS;
    let (mut t, mut m) = (Vec::with_capacity(BLOCKS), Vec::with_capacity(BLOCKS));
    for b in 0..BLOCKS {
        let block = &values[skip + b * per..skip + (b + 1) * per];
        m.push(block.iter().sum::<f64>() / per as f64);
        t.push(first as f64 + (skip + b * per) as f64 + 0.5 * (per - 1) as f64);
    }
    let n = BLOCKS as f64;
    let (tm, mm) = (t.iter().sum::<f64>() / n, m.iter().sum::<f64>() / n);
    let stt: f64 = t.iter().map(|t| (t - tm) * (t - tm)).sum();
    let stm: f64 = t.iter().zip(&m).map(|(t, m)| (t - tm) * (m - mm)).sum();
    let slope = stm / stt;
    let residual: f64 = t.iter().zip(&m).map(|(t, m)| (m - mm - slope * (t - tm)).powi(2)).sum();
    let slope_stderr = (residual / (n - 2.0) / stt).sqrt();
    let span = t[BLOCKS - 1] - t[0];
    Some(Stationarity {
        quantity: quantity.to_string(),
        blocks: BLOCKS,
        block_iterations: per,
        slope,
        slope_stderr,
        drift: slope * span,
        drift_stderr: slope_stderr * span,
        steady: slope.abs() <= THRESHOLD * slope_stderr,
    })
}

/// The warning for a run whose `quantity` was tested (`test` the result) over `averaged`
/// iterations: the drift with its error when it is not steady, "too few" when there were too
/// few iterations to test (but at least 2, so that there was something to average), else none.
pub fn warning(quantity: &str, test: Option<&Stationarity>, averaged: usize) -> Option<String> {
    match test {
        Some(st) if !st.steady => Some(format!(
            "the {quantity} still drifts after the transient: {} +- {} over the averaged iterations ({:.1} standard errors; a longer run or transient is needed)",
            crate::number::plain(st.drift, 3),
            crate::number::plain(st.drift_stderr, 2),
            (st.slope / st.slope_stderr).abs()
        )),
        None if averaged >= 2 => Some(format!(
            "only {averaged} iterations averaged: too few to test whether the run is steady (at least {} needed)",
            2 * BLOCKS
        )),
        _ => None,
    }
}

/// One line for a text report: the drift, its error, the blocks and the verdict.
pub fn describe(test: Option<&Stationarity>) -> String {
    match test {
        Some(st) => format!(
            "{} drifts by {} +- {} over the averaged iterations ({} blocks of {}): {}",
            st.quantity,
            crate::number::plain(st.drift, 3),
            crate::number::plain(st.drift_stderr, 2),
            st.blocks,
            st.block_iterations,
            if st.steady { "steady" } else { "NOT steady" }
        ),
        None => format!("not tested (fewer than {} averaged iterations)", 2 * BLOCKS),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A saw-tooth of period 7 (correlated, like loading then an avalanche) plus `ramp` per
    /// iteration, 300 values from iteration 101.
    fn sawtooth(ramp: f64) -> Vec<f64> {
        (0..300).map(|i| 2.0 + 0.1 * (i % 7) as f64 + ramp * i as f64).collect()
    }

    #[test]
    fn a_drifting_series_warns_and_a_stationary_one_does_not() {
        let steady = test("drag", 101, &sawtooth(0.0)).unwrap();
        assert!(steady.steady, "{steady:?}");
        assert_eq!(warning("drag", Some(&steady), 300), None);
        assert!(describe(Some(&steady)).ends_with("(10 blocks of 30): steady"), "{}", describe(Some(&steady)));
        // 1e-3 per iteration: 0.27 over the 270 iterations between the first and last block's
        // middles, plus the saw-tooth's own trend (its block means differ by at most 0.1 * 6 / 30
        // = 0.02, a bound by hand).
        let rising = test("drag", 101, &sawtooth(1e-3)).unwrap();
        assert!(!rising.steady && (rising.drift - 0.27).abs() < 0.02, "{rising:?}");
        let w = warning("drag", Some(&rising), 300).unwrap();
        assert!(w.starts_with("the drag still drifts after the transient: 0.27"), "{w}");
        assert!(describe(Some(&rising)).ends_with("NOT steady"));
        // Too short: 19 values make blocks of one.
        assert_eq!(test("drag", 1, &sawtooth(0.0)[..19]), None);
        let w = warning("drag", None, 19).unwrap();
        assert!(w.contains("only 19 iterations averaged") && w.contains("at least 20"), "{w}");
        assert_eq!(warning("drag", None, 1), None);
    }

    #[test]
    fn a_ramp_drifts_and_alternating_noise_does_not() {
        // 0.01 per iteration over 105 values: 5 left out, blocks of 10; the means lie exactly on
        // the line, so the slope is 0.01 (to round-off) with no scatter.
        let ramp: Vec<f64> = (0..105).map(|i| 1.0 + 0.01 * i as f64).collect();
        let s = test("drag", 601, &ramp).unwrap();
        assert_eq!((s.blocks, s.block_iterations), (10, 10));
        assert!((s.slope - 0.01).abs() < 1e-12 && s.slope_stderr < 1e-12, "{s:?}");
        // The middles: iterations 610.5 ... 700.5, a span of 90.
        assert!((s.drift - 0.9).abs() < 1e-10, "{s:?}");
        assert!(!s.steady);
        // Block means +1, -1, +1, ...: no trend beyond its error.
        let flat: Vec<f64> = (0..100).map(|i| if (i / 10) % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let s = test("drag", 1, &flat).unwrap();
        assert!(s.steady, "{s:?}");
        // The slope of +-1 alternating over ten blocks: -1/16.5 per block of 10, by hand.
        assert!((s.slope - (-1.0 / 165.0)).abs() < 1e-12, "{s:?}");
        assert_eq!(test("drag", 1, &flat[..19]), None);
    }
}
