//! The periodic channel (or torus) the foam lives in.
use super::Vec2;
use serde::{Deserialize, Serialize};

/// Integer periodic image offset, in units of the periods (x, y).
pub type Shift = [i32; 2];

/// Which wall a boundary vertex slides on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Wall {
    /// y = 0
    Bottom,
    /// y = width
    Top,
}

/// The domain: always periodic in x; in y either bounded by two free-slip walls or periodic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    /// Period in x.
    pub lx: f64,
    /// Walls at y = 0 and y = width, or period in y.
    pub y: YBoundary,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum YBoundary {
    Walls { width: f64 },
    Periodic { ly: f64 },
}

impl Domain {
    /// A channel of length `lx` (periodic) between walls at y = 0 and y = `width`.
    pub fn walls(lx: f64, width: f64) -> Self {
        Domain { lx, y: YBoundary::Walls { width } }
    }

    /// A torus of periods `lx` and `ly`.
    pub fn torus(lx: f64, ly: f64) -> Self {
        Domain { lx, y: YBoundary::Periodic { ly } }
    }

    /// Height of the domain (wall distance or y period).
    pub fn height(&self) -> f64 {
        match self.y {
            YBoundary::Walls { width } => width,
            YBoundary::Periodic { ly } => ly,
        }
    }

    /// Area available to the foam (before any obstacle).
    pub fn area(&self) -> f64 {
        self.lx * self.height()
    }

    /// Offset vector of a periodic image. The y part is zero for a walled channel.
    pub fn offset(&self, s: Shift) -> Vec2 {
        let ly = match self.y {
            YBoundary::Walls { .. } => 0.0,
            YBoundary::Periodic { ly } => ly,
        };
        Vec2::new(s[0] as f64 * self.lx, s[1] as f64 * ly)
    }

    /// y coordinate of a wall.
    pub fn wall_y(&self, wall: Wall) -> f64 {
        match (wall, self.y) {
            (Wall::Bottom, _) => 0.0,
            (Wall::Top, YBoundary::Walls { width }) => width,
            (Wall::Top, YBoundary::Periodic { ly }) => ly,
        }
    }

    /// The integer periods `s` with `actual + offset(s) = target`, for two points known to be
    /// periodic images of each other up to round-off.
    pub fn shift_between(&self, target: Vec2, actual: Vec2) -> Shift {
        let d = target - actual;
        let sy = match self.y {
            YBoundary::Periodic { ly } => (d.y / ly).round() as i32,
            YBoundary::Walls { .. } => 0,
        };
        [(d.x / self.lx).round() as i32, sy]
    }

    pub fn is_periodic_y(&self) -> bool {
        matches!(self.y, YBoundary::Periodic { .. })
    }

    /// The shift that brings `p` into the fundamental cell `[0, lx) x [0, ly)` (y only when periodic).
    pub fn wrap_shift(&self, p: Vec2) -> Shift {
        let sx = (p.x / self.lx).floor() as i32;
        let sy = match self.y {
            YBoundary::Periodic { ly } => (p.y / ly).floor() as i32,
            YBoundary::Walls { .. } => 0,
        };
        [sx, sy]
    }
}

pub fn add(a: Shift, b: Shift) -> Shift {
    [a[0] + b[0], a[1] + b[1]]
}

pub fn neg(a: Shift) -> Shift {
    [-a[0], -a[1]]
}
