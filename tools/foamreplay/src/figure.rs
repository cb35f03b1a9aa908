//! The picture of a field map: the boxes coloured by value, the obstacle as its exact outline
//! (filled grey, drawn over the boxes it cuts, so that it has its true size), axes with ticks in
//! the scene's length unit, a colour bar with its unit, and a title naming the quantity, the scene
//! and the averaging window. Overlays (arrows, ellipses) are drawn in data coordinates.

use anyhow::Result;

use crate::raster::{BLACK, Canvas, Rgb, text_width};

/// Font scale of all labels (here and in the charts of [`crate::chart`]): 5 x 7 glyphs drawn
/// 2 x 2, 12 pixels a character.
pub const SCALE: usize = 2;
/// Height of a line of labels, pixels.
pub const LINE: i64 = (7 * SCALE + 6) as i64;
const LEFT: usize = 84;
const RIGHT: usize = 150;
const TOP: usize = 2 * (7 * SCALE + 6) + 14;
const BOTTOM: usize = 62;
/// Grey of places without foam (inside the obstacle).
pub const NO_FOAM: Rgb = [150, 150, 150];

/// Where the map lies in the picture, and the picture's size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    pub left: usize,
    pub top: usize,
    pub map_width: usize,
    pub map_height: usize,
    pub width: usize,
    pub height: usize,
}

/// The layout of a map of `nx x ny` boxes, `pixels` each, under a title of `title_chars`
/// characters at most a line (the picture widens to fit it).
pub fn layout(nx: usize, ny: usize, pixels: usize, title_chars: usize) -> Layout {
    let (map_width, map_height) = (nx * pixels, ny * pixels);
    let width = (LEFT + map_width + RIGHT).max(text_width(&"x".repeat(title_chars), SCALE) + 20);
    Layout { left: LEFT, top: TOP, map_width, map_height, width, height: TOP + map_height + BOTTOM }
}

/// The colour scale of a map.
pub struct ColourBar {
    pub lo: f64,
    pub hi: f64,
    /// The colour of a value.
    pub colour: Box<dyn Fn(f64) -> Rgb>,
    /// Under the bar: the unit of the values.
    pub unit: String,
}

pub struct MapPicture<'a> {
    /// `[x0, x1, y0, y1]` of the map, length units.
    pub region: [f64; 4],
    pub nx: usize,
    pub ny: usize,
    pub pixels: usize,
    /// Each box's value (row-major from the bottom left, x fastest); `None`: no foam.
    pub values: &'a [Option<f64>],
    pub bar: ColourBar,
    /// Two lines: the quantity and its unit; the scene and the averaging window.
    pub title: [String; 2],
    /// The obstacle's outline, closed, length units (empty without obstacle).
    pub outline: Vec<[f64; 2]>,
    /// The channel length (the outline is drawn with its periodic images).
    pub length: f64,
}

/// Maps data coordinates to pixels of the picture.
#[derive(Clone, Copy)]
pub struct Transform {
    pub region: [f64; 4],
    pub layout: Layout,
}

impl Transform {
    pub fn to_pixel(&self, p: [f64; 2]) -> [f64; 2] {
        let [x0, x1, y0, y1] = self.region;
        let l = self.layout;
        [
            l.left as f64 + (p[0] - x0) / (x1 - x0) * l.map_width as f64,
            l.top as f64 + (y1 - p[1]) / (y1 - y0) * l.map_height as f64,
        ]
    }

    /// Pixels per length unit along x.
    pub fn scale(&self) -> f64 {
        self.layout.map_width as f64 / (self.region[1] - self.region[0])
    }

    fn clip(&self) -> [f64; 4] {
        let l = self.layout;
        [l.left as f64, l.top as f64, (l.left + l.map_width) as f64, (l.top + l.map_height) as f64]
    }
}

/// Ticks between `lo` and `hi`: a step of 1, 2 or 5 times a power of ten giving 3 to 7 ticks,
/// and the decimals that step needs.
pub fn ticks(lo: f64, hi: f64) -> (Vec<f64>, usize) {
    if hi.is_nan() || lo.is_nan() || hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return (vec![lo], 2);
    }
    let raw = (hi - lo) / 5.0;
    let power = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * power).find(|s| (hi - lo) / s <= 7.0).unwrap_or(10.0 * power);
    let first = (lo / step - 1e-9).ceil();
    let mut out = Vec::new();
    let mut k = first;
    while k * step <= hi + 1e-9 * step {
        // Exact zero rather than -0 or 1e-17.
        let v = k * step;
        out.push(if v.abs() < 1e-9 * step { 0.0 } else { v });
        k += 1.0;
    }
    let decimals = (-(step.log10().floor())).max(0.0) as usize;
    (out, decimals.min(8))
}

/// A tick label: `decimals` digits after the point.
pub fn label(v: f64, decimals: usize) -> String {
    format!("{v:.decimals$}")
}

impl MapPicture<'_> {
    /// Draws the picture; `overlay` then draws over the map (arrows, ellipses) through the
    /// transform.
    pub fn draw(&self, overlay: &dyn Fn(&mut Canvas, &Transform)) -> Canvas {
        let chars = self.title.iter().map(|t| t.chars().count()).max().unwrap_or(0);
        let l = layout(self.nx, self.ny, self.pixels, chars);
        let t = Transform { region: self.region, layout: l };
        let mut c = Canvas::new(l.width, l.height);
        // The boxes.
        for j in 0..self.ny {
            for i in 0..self.nx {
                let colour = match self.values[j * self.nx + i] {
                    Some(v) if v.is_finite() => (self.bar.colour)(v),
                    _ => NO_FOAM,
                };
                let x = (l.left + i * self.pixels) as i64;
                let y = (l.top + (self.ny - 1 - j) * self.pixels) as i64;
                c.fill_rect(x, y, self.pixels as i64, self.pixels as i64, colour);
            }
        }
        overlay(&mut c, &t);
        // The obstacle over the boxes and glyphs it cuts, with the images that reach into the cell.
        if self.outline.len() > 2 {
            for shift in [-self.length, 0.0, self.length] {
                let pts: Vec<[f64; 2]> = self.outline.iter().map(|p| t.to_pixel([p[0] + shift, p[1]])).collect();
                c.fill_polygon(&pts, NO_FOAM, t.clip());
                c.polyline(&pts, 2.0, BLACK, Some(t.clip()));
            }
        }
        self.frame_and_axes(&mut c, &t);
        self.colour_bar(&mut c, &l);
        for (k, line) in self.title.iter().enumerate() {
            let w = text_width(line, SCALE) as i64;
            c.text(((l.width as i64 - w) / 2).max(4), 6 + k as i64 * LINE, line, SCALE, BLACK);
        }
        c
    }

    pub fn png(&self, overlay: &dyn Fn(&mut Canvas, &Transform)) -> Result<Vec<u8>> {
        self.draw(overlay).png()
    }

    fn frame_and_axes(&self, c: &mut Canvas, t: &Transform) {
        let l = t.layout;
        let (x0, y0) = (l.left as f64 - 1.0, l.top as f64 - 1.0);
        let (x1, y1) = ((l.left + l.map_width) as f64, (l.top + l.map_height) as f64);
        c.polyline(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], 1.0, BLACK, None);
        let [rx0, rx1, ry0, ry1] = self.region;
        let (xt, xd) = ticks(rx0, rx1);
        for v in xt {
            let px = t.to_pixel([v, ry0])[0];
            c.line([px, y1], [px, y1 + 6.0], 1.0, BLACK, None);
            let s = label(v, xd);
            c.text(px as i64 - text_width(&s, SCALE) as i64 / 2, y1 as i64 + 10, &s, SCALE, BLACK);
        }
        let xl = "x (length units)";
        c.text((x0 + x1) as i64 / 2 - text_width(xl, SCALE) as i64 / 2, y1 as i64 + 10 + LINE, xl, SCALE, BLACK);
        let (yt, yd) = ticks(ry0, ry1);
        for v in yt {
            let py = t.to_pixel([rx0, v])[1];
            c.line([x0 - 6.0, py], [x0, py], 1.0, BLACK, None);
            let s = label(v, yd);
            c.text(x0 as i64 - 10 - text_width(&s, SCALE) as i64, py as i64 - 7, &s, SCALE, BLACK);
        }
        c.text(6, (y0 + y1) as i64 / 2 - 7, "y", SCALE, BLACK);
    }

    fn colour_bar(&self, c: &mut Canvas, l: &Layout) {
        let x = (l.left + l.map_width + 18) as i64;
        let (top, h) = (l.top as i64, l.map_height.max(60) as i64);
        let (lo, hi) = (self.bar.lo, self.bar.hi);
        for row in 0..h {
            let v = hi - (row as f64 + 0.5) / h as f64 * (hi - lo);
            c.fill_rect(x, top + row, 18, 1, (self.bar.colour)(v));
        }
        let (fx0, fy0, fx1, fy1) = (x as f64 - 1.0, top as f64 - 1.0, x as f64 + 18.0, (top + h) as f64);
        c.polyline(&[[fx0, fy0], [fx1, fy0], [fx1, fy1], [fx0, fy1], [fx0, fy0]], 1.0, BLACK, None);
        let (vt, vd) = ticks(lo, hi);
        for v in vt {
            let py = top as f64 + (hi - v) / (hi - lo) * h as f64;
            c.line([fx1, py], [fx1 + 5.0, py], 1.0, BLACK, None);
            c.text(x + 26, py as i64 - 7, &label(v, vd), SCALE, BLACK);
        }
        // Under the bar, right of the x axis's last tick label.
        c.text(x + 26, top + h + 10, &self.bar.unit, SCALE, BLACK);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        let labels = |lo, hi| {
            let (t, d) = ticks(lo, hi);
            t.iter().map(|v| label(*v, d)).collect::<Vec<_>>()
        };
        assert_eq!(labels(0.0, 1.0), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_eq!(labels(4.0, 7.5), ["4.0", "4.5", "5.0", "5.5", "6.0", "6.5", "7.0", "7.5"]);
        assert_eq!(labels(0.0, 1234.0), ["0", "200", "400", "600", "800", "1000", "1200"]);
        let (t, d) = ticks(-0.031, 0.031);
        assert_eq!(d, 2);
        assert_eq!(
            t.iter().map(|v| label(*v, d)).collect::<Vec<_>>(),
            ["-0.03", "-0.02", "-0.01", "0.00", "0.01", "0.02", "0.03"]
        );
        let (t, d) = ticks(0.0, 0.8);
        assert_eq!(t.iter().map(|v| label(*v, d)).collect::<Vec<_>>(), ["0.0", "0.2", "0.4", "0.6", "0.8"]);
    }
}
