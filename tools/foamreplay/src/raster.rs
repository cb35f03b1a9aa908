//! A small RGB canvas for the pictures `field` writes: filled rectangles and polygons, thick
//! lines, arrows, ellipses and text in the bitmap font of [`crate::font`], encoded as PNG. Kept
//! here (a hundred lines) rather than pulling a drawing crate into the build.

use anyhow::{Context, Result};

use crate::font;

pub type Rgb = [u8; 3];

pub const WHITE: Rgb = [255, 255, 255];
pub const BLACK: Rgb = [0, 0, 0];

pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A white canvas.
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas { width, height, rgb: vec![255; width * height * 3] }
    }

    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let k = (y * self.width + x) * 3;
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }

    /// Sets a pixel; coordinates off the canvas are ignored.
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = (y as usize * self.width + x as usize) * 3;
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// Fills `[x, x + w) x [y, y + h)`.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        for yy in y.max(0)..(y + h).min(self.height as i64) {
            for xx in x.max(0)..(x + w).min(self.width as i64) {
                self.put(xx, yy, c);
            }
        }
    }

    /// A line `width` pixels thick (squares stamped along it), clipped to `clip` = `[x0, y0, x1,
    /// y1]` in pixels if given.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, c: Rgb, clip: Option<[f64; 4]>) {
        let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()) * 2.0).ceil().max(1.0) as usize;
        let r = (width / 2.0).max(0.5);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
            if !(x.is_finite() && y.is_finite()) {
                return;
            }
            if let Some([x0, y0, x1, y1]) = clip
                && (x < x0 || x > x1 || y < y0 || y > y1)
            {
                continue;
            }
            let (lo_x, hi_x) = ((x - r + 0.5).floor() as i64, (x + r - 0.5).ceil() as i64);
            let (lo_y, hi_y) = ((y - r + 0.5).floor() as i64, (y + r - 0.5).ceil() as i64);
            for yy in lo_y..=hi_y {
                for xx in lo_x..=hi_x {
                    self.put(xx, yy, c);
                }
            }
        }
    }

    pub fn polyline(&mut self, points: &[[f64; 2]], width: f64, c: Rgb, clip: Option<[f64; 4]>) {
        for w in points.windows(2) {
            self.line(w[0], w[1], width, c, clip);
        }
    }

    /// Fills the pixels whose centres lie inside a closed polygon (even-odd rule), within `clip`.
    pub fn fill_polygon(&mut self, poly: &[[f64; 2]], c: Rgb, clip: [f64; 4]) {
        if poly.len() < 3 {
            return;
        }
        let y_lo = poly.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min).max(clip[1]);
        let y_hi = poly.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max).min(clip[3]);
        if !(y_lo.is_finite() && y_hi.is_finite()) {
            return;
        }
        let mut xs = Vec::new();
        for y in (y_lo.floor() as i64).max(0)..=(y_hi.ceil() as i64).min(self.height as i64 - 1) {
            let yc = y as f64 + 0.5;
            xs.clear();
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                if (p[1] <= yc) != (q[1] <= yc) {
                    xs.push(p[0] + (yc - p[1]) / (q[1] - p[1]) * (q[0] - p[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let from = (pair[0] - 0.5).ceil().max(clip[0].ceil()) as i64;
                let to = (pair[1] - 0.5).floor().min(clip[2].floor() - 1.0) as i64;
                for x in from..=to {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// An arrow from `a` to `b` with a head of `head` pixels.
    pub fn arrow(&mut self, a: [f64; 2], b: [f64; 2], width: f64, head: f64, c: Rgb) {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if len.is_nan() || len <= 0.5 {
            self.put(a[0].round() as i64, a[1].round() as i64, c);
            return;
        }
        self.line(a, b, width, c, None);
        let h = head.min(0.5 * len);
        let (ux, uy) = (dx / len, dy / len);
        for side in [-1.0, 1.0] {
            // 25 degrees either side of the shaft.
            let (s, co) = (0.4226 * side, 0.9063);
            let back = [b[0] - h * (co * ux - s * uy), b[1] - h * (s * ux + co * uy)];
            self.line(b, back, width, c, None);
        }
    }

    /// The outline of an ellipse centred at `c` with semi-axes `a` along angle `theta` (radians,
    /// counter-clockwise on the canvas as seen, y pointing down in pixels) and `b` across it.
    pub fn ellipse(&mut self, c: [f64; 2], a: f64, b: f64, theta: f64, width: f64, colour: Rgb) {
        let n = ((a.max(b) * 0.8).ceil() as usize).clamp(12, 96);
        let (s, co) = theta.sin_cos();
        let pts: Vec<[f64; 2]> = (0..=n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                let (x, y) = (a * t.cos(), b * t.sin());
                [c[0] + co * x - s * y, c[1] - (s * x + co * y)]
            })
            .collect();
        self.polyline(&pts, width, colour, None);
    }

    /// Text with its top-left corner at `(x, y)`, each font pixel `scale` pixels (descenders
    /// reach 2 font pixels lower).
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        for (k, ch) in text.chars().enumerate() {
            let left = x + (k * (font::WIDTH + 1) * scale) as i64;
            let y = y + (font::drop(ch) * scale) as i64;
            for (row, bits) in font::glyph(ch).iter().enumerate() {
                for col in 0..font::WIDTH {
                    if bits & (1 << (font::WIDTH - 1 - col)) != 0 {
                        let (px, py) = (left + (col * scale) as i64, y + (row * scale) as i64);
                        self.fill_rect(px, py, scale as i64, scale as i64, c);
                    }
                }
            }
        }
    }

    /// Encodes the canvas as an 8-bit RGB PNG.
    pub fn png(&self) -> Result<Vec<u8>> {
        png_bytes(self.width as u32, self.height as u32, &self.rgb)
    }
}

/// Width in pixels of `text` at `scale`.
pub fn text_width(text: &str, scale: usize) -> usize {
    let n = text.chars().count();
    if n == 0 { 0 } else { (n * (font::WIDTH + 1) - 1) * scale }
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
    fn polygon_fill_covers_pixel_centres_inside() {
        let mut c = Canvas::new(10, 10);
        c.fill_polygon(&[[2.0, 2.0], [8.0, 2.0], [8.0, 8.0], [2.0, 8.0]], BLACK, [0.0, 0.0, 10.0, 10.0]);
        let black = (0..10).flat_map(|y| (0..10).map(move |x| (x, y))).filter(|&(x, y)| c.pixel(x, y) == BLACK);
        // Pixel centres 2.5 ..= 7.5: a 6 x 6 block.
        assert_eq!(black.count(), 36);
        assert_eq!(c.pixel(2, 2), BLACK);
        assert_eq!(c.pixel(8, 8), WHITE);
    }

    #[test]
    fn text_is_drawn_where_asked() {
        let mut c = Canvas::new(20, 10);
        c.text(1, 1, "1", 1, BLACK);
        // '1' has its stem in column 2 of the glyph, rows 0..7.
        assert_eq!(c.pixel(3, 1), BLACK);
        assert_eq!(c.pixel(3, 7), BLACK);
        assert_eq!(c.pixel(10, 5), WHITE);
        assert_eq!(text_width("ab", 2), 22);
    }
}
