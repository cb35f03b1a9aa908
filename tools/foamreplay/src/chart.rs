//! A bar chart for the histograms of `stats --plots`: bars over a numeric x axis, ticks and
//! labels with units on both axes, a two-line title (the quantity; the recording and the
//! averaging window), and optional marks (a vertical line at the transient, a horizontal one at
//! a mean). Drawn with the canvas and font of the field maps.

use anyhow::Result;

use crate::figure::{LINE, SCALE, label, ticks};
use crate::raster::{BLACK, Canvas, Rgb, WHITE, text_width};

const LEFT: usize = 96;
const RIGHT: usize = 40;
/// Two title lines and the y axis's label above the plot.
const TOP: usize = 3 * (7 * SCALE + 6) + 16;
const BOTTOM: usize = 64;
const PLOT_WIDTH: usize = 640;
const PLOT_HEIGHT: usize = 320;
pub const BAR: Rgb = [70, 110, 170];
pub const MARK: Rgb = [200, 40, 30];

/// A bar `[x0, x1)` of height `h`.
#[derive(Clone, Copy, Debug)]
pub struct Bar {
    pub x0: f64,
    pub x1: f64,
    pub h: f64,
}

pub struct Chart {
    pub title: [String; 2],
    pub x_label: String,
    pub y_label: String,
    pub bars: Vec<Bar>,
    /// Integer x values (sides, sizes): a tick under every bar when there are at most 20.
    pub integer_x: bool,
    /// A vertical line at x, labelled.
    pub vertical: Option<(f64, String)>,
    /// A horizontal line at y from x on to the right end, labelled.
    pub horizontal: Option<Mean>,
}

/// A horizontal line at `y` from `from` to the plot's right end.
pub struct Mean {
    pub y: f64,
    pub from: f64,
    pub text: String,
}

/// Text on a white box, so that it reads over the bars.
fn boxed_text(c: &mut Canvas, x: i64, y: i64, text: &str, colour: Rgb) {
    c.fill_rect(x - 3, y - 3, text_width(text, SCALE) as i64 + 6, (7 * SCALE) as i64 + 6, WHITE);
    c.text(x, y, text, SCALE, colour);
}

/// Where the plot area lies.
struct Frame {
    left: f64,
    top: f64,
    x: [f64; 2],
    y_max: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x[0]) / (self.x[1] - self.x[0]) * PLOT_WIDTH as f64
    }

    fn py(&self, y: f64) -> f64 {
        self.top + (1.0 - y / self.y_max) * PLOT_HEIGHT as f64
    }
}

impl Chart {
    pub fn draw(&self) -> Canvas {
        let chars = self.title.iter().map(|t| t.chars().count()).max().unwrap_or(0);
        let width = (LEFT + PLOT_WIDTH + RIGHT).max(text_width(&"x".repeat(chars), SCALE) + 20);
        let height = TOP + PLOT_HEIGHT + BOTTOM;
        let mut c = Canvas::new(width, height);
        let x0 = self.bars.iter().map(|b| b.x0).fold(f64::INFINITY, f64::min);
        let x1 = self.bars.iter().map(|b| b.x1).fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1) = if x0.is_finite() && x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
        let top = self.bars.iter().map(|b| b.h).chain(self.horizontal.as_ref().map(|h| h.y)).fold(0.0, f64::max);
        let y_max = if top > 0.0 { top * 1.08 } else { 1.0 };
        // Centred when a long title widens the picture.
        let left = (LEFT + (width - (LEFT + PLOT_WIDTH + RIGHT)) / 2) as f64;
        let f = Frame { left, top: TOP as f64, x: [x0, x1], y_max };
        for b in &self.bars {
            let (a, z) = (f.px(b.x0), f.px(b.x1));
            // A pixel of white between adjacent bars when they are wide enough to show it.
            let gap = if z - a > 4.0 { 1.0 } else { 0.0 };
            let (y, base) = (f.py(b.h), f.py(0.0));
            c.fill_rect(
                a.round() as i64,
                y.round() as i64,
                ((z - a).round() - gap).max(1.0) as i64,
                (base - y).round() as i64,
                BAR,
            );
        }
        let (right, bottom) = (f.left + PLOT_WIDTH as f64, f.top + PLOT_HEIGHT as f64);
        if let Some((x, text)) = &self.vertical {
            let px = f.px(*x);
            c.line([px, f.top], [px, bottom], 2.0, MARK, None);
            boxed_text(&mut c, px as i64 + 8, f.top as i64 + 6, text, MARK);
        }
        if let Some(m) = &self.horizontal {
            let py = f.py(m.y);
            c.line([f.px(m.from.max(x0)), py], [right, py], 2.0, MARK, None);
            let w = text_width(&m.text, SCALE) as i64;
            boxed_text(&mut c, right as i64 - w - 4, py as i64 - LINE - 2, &m.text, MARK);
        }
        c.polyline(&[[f.left - 1.0, f.top], [f.left - 1.0, bottom], [right, bottom]], 1.0, BLACK, None);
        let (xt, xd) = if self.integer_x && x1 - x0 <= 20.5 {
            (((x0 + 0.5).round() as i64..=(x1 - 0.5).round() as i64).map(|v| v as f64).collect(), 0)
        } else {
            ticks(x0, x1)
        };
        for v in xt {
            let px = f.px(v);
            c.line([px, bottom], [px, bottom + 6.0], 1.0, BLACK, None);
            let s = label(v, xd);
            c.text(px as i64 - text_width(&s, SCALE) as i64 / 2, bottom as i64 + 10, &s, SCALE, BLACK);
        }
        let xl = &self.x_label;
        let centre = (f.left + right) as i64 / 2;
        c.text(centre - text_width(xl, SCALE) as i64 / 2, bottom as i64 + 10 + LINE, xl, SCALE, BLACK);
        let (yt, yd) = ticks(0.0, y_max);
        for v in yt {
            let py = f.py(v);
            c.line([f.left - 7.0, py], [f.left - 1.0, py], 1.0, BLACK, None);
            let s = label(v, yd);
            c.text(f.left as i64 - 12 - text_width(&s, SCALE) as i64, py as i64 - 7, &s, SCALE, BLACK);
        }
        c.text(f.left as i64 - LEFT as i64 + 8, f.top as i64 - LINE - 4, &self.y_label, SCALE, BLACK);
        for (k, line) in self.title.iter().enumerate() {
            let w = text_width(line, SCALE) as i64;
            c.text(((width as i64 - w) / 2).max(4), 6 + k as i64 * LINE, line, SCALE, BLACK);
        }
        c
    }

    pub fn png(&self) -> Result<Vec<u8>> {
        self.draw().png()
    }
}
