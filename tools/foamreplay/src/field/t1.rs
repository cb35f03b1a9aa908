//! The T1 density: the T1 events of `/events` (each at the midpoint of the film that vanished,
//! wrapped into the cell) after the transient, counted per box and divided by the box's area and
//! by the area pushed over the window (`area_step` times the push iterations after the
//! transient): T1s per unit foam area per unit pushed area (length^-4). The CSV also gives the
//! raw count and the count per unit pushed area of each box. Boxes cut by the obstacle are
//! divided by their whole area.

use anyhow::{Result, bail};

use super::boxes::Boxes;
use super::{FieldMap, Overlay, Quantity, Scale, Setup, outline_of};
use foamproto::v1::EventKind;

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
    let area = s.box_area();
    let rows: Vec<Vec<Option<f64>>> = counts
        .iter()
        .map(|&n| vec![Some(n as f64), Some(n as f64 / pushed), Some(n as f64 / (area * pushed))])
        .collect();
    let max = rows.iter().filter_map(|r| r[2]).fold(0.0, f64::max);
    let total: usize = counts.iter().sum();
    Ok(FieldMap {
        quantity: Quantity::T1,
        nx: s.nx,
        ny: s.ny,
        region: s.region(),
        pixels: s.pixels,
        columns: vec!["t1", "t1_per_pushed_area", "t1_density"],
        rows,
        shown: 2,
        scale: Scale::Sequential { max: if max > 0.0 { max } else { 1.0 } },
        what: format!("T1 density: T1s per unit area per unit pushed area ({total} T1s)"),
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
