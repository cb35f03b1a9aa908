//! The texture and the elastic strain (Aubouy, Jiang, Glazier & Graner 2003; Graner, Dollet,
//! Raufaste & Marmottant 2008). A link joins the centroids of two bubbles that share a film (the
//! nearest image across a periodic boundary; two bubbles sharing several films are one link).
//! The texture of a box is M = <l (x) l> over the links whose midpoint lies in it, over the
//! frames after the transient. The statistical elastic strain is U = (log M - log M0) / 2 with
//! the matrix logarithm, M0 the texture of the foam at rest: the first frame's foam (iteration 0:
//! relaxed, before any push), either taken isotropic, M0 = m0 I with m0 = tr <l (x) l> / 2 over
//! all its links, or (`--rest rows`) that frame's <l (x) l> over each row of boxes, which takes
//! out the walls' layering (links along a wall, none to it) at the noise of a row's links. The
//! picture colours the shear part of U, sqrt(((Uxx - Uyy) / 2)^2 + Uxy^2), and draws
//! M as an ellipse per box (semi-axes along the eigenvectors, proportional to the square roots of
//! the eigenvalues; M0 would be a circle).

use std::collections::HashSet;

use anyhow::{Context, Result, bail};

use super::boxes::Boxes;
use super::pairs::{Content, Window};
use super::{FieldMap, Overlay, Quantity, RestTexture, Setup, short};
use crate::series::{self, McapFile};
use crate::tensor::Sym2;
use foamproto::v1::Frame;

/// One link of a frame.
#[derive(Clone, Copy, Debug)]
pub struct Link {
    /// Midpoint (not wrapped) and vector from the lower-index bubble's centroid.
    pub mid: [f64; 2],
    pub l: [f64; 2],
    /// The two bubbles' ids, smaller first.
    pub ids: (u64, u64),
}

/// Every link of a frame.
pub fn links(frame: &Frame, boxes: &Boxes, out: &mut Vec<Link>) -> Result<()> {
    out.clear();
    let network = frame.network.as_ref().context("a frame without network")?;
    let b = frame.bubbles.as_ref().context("a frame without bubbles")?;
    let n = b.centroid_x.len();
    if b.centroid_y.len() != n || network.bubble_id.len() != n {
        bail!("{n} centroids (x), {} (y) and {} bubble ids", b.centroid_y.len(), network.bubble_id.len());
    }
    if network.film_left.len() != network.film_right.len() {
        bail!("{} films with a left bubble and {} with a right one", network.film_left.len(), network.film_right.len());
    }
    let mut seen = HashSet::with_capacity(network.film_left.len());
    for (&l, &r) in network.film_left.iter().zip(&network.film_right) {
        if l as usize >= n || r as usize >= n {
            bail!("a film between bubbles {l} and {r}, of {n} bubbles");
        }
        let (lo, hi) = (l.min(r), l.max(r));
        if l == r || !seen.insert((lo, hi)) {
            continue;
        }
        let a = [b.centroid_x[lo as usize], b.centroid_y[lo as usize]];
        let c = [b.centroid_x[hi as usize], b.centroid_y[hi as usize]];
        let d = boxes.nearest(a, c);
        if !(d[0].is_finite() && d[1].is_finite()) {
            bail!("a bubble centroid is not finite");
        }
        let (ia, ib) = (network.bubble_id[lo as usize], network.bubble_id[hi as usize]);
        out.push(Link { mid: [a[0] + 0.5 * d[0], a[1] + 0.5 * d[1]], l: d, ids: (ia.min(ib), ia.max(ib)) });
    }
    Ok(())
}

/// The isotropic rest texture m0 of a frame's links, m0 = tr <l (x) l> / 2 (`None` without
/// links).
pub fn rest_texture(links: &[Link]) -> Option<f64> {
    let mut all = Sym2::default();
    for link in links {
        all.add(Sym2::outer(link.l));
    }
    (!links.is_empty()).then(|| all.trace() / (2.0 * links.len() as f64))
}

/// The first frame's texture: isotropic over the foam, and per row of boxes.
struct Rest {
    iteration: u32,
    m0: f64,
    rows: Vec<Sym2>,
    row_links: Vec<usize>,
}

pub fn map(file: &McapFile, s: Setup, rest_kind: RestTexture) -> Result<FieldMap> {
    let run = s.series.run().clone();
    let boxes = Boxes::new(&s.cell, s.periodic_y, s.nx, s.ny);
    let mut sums = vec![Sym2::default(); s.nx * s.ny];
    let mut counts = vec![0usize; s.nx * s.ny];
    let mut rest: Option<Rest> = None;
    let (mut first, mut last, mut frames) = (u32::MAX, 0, 0usize);
    let mut scratch = Vec::new();
    let status = series::for_each_frame(file, |frame| {
        let averaged = frame.iteration > s.transient || run.command == "relax";
        if rest.is_some() && !averaged {
            return Ok(());
        }
        links(&frame, &boxes, &mut scratch).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        if rest.is_none() {
            let Some(m0) = rest_texture(&scratch) else {
                bail!("frame of iteration {}: no links (no film between two bubbles)", frame.iteration);
            };
            let (mut rows, mut row_links) = (vec![Sym2::default(); s.ny], vec![0usize; s.ny]);
            for link in &scratch {
                if let Some(k) = boxes.index(link.mid) {
                    rows[k / s.nx].add(Sym2::outer(link.l));
                    row_links[k / s.nx] += 1;
                }
            }
            rest = Some(Rest { iteration: frame.iteration, m0, rows, row_links });
        }
        if !averaged {
            return Ok(());
        }
        for link in &scratch {
            if let Some(k) = boxes.index(link.mid) {
                sums[k].add(Sym2::outer(link.l));
                counts[k] += 1;
            }
        }
        frames += 1;
        first = first.min(frame.iteration);
        last = last.max(frame.iteration);
        Ok(())
    })?;
    let Some(rest) = rest else {
        bail!("{}: no frame could be read ({})", file.path.display(), series::describe(&status, "frames"));
    };
    if frames == 0 {
        bail!(
            "{}: no frame after the transient (iteration {}) could be read ({})",
            file.path.display(),
            s.transient,
            series::describe(&status, "frames")
        );
    }
    // log M0 of each row (the same for every row when isotropic); `None` for a row whose rest
    // links do not span both directions.
    let log_m0 = Sym2 { xx: rest.m0.ln(), xy: 0.0, yy: rest.m0.ln() };
    let row_log_m0: Vec<Option<Sym2>> = match rest_kind {
        RestTexture::Isotropic => vec![Some(log_m0); s.ny],
        RestTexture::Rows => (rest.rows.iter().zip(&rest.row_links))
            .map(|(m, &n)| if n > 0 { m.scaled(1.0 / n as f64).log() } else { None })
            .collect(),
    };
    let mut textures = Vec::with_capacity(sums.len());
    let rows: Vec<Vec<Option<f64>>> = sums
        .iter()
        .zip(&counts)
        .enumerate()
        .map(|(k, (sum, &n))| {
            let row = k / s.nx;
            let m = (n > 0).then(|| sum.scaled(1.0 / n as f64));
            textures.push(m);
            let u = m.and_then(|m| m.log()).zip(row_log_m0[row]).map(|(l, l0)| Sym2 {
                xx: 0.5 * (l.xx - l0.xx),
                xy: 0.5 * (l.xy - l0.xy),
                yy: 0.5 * (l.yy - l0.yy),
            });
            let rest_links = match rest_kind {
                RestTexture::Isotropic => rest.row_links.iter().sum(),
                RestTexture::Rows => rest.row_links[row],
            };
            vec![
                Some(n as f64),
                m.map(|m| m.xx),
                m.map(|m| m.xy),
                m.map(|m| m.yy),
                u.map(|u| u.xx),
                u.map(|u| u.xy),
                u.map(|u| u.yy),
                u.map(|u| u.deviator_norm()),
                Some(rest_links as f64),
            ]
        })
        .collect();
    let rest_what = match rest_kind {
        RestTexture::Isotropic => format!("isotropic, m0 = {}", short(rest.m0)),
        RestTexture::Rows => "per row of boxes".to_string(),
    };
    let m0 = rest.m0;
    let content = Content {
        quantity: Quantity::Texture,
        columns: vec!["links", "m_xx", "m_xy", "m_yy", "u_xx", "u_xy", "u_yy", "u_shear", "rest_links"],
        rows,
        shown: 7,
        what: format!(
            "elastic shear strain |U dev| (colour), texture M (ellipses); rest: iteration {}, {rest_what}",
            rest.iteration
        ),
        unit: "strain 1",
        min_count: Some((0, 0.5 * frames as f64)),
        overlay: Overlay::Ellipses(textures, m0),
    };
    Ok(s.sequential_map(content, Window { first, last, samples: frames, sample_kind: "frames", status }))
}
