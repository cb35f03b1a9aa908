//! The plastic (T1) strain rate of Marmottant, Raufaste & Graner (Eur. Phys. J. E 25, 371,
//! 2008) as defined by Graner et al. (2008): between consecutive frames, the links that
//! appeared and those that disappeared (pairs of bubble ids present in one frame only; a T1
//! removes one link and creates another) give the topological rate
//!   T = (sum of l (x) l over appeared links - sum over disappeared links) / (N dA),
//! per box (by the link's midpoint, in the frame where it exists), N the box's mean number of
//! links and dA the area pushed; the rearrangement rate is P = -(M^-1 T + T M^-1) / 4 with M the
//! box's texture. Summed over the frame pairs after the transient and divided by the area pushed
//! over them, P is a strain per unit pushed area (length^-2). A T1 between two recorded frames is
//! caught only if the frames are consecutive enough that its links do not come and go in
//! between: the default recording has a frame every iteration.

use std::collections::HashMap;

use anyhow::Result;

use super::boxes::Boxes;
use super::pairs::{Content, frame_pairs};
use super::texture::{Link, links};
use super::{FieldMap, Overlay, Quantity, Setup};
use crate::series::McapFile;
use crate::tensor::Sym2;
use foamproto::v1::Frame;

/// A frame's links by their bubbles' ids.
type Links = HashMap<(u64, u64), Link>;

pub fn map(file: &McapFile, s: Setup) -> Result<FieldMap> {
    let boxes = Boxes::new(&s.cell, s.periodic_y, s.nx, s.ny);
    let cells = s.nx * s.ny;
    let (mut texture, mut counts, mut topological) =
        (vec![Sym2::default(); cells], vec![0usize; cells], vec![Sym2::default(); cells]);
    let (mut pushed, mut changes) = (0.0, 0usize);
    let mut scratch = Vec::new();
    let read = |frame: &Frame| -> Result<Links> {
        links(frame, &boxes, &mut scratch)?;
        Ok(scratch.iter().map(|l| (l.ids, *l)).collect())
    };
    let window = frame_pairs(file, &s, "a plastic rate", read, |before, now, step| {
        for link in now.values() {
            if let Some(k) = boxes.index(link.mid) {
                texture[k].add(Sym2::outer(link.l));
                counts[k] += 1;
                if !before.contains_key(&link.ids) {
                    topological[k].add(Sym2::outer(link.l));
                    changes += 1;
                }
            }
        }
        for link in before.values() {
            if !now.contains_key(&link.ids)
                && let Some(k) = boxes.index(link.mid)
            {
                topological[k].add(Sym2::outer(link.l).scaled(-1.0));
                changes += 1;
            }
        }
        pushed += step;
        Ok(())
    })?;
    let pairs = window.samples;
    let rows: Vec<Vec<Option<f64>>> = (0..cells)
        .map(|k| {
            let n = counts[k];
            if n == 0 {
                return vec![Some(0.0), None, None, None, None, None, None, None];
            }
            let m = texture[k].scaled(1.0 / n as f64);
            // N: the mean number of links of the box per frame.
            let t = topological[k].scaled(pairs as f64 / (n as f64 * pushed));
            let p = m.inverse().map(|mi| Sym2::anticommutator(mi, t).scaled(-0.25));
            vec![
                Some(n as f64),
                Some(t.xx),
                Some(t.xy),
                Some(t.yy),
                p.map(|p| p.xx),
                p.map(|p| p.xy),
                p.map(|p| p.yy),
                p.map(|p| p.deviator_norm()),
            ]
        })
        .collect();
    let content = Content {
        quantity: Quantity::Plastic,
        columns: vec!["links", "t_xx", "t_xy", "t_yy", "p_xx", "p_xy", "p_yy", "p_shear"],
        rows,
        shown: 7,
        what: format!("plastic shear rate |P dev| per unit pushed area ({changes} link changes)"),
        unit: "L^-2",
        min_count: Some((0, 0.5 * pairs as f64)),
        overlay: Overlay::None,
    };
    Ok(s.sequential_map(content, window))
}
