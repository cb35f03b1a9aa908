//! One piece of an outline (a straight segment or a circular arc): its parametrisation by arc
//! length, its winding about a point, its image under a similarity, and where two pieces meet.

use super::super::Vec2;
use super::super::arc::{cross, rotate};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// One piece of an outline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Piece {
    /// Straight segment from `from` to `to`.
    Segment { from: Vec2, to: Vec2 },
    /// Circular arc: points `centre + radius (cos a, sin a)` for `a` from `start_angle` to
    /// `start_angle + sweep`; `sweep > 0` runs counter-clockwise (convex on a ccw outline),
    /// `sweep < 0` clockwise (concave). `0 < |sweep| < 2 pi`.
    Arc { centre: Vec2, radius: f64, start_angle: f64, sweep: f64 },
}

pub(super) fn unit(a: f64) -> Vec2 {
    Vec2::new(a.cos(), a.sin())
}

/// `sigma - sin(sigma)`, accurate near 0 (series below |sigma| = 1).
pub(super) fn sigma_minus_sin(sigma: f64) -> f64 {
    if sigma.abs() >= 1.0 {
        return sigma - sigma.sin();
    }
    // sum_{k>=1} (-1)^(k+1) sigma^(2k+1) / (2k+1)!
    let s2 = sigma * sigma;
    let mut term = sigma * s2 / 6.0;
    let mut sum = 0.0f64;
    let mut k = 1.0f64;
    while term.abs() > 1e-20 * sum.abs().max(f64::MIN_POSITIVE) {
        sum += term;
        term *= -s2 / ((2.0 * k + 2.0) * (2.0 * k + 3.0));
        k += 1.0;
    }
    sum
}

/// Winding contribution (+1 up, -1 down, 0 none) of a y-monotone piece of boundary running from
/// height `y0` to `y1` to the horizontal ray from a point at height `py` towards +x; `right_of`
/// says whether the piece crosses that height to the right of the point. Half-open in y, so a
/// ray through a joint counts the joint once.
fn ray_crossing(y0: f64, y1: f64, py: f64, right_of: impl FnOnce() -> bool) -> i32 {
    if (y0 > py) == (y1 > py) || !right_of() {
        0
    } else if y1 > py {
        1
    } else {
        -1
    }
}

impl Piece {
    /// Start point.
    pub fn start(&self) -> Vec2 {
        match *self {
            Piece::Segment { from, .. } => from,
            Piece::Arc { centre, radius, start_angle, .. } => centre + unit(start_angle) * radius,
        }
    }

    /// End point.
    pub fn end(&self) -> Vec2 {
        match *self {
            Piece::Segment { to, .. } => to,
            Piece::Arc { centre, radius, start_angle, sweep } => centre + unit(start_angle + sweep) * radius,
        }
    }

    /// Arc length of the piece.
    pub fn length(&self) -> f64 {
        match *self {
            Piece::Segment { from, to } => (to - from).norm(),
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Signed curvature (`+1/r` ccw arc, `-1/r` cw arc, 0 segment).
    pub fn curvature(&self) -> f64 {
        match *self {
            Piece::Segment { .. } => 0.0,
            Piece::Arc { radius, sweep, .. } => sweep.signum() / radius,
        }
    }

    /// Point at local arc length `t` in `[0, length]`.
    pub fn point_at(&self, t: f64) -> Vec2 {
        match *self {
            Piece::Segment { from, to } => {
                let l = (to - from).norm();
                from + (to - from) * (t / l)
            }
            Piece::Arc { centre, radius, start_angle, sweep } => {
                centre + unit(start_angle + sweep.signum() * t / radius) * radius
            }
        }
    }

    /// Unit tangent (direction of travel) at local arc length `t`.
    pub fn tangent_at(&self, t: f64) -> Vec2 {
        match *self {
            Piece::Segment { from, to } => (to - from) / (to - from).norm(),
            Piece::Arc { radius, start_angle, sweep, .. } => {
                let a = start_angle + sweep.signum() * t / radius;
                Vec2::new(-a.sin(), a.cos()) * sweep.signum()
            }
        }
    }

    /// `point_at(t + step) - point_at(t)` from the piece's own parameters (no subtraction of
    /// nearby points, so a short chord keeps its relative accuracy).
    pub(super) fn chord(&self, t: f64, step: f64) -> Vec2 {
        match *self {
            Piece::Segment { from, to } => (to - from) * (step / (to - from).norm()),
            Piece::Arc { radius, start_angle, sweep, .. } => {
                let sigma = sweep.signum() * step / radius;
                let mid = start_angle + sweep.signum() * t / radius + 0.5 * sigma;
                Vec2::new(-mid.sin(), mid.cos()) * (2.0 * radius * (0.5 * sigma).sin())
            }
        }
    }

    /// Winding contribution of the piece to the ray from `p` towards +x (see [`ray_crossing`]).
    /// Arcs are cut at their highest and lowest points into y-monotone parts; on each part the
    /// crossing lies right of `p` by a side-of-circle test, so no intersection is computed.
    pub(super) fn winding(&self, p: Vec2) -> i32 {
        match *self {
            Piece::Segment { from, to } => {
                ray_crossing(from.y, to.y, p.y, || cross(to - from, p - from) * (to.y - from.y) > 0.0)
            }
            Piece::Arc { centre, radius, start_angle, sweep } => {
                let end_angle = start_angle + sweep;
                // (angle, y) at the ends of the monotone parts, in the order of travel; |sweep| < 2 pi
                // leaves room for at most two extrema inside.
                let mut cuts = [(start_angle, self.start().y); 4];
                let mut count = 1;
                let (lo, hi) = (start_angle.min(end_angle), start_angle.max(end_angle));
                let mut k = ((lo - FRAC_PI_2) / PI).floor() + 1.0;
                while FRAC_PI_2 + k * PI < hi && count < 3 {
                    let top = k.rem_euclid(2.0) == 0.0;
                    cuts[count] = (FRAC_PI_2 + k * PI, centre.y + if top { radius } else { -radius });
                    count += 1;
                    k += 1.0;
                }
                if sweep < 0.0 {
                    cuts[1..count].reverse();
                }
                cuts[count] = (end_angle, self.end().y);
                let inside = (p - centre).norm() < radius;
                let left_of_centre = p.x < centre.x;
                (0..count)
                    .map(|j| {
                        let ((a0, y0), (a1, y1)) = (cuts[j], cuts[j + 1]);
                        // Right half: crossing at x = cx + sqrt(r^2 - dy^2); left half: cx - sqrt(..).
                        let right_half = (0.5 * (a0 + a1)).cos() > 0.0;
                        ray_crossing(y0, y1, p.y, || {
                            if right_half { left_of_centre || inside } else { left_of_centre && !inside }
                        })
                    })
                    .sum()
            }
        }
    }

    /// The piece with every point mapped by `p -> about + k R(angle) (p - about)`, `k > 0`.
    pub(super) fn transformed(&self, about: Vec2, angle: f64, k: f64, shift: Vec2) -> Piece {
        let map = |p: Vec2| about + rotate(p - about, angle) * k + shift;
        match *self {
            Piece::Segment { from, to } => Piece::Segment { from: map(from), to: map(to) },
            Piece::Arc { centre, radius, start_angle, sweep } => {
                Piece::Arc { centre: map(centre), radius: radius * k, start_angle: start_angle + angle, sweep }
            }
        }
    }

    /// Whether `p` (assumed on the underlying line or circle) lies within the piece, with
    /// tolerance `eps` in length.
    pub(super) fn contains(&self, p: Vec2, eps: f64) -> bool {
        match *self {
            Piece::Segment { from, to } => {
                let e = to - from;
                let l = e.norm();
                let u = (p - from).dot(&e) / l;
                u >= -eps && u <= l + eps
            }
            Piece::Arc { centre, radius, start_angle, sweep } => {
                let q = p - centre;
                let a = q.y.atan2(q.x);
                let t = ((a - start_angle) * sweep.signum()).rem_euclid(TAU);
                let ea = eps / radius;
                t <= sweep.abs() + ea || t >= TAU - ea
            }
        }
    }
}

/// Points where the underlying line/circle of two pieces meet (not yet filtered by the pieces'
/// extents). Coincident carriers are handled by the caller.
pub(super) fn carrier_intersections(p: &Piece, q: &Piece, eps: f64) -> Vec<Vec2> {
    match (*p, *q) {
        (Piece::Segment { from: a, to: b }, Piece::Segment { from: c, to: d }) => {
            let e = b - a;
            let f = d - c;
            let den = cross(e, f);
            if den.abs() <= 1e-14 * e.norm() * f.norm() {
                // Parallel: collinear overlap gives the overlap's end points.
                let el = e.norm();
                if (cross(e, c - a) / el).abs() > eps {
                    return vec![];
                }
                let u = |x: Vec2| (x - a).dot(&e) / (el * el);
                let (uc, ud) = (u(c), u(d));
                let lo = uc.min(ud).max(0.0);
                let hi = uc.max(ud).min(1.0);
                if lo <= hi + eps / el { vec![a + e * lo, a + e * hi] } else { vec![] }
            } else {
                let u = cross(c - a, f) / den;
                vec![a + e * u]
            }
        }
        (Piece::Segment { from, to }, Piece::Arc { centre, radius, .. })
        | (Piece::Arc { centre, radius, .. }, Piece::Segment { from, to }) => {
            let e = (to - from) / (to - from).norm();
            let w = from - centre;
            // |w + u e|^2 = r^2: u^2 + 2 (w.e) u + |w|^2 - r^2 = 0
            let bh = w.dot(&e);
            let foot = from - e * bh;
            let dist = cross(e, w).abs();
            if dist > radius + eps {
                return vec![];
            }
            let half = (radius * radius - dist * dist).max(0.0).sqrt();
            vec![foot + e * half, foot - e * half]
        }
        (Piece::Arc { centre: c1, radius: r1, .. }, Piece::Arc { centre: c2, radius: r2, .. }) => {
            let d = (c2 - c1).norm();
            if d > r1 + r2 + eps || d < (r1 - r2).abs() - eps || d == 0.0 {
                return vec![];
            }
            let u = (c2 - c1) / d;
            let a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
            let h = (r1 * r1 - a * a).max(0.0).sqrt();
            let m = c1 + u * a;
            let w = Vec2::new(-u.y, u.x);
            vec![m + w * h, m - w * h]
        }
    }
}

/// Intersections of two pieces that share the joint `joint` (adjacent, tangent-continuous): the
/// joint itself is a known intersection, so the other one is found without cancellation.
pub(super) fn adjacent_other_intersections(p: &Piece, q: &Piece) -> Vec<Vec2> {
    let joint = p.end();
    match (*p, *q) {
        (Piece::Segment { .. }, Piece::Segment { .. }) => vec![],
        (Piece::Segment { from, to }, Piece::Arc { centre, .. })
        | (Piece::Arc { centre, .. }, Piece::Segment { from, to }) => {
            // Roots u of |joint + u e - c|^2 = r^2 sum to -2 e.(joint - c); one is 0.
            let e = (to - from) / (to - from).norm();
            vec![joint - e * (2.0 * e.dot(&(joint - centre)))]
        }
        (
            Piece::Arc { centre: c1, radius: r1, sweep: s1, .. },
            Piece::Arc { centre: c2, radius: r2, sweep: s2, .. },
        ) => {
            let d = (c2 - c1).norm();
            if d <= 1e-12 * (r1 + r2) && (r1 - r2).abs() <= 1e-12 * (r1 + r2) {
                // Same circle, same direction: they overlap iff together they wrap round.
                if s1.abs() + s2.abs() > TAU { vec![p.start()] } else { vec![] }
            } else {
                // The other intersection is the mirror image of the joint in the line of centres.
                let u = (c2 - c1) / d;
                let v = joint - c1;
                vec![c1 + u * (2.0 * v.dot(&u)) - v]
            }
        }
    }
}

pub(super) fn same_circle(p: &Piece, q: &Piece, eps: f64) -> bool {
    match (*p, *q) {
        (Piece::Arc { centre: c1, radius: r1, .. }, Piece::Arc { centre: c2, radius: r2, .. }) => {
            (c1 - c2).norm() <= eps && (r1 - r2).abs() <= eps
        }
        _ => false,
    }
}
