//! What the maps averaged over frames share: the loop over consecutive frames from the transient
//! on (velocity, plastic rate), and the set-up of a map on a sequential colour scale (velocity,
//! texture, plastic rate).

use anyhow::{Context, Result, bail};

use super::{FieldMap, Overlay, Quantity, Scale, Setup, outline_of};
use crate::series::{self, McapFile, ReadStatus};
use foamproto::v1::Frame;

/// The averaging window of a map: first and last iteration, what and how many samples went in,
/// and how far the frames could be read.
pub struct Window {
    pub first: u32,
    pub last: u32,
    pub samples: usize,
    pub sample_kind: &'static str,
    pub status: ReadStatus,
}

/// What a map shows, besides its grid and window (the fields of [`FieldMap`] of the same names).
pub struct Content {
    pub quantity: Quantity,
    pub columns: Vec<&'static str>,
    pub rows: Vec<Vec<Option<f64>>>,
    pub shown: usize,
    pub what: String,
    pub unit: &'static str,
    pub min_count: Option<(usize, f64)>,
    pub overlay: Overlay,
}

/// The run's area pushed per iteration, checked positive: `what` (a velocity, a plastic rate)
/// is per unit pushed area.
pub fn area_step(file: &McapFile, s: &Setup, what: &str) -> Result<f64> {
    let run = s.series.run();
    if !(run.area_step.is_finite() && run.area_step > 0.0) {
        bail!(
            "{}: the run's area_step is {}: no push, so no {what} (a `{}` recording)",
            file.path.display(),
            run.area_step,
            run.command
        );
    }
    Ok(run.area_step)
}

/// Reads the frames from the transient on, each once with `read` (its error names the frame's
/// iteration), and calls `pair(before, now, pushed)` for each two consecutive ones, `pushed` the
/// area pushed between them. An error if fewer than two frames could be read: `what` (a
/// velocity, a plastic rate) needs two.
pub fn frame_pairs<T>(
    file: &McapFile,
    s: &Setup,
    what: &str,
    mut read: impl FnMut(&Frame) -> Result<T>,
    mut pair: impl FnMut(&T, &T, f64) -> Result<()>,
) -> Result<Window> {
    let step = area_step(file, s, what)?;
    let mut previous: Option<(u32, T)> = None;
    let (mut first, mut last, mut pairs) = (u32::MAX, 0, 0usize);
    let status = series::for_each_frame(file, |frame| {
        if frame.iteration < s.transient {
            return Ok(());
        }
        let now = read(&frame).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        if let Some((it, before)) = &previous {
            pair(before, &now, step * (frame.iteration - it) as f64)?;
            pairs += 1;
            first = first.min(*it);
            last = frame.iteration;
        }
        previous = Some((frame.iteration, now));
        Ok(())
    })?;
    if pairs == 0 {
        bail!(
            "{}: fewer than two frames from the transient (iteration {}) on could be read ({}): {what} needs two",
            file.path.display(),
            s.transient,
            series::describe(&status, "frames")
        );
    }
    Ok(Window { first, last, samples: pairs, sample_kind: "frame pairs", status })
}

impl Setup {
    /// The map of `content` over this set-up's grid and `window`, coloured from 0 to its largest
    /// shown value (sparse boxes left out).
    pub fn sequential_map(&self, content: Content, window: Window) -> FieldMap {
        let mut map = FieldMap {
            quantity: content.quantity,
            nx: self.nx,
            ny: self.ny,
            region: self.region(),
            pixels: self.pixels,
            columns: content.columns,
            rows: content.rows,
            shown: content.shown,
            scale: Scale::Sequential { max: 1.0 },
            what: content.what,
            unit: content.unit,
            min_count: content.min_count,
            overlay: content.overlay,
            transient: self.transient,
            first: window.first,
            last: window.last,
            samples: window.samples,
            sample_kind: window.sample_kind,
            scene: self.series.run().scene_name.clone(),
            outline: outline_of(&self.cell),
            length: self.cell.length,
            status: window.status,
        };
        map.scale = Scale::Sequential { max: map.largest_shown() };
        map
    }
}
