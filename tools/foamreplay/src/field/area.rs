//! Bubble values spread over the boxes by the area each bubble covers: each frame's bubbles,
//! cut to the cell with their periodic images, are clipped against every box they touch (exact
//! polygon clipping), so a box's value is the area- and time-weighted mean over the foam that
//! covered it. Used for the pressure (each iteration's mean subtracted: the paper's figure 6a/6b)
//! and the side number (films per bubble; contacts with walls and obstacle not counted).

use anyhow::{Context, Result, bail};

use super::{FieldMap, Overlay, Quantity, Scale, Setup, outline_of};
use crate::geometry::{ArcSampling, P, area_centroid, bbox, clip_polygon};
use crate::series::{self, McapFile};

pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    /// `[x0, x1, y0, y1]` of the gridded region.
    pub region: [f64; 4],
    /// Sum over frames of value times covered area, and of covered area, per box (row-major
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

    /// Adds a polygon of value `p`, spread over the boxes it covers.
    pub fn add(&mut self, poly: &[P], p: f64) {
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

    /// Mean value of each box, `None` where less than 1% of the box was ever covered (inside the
    /// obstacle).
    pub fn means(&self) -> Vec<Option<f64>> {
        let cell = self.dx() * self.dy() * self.frames.max(1) as f64;
        self.weighted.iter().zip(&self.covered).map(|(&w, &c)| (c > 0.01 * cell).then(|| w / c)).collect()
    }

    /// Fraction of the box covered by foam, averaged over the frames.
    pub fn coverage(&self) -> Vec<f64> {
        let cell = self.dx() * self.dy() * self.frames.max(1) as f64;
        self.covered.iter().map(|c| c / cell).collect()
    }
}

/// The pressure or side-number map.
pub fn map(file: &McapFile, s: Setup, quantity: Quantity) -> Result<FieldMap> {
    let run = s.series.run().clone();
    let mut grid = Grid::new(s.nx, s.ny, s.region());
    let (mut first, mut last) = (u32::MAX, 0);
    let mut pieces = Vec::new();
    let mut values = Vec::new();
    let status = series::for_each_frame(file, |frame| {
        // A `relax` recording has one frame, the relaxed foam at iteration 0: averaged.
        if frame.iteration <= s.transient && run.command != "relax" {
            return Ok(());
        }
        let network = frame.network.as_ref().context("a frame without network")?;
        let bubbles = s
            .cell
            .bubbles(network, ArcSampling::Area)
            .with_context(|| format!("frame of iteration {}", frame.iteration))?;
        let b = frame.bubbles.as_ref();
        values.clear();
        match quantity {
            Quantity::Sides => {
                let sides = b.map(|b| b.sides.as_slice()).unwrap_or(&[]);
                if sides.len() != bubbles.len() {
                    bail!(
                        "frame of iteration {}: {} side numbers for {} bubbles",
                        frame.iteration,
                        sides.len(),
                        bubbles.len()
                    );
                }
                values.extend(sides.iter().map(|&n| n as f64));
            }
            _ => {
                let pressure = b.map(|b| b.pressure.as_slice()).unwrap_or(&[]);
                if pressure.len() != bubbles.len() {
                    bail!(
                        "frame of iteration {}: {} pressures for {} bubbles",
                        frame.iteration,
                        pressure.len(),
                        bubbles.len()
                    );
                }
                if let Some(p) = pressure.iter().find(|p| !p.is_finite()) {
                    bail!("frame of iteration {}: a bubble pressure is not finite ({p})", frame.iteration);
                }
                let mean = pressure.iter().sum::<f64>() / pressure.len().max(1) as f64;
                values.extend(pressure.iter().map(|p| p - mean));
            }
        }
        for (poly, &v) in bubbles.iter().zip(&values) {
            pieces.clear();
            s.cell.clip_polygon_to_cell(poly, s.periodic_y, &mut pieces);
            for piece in &pieces {
                grid.add(piece, v);
            }
        }
        grid.frames += 1;
        first = first.min(frame.iteration);
        last = last.max(frame.iteration);
        Ok(())
    })?;
    if grid.frames == 0 {
        bail!(
            "{}: no frame after the transient (iteration {}) could be read ({})",
            file.path.display(),
            s.transient,
            series::describe(&status, "frames")
        );
    }
    let means = grid.means();
    let coverage = grid.coverage();
    let rows = means.iter().zip(&coverage).map(|(&m, &c)| vec![m, Some(c)]).collect();
    let (columns, scale, what, unit) = match quantity {
        Quantity::Sides => {
            let half = means.iter().flatten().fold(0.0f64, |a, &m| a.max((m - 6.0).abs()));
            (
                vec!["sides", "coverage"],
                Scale::Diverging { centre: 6.0, half: if half > 0.0 { half } else { 1.0 } },
                "mean side number of the bubbles (area-weighted; white: 6)".to_string(),
                "sides",
            )
        }
        _ => {
            let half = means.iter().flatten().fold(0.0f64, |a, &m| a.max(m.abs()));
            (
                vec!["pressure", "coverage"],
                Scale::Diverging { centre: 0.0, half: if half > 0.0 { half } else { 1.0 } },
                "bubble pressure p - <p> (tension per length, gamma/L)".to_string(),
                "gamma/L",
            )
        }
    };
    Ok(FieldMap {
        quantity,
        nx: s.nx,
        ny: s.ny,
        region: s.region(),
        pixels: s.pixels,
        columns,
        rows,
        shown: 0,
        scale,
        what,
        unit,
        min_count: None,
        overlay: Overlay::None,
        transient: s.transient,
        first,
        last,
        samples: grid.frames,
        sample_kind: "frames",
        scene: run.scene_name.clone(),
        outline: outline_of(&s.cell),
        length: s.cell.length,
        status,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_of_a_square_is_exact() {
        let mut g = Grid::new(4, 4, [0.0, 1.0, 0.0, 1.0]);
        // A square covering boxes (1..3) x (1..3) half each on the border.
        let sq = [[0.125, 0.125], [0.625, 0.125], [0.625, 0.625], [0.125, 0.625]];
        g.add(&sq, 2.0);
        g.frames = 1;
        let total: f64 = g.covered.iter().sum();
        assert!((total - 0.25).abs() < 1e-15);
        // Box (0, 0) is covered over [0.125, 0.25]^2.
        assert!((g.covered[0] - 0.015625).abs() < 1e-15);
        let m = g.means();
        assert_eq!(m[0], Some(2.0));
        assert_eq!(m[3], None);
    }
}
