//! The histograms of `foamreplay stats` (in its JSON, and drawn by `stats --plots DIR`): bubble
//! pressure and side number over the frames of the averaging window, avalanche sizes (T1s per
//! iteration with T1s, counted from `/events`) and the T1 rate against iteration over the whole
//! run, so that the transient shows.

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::chart::{Bar, Chart, Mean};
use crate::series::{self, McapFile, ReadStatus, Series};
use crate::stats::Report;
use foamproto::v1::EventKind;

/// Bins of a continuous quantity (the pressure).
pub const PRESSURE_BINS: usize = 40;
/// Most blocks of the T1 rate against iteration.
pub const MAX_RATE_BLOCKS: usize = 60;

/// Counts in bins `[bin_edges[k], bin_edges[k + 1])` (the last bin closed).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// What is counted, its unit, and over what.
    pub quantity: String,
    pub unit: &'static str,
    pub counted: &'static str,
    /// First and last iteration whose samples are counted.
    pub iterations: [u32; 2],
    /// Total of `counts`.
    pub samples: u64,
    pub bin_edges: Vec<f64>,
    /// For integer quantities (sides, avalanche sizes) the integer of each bin (edges at
    /// half-integers); absent for continuous ones.
    pub values: Option<Vec<i64>>,
    pub counts: Vec<u64>,
}

impl Histogram {
    /// `bins` equal bins from the smallest to the largest sample (one bin of width 1 about the
    /// value if all are equal); `None` without samples.
    pub fn uniform(samples: &[f64], bins: usize) -> Option<(Vec<f64>, Vec<u64>)> {
        let lo = samples.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if samples.is_empty() || bins == 0 {
            return None;
        }
        let (lo, hi, bins) = if hi > lo { (lo, hi, bins) } else { (lo - 0.5, lo + 0.5, 1) };
        let width = (hi - lo) / bins as f64;
        let edges = (0..=bins).map(|k| if k == bins { hi } else { lo + k as f64 * width }).collect();
        let mut counts = vec![0u64; bins];
        for &v in samples {
            counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
        }
        Some((edges, counts))
    }

    /// One bin per integer from the smallest to the largest sample; `None` without samples.
    pub fn integers(samples: &[i64]) -> Option<(Vec<i64>, Vec<u64>)> {
        let (lo, hi) = (*samples.iter().min()?, *samples.iter().max()?);
        let mut counts = vec![0u64; (hi - lo + 1) as usize];
        for &v in samples {
            counts[(v - lo) as usize] += 1;
        }
        Some(((lo..=hi).collect(), counts))
    }

    fn of_integers(
        quantity: String,
        unit: &'static str,
        counted: &'static str,
        iterations: [u32; 2],
        samples: &[i64],
    ) -> Option<Histogram> {
        let (values, counts) = Self::integers(samples)?;
        Some(Histogram {
            quantity,
            unit,
            counted,
            iterations,
            samples: samples.len() as u64,
            bin_edges: values.iter().map(|&v| v as f64 - 0.5).chain([*values.last()? as f64 + 0.5]).collect(),
            values: Some(values),
            counts,
        })
    }
}

/// T1s per block of iterations over the whole run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RateSeries {
    pub quantity: String,
    pub unit: &'static str,
    /// Block `k` holds iterations `iteration_edges[k] + 1 ..= iteration_edges[k + 1]`.
    pub iteration_edges: Vec<u32>,
    pub t1: Vec<u64>,
    /// `t1` over the block's length.
    pub rate: Vec<f64>,
    /// The transient of the report (the rate after it is the report's T1 rate).
    pub transient: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histograms {
    /// Frames counted (those of the averaging window that could be read).
    pub frames: usize,
    /// `p - <p>` of every bubble, `<p>` its frame's mean.
    pub bubble_pressure: Option<Histogram>,
    pub side_number: Option<Histogram>,
    /// From `/events`; absent if the recording has no `/events` topic.
    pub avalanche_size: Option<Histogram>,
    pub t1_rate: Option<RateSeries>,
    /// How far the frames could be read.
    #[serde(skip)]
    pub frames_status: ReadStatus,
}

/// A round block length (1, 2 or 5 times a power of ten) giving at most `MAX_RATE_BLOCKS`
/// blocks over `iterations`.
pub fn block_length(iterations: u32) -> u32 {
    let mut power = 1u32;
    loop {
        for m in [1, 2, 5] {
            let b = m * power;
            if iterations.div_ceil(b) as usize <= MAX_RATE_BLOCKS {
                return b;
            }
        }
        power *= 10;
    }
}

/// The T1 events per iteration of `/events`, by iteration (iterations without one absent).
fn t1_per_iteration(series: &Series) -> Vec<(u32, u64)> {
    series
        .events
        .iter()
        .map(|m| (m.iteration, m.events.iter().filter(|e| e.kind == EventKind::T1 as i32).count() as u64))
        .filter(|&(_, n)| n > 0)
        .collect()
}

impl Histograms {
    /// The histograms of the report's averaging window (a second pass over the frames).
    pub fn of(file: &McapFile, series: &Series, report: &Report) -> Result<Histograms> {
        let Some([first, last]) = report.averaged_iterations else {
            bail!("{}: no averaged iteration: no histogram", file.path.display());
        };
        let (mut pressures, mut sides, mut frames) = (Vec::new(), Vec::new(), 0usize);
        let frames_status = series::for_each_frame(file, |frame| {
            if frame.iteration < first || frame.iteration > last {
                return Ok(());
            }
            let it = frame.iteration;
            let b = frame.bubbles.as_ref().with_context(|| format!("frame of iteration {it}: no bubbles"))?;
            if b.sides.len() != b.pressure.len() {
                bail!("frame of iteration {it}: {} side numbers for {} pressures", b.sides.len(), b.pressure.len());
            }
            if let Some(p) = b.pressure.iter().find(|p| !p.is_finite()) {
                bail!("frame of iteration {it}: a bubble pressure is not finite ({p})");
            }
            let mean = b.pressure.iter().sum::<f64>() / b.pressure.len().max(1) as f64;
            pressures.extend(b.pressure.iter().map(|p| p - mean));
            sides.extend(b.sides.iter().map(|&n| n as i64));
            frames += 1;
            Ok(())
        })?;
        let window = [first, last];
        let bubble_pressure = Histogram::uniform(&pressures, PRESSURE_BINS).map(|(bin_edges, counts)| Histogram {
            quantity: "bubble pressure minus its frame's mean, p - <p>".into(),
            unit: "gamma/L",
            counted: "bubbles x frames",
            iterations: window,
            samples: pressures.len() as u64,
            bin_edges,
            values: None,
            counts,
        });
        let side_number = Histogram::of_integers(
            "side number (films per bubble)".into(),
            "sides",
            "bubbles x frames",
            window,
            &sides,
        );
        let run = series.run();
        let has_events = run.recording.as_ref().is_none_or(|r| r.topics.iter().any(|t| t == foamproto::topics::EVENTS))
            || !series.events.is_empty();
        let (avalanche_size, t1_rate) = if has_events {
            let per_iteration = t1_per_iteration(series);
            let sizes: Vec<i64> =
                per_iteration.iter().filter(|&&(it, _)| (first..=last).contains(&it)).map(|&(_, n)| n as i64).collect();
            let avalanche = Histogram::of_integers(
                "avalanche size (T1s in one iteration, from /events)".into(),
                "T1s",
                "iterations with T1s",
                window,
                &sizes,
            );
            let end = series.solver.last().map(|s| s.iteration).unwrap_or(last).max(last);
            let block = block_length(end);
            let blocks = end.div_ceil(block) as usize;
            let iteration_edges: Vec<u32> = (0..=blocks as u32).map(|k| (k * block).min(end)).collect();
            let mut t1 = vec![0u64; blocks];
            for &(it, n) in per_iteration.iter().filter(|&&(it, _)| it >= 1 && it <= end) {
                t1[((it - 1) / block) as usize] += n;
            }
            let rate =
                t1.iter().zip(iteration_edges.windows(2)).map(|(&n, w)| n as f64 / (w[1] - w[0]) as f64).collect();
            let series = RateSeries {
                quantity: format!("T1 rate: T1s per iteration in blocks of {block} iterations (from /events)"),
                unit: "T1 per iteration",
                iteration_edges,
                t1,
                rate,
                transient: report.transient,
            };
            (avalanche, (blocks > 0).then_some(series))
        } else {
            (None, None)
        };
        Ok(Histograms { frames, bubble_pressure, side_number, avalanche_size, t1_rate, frames_status })
    }
}

/// The file names `stats --plots DIR` writes, in the order of [`Histograms::charts`].
pub const PLOT_FILES: [&str; 4] = ["bubble-pressure.png", "side-number.png", "avalanche-size.png", "t1-rate.png"];

fn bars(h: &Histogram) -> Vec<Bar> {
    h.counts.iter().enumerate().map(|(k, &n)| Bar { x0: h.bin_edges[k], x1: h.bin_edges[k + 1], h: n as f64 }).collect()
}

impl Histograms {
    /// The charts of the histograms there are, with their file names (of [`PLOT_FILES`]);
    /// `recording` names the file in the titles.
    pub fn charts(&self, recording: &str, report: &Report) -> Vec<(&'static str, Chart)> {
        let mut out = Vec::new();
        let window = |h: &Histogram, what: String| {
            format!(
                "{recording} ({}), iterations {}-{} ({what}, transient {})",
                report.scene, h.iterations[0], h.iterations[1], report.transient
            )
        };
        let frames = format!("{} frames", self.frames);
        let histogram = |h: &Histogram, x_label: String, what: String| Chart {
            title: [format!("{} [{}]", h.quantity, h.unit), window(h, what)],
            x_label,
            y_label: format!("count ({}, {} in all)", h.counted, h.samples),
            bars: bars(h),
            integer_x: h.values.is_some(),
            vertical: None,
            horizontal: None,
        };
        if let Some(h) = &self.bubble_pressure {
            out.push((PLOT_FILES[0], histogram(h, format!("p - <p> ({})", h.unit), frames.clone())));
        }
        if let Some(h) = &self.side_number {
            out.push((PLOT_FILES[1], histogram(h, "side number (films per bubble)".into(), frames.clone())));
        }
        if let Some(h) = &self.avalanche_size {
            let n = h.iterations[1] - h.iterations[0] + 1;
            out.push((PLOT_FILES[2], histogram(h, "T1s in one iteration".into(), format!("{n} iterations"))));
        }
        if let Some(r) = &self.t1_rate {
            let end = r.iteration_edges.last().copied().unwrap_or(0);
            let mean = report.topology.t1_per_iteration.mean;
            out.push((
                PLOT_FILES[3],
                Chart {
                    title: [
                        r.quantity.clone(),
                        format!("{recording} ({}), iterations 1-{end} (transient {})", report.scene, r.transient),
                    ],
                    x_label: "iteration".into(),
                    y_label: "T1s per iteration".into(),
                    bars: r
                        .rate
                        .iter()
                        .zip(r.iteration_edges.windows(2))
                        .map(|(&h, w)| Bar { x0: w[0] as f64, x1: w[1] as f64, h })
                        .collect(),
                    integer_x: false,
                    vertical: Some((r.transient as f64, "end of transient".into())),
                    horizontal: Some(Mean {
                        y: mean,
                        from: r.transient as f64,
                        text: format!("mean after the transient: {}", crate::field::short(mean)),
                    }),
                },
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_bins_hold_every_sample_the_largest_in_the_last() {
        let (edges, counts) = Histogram::uniform(&[0.0, 0.1, 0.25, 0.99, 1.0], 4).unwrap();
        assert_eq!(edges, [0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(counts, [2, 1, 0, 2]);
        let (edges, counts) = Histogram::uniform(&[3.0, 3.0], 10).unwrap();
        assert_eq!((edges, counts), (vec![2.5, 3.5], vec![2]));
        assert_eq!(Histogram::uniform(&[], 4), None);
    }

    #[test]
    fn integer_bins_run_from_the_smallest_to_the_largest() {
        assert_eq!(Histogram::integers(&[6, 5, 7, 6, 9]), Some((vec![5, 6, 7, 8, 9], vec![1, 2, 1, 0, 1])));
        assert_eq!(Histogram::integers(&[]), None);
    }

    #[test]
    fn rate_blocks_are_round_and_at_most_sixty() {
        assert_eq!(block_length(1500), 50);
        assert_eq!(block_length(60), 1);
        assert_eq!(block_length(61), 2);
        assert_eq!(block_length(300), 5);
    }
}
