//! `foamreplay field`: continuum fields of the foam on a grid of boxes over the channel, averaged
//! after the transient, each written as CSV and as a PNG map (axes in length units, colour bar,
//! title, the obstacle's exact outline). One module per quantity:
//!
//! - [`area`]: bubble values spread over the boxes by the area each bubble covers (exact polygon
//!   clipping): the pressure (each iteration's mean subtracted, the paper's figure 6) and the
//!   side number.
//! - [`velocity`]: bubble displacements between frames per unit pushed area.
//! - [`texture`]: the texture M of the neighbour links and the elastic strain U.
//! - [`t1`]: the T1 density from the event log.
//! - [`plastic`]: the T1 (plastic) strain rate from the links that appear and disappear.
//!
//! The formulas and their references are in `docs/replay.md`.

pub mod area;
pub mod boxes;
pub mod pairs;
pub mod plastic;
pub mod t1;
pub mod texture;
pub mod velocity;

use std::fmt::Write as _;

use anyhow::{Result, bail};

use crate::figure::{ColourBar, MapPicture, Transform};
use crate::geometry::Cell;
use crate::number::exact;
use crate::raster::{BLACK, Canvas};
use crate::series::{McapFile, ReadStatus, Series};
use crate::tensor::Sym2;

pub use area::Grid;

/// The quantities `field` maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Quantity {
    /// Bubble pressure minus each iteration's mean (tension per length).
    Pressure,
    /// Bubble velocity per unit pushed area, with arrows.
    Velocity,
    /// Texture of the neighbour links (ellipses) and elastic strain against the first frame.
    Texture,
    /// T1 events per unit foam area per unit pushed area.
    T1,
    /// Mean number of sides (films) of the bubbles.
    Sides,
    /// The T1 (plastic) strain rate per unit pushed area from the links that change.
    Plastic,
}

impl Quantity {
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Pressure => "pressure",
            Quantity::Velocity => "velocity",
            Quantity::Texture => "texture",
            Quantity::T1 => "t1",
            Quantity::Sides => "sides",
            Quantity::Plastic => "plastic",
        }
    }

    /// Boxes along the channel by default: fine for area-weighted maps, about a bubble diameter
    /// (0.04 in the bundled scenes) for those averaged over bubbles, links or events.
    pub fn default_nx(self) -> usize {
        match self {
            Quantity::Pressure | Quantity::Sides => 80,
            _ => 25,
        }
    }
}

pub struct FieldOptions {
    pub quantity: Quantity,
    pub transient: Option<u32>,
    /// Boxes along the channel (default: the quantity's); across it they follow for square
    /// boxes unless `ny` is given.
    pub nx: Option<usize>,
    pub ny: Option<usize>,
    /// Pixels per box in the PNG (default: a map about 640 pixels wide).
    pub pixels: Option<usize>,
    /// The rest texture M0 of the elastic strain (`texture` only).
    pub rest: RestTexture,
}

/// The foam at rest that the elastic strain U = (log M - log M0) / 2 is measured against, both
/// from the first frame (the relaxed foam, before any push).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum RestTexture {
    /// One isotropic texture m0 I for the whole foam, m0 = tr <l (x) l> / 2 over all links: the
    /// least noisy, but the layering of bubbles at a wall shows as strain there.
    #[default]
    Isotropic,
    /// The texture <l (x) l> of each row of boxes (all its links across the channel): takes out
    /// the walls' layering, at the noise of the row's fewer links.
    Rows,
}

/// Most boxes of a map (16 bytes a column each: 64 MB) and most pixels of its picture (3 bytes
/// each: 192 MB): `--nx 10000 --pixels 64` once used 1.15 GB and produced nothing in 40 s.
pub const MAX_CELLS: usize = 4_000_000;
pub const MAX_PIXELS: usize = 64_000_000;

/// What is drawn over the boxes.
pub enum Overlay {
    None,
    /// A vector per box (length units per unit pushed area) and the speed drawn one box long.
    Arrows(Vec<Option<[f64; 2]>>),
    /// A texture per box and the isotropic reference texture m0 (drawn as a circle of 0.4 box).
    Ellipses(Vec<Option<Sym2>>, f64),
}

/// Which colour map the shown column uses.
#[derive(Clone, Copy, Debug)]
pub enum Scale {
    /// Blue - white - red, white at `centre`, saturating at `centre +- half`.
    Diverging { centre: f64, half: f64 },
    /// From 0 (light) to `max` (dark).
    Sequential { max: f64 },
}

/// The geometry and the averaging window every quantity shares.
pub struct Setup {
    pub series: Series,
    pub cell: Cell,
    pub periodic_y: bool,
    pub transient: u32,
    pub nx: usize,
    pub ny: usize,
    pub pixels: usize,
}

impl Setup {
    pub fn region(&self) -> [f64; 4] {
        [0.0, self.cell.length, 0.0, self.cell.period_y]
    }

    pub fn box_area(&self) -> f64 {
        self.cell.length * self.cell.period_y / (self.nx * self.ny) as f64
    }
}

/// A computed map.
pub struct FieldMap {
    pub quantity: Quantity,
    pub nx: usize,
    pub ny: usize,
    pub region: [f64; 4],
    pub pixels: usize,
    /// CSV columns after `x,y`, and per box their values (`None`: empty, no data there).
    pub columns: Vec<&'static str>,
    pub rows: Vec<Vec<Option<f64>>>,
    /// Index in `columns` of the coloured value, and how it is coloured.
    pub shown: usize,
    /// Boxes whose value of column `.0` is below `.1` are left out of the picture (drawn as no
    /// data, no glyph): boxes the foam rarely reaches, at the obstacle's edge, whose few samples
    /// would dominate the colour scale. The CSV keeps them, with their counts.
    pub min_count: Option<(usize, f64)>,
    pub scale: Scale,
    /// Title line 1: the quantity and its unit; the colour bar's unit.
    pub what: String,
    pub unit: &'static str,
    pub overlay: Overlay,
    /// The averaging window, for the title and the report: iterations `first..=last`, after the
    /// transient, and how many frames (or event iterations) went in.
    pub transient: u32,
    pub first: u32,
    pub last: u32,
    pub samples: usize,
    pub sample_kind: &'static str,
    pub scene: String,
    pub outline: Vec<[f64; 2]>,
    pub length: f64,
    pub status: ReadStatus,
}

/// Reads the run's geometry and checks the options.
fn setup(file: &McapFile, options: &FieldOptions) -> Result<Setup> {
    let series = Series::read(file)?;
    let (cell, periodic_y) = crate::view::cell_of(series.run())?;
    let transient = options.transient.unwrap_or(series.run().transient);
    let nx = options.nx.unwrap_or(options.quantity.default_nx());
    if nx == 0 || nx > 10_000 {
        bail!("--nx must be between 1 and 10000 (got {nx})");
    }
    let ny = options.ny.unwrap_or(((nx as f64) * cell.period_y / cell.length).round().max(1.0) as usize);
    if ny == 0 || ny > 10_000 {
        bail!("--ny must be between 1 and 10000 (got {ny})");
    }
    let cells = nx * ny;
    if cells > MAX_CELLS {
        bail!("--nx {nx} by --ny {ny} is {cells} cells, more than the {MAX_CELLS} a map may have");
    }
    let pixels = options.pixels.unwrap_or((640 / nx).clamp(1, 64));
    if pixels == 0 || pixels > 64 {
        bail!("--pixels must be between 1 and 64 (got {pixels})");
    }
    let total = cells.saturating_mul(pixels * pixels);
    if total > MAX_PIXELS {
        bail!(
            "the picture of {cells} cells at --pixels {pixels} would have {total} pixels, more than {MAX_PIXELS}: lower --nx or --pixels"
        );
    }
    Ok(Setup { series, cell, periodic_y, transient, nx, ny, pixels })
}

/// Computes the map of `options.quantity`.
pub fn field(file: &McapFile, options: &FieldOptions) -> Result<FieldMap> {
    let s = setup(file, options)?;
    match options.quantity {
        Quantity::Pressure | Quantity::Sides => area::map(file, s, options.quantity),
        Quantity::Velocity => velocity::map(file, s),
        Quantity::Texture => texture::map(file, s, options.rest),
        Quantity::T1 => t1::map(s),
        Quantity::Plastic => plastic::map(file, s),
    }
}

/// A number for the title: four significant digits, plain decimal.
pub fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i64).clamp(0, 12) as usize;
    format!("{v:.digits$}")
}

impl FieldMap {
    /// `x,y,` then the columns, per box centre (row-major from the bottom left, x fastest;
    /// empty where there is no data), each number the shortest decimal that reads back exactly.
    pub fn to_csv(&self) -> String {
        let (dx, dy) =
            ((self.region[1] - self.region[0]) / self.nx as f64, (self.region[3] - self.region[2]) / self.ny as f64);
        let mut out = format!("x,y,{}\n", self.columns.join(","));
        for j in 0..self.ny {
            for i in 0..self.nx {
                let k = j * self.nx + i;
                let x = self.region[0] + (i as f64 + 0.5) * dx;
                let y = self.region[2] + (j as f64 + 0.5) * dy;
                let _ = write!(out, "{},{}", exact(x), exact(y));
                for v in &self.rows[k] {
                    out.push(',');
                    if let Some(v) = v {
                        out.push_str(&exact(*v));
                    }
                }
                out.push('\n');
            }
        }
        out
    }

    /// Whether box `k` has too few samples to be drawn.
    pub fn hidden(&self, k: usize) -> bool {
        self.min_count.is_some_and(|(c, min)| self.rows[k][c].is_none_or(|n| n < min))
    }

    /// The coloured value of each box (`None`: no data, or too few samples).
    pub fn shown_values(&self) -> Vec<Option<f64>> {
        (0..self.rows.len()).map(|k| if self.hidden(k) { None } else { self.rows[k][self.shown] }).collect()
    }

    /// The largest shown value (1 if there is none), for a sequential colour scale.
    pub fn largest_shown(&self) -> f64 {
        let max = self.shown_values().into_iter().flatten().fold(0.0, f64::max);
        if max > 0.0 { max } else { 1.0 }
    }

    /// The two title lines.
    pub fn title(&self) -> [String; 2] {
        [
            self.what.clone(),
            format!(
                "{}, iterations {}-{} ({} {}, transient {}), {}x{} boxes",
                self.scene, self.first, self.last, self.samples, self.sample_kind, self.transient, self.nx, self.ny
            ),
        ]
    }

    pub fn picture(&self) -> Canvas {
        let values = self.shown_values();
        type Colour = Box<dyn Fn(f64) -> [u8; 3]>;
        let (lo, hi, colour) = match self.scale {
            Scale::Diverging { centre, half } => {
                let f: Colour = Box::new(move |v| crate::colormap::diverging(v - centre, half));
                (centre - half, centre + half, f)
            }
            Scale::Sequential { max } => {
                let f: Colour = Box::new(move |v| crate::colormap::sequential(v, max));
                (0.0, max, f)
            }
        };
        let picture = MapPicture {
            region: self.region,
            nx: self.nx,
            ny: self.ny,
            pixels: self.pixels,
            values: &values,
            bar: ColourBar { lo, hi, colour, unit: self.unit.to_string() },
            title: self.title(),
            outline: self.outline.clone(),
            length: self.length,
        };
        picture.draw(&|c, t| self.draw_overlay(c, t))
    }

    pub fn png(&self) -> Result<Vec<u8>> {
        self.picture().png()
    }

    /// Every `step`-th box in each direction, so that glyphs are at least 14 pixels apart.
    fn glyph_boxes(&self) -> impl Iterator<Item = (usize, [f64; 2], f64)> + '_ {
        let step = 14usize.div_ceil(self.pixels.max(1)).max(1);
        let (dx, dy) =
            ((self.region[1] - self.region[0]) / self.nx as f64, (self.region[3] - self.region[2]) / self.ny as f64);
        let (offset_i, offset_j) = ((self.nx % step) / 2, (self.ny % step) / 2);
        (offset_j..self.ny).step_by(step).flat_map(move |j| {
            (offset_i..self.nx).step_by(step).map(move |i| {
                let centre = [self.region[0] + (i as f64 + 0.5) * dx, self.region[2] + (j as f64 + 0.5) * dy];
                (j * self.nx + i, centre, step as f64 * dx)
            })
        })
    }

    fn draw_overlay(&self, c: &mut Canvas, t: &Transform) {
        match &self.overlay {
            Overlay::None => {}
            Overlay::Arrows(v) => {
                let largest = (0..v.len())
                    .filter(|&k| !self.hidden(k))
                    .filter_map(|k| v[k])
                    .map(|v| v[0].hypot(v[1]))
                    .fold(0.0, f64::max);
                if largest <= 0.0 {
                    return;
                }
                for (k, centre, spacing) in self.glyph_boxes() {
                    let Some(v) = v[k].filter(|_| !self.hidden(k)) else { continue };
                    // The largest speed is drawn 0.9 glyph spacing long, centred on the box.
                    let half = [0.45 * spacing * v[0] / largest, 0.45 * spacing * v[1] / largest];
                    let a = t.to_pixel([centre[0] - half[0], centre[1] - half[1]]);
                    let b = t.to_pixel([centre[0] + half[0], centre[1] + half[1]]);
                    c.arrow(a, b, 1.5, 5.0, BLACK);
                }
            }
            Overlay::Ellipses(m, m0) => {
                for (k, centre, spacing) in self.glyph_boxes() {
                    let Some(m) = m[k].filter(|_| !self.hidden(k)) else { continue };
                    let (a, b, angle) = m.eigen();
                    if !(a > 0.0 && b > 0.0 && *m0 > 0.0) {
                        continue;
                    }
                    // The rest texture m0 I is a circle of radius 0.4 spacing.
                    let r = 0.4 * spacing * t.scale();
                    c.ellipse(t.to_pixel(centre), r * (a / m0).sqrt(), r * (b / m0).sqrt(), angle, 1.5, BLACK);
                }
            }
        }
    }
}

/// The obstacle's closed outline (empty without obstacle).
pub fn outline_of(cell: &Cell) -> Vec<[f64; 2]> {
    cell.outline.as_ref().map(|o| o.closed_points()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers_have_four_significant_digits() {
        assert_eq!(short(0.012345), "0.01235");
        assert_eq!(short(1.25), "1.250");
        assert_eq!(short(1234.4), "1234");
        assert_eq!(short(0.0), "0");
    }
}
