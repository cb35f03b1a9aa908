//! The viewer's optional field layers (`view --layers velocity,strain,t1`), on the same
//! iteration timeline as the foam, computed with the field module's own pieces:
//! - `foam/layers/velocity`: an arrow per bubble, its centroid's displacement between
//!   consecutive sent frames per unit pushed area ([`crate::field::velocity`]); the mean flow
//!   V = 1 / width is drawn 0.6 bubble diameter long.
//! - `foam/layers/strain`: the texture of each bubble's links, M = <l (x) l> over the links to its
//!   neighbours ([`crate::field::texture`]), as an ellipse (semi-axes along M's eigenvectors, as
//!   the square roots of its eigenvalues); the rest texture m0 I of the first frame is a circle
//!   of 0.3 bubble diameter, so that the ellipse's stretch is the bubble's elastic strain.
//! - `foam/layers/t1`: the T1 events of the last [`T1_FADE`] iterations at their positions, each
//!   fading as it ages, so that where T1s cluster stays visible.

use std::collections::HashMap;

use anyhow::{Context, Result, bail};
use rerun::{RecordingStream, TimeColumn};

use crate::field::boxes::Boxes;
use crate::field::texture::{Link, links, rest_texture};
use crate::field::velocity::{centroids, displacements};
use crate::geometry::{Cell, P};
use crate::series::Series;
use crate::tensor::Sym2;
use foamproto::v1::{EventKind, Frame, RunInfo};

pub const VELOCITY: &str = "foam/layers/velocity";
pub const STRAIN: &str = "foam/layers/strain";
pub const T1: &str = "foam/layers/t1";
const ELLIPSE_SEGMENTS: usize = 16;
/// Iterations over which a T1 event fades out.
pub const T1_FADE: u32 = 100;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Layer {
    /// Bubble velocity arrows between consecutive sent frames.
    Velocity,
    /// Texture (elastic strain) ellipses per bubble.
    Strain,
    /// T1 events at their positions, fading over 100 iterations.
    T1,
}

/// The sizes the layers draw at, from the first frame: its rest texture and mean bubble area.
#[derive(Clone, Copy, Debug)]
pub struct Rest {
    pub m0: f64,
    pub mean_area: f64,
}

impl Rest {
    pub fn of(frame: &Frame, cell: &Cell, periodic_y: bool) -> Result<Rest> {
        let boxes = Boxes::new(cell, periodic_y, 1, 1);
        let mut scratch = Vec::new();
        links(frame, &boxes, &mut scratch).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        let m0 = rest_texture(&scratch).with_context(|| {
            format!("frame of iteration {}: no links (no film between two bubbles)", frame.iteration)
        })?;
        let area = frame.bubbles.as_ref().map(|b| b.area.as_slice()).unwrap_or(&[]);
        let mean_area = area.iter().sum::<f64>() / area.len().max(1) as f64;
        Ok(Rest { m0, mean_area })
    }

    fn diameter(&self) -> f64 {
        self.mean_area.max(0.0).sqrt()
    }
}

/// The per-frame layers (velocity, strain) and what they keep between sent frames.
pub struct FrameLayers {
    velocity: bool,
    strain: bool,
    boxes: Boxes,
    area_step: f64,
    width: f64,
    rest: Rest,
    previous: Option<(u32, HashMap<u64, P>)>,
    scratch: Vec<Link>,
}

impl FrameLayers {
    pub fn new(layers: &[Layer], cell: &Cell, periodic_y: bool, run: &RunInfo, rest: Rest) -> Result<FrameLayers> {
        let velocity = layers.contains(&Layer::Velocity);
        if velocity && !(run.area_step.is_finite() && run.area_step > 0.0) {
            bail!(
                "--layers velocity: the run's area_step is {}: no push, so no velocity (a `{}` recording)",
                run.area_step,
                run.command
            );
        }
        Ok(FrameLayers {
            velocity,
            strain: layers.contains(&Layer::Strain),
            boxes: Boxes::new(cell, periodic_y, 1, 1),
            area_step: run.area_step,
            width: cell.period_y,
            rest,
            previous: None,
            scratch: Vec::new(),
        })
    }

    /// Keeps `frame`'s centroids as the one before the next sent frame, without sending it.
    pub fn remember(&mut self, frame: &Frame) -> Result<()> {
        if self.velocity {
            self.previous = Some((frame.iteration, centroids(frame)?));
        }
        Ok(())
    }

    /// The layers of a sent frame.
    pub fn send(&mut self, rec: &RecordingStream, frame: &Frame) -> Result<()> {
        let it = frame.iteration as i64;
        if self.velocity {
            let now = centroids(frame)?;
            let (mut origins, mut vectors) = (Vec::new(), Vec::new());
            if let Some((before_it, before)) = &self.previous
                && frame.iteration > *before_it
            {
                let pushed = self.area_step * (frame.iteration - before_it) as f64;
                // The mean flow V = 1 / width drawn 0.6 bubble diameter long.
                let k = 0.6 * self.rest.diameter() * self.width;
                for (id, _, v) in displacements(&self.boxes, before, &now, pushed) {
                    let c = self.wrapped(now[&id]);
                    origins.push([c[0] as f32, c[1] as f32, 0.008]);
                    vectors.push([(k * v[0]) as f32, (k * v[1]) as f32, 0.0]);
                }
            }
            crate::view::send_row(
                rec,
                VELOCITY,
                it,
                &rerun::Arrows3D::from_vectors(vectors)
                    .with_origins(origins)
                    .with_colors([rerun::Color::from_rgb(0, 30, 120)])
                    .with_radii([rerun::Radius::new_ui_points(1.2)]),
            )?;
            self.previous = Some((frame.iteration, now));
        }
        if self.strain {
            let strips = self.ellipses(frame)?;
            crate::view::send_row(
                rec,
                STRAIN,
                it,
                &rerun::LineStrips3D::new(strips)
                    .with_colors([rerun::Color::from_rgb(0, 110, 40)])
                    .with_radii([rerun::Radius::new_ui_points(0.8)]),
            )?;
        }
        Ok(())
    }

    /// A centroid moved into the cell (a bubble across a periodic boundary has it outside).
    fn wrapped(&self, p: P) -> P {
        let y = if self.boxes.periodic_y { p[1].rem_euclid(self.boxes.width) } else { p[1] };
        [p[0].rem_euclid(self.boxes.length), y]
    }

    /// Each bubble's texture ellipse, centred on its centroid.
    fn ellipses(&mut self, frame: &Frame) -> Result<Vec<Vec<[f32; 3]>>> {
        let centres = centroids(frame)?;
        links(frame, &self.boxes, &mut self.scratch)?;
        let mut texture: HashMap<u64, (Sym2, usize)> = HashMap::with_capacity(centres.len());
        for link in &self.scratch {
            for id in [link.ids.0, link.ids.1] {
                let e = texture.entry(id).or_default();
                e.0.add(Sym2::outer(link.l));
                e.1 += 1;
            }
        }
        let r0 = 0.3 * self.rest.diameter();
        let mut strips = Vec::with_capacity(texture.len());
        for (id, (sum, n)) in &texture {
            let (Some(&c), true) = (centres.get(id), self.rest.m0 > 0.0) else { continue };
            let c = self.wrapped(c);
            let (a, b, angle) = sum.scaled(1.0 / *n as f64).eigen();
            if !(a > 0.0 && b > 0.0) {
                continue;
            }
            let (ra, rb) = (r0 * (a / self.rest.m0).sqrt(), r0 * (b / self.rest.m0).sqrt());
            let (s, co) = angle.sin_cos();
            // 16 segments: a smooth enough ellipse at a bubble's size, and half the .rrd of 32.
            strips.push(
                (0..=ELLIPSE_SEGMENTS)
                    .map(|k| {
                        let t = std::f64::consts::TAU * k as f64 / ELLIPSE_SEGMENTS as f64;
                        let (x, y) = (ra * t.cos(), rb * t.sin());
                        [(c[0] + co * x - s * y) as f32, (c[1] + s * x + co * y) as f32, 0.008]
                    })
                    .collect(),
            );
        }
        Ok(strips)
    }
}

/// The T1 layer: at every `/solver` iteration, the T1 events of the last [`T1_FADE`]
/// iterations, opaque when new and fading out with age.
pub fn send_t1(rec: &RecordingStream, series: &Series) -> Result<()> {
    let mut t1: Vec<(u32, [f32; 3])> = Vec::new();
    for m in &series.events {
        for e in m.events.iter().filter(|e| e.kind == EventKind::T1 as i32) {
            if let Some(p) = e.position.filter(|p| p.x.is_finite() && p.y.is_finite()) {
                t1.push((m.iteration, [p.x as f32, p.y as f32, 0.009]));
            }
        }
    }
    let its: Vec<i64> = series.solver.iter().map(|m| m.iteration as i64).collect();
    let (mut positions, mut colors, mut lengths) = (Vec::new(), Vec::new(), Vec::new());
    for m in &series.solver {
        let mut n = 0;
        for &(it, p) in t1.iter().filter(|(it, _)| *it <= m.iteration && m.iteration - it < T1_FADE) {
            let alpha = 255.0 * (1.0 - (m.iteration - it) as f64 / T1_FADE as f64);
            positions.push(p);
            colors.push(rerun::Color::from_unmultiplied_rgba(200, 0, 120, alpha.round() as u8));
            n += 1;
        }
        lengths.push(n);
    }
    let total = positions.len();
    rec.send_columns(
        T1,
        [TimeColumn::new_sequence(crate::view::TIMELINE, its)],
        rerun::Points3D::update_fields()
            .with_positions(positions)
            .with_colors(colors)
            .with_radii(std::iter::repeat_n(rerun::Radius::new_ui_points(3.0), total))
            .columns(lengths)?,
    )?;
    Ok(())
}
