//! Point samples (a bubble's displacement, a link, an event) binned into the boxes of a map: a
//! sample belongs to the box holding its position, wrapped into the fundamental cell along the
//! periodic directions.

use crate::geometry::{Cell, P};

#[derive(Clone, Copy)]
pub struct Boxes {
    pub nx: usize,
    pub ny: usize,
    pub length: f64,
    pub width: f64,
    pub periodic_y: bool,
}

impl Boxes {
    pub fn new(cell: &Cell, periodic_y: bool, nx: usize, ny: usize) -> Boxes {
        Boxes { nx, ny, length: cell.length, width: cell.period_y, periodic_y }
    }

    /// The box holding `p` (x wrapped; y wrapped if periodic, else `None` outside the walls,
    /// where no foam is).
    pub fn index(&self, p: P) -> Option<usize> {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let x = p[0].rem_euclid(self.length);
        let y = if self.periodic_y { p[1].rem_euclid(self.width) } else { p[1] };
        if !(0.0..=self.width).contains(&y) {
            return None;
        }
        let i = ((x / self.length * self.nx as f64) as usize).min(self.nx - 1);
        let j = ((y / self.width * self.ny as f64) as usize).min(self.ny - 1);
        Some(j * self.nx + i)
    }

    /// `b - a` for the nearest image of `b` (x always periodic, y if the channel is).
    pub fn nearest(&self, a: P, b: P) -> P {
        let mut d = [b[0] - a[0], b[1] - a[1]];
        d[0] -= self.length * (d[0] / self.length).round();
        if self.periodic_y {
            d[1] -= self.width * (d[1] / self.width).round();
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_wrap_and_links_take_the_nearest_image() {
        let b = Boxes { nx: 4, ny: 2, length: 1.0, width: 0.5, periodic_y: false };
        assert_eq!(b.index([0.1, 0.1]), Some(0));
        assert_eq!(b.index([1.1, 0.3]), Some(4));
        assert_eq!(b.index([-0.1, 0.3]), Some(7));
        assert_eq!(b.index([0.5, 0.6]), None);
        assert_eq!(b.index([1.0, 0.5]), Some(4), "x = length wraps to 0, y = width is the top row");
        let d = b.nearest([0.95, 0.1], [0.05, 0.2]);
        assert!((d[0] - 0.1).abs() < 1e-15 && (d[1] - 0.1).abs() < 1e-15, "{d:?}");
    }
}
