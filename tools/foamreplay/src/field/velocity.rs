//! The velocity field: each bubble's centroid displacement between consecutive frames (the same
//! `bubble_id` in both; x unwrapped to the nearest image, y too in a periodic channel), divided
//! by the area pushed between them (`area_step` per iteration), binned at the displacement's
//! midpoint and averaged per box over the bubbles and frame pairs after the transient. Its unit
//! is length per pushed area; the mean flow of the channel is V = 1 / width (the pushed area
//! dA moves the foam by dA / width on average), and the picture shows the speed in units of V.

use std::collections::HashMap;

use anyhow::{Context, Result, bail};

use super::boxes::Boxes;
use super::pairs::{Content, frame_pairs};
use super::{FieldMap, Overlay, Quantity, Setup, short};
use crate::geometry::P;
use crate::series::McapFile;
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

/// The displacement of every bubble present in both frames per unit pushed area, by id, with
/// the midpoint of the displacement (x unwrapped to the nearest image, y too if periodic).
pub fn displacements<'a>(
    boxes: &'a Boxes,
    before: &'a HashMap<u64, P>,
    now: &'a HashMap<u64, P>,
    pushed: f64,
) -> impl Iterator<Item = (u64, P, [f64; 2])> + 'a {
    now.iter().filter_map(move |(&id, &b)| {
        let a = *before.get(&id)?;
        let d = boxes.nearest(a, b);
        Some((id, [a[0] + 0.5 * d[0], a[1] + 0.5 * d[1]], [d[0] / pushed, d[1] / pushed]))
    })
}

pub fn map(file: &McapFile, s: Setup) -> Result<FieldMap> {
    let boxes = Boxes::new(&s.cell, s.periodic_y, s.nx, s.ny);
    let mut sums = vec![[0.0f64; 2]; s.nx * s.ny];
    let mut counts = vec![0usize; s.nx * s.ny];
    let window = frame_pairs(file, &s, "a velocity", centroids, |before, now, pushed| {
        for (_, mid, v) in displacements(&boxes, before, now, pushed) {
            let Some(k) = boxes.index(mid) else { continue };
            sums[k][0] += v[0];
            sums[k][1] += v[1];
            counts[k] += 1;
        }
        Ok(())
    })?;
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
    let pairs = window.samples;
    let content = Content {
        quantity: Quantity::Velocity,
        columns: vec!["vx", "vy", "speed_over_mean_flow", "samples"],
        rows,
        shown: 2,
        what: format!("bubble speed |v| / V, V = 1/width = {} the mean flow per pushed area", short(mean_flow)),
        unit: "V",
        min_count: Some((3, 0.5 * pairs as f64)),
        overlay: Overlay::Arrows(v),
    };
    Ok(s.sequential_map(content, window))
}
