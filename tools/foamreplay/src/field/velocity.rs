//! The velocity field: each bubble's centroid displacement between consecutive frames (the same
//! `bubble_id` in both; x unwrapped to the nearest image, y too in a periodic channel), divided
//! by the area pushed between them (`area_step` per iteration), binned at the displacement's
//! midpoint and averaged per box over the bubbles and frame pairs after the transient. Its unit
//! is length per pushed area; the mean flow of the channel is V = 1 / width (the pushed area
//! dA moves the foam by dA / width on average), and the picture shows the speed in units of V.

use std::collections::HashMap;

use anyhow::{Context, Result, bail};

use super::boxes::Boxes;
use super::{FieldMap, Overlay, Quantity, Scale, Setup, outline_of, short};
use crate::geometry::P;
use crate::series::{self, McapFile};
use foamproto::v1::Frame;

/// The bubbles of a frame by id: their centroids, checked.
pub fn centroids(frame: &Frame) -> Result<HashMap<u64, P>> {
    let network = frame.network.as_ref().context("a frame without network")?;
    let b = frame.bubbles.as_ref().context("a frame without bubbles")?;
    let n = network.bubble_id.len();
    if b.centroid_x.len() != n || b.centroid_y.len() != n {
        bail!("{} centroids (x) and {} (y) for {n} bubble ids", b.centroid_x.len(), b.centroid_y.len());
    }
    let mut out = HashMap::with_capacity(n);
    for k in 0..n {
        let p = [b.centroid_x[k], b.centroid_y[k]];
        if !(p[0].is_finite() && p[1].is_finite()) {
            bail!("bubble {} has a centroid that is not finite ({}, {})", network.bubble_id[k], p[0], p[1]);
        }
        if out.insert(network.bubble_id[k], p).is_some() {
            bail!("bubble id {} appears twice", network.bubble_id[k]);
        }
    }
    Ok(out)
}

pub fn map(file: &McapFile, s: Setup) -> Result<FieldMap> {
    let run = s.series.run().clone();
    if !(run.area_step.is_finite() && run.area_step > 0.0) {
        bail!(
            "{}: the run's area_step is {}: no push, so no velocity (a `{}` recording)",
            file.path.display(),
            run.area_step,
            run.command
        );
    }
    let boxes = Boxes::new(&s.cell, s.periodic_y, s.nx, s.ny);
    let mut sums = vec![[0.0f64; 2]; s.nx * s.ny];
    let mut counts = vec![0usize; s.nx * s.ny];
    let mut previous: Option<(u32, HashMap<u64, P>)> = None;
    let (mut first, mut last, mut pairs) = (u32::MAX, 0, 0usize);
    let status = series::for_each_frame(file, |frame| {
        if frame.iteration < s.transient {
            return Ok(());
        }
        let now = centroids(&frame).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        if let Some((it, before)) = &previous {
            let pushed = run.area_step * (frame.iteration - it) as f64;
            for (id, &b) in &now {
                let Some(&a) = before.get(id) else { continue };
                let d = boxes.nearest(a, b);
                let Some(k) = boxes.index([a[0] + 0.5 * d[0], a[1] + 0.5 * d[1]]) else { continue };
                sums[k][0] += d[0] / pushed;
                sums[k][1] += d[1] / pushed;
                counts[k] += 1;
            }
            pairs += 1;
            first = first.min(*it);
            last = frame.iteration;
        }
        previous = Some((frame.iteration, now));
        Ok(())
    })?;
    if pairs == 0 {
        bail!(
            "{}: fewer than two frames from the transient (iteration {}) on could be read ({}): a velocity needs two",
            file.path.display(),
            s.transient,
            series::describe(&status, "frames")
        );
    }
    let mean_flow = 1.0 / s.cell.period_y;
    let v: Vec<Option<[f64; 2]>> =
        sums.iter().zip(&counts).map(|(s, &n)| (n > 0).then(|| [s[0] / n as f64, s[1] / n as f64])).collect();
    let rows: Vec<Vec<Option<f64>>> = v
        .iter()
        .zip(&counts)
        .map(|(v, &n)| {
            let speed = v.map(|v| v[0].hypot(v[1]) / mean_flow);
            vec![v.map(|v| v[0]), v.map(|v| v[1]), speed, Some(n as f64)]
        })
        .collect();
    let mut map = FieldMap {
        quantity: Quantity::Velocity,
        nx: s.nx,
        ny: s.ny,
        region: s.region(),
        pixels: s.pixels,
        columns: vec!["vx", "vy", "speed_over_mean_flow", "samples"],
        rows,
        shown: 2,
        scale: Scale::Sequential { max: 1.0 },
        what: format!("bubble speed |v| / V, V = 1/width = {} the mean flow per pushed area", short(mean_flow)),
        unit: "V",
        min_count: Some((3, 0.5 * pairs as f64)),
        overlay: Overlay::Arrows(v),
        transient: s.transient,
        first,
        last,
        samples: pairs,
        sample_kind: "frame pairs",
        scene: run.scene_name.clone(),
        outline: outline_of(&s.cell),
        length: s.cell.length,
        status,
    };
    // The scale of what the picture shows (sparse boxes left out).
    map.scale = Scale::Sequential { max: map.largest_shown() };
    Ok(map)
}
