//! The T1 density: the T1 events of `/events` (each at the midpoint of the film that vanished,
//! wrapped into the cell) after the transient, counted per box and divided by the box's foam
//! area and by the area pushed over the window (`area_step` times the push iterations after the
//! transient): T1s per unit foam area per unit pushed area (length^-4). The CSV also gives the
//! raw count and the count per unit pushed area of each box. A box cut by the obstacle is
//! divided by its area outside the obstacle (its foam area, `foam_fraction` of the box, from the
//! outline sampled every [`OBSTACLE_TURN`] radians and clipped to the box exactly); one less than
//! [`MIN_FOAM_FRACTION`] foam is left blank, since its few T1s over a sliver of foam would be
//! noise (they stay in its counts).

use anyhow::{Result, bail};

use super::area::Grid;
use super::boxes::Boxes;
use super::{FieldMap, Overlay, Quantity, Scale, Setup, outline_of};
use foamproto::v1::EventKind;

/// The turning between the outline's samples for its area in each box: a polygon of such
/// samples misses `OBSTACLE_TURN^2 / 6` of a circle's area (4e-6), far below the counts' noise.
pub const OBSTACLE_TURN: f64 = 0.005;

/// The least foam fraction of a box whose T1 density is shown.
pub const MIN_FOAM_FRACTION: f64 = 0.25;

/// The area outside the obstacle of each box of `s`'s grid (row-major from the bottom-left):
/// the box's area minus that of the outline's polygon clipped to it, with its images one period
/// along x either way (an outline across the cell's ends, as the Python scripts' periodic boxes
/// see it).
pub fn foam_areas(s: &Setup) -> Vec<f64> {
    let whole = s.box_area();
    let Some(outline) = &s.cell.outline else { return vec![whole; s.nx * s.ny] };
    let polygon = outline.closed_points_every(OBSTACLE_TURN);
    let mut grid = Grid::new(s.nx, s.ny, s.region());
    for shift in [-s.cell.length, 0.0, s.cell.length] {
        let image: Vec<[f64; 2]> = polygon.iter().map(|p| [p[0] + shift, p[1]]).collect();
        grid.add(&image, 1.0);
    }
    grid.covered.iter().map(|&inside| (whole - inside).max(0.0)).collect()
}

pub fn map(s: Setup) -> Result<FieldMap> {
    let run = s.series.run().clone();
    if !(run.area_step.is_finite() && run.area_step > 0.0) {
        bail!("the run's area_step is {}: no push, so no T1 rate (a `{}` recording)", run.area_step, run.command);
    }
    let last = s.series.solver.last().map(|m| m.iteration).unwrap_or(0);
    if last <= s.transient {
        bail!(
            "the recording's last iteration ({last}, from /solver) is not after the transient ({}): no T1 window",
            s.transient
        );
    }
    let pushed = run.area_step * (last - s.transient) as f64;
    let boxes = Boxes::new(&s.cell, s.periodic_y, s.nx, s.ny);
    let mut counts = vec![0usize; s.nx * s.ny];
    let mut outside = 0usize;
    for m in &s.series.events {
        if m.iteration <= s.transient || m.iteration > last {
            continue;
        }
        for e in &m.events {
            if e.kind != EventKind::T1 as i32 {
                continue;
            }
            match e.position.and_then(|p| boxes.index([p.x, p.y])) {
                Some(k) => counts[k] += 1,
                None => outside += 1,
            }
        }
    }
    if outside > 0 {
        eprintln!("note: {outside} T1 events without a position in the channel were not counted");
    }
    let whole = s.box_area();
    let foam = foam_areas(&s);
    let rows: Vec<Vec<Option<f64>>> = counts
        .iter()
        .zip(&foam)
        .map(|(&n, &area)| {
            let fraction = area / whole;
            let density = (fraction >= MIN_FOAM_FRACTION).then_some(n as f64 / (area * pushed));
            vec![Some(n as f64), Some(n as f64 / pushed), Some(fraction), density]
        })
        .collect();
    let max = rows.iter().filter_map(|r| r[3]).fold(0.0, f64::max);
    let total: usize = counts.iter().sum();
    Ok(FieldMap {
        quantity: Quantity::T1,
        nx: s.nx,
        ny: s.ny,
        region: s.region(),
        pixels: s.pixels,
        columns: vec!["t1", "t1_per_pushed_area", "foam_fraction", "t1_density"],
        rows,
        shown: 3,
        scale: Scale::Sequential { max: if max > 0.0 { max } else { 1.0 } },
        what: format!("T1 density: T1s per unit foam area per unit pushed area ({total} T1s)"),
        unit: "L^-4",
        min_count: None,
        overlay: Overlay::None,
        transient: s.transient,
        first: s.transient + 1,
        last,
        samples: last as usize - s.transient as usize,
        sample_kind: "iterations",
        scene: run.scene_name.clone(),
        outline: outline_of(&s.cell),
        length: s.cell.length,
        status: s.series.status.clone(),
    })
}
