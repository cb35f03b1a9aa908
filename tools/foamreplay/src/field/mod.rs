//! `foamreplay field`: the bubble pressure (each iteration's mean subtracted) averaged on a grid
//! over the channel, after the transient: each frame's bubbles are spread over the grid cells by
//! the area they cover (exact polygon clipping), so a cell's value is the area- and
//! time-weighted mean pressure of the foam that covered it. Written as CSV and as a PNG image with
//! a diverging colour map (the paper's figure 6a/6b).

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};

use crate::colormap::diverging;
use crate::geometry::{area_centroid, bbox, clip_polygon};
use crate::series::{self, McapFile, ReadStatus, Series};

pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    /// `[x0, x1, y0, y1]` of the gridded region.
    pub region: [f64; 4],
    /// Sum over frames of pressure times covered area, and of covered area, per cell (row-major
    /// from the bottom-left, x fastest).
    pub weighted: Vec<f64>,
    pub covered: Vec<f64>,
    pub frames: usize,
}

impl Grid {
    pub fn new(nx: usize, ny: usize, region: [f64; 4]) -> Grid {
        Grid { nx, ny, region, weighted: vec![0.0; nx * ny], covered: vec![0.0; nx * ny], frames: 0 }
    }

    fn dx(&self) -> f64 {
        (self.region[1] - self.region[0]) / self.nx as f64
    }

    fn dy(&self) -> f64 {
        (self.region[3] - self.region[2]) / self.ny as f64
    }

    /// Adds a polygon of pressure `p`, spread over the cells it covers.
    pub fn add(&mut self, poly: &[P2], p: f64) {
        let b = bbox(poly);
        let (dx, dy) = (self.dx(), self.dy());
        let i0 = (((b[0] - self.region[0]) / dx).floor().max(0.0)) as usize;
        let i1 = (((b[1] - self.region[0]) / dx).ceil().min(self.nx as f64)) as usize;
        let j0 = (((b[2] - self.region[2]) / dy).floor().max(0.0)) as usize;
        let j1 = (((b[3] - self.region[2]) / dy).ceil().min(self.ny as f64)) as usize;
        for i in i0..i1 {
            let x0 = self.region[0] + i as f64 * dx;
            let column = clip_polygon(poly, 0, x0, x0 + dx);
            if column.len() < 3 {
                continue;
            }
            for j in j0..j1 {
                let y0 = self.region[2] + j as f64 * dy;
                let piece = clip_polygon(&column, 1, y0, y0 + dy);
                if piece.len() < 3 {
                    continue;
                }
                let a = area_centroid(&piece).0.abs();
                self.weighted[j * self.nx + i] += a * p;
                self.covered[j * self.nx + i] += a;
            }
        }
    }

    /// Mean pressure of each cell, `None` where less than 1% of the cell was ever covered (inside
    /// the obstacle).
    pub fn means(&self) -> Vec<Option<f64>> {
        let cell = self.dx() * self.dy() * self.frames.max(1) as f64;
        self.weighted.iter().zip(&self.covered).map(|(&w, &c)| (c > 0.01 * cell).then(|| w / c)).collect()
    }

    /// Fraction of the cell covered by foam, averaged over the frames.
    pub fn coverage(&self) -> Vec<f64> {
        let cell = self.dx() * self.dy() * self.frames.max(1) as f64;
        self.covered.iter().map(|c| c / cell).collect()
    }
}

type P2 = crate::geometry::P;

pub struct FieldOptions {
    pub transient: Option<u32>,
    /// Cells across the channel length; the height follows for square cells unless `ny` is given.
    pub nx: usize,
    pub ny: Option<usize>,
    /// Pixels per cell in the PNG.
    pub pixels: usize,
}

pub struct FieldResult {
    pub grid: Grid,
    pub transient: u32,
    pub scale: f64,
    pub status: ReadStatus,
    pub first: u32,
    pub last: u32,
}

/// Most cells of a map (16 bytes each: 64 MB) and most pixels of its picture (3 bytes each:
/// 192 MB): `--nx 10000 --pixels 64` once used 1.15 GB and produced nothing in 40 s.
pub const MAX_CELLS: usize = 4_000_000;
pub const MAX_PIXELS: usize = 64_000_000;

pub fn field(file: &McapFile, options: &FieldOptions) -> Result<FieldResult> {
    let series = Series::read(file)?;
    let run = series.run().clone();
    let (cell, periodic_y) = crate::view::cell_of(&run)?;
    let transient = options.transient.unwrap_or(run.transient);
    if options.nx == 0 || options.nx > 10_000 {
        bail!("--nx must be between 1 and 10000 (got {})", options.nx);
    }
    let ny = options.ny.unwrap_or(((options.nx as f64) * cell.period_y / cell.length).round().max(1.0) as usize);
    if ny == 0 || ny > 10_000 {
        bail!("--ny must be between 1 and 10000 (got {ny})");
    }
    let cells = options.nx * ny;
    if cells > MAX_CELLS {
        bail!("--nx {} by --ny {ny} is {cells} cells, more than the {MAX_CELLS} a map may have", options.nx);
    }
    let pixels = cells.saturating_mul(options.pixels * options.pixels);
    if pixels > MAX_PIXELS {
        bail!(
            "the picture of {cells} cells at --pixels {} would have {pixels} pixels, more than {MAX_PIXELS}: lower --nx or --pixels",
            options.pixels
        );
    }
    let mut grid = Grid::new(options.nx, ny, [0.0, cell.length, 0.0, cell.period_y]);
    let (mut first, mut last) = (u32::MAX, 0);
    let mut pieces = Vec::new();
    let status = series::for_each_frame(file, |frame| {
        // A `relax` recording has one frame, the relaxed foam at iteration 0: averaged.
        if frame.iteration <= transient && run.command != "relax" {
            return Ok(());
        }
        let network = frame.network.as_ref().context("a frame without network")?;
        let bubbles = cell.bubbles(network).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        let pressure = frame.bubbles.as_ref().map(|b| b.pressure.as_slice()).unwrap_or(&[]);
        if pressure.len() != bubbles.len() {
            bail!("frame of iteration {}: {} pressures for {} bubbles", frame.iteration, pressure.len(), bubbles.len());
        }
        if let Some(p) = pressure.iter().find(|p| !p.is_finite()) {
            bail!("frame of iteration {}: a bubble pressure is not finite ({p})", frame.iteration);
        }
        let mean = pressure.iter().sum::<f64>() / pressure.len().max(1) as f64;
        for (poly, &p) in bubbles.iter().zip(pressure) {
            pieces.clear();
            cell.clip_polygon_to_cell(poly, periodic_y, &mut pieces);
            for piece in &pieces {
                grid.add(piece, p - mean);
            }
        }
        grid.frames += 1;
        first = first.min(frame.iteration);
        last = last.max(frame.iteration);
        Ok(())
    })?;
    if grid.frames == 0 {
        bail!(
            "{}: no frame after the transient (iteration {transient}) could be read ({})",
            file.path.display(),
            series::describe(&status, "frames")
        );
    }
    let means = grid.means();
    let scale = means.iter().flatten().fold(0.0f64, |a, &m| a.max(m.abs()));
    Ok(FieldResult { grid, transient, scale: if scale > 0.0 { scale } else { 1.0 }, status, first, last })
}

impl FieldResult {
    /// `x,y,pressure,coverage` per cell (cell centres; pressure empty where no foam was).
    pub fn to_csv(&self) -> String {
        let g = &self.grid;
        let (dx, dy) = (g.dx(), g.dy());
        let mut out = String::from("x,y,pressure,coverage\n");
        let (means, coverage) = (g.means(), g.coverage());
        for j in 0..g.ny {
            for i in 0..g.nx {
                let k = j * g.nx + i;
                let x = g.region[0] + (i as f64 + 0.5) * dx;
                let y = g.region[2] + (j as f64 + 0.5) * dy;
                let p = means[k].map(|p| format!("{p:e}")).unwrap_or_default();
                let _ = writeln!(out, "{x:e},{y:e},{p},{:.6}", coverage[k]);
            }
        }
        out
    }

    /// The map as RGB rows, top row first (y up), `pixels` per cell; grey where no foam was.
    pub fn to_rgb(&self, pixels: usize) -> (u32, u32, Vec<u8>) {
        let g = &self.grid;
        let means = g.means();
        let (w, h) = (g.nx * pixels, g.ny * pixels);
        let mut rgb = vec![0u8; w * h * 3];
        for row in 0..h {
            let j = g.ny - 1 - row / pixels;
            for col in 0..w {
                let i = col / pixels;
                let c = match means[j * g.nx + i] {
                    Some(p) => diverging(p, self.scale),
                    None => [110, 110, 110],
                };
                rgb[(row * w + col) * 3..(row * w + col) * 3 + 3].copy_from_slice(&c);
            }
        }
        (w as u32, h as u32, rgb)
    }

    /// The map as an 8-bit RGB PNG, `pixels` pixels per cell.
    pub fn png(&self, pixels: usize) -> Result<Vec<u8>> {
        let (w, h, rgb) = self.to_rgb(pixels);
        png_bytes(w, h, &rgb)
    }
}

/// Encodes an 8-bit RGB PNG.
pub fn png_bytes(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().context("cannot encode the PNG")?;
    writer.write_image_data(rgb).context("cannot encode the PNG")?;
    writer.finish().context("cannot encode the PNG")?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_of_a_square_is_exact() {
        let mut g = Grid::new(4, 4, [0.0, 1.0, 0.0, 1.0]);
        // A square covering cells (1..3) x (1..3) half each on the border.
        let sq = [[0.125, 0.125], [0.625, 0.125], [0.625, 0.625], [0.125, 0.625]];
        g.add(&sq, 2.0);
        g.frames = 1;
        let total: f64 = g.covered.iter().sum();
        assert!((total - 0.25).abs() < 1e-15);
        // Cell (0, 0) is covered over [0.125, 0.25]^2.
        assert!((g.covered[0] - 0.015625).abs() < 1e-15);
        let m = g.means();
        assert_eq!(m[0], Some(2.0));
        assert_eq!(m[3], None);
    }
}
