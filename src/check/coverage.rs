//! What a recording exercises: the fewest-sided bubbles at the walls and at the obstacle, and the
//! most and least curved films. Not a check (nothing can fail here); the stability suite asserts
//! from it that its cases reach the shapes they are meant to (docs/stability.md).
use super::Where;
use foamproto::v1 as proto;
use serde::Serialize;

/// Bubbles of at most this many sides are counted, per boundary.
pub const FEW_SIDES: [u32; 2] = [3, 4];

/// The extremes over the frames checked. A bubble's sides are its films and its contacts with the
/// boundary (a wall bubble with two films has three sides).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Coverage {
    /// Fewest sides of a bubble touching a wall, and where first seen.
    pub fewest_sides_wall: Option<u32>,
    pub fewest_sides_wall_at: Option<Where>,
    /// Fewest sides of a bubble touching the obstacle.
    pub fewest_sides_obstacle: Option<u32>,
    pub fewest_sides_obstacle_at: Option<Where>,
    /// Bubble-frames with exactly 3 and exactly 4 sides touching a wall, and the obstacle.
    pub sided_wall: [u64; 2],
    pub sided_obstacle: [u64; 2],
    /// Largest `|phi|` of a film (radians; a semicircle is pi/2), and where.
    pub largest_half_angle: f64,
    pub largest_half_angle_at: Option<Where>,
    /// Smallest `|phi|` of a film (0 when a film is exactly straight).
    pub smallest_half_angle: Option<f64>,
}

impl Coverage {
    /// Take one frame's network (already checked for structure: the contact arrays are as long as
    /// the zeros of the sides say).
    pub(crate) fn observe(&mut self, iteration: u64, net: &proto::Network) {
        for (k, phi) in net.film_phi.iter().map(|p| p.abs()).enumerate() {
            if phi > self.largest_half_angle {
                self.largest_half_angle = phi;
                self.largest_half_angle_at = Some(Where { iteration, element: format!("film {k}") });
            }
            if self.smallest_half_angle.is_none_or(|s| phi < s) {
                self.smallest_half_angle = Some(phi);
            }
        }
        let (mut side, mut contact) = (0usize, 0usize);
        for (b, &count) in net.bubble_side_count.iter().enumerate() {
            let Some(sides) = net.bubble_sides.get(side..side + count as usize) else { return };
            side += count as usize;
            let (mut wall, mut obstacle) = (false, false);
            for _ in sides.iter().filter(|&&s| s == 0) {
                match net.contact_boundary.get(contact) {
                    Some(1 | 2) => wall = true,
                    Some(3) => obstacle = true,
                    _ => {}
                }
                contact += 1;
            }
            let at = || Some(Where { iteration, element: format!("bubble {b}") });
            let slot = FEW_SIDES.iter().position(|&n| n == count);
            if wall {
                if self.fewest_sides_wall.is_none_or(|n| count < n) {
                    (self.fewest_sides_wall, self.fewest_sides_wall_at) = (Some(count), at());
                }
                if let Some(i) = slot {
                    self.sided_wall[i] += 1;
                }
            }
            if obstacle {
                if self.fewest_sides_obstacle.is_none_or(|n| count < n) {
                    (self.fewest_sides_obstacle, self.fewest_sides_obstacle_at) = (Some(count), at());
                }
                if let Some(i) = slot {
                    self.sided_obstacle[i] += 1;
                }
            }
        }
    }

    /// One line for the text report.
    pub fn summary(&self) -> String {
        let fewest = |n: Option<u32>, at: &Option<Where>| match (n, at) {
            (Some(n), Some(w)) => format!("{n} (iteration {}, {})", w.iteration, w.element),
            _ => "none touches it".into(),
        };
        let largest = match &self.largest_half_angle_at {
            Some(w) => format!("{:.3} rad (iteration {}, {})", self.largest_half_angle, w.iteration, w.element),
            None => "no film".into(),
        };
        format!(
            "fewest sides at a wall {}, at the obstacle {}; bubble-frames with 3/4 sides at a wall {}/{}, at the obstacle {}/{}; largest |phi| {largest}, smallest {:.1e} rad",
            fewest(self.fewest_sides_wall, &self.fewest_sides_wall_at),
            fewest(self.fewest_sides_obstacle, &self.fewest_sides_obstacle_at),
            self.sided_wall[0],
            self.sided_wall[1],
            self.sided_obstacle[0],
            self.sided_obstacle[1],
            self.smallest_half_angle.unwrap_or(0.0),
        )
    }
}
