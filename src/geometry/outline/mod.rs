//! Obstacle outlines: closed, tangent-continuous, counter-clockwise chains of circular arcs and
//! straight segments, so that every boundary integral has a closed form.
//!
//! Conventions:
//! - An [`Outline`] is parametrised by arc length `s` from the start of its first piece, running
//!   counter-clockwise; every function of `s` takes it modulo the perimeter.
//! - The outward normal is the unit tangent rotated by -90 degrees (`(t_y, -t_x)`), the signed
//!   curvature is `+1/r` on a counter-clockwise (convex) arc, `-1/r` on a clockwise (concave) arc
//!   and 0 on a segment.
//! - At a joint between pieces the functions of `s` use the piece that starts there
//!   (right-continuous); position and tangent are continuous, the curvature jumps.
//! - Areas of partial arcs use `r^2 (sigma - sin sigma) / 2` with a series below |sigma| = 1, so
//!   short contacts keep all their digits.
//!
//! This file holds the validated chain and what is read off it (areas, points, the inside test);
//! `piece` one segment or arc, `contact` the contact integrals, `shapes` the shapes catalogue.

mod contact;
mod piece;
mod shapes;

pub use piece::Piece;
pub use shapes::{Shape, build, ellipse_deviation};

use super::Vec2;
use super::arc::cross;
use piece::{adjacent_other_intersections, carrier_intersections, same_circle, sigma_minus_sin, unit};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Closure tolerance between consecutive pieces, relative to the outline's size (see [`Outline::new`]).
pub const CLOSURE_TOLERANCE: f64 = 1e-12;
/// Largest allowed angle (radians) between the end tangent of a piece and the start tangent of the next.
pub const TANGENT_TOLERANCE: f64 = 1e-9;

/// What is wrong with a chain of pieces.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OutlineError {
    /// No pieces at all.
    #[error("an outline needs at least one piece")]
    Empty,
    /// Piece `index` has zero length, a non-positive radius, a sweep outside `(0, 2 pi)` in
    /// magnitude, or non-finite data.
    #[error("piece {index} is degenerate: {what}")]
    Degenerate { index: usize, what: String },
    /// Piece `index` ends `gap` away from the start of piece `next`.
    #[error("open chain: piece {index} ends {gap:e} away from the start of piece {next}")]
    Open { index: usize, next: usize, gap: f64 },
    /// The tangent turns by `angle` (radians, > `TANGENT_TOLERANCE`) from piece `index` to `next`.
    #[error("kink: the tangent turns by {angle:e} rad between piece {index} and piece {next}")]
    Kink { index: usize, next: usize, angle: f64 },
    /// The enclosed signed area of a chain that does not cross itself is negative.
    #[error(
        "the chain runs clockwise (signed area {area:e}); outlines must run counter-clockwise (reverse the order \
         of the pieces and the direction of each)"
    )]
    Clockwise { area: f64 },
    /// Pieces `first < second` meet at `(x, y)` away from their shared joint (if any).
    #[error("the chain crosses itself: piece {first} meets piece {second} at ({x}, {y})")]
    SelfIntersecting { first: usize, second: usize, x: f64, y: f64 },
    /// [`build`] was given impossible shape parameters.
    #[error("impossible shape: {0}")]
    Shape(String),
}

/// A validated obstacle outline (see the module docs for conventions).
#[derive(Clone, Debug, PartialEq)]
pub struct Outline {
    pieces: Vec<Piece>,
    /// `cumulative[i]` = arc length at the start of piece `i`; `cumulative[n]` = perimeter.
    cumulative: Vec<f64>,
    /// Exact bounding box `(min, max)`, kept so that [`Outline::contains`] rejects far points in O(1).
    bbox: (Vec2, Vec2),
}

/// Exact axis-aligned bounding box `(min, max)` of a chain, including arc extrema.
fn exact_bounds(pieces: &[Piece]) -> (Vec2, Vec2) {
    let (mut lo, mut hi) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(-f64::INFINITY));
    for p in pieces {
        for q in [p.start(), p.end()] {
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        if let Piece::Arc { centre, radius, .. } = *p {
            for k in 0..4 {
                let dir = unit(k as f64 * FRAC_PI_2);
                let q = centre + dir * radius;
                if p.contains(q, 0.0) {
                    lo = lo.inf(&q);
                    hi = hi.sup(&q);
                }
            }
        }
    }
    (lo, hi)
}

impl Outline {
    /// Validate a chain and build the outline. Checks, in order:
    /// - non-degenerate pieces (finite, positive length, positive radius, `0 < |sweep| < 2 pi`);
    /// - closed: each piece ends within `CLOSURE_TOLERANCE * scale` of the next one's start, where
    ///   `scale` = max(bounding-box diagonal of the end points, largest coordinate magnitude);
    /// - tangent-continuous to `TANGENT_TOLERANCE` rad at every joint;
    /// - not self-intersecting: every pair of pieces is intersected exactly (line/circle algebra;
    ///   for adjacent pieces the shared joint is deflated out, so tangent joints are not reported);
    /// - counter-clockwise (positive exact area). Checked last: a chain that crosses itself (a
    ///   figure eight) has no orientation, and its signed area says nothing.
    ///
    /// Errors name the piece index(es) and the defect.
    pub fn new(pieces: Vec<Piece>) -> Result<Outline, OutlineError> {
        let n = pieces.len();
        if n == 0 {
            return Err(OutlineError::Empty);
        }
        let (mut lo, mut hi, mut big) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(-f64::INFINITY), 0.0f64);
        for (index, p) in pieces.iter().enumerate() {
            let bad = |what: &str| Err(OutlineError::Degenerate { index, what: what.to_string() });
            match *p {
                Piece::Segment { from, to } => {
                    if !(from.iter().chain(to.iter()).all(|x| x.is_finite())) {
                        return bad("non-finite end point");
                    }
                    if (to - from).norm() <= 1e-14 * (from.norm() + to.norm()).max(f64::MIN_POSITIVE) {
                        return bad("zero-length segment");
                    }
                }
                Piece::Arc { centre, radius, start_angle, sweep } => {
                    if !(centre.iter().all(|x| x.is_finite()) && start_angle.is_finite() && sweep.is_finite()) {
                        return bad("non-finite arc parameter");
                    }
                    if !(radius > 0.0 && radius.is_finite()) {
                        return bad("radius must be positive and finite");
                    }
                    if sweep == 0.0 || sweep.abs() >= TAU {
                        return bad("sweep must satisfy 0 < |sweep| < 2 pi");
                    }
                }
            }
            for q in [p.start(), p.end()] {
                lo = lo.inf(&q);
                hi = hi.sup(&q);
                big = big.max(q.abs().max());
            }
        }
        let scale = (hi - lo).norm().max(big);
        let gap_tol = CLOSURE_TOLERANCE * scale;
        for i in 0..n {
            let j = (i + 1) % n;
            let gap = (pieces[i].end() - pieces[j].start()).norm();
            if gap > gap_tol {
                return Err(OutlineError::Open { index: i, next: j, gap });
            }
        }
        for i in 0..n {
            let j = (i + 1) % n;
            let t0 = pieces[i].tangent_at(pieces[i].length());
            let t1 = pieces[j].tangent_at(0.0);
            let angle = cross(t0, t1).atan2(t0.dot(&t1)).abs();
            if angle > TANGENT_TOLERANCE {
                return Err(OutlineError::Kink { index: i, next: j, angle });
            }
        }
        let outline = Outline::unchecked(pieces);
        outline.check_self_intersection(scale)?;
        let area = outline.area();
        if area <= 0.0 {
            return Err(OutlineError::Clockwise { area });
        }
        Ok(outline)
    }

    fn unchecked(pieces: Vec<Piece>) -> Outline {
        let mut cumulative = Vec::with_capacity(pieces.len() + 1);
        let mut s = 0.0;
        cumulative.push(0.0);
        for p in &pieces {
            s += p.length();
            cumulative.push(s);
        }
        let bbox = exact_bounds(&pieces);
        Outline { pieces, cumulative, bbox }
    }

    fn check_self_intersection(&self, scale: f64) -> Result<(), OutlineError> {
        let n = self.pieces.len();
        let eps = 1e-10 * scale;
        let joint_eps = 1e-9 * scale;
        for i in 0..n {
            for j in i + 1..n {
                let (p, q) = (&self.pieces[i], &self.pieces[j]);
                let adjacent_fwd = j == i + 1;
                let adjacent_back = i == 0 && j == n - 1;
                let mut joints = vec![];
                if adjacent_fwd {
                    joints.push(p.end());
                }
                if adjacent_back {
                    joints.push(q.end());
                }
                let candidates = if adjacent_fwd {
                    adjacent_other_intersections(p, q)
                } else if adjacent_back {
                    adjacent_other_intersections(q, p)
                } else if same_circle(p, q, eps) {
                    // Two arcs of one circle: they meet where an end of one lies on the other.
                    vec![p.start(), p.end(), q.start(), q.end()]
                } else {
                    carrier_intersections(p, q, eps)
                };
                for x in candidates {
                    if joints.iter().any(|jt| (x - jt).norm() <= joint_eps) {
                        continue;
                    }
                    if p.contains(x, eps) && q.contains(x, eps) {
                        return Err(OutlineError::SelfIntersecting { first: i, second: j, x: x.x, y: x.y });
                    }
                }
            }
        }
        Ok(())
    }

    /// The pieces, in order (counter-clockwise).
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Arc length at the start of piece `i` (`i = pieces().len()` gives the perimeter).
    pub fn piece_start(&self, i: usize) -> f64 {
        self.cumulative[i]
    }

    /// Piece index and local arc length of `s` (taken modulo the perimeter).
    pub fn locate(&self, s: f64) -> (usize, f64) {
        let p = self.perimeter();
        let s = s.rem_euclid(p);
        let n = self.pieces.len();
        // Last i with cumulative[i] <= s.
        let i = self.cumulative[..n].partition_point(|&c| c <= s).saturating_sub(1);
        (i, (s - self.cumulative[i]).min(self.pieces[i].length()))
    }

    /// Total length.
    pub fn perimeter(&self) -> f64 {
        *self.cumulative.last().unwrap()
    }

    /// `s` taken modulo the perimeter, in `[0, perimeter)`.
    pub fn wrap(&self, s: f64) -> f64 {
        let p = self.perimeter();
        let w = s.rem_euclid(p);
        // rem_euclid can round up to the perimeter itself.
        if w < p { w } else { 0.0 }
    }

    /// Origin used for the area sums (reduces cancellation far from the coordinate origin).
    fn origin(&self) -> Vec2 {
        self.pieces[0].start()
    }

    /// Exact enclosed area (Green's theorem per piece: a triangle from a reference point plus,
    /// for arcs, the signed circular segment `r^2 (sigma - sin sigma) / 2`).
    pub fn area(&self) -> f64 {
        let o = self.origin();
        self.pieces
            .iter()
            .map(|p| {
                let t = 0.5 * cross(p.start() - o, p.end() - o);
                match *p {
                    Piece::Segment { .. } => t,
                    Piece::Arc { radius, sweep, .. } => t + 0.5 * radius * radius * sigma_minus_sin(sweep),
                }
            })
            .sum()
    }

    /// Exact centroid of the enclosed region.
    pub fn centroid(&self) -> Vec2 {
        let o = self.origin();
        let mut area = 0.0;
        let mut moment = Vec2::zeros();
        for p in &self.pieces {
            let (a, b) = (p.start() - o, p.end() - o);
            let t = 0.5 * cross(a, b);
            area += t;
            moment += (a + b) * (t / 3.0);
            if let Piece::Arc { centre, radius, start_angle, sweep } = *p {
                // Circular segment: signed area S = r^2 (sigma - sin sigma)/2, centroid at
                // c + e_mid 4 r sin^3(sigma/2) / (3 (sigma - sin sigma)), so
                // S * centroid = S (c - o) + e_mid (2/3) r^3 sin^3(sigma/2).
                let s = 0.5 * radius * radius * sigma_minus_sin(sweep);
                area += s;
                let h = (0.5 * sweep).sin();
                moment += (centre - o) * s + unit(start_angle + 0.5 * sweep) * (2.0 / 3.0 * radius.powi(3) * h * h * h);
            }
        }
        o + moment / area
    }

    /// Position at arc length `s` (modulo the perimeter).
    pub fn point(&self, s: f64) -> Vec2 {
        let (i, t) = self.locate(s);
        self.pieces[i].point_at(t)
    }

    /// Unit tangent (counter-clockwise direction) at `s`.
    pub fn tangent(&self, s: f64) -> Vec2 {
        let (i, t) = self.locate(s);
        self.pieces[i].tangent_at(t)
    }

    /// Outward unit normal at `s`: the tangent rotated by -90 degrees.
    pub fn normal(&self, s: f64) -> Vec2 {
        let t = self.tangent(s);
        Vec2::new(t.y, -t.x)
    }

    /// Signed curvature at `s` (positive where convex), right-continuous at joints.
    pub fn curvature(&self, s: f64) -> f64 {
        let (i, _) = self.locate(s);
        self.pieces[i].curvature()
    }

    /// Second derivative of position in `s`: curvature times the inward normal.
    pub fn point_dd(&self, s: f64) -> Vec2 {
        let (i, t) = self.locate(s);
        let tg = self.pieces[i].tangent_at(t);
        Vec2::new(-tg.y, tg.x) * self.pieces[i].curvature()
    }

    /// Whether `p` lies strictly inside the outline: winding number of the exact pieces about `p`
    /// (a horizontal ray, arcs cut into y-monotone parts). Points on the boundary, to rounding,
    /// may go either way; points outside the bounding box are rejected at once.
    pub fn contains(&self, p: Vec2) -> bool {
        let (lo, hi) = self.bbox;
        if !(p.x > lo.x && p.x < hi.x && p.y > lo.y && p.y < hi.y) {
            return false;
        }
        // A simple ccw outline winds once about inside points and not at all about outside ones.
        self.pieces.iter().map(|piece| piece.winding(p)).sum::<i32>() != 0
    }

    /// Whether the circular arc from `a` with chord `chord` and half-angle `phi` (the films'
    /// convention, [`crate::geometry::arc::point_at`]) meets the outline anywhere but within
    /// `end_gap` of its two ends: exactly, by the intersections of its circle (or line) with each
    /// piece's. A film that crosses a part of the obstacle thinner than any spacing of samples
    /// along it (the tail of a thin aerofoil) meets the outline twice, where samples may all lie
    /// outside; a film ending on the outline meets it there only, and that end is left out.
    pub fn meets_arc(&self, a: Vec2, chord: Vec2, phi: f64, end_gap: f64) -> bool {
        let d = chord.norm();
        if !(d > 0.0) {
            return false;
        }
        let film = if phi.abs() < 1e-12 {
            Piece::Segment { from: a, to: a + chord }
        } else {
            let (centre, r) = crate::geometry::arc::centre(a, chord, phi);
            let start = a - centre;
            Piece::Arc { centre, radius: r.abs(), start_angle: start.y.atan2(start.x), sweep: 2.0 * phi }
        };
        let b = a + chord;
        // Lengths within round-off of the obstacle's size count as on a piece.
        let eps = 1e-12 * (self.bbox.1 - self.bbox.0).norm().max(d);
        self.pieces.iter().any(|piece| {
            !same_circle(&film, piece, eps)
                && carrier_intersections(&film, piece, eps).into_iter().any(|x| {
                    film.contains(x, eps)
                        && piece.contains(x, eps)
                        && (x - a).norm() > end_gap
                        && (x - b).norm() > end_gap
                })
        })
    }

    /// Distance from `p` to the outline, negative inside (nearest point by [`Outline::project`],
    /// sign by [`Outline::contains`]).
    pub fn signed_distance(&self, p: Vec2) -> f64 {
        let d = (self.point(self.project(p)) - p).norm();
        if self.contains(p) { -d } else { d }
    }

    /// The outline moved by `d`.
    pub fn translated(&self, d: Vec2) -> Outline {
        self.map(Vec2::zeros(), 0.0, 1.0, d)
    }

    /// The outline rotated by `angle` (ccw) about `about`.
    pub fn rotated(&self, angle: f64, about: Vec2) -> Outline {
        self.map(about, angle, 1.0, Vec2::zeros())
    }

    /// The outline scaled by `k > 0` about `about`. Panics unless `k` is positive and finite.
    pub fn scaled(&self, k: f64, about: Vec2) -> Outline {
        assert!(k > 0.0 && k.is_finite(), "scale factor must be positive, got {k}");
        self.map(about, 0.0, k, Vec2::zeros())
    }

    fn map(&self, about: Vec2, angle: f64, k: f64, shift: Vec2) -> Outline {
        Outline::unchecked(self.pieces.iter().map(|p| p.transformed(about, angle, k, shift)).collect())
    }

    /// Exact axis-aligned bounding box `(min, max)`, including arc extrema.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        self.bbox
    }

    /// Arc length `s` in `[0, perimeter)` of the point of the outline closest to `p` (exact per
    /// piece; ties go to the first piece).
    pub fn project(&self, p: Vec2) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for (i, piece) in self.pieces.iter().enumerate() {
            let l = piece.length();
            let mut consider = |t: f64| {
                let d = (piece.point_at(t) - p).norm();
                if d < best.0 {
                    best = (d, self.cumulative[i] + t);
                }
            };
            match *piece {
                Piece::Segment { from, to } => {
                    let e = to - from;
                    consider(((p - from).dot(&e) / e.norm()).clamp(0.0, l));
                }
                Piece::Arc { centre, radius, start_angle, sweep } => {
                    consider(0.0);
                    consider(l);
                    let q = p - centre;
                    if q.norm() > 0.0 {
                        let a = q.y.atan2(q.x);
                        let t = ((a - start_angle) * sweep.signum()).rem_euclid(TAU);
                        if t <= sweep.abs() {
                            consider(t * radius);
                        }
                    }
                }
            }
        }
        best.1.rem_euclid(self.perimeter())
    }
}

#[cfg(test)]
mod tests {
    use super::shapes::{asymmetric_aerofoil, circle_pieces};
    use super::*;
    use crate::geometry::arc::rotate;
    use std::f64::consts::PI;

    /// Small deterministic generator (xorshift64*), uniform in [0, 1).
    pub(super) struct Rng(pub(super) u64);
    impl Rng {
        pub(super) fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    pub(super) const AREA: f64 = 0.03;

    pub(super) fn centre() -> Vec2 {
        Vec2::new(0.5, 0.4)
    }

    pub(super) fn all_shapes() -> Vec<(&'static str, Shape)> {
        vec![
            ("circle", Shape::Circle),
            ("hstadium", Shape::HorizontalStadium),
            ("vstadium", Shape::VerticalStadium),
            ("square", Shape::square()),
            ("diamond", Shape::diamond()),
            ("diamond-circle", Shape::DiamondCircle { corner_fraction: 0.125 }),
            ("symaero", Shape::SymmetricAerofoil { r1: 1.0, r2: 0.5, l: 3.0 }),
            ("symaero-eq", Shape::SymmetricAerofoil { r1: 1.0, r2: 1.0, l: 2.0 }),
            ("asymaero", Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.75, theta1: PI / 6.0 }),
            ("flat", Shape::flat_bottomed_figure_7b()),
            (
                "polygon",
                Shape::RoundedPolygon {
                    corners: vec![Vec2::new(0.0, 0.0), Vec2::new(3.0, -0.5), Vec2::new(4.0, 1.0), Vec2::new(1.0, 2.0)],
                    radius: 0.3,
                },
            ),
            ("ellipse", Shape::Ellipse { aspect: 2.0, tolerance: 1e-5 }),
        ]
    }

    pub(super) fn built(shape: &Shape) -> Outline {
        build(shape, AREA, centre(), 0.3).unwrap()
    }

    /// Points at `n + 1` uniformly spaced arc lengths over `[s0, s0 + len]`.
    pub(super) fn samples(o: &Outline, s0: f64, len: f64, n: usize) -> Vec<Vec2> {
        (0..=n).map(|k| o.point(s0 + len * k as f64 / n as f64)).collect()
    }

    /// Largest |curvature| of the outline.
    pub(super) fn kmax(o: &Outline) -> f64 {
        o.pieces().iter().map(|p| p.curvature().abs()).fold(0.0, f64::max)
    }

    pub(super) fn shoelace(ps: &[Vec2]) -> f64 {
        // Relative to the first point, so that far-away coordinates cost no digits.
        let o = ps[0];
        (0..ps.len()).map(|i| 0.5 * cross(ps[i] - o, ps[(i + 1) % ps.len()] - o)).sum()
    }

    /// Random contacts, half of them starting or ending near a joint or running across s = 0.
    pub(super) fn random_contacts(o: &Outline, rng: &mut Rng, count: usize) -> Vec<(f64, f64)> {
        let per = o.perimeter();
        let n = o.pieces().len();
        (0..count)
            .map(|k| match k % 4 {
                0 => (rng.next() * per, rng.next() * per),
                1 => (per - rng.next() * 0.3 * per, rng.next() * 0.3 * per), // across the start
                2 => {
                    let j = o.piece_start((rng.next() * n as f64) as usize % n);
                    (j - 0.01 * per * rng.next() - 1e-3 * per, j + 0.2 * per * rng.next() + 1e-3 * per)
                }
                _ => {
                    let sa = rng.next() * per;
                    (sa, sa + rng.next() * 0.05 * per)
                }
            })
            .collect()
    }

    /// Crossing-number test against a fine polygon through the outline's points (independent of
    /// the pieces).
    fn polygon_contains(ps: &[Vec2], p: Vec2) -> bool {
        let mut inside = false;
        for k in 0..ps.len() {
            let (a, b) = (ps[k], ps[(k + 1) % ps.len()]);
            if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                inside = !inside;
            }
        }
        inside
    }

    #[test]
    fn contains_agrees_with_a_fine_polygon() {
        let mut rng = Rng(41);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let n = 200_000;
            let ps = samples(&o, 0.0, o.perimeter(), n);
            let ps = &ps[..n];
            let (lo, hi) = o.bounds();
            let size = (hi - lo).norm();
            let (mut inside, mut total) = (0, 0);
            while total < 400 {
                let p = lo + (hi - lo).component_mul(&Vec2::new(rng.next(), rng.next())) * 1.2 - (hi - lo) * 0.1;
                // The polygon is within L^2 kmax / (8 n^2) ~ 1e-10 size of the outline.
                if (o.point(o.project(p)) - p).norm() < 1e-6 * size {
                    continue;
                }
                total += 1;
                let want = polygon_contains(ps, p);
                inside += want as usize;
                assert_eq!(o.contains(p), want, "{name}: {p:?}");
            }
            assert!(inside > 50, "{name}: only {inside} points inside");
            assert!(!o.contains(hi + Vec2::new(1.0, 0.0)) && !o.contains(lo - Vec2::new(0.0, 5.0)));
        }
    }

    #[test]
    fn contains_near_the_boundary_and_in_a_concave_notch() {
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let (lo, hi) = o.bounds();
            let size = (hi - lo).norm();
            for k in 0..997 {
                let s = o.perimeter() * k as f64 / 997.0;
                for delta in [1e-12, 1e-9, 1e-4] {
                    let (q, nrm) = (o.point(s), o.normal(s));
                    assert!(o.contains(q - nrm * (delta * size)), "{name}: {delta} inside at s = {s}");
                    assert!(!o.contains(q + nrm * (delta * size)), "{name}: {delta} outside at s = {s}");
                }
            }
        }
        // Bent stadium about the origin: inner (concave) arc radius 3, outer 4.5, caps radius 0.75
        // down to y = 3.75 cos(pi/6) - 0.75 ~ 2.50. The notch under the inner arc is outside even
        // though it lies within the bounding box and a ray from it crosses the right cap twice.
        let raw = Outline::new(asymmetric_aerofoil(3.0, 0.75, PI / 6.0).unwrap()).unwrap();
        let cases = [
            (Vec2::new(0.0, 2.9), false),
            (Vec2::new(0.0, 2.99), false),
            (Vec2::new(0.0, 3.01), true),
            (Vec2::new(0.0, 3.75), true),
            (Vec2::new(0.0, 4.49), true),
            (Vec2::new(0.0, 4.51), false),
            (Vec2::new(1.0, 2.7), false),
            (Vec2::new(1.875, 3.2476), true),
            (Vec2::new(1.875, 2.55), true),
            (Vec2::new(2.7, 3.25), false),
        ];
        assert!(raw.bounds().0.y < 2.9 && raw.bounds().1.y > 4.49);
        for &(p, want) in &cases {
            assert_eq!(raw.contains(p), want, "{p:?}");
            // The same under a rotation and shift of the outline.
            let about = Vec2::new(0.3, -0.2);
            let moved = raw.rotated(0.9, about).translated(Vec2::new(-1.0, 2.0));
            let q = about + rotate(p - about, 0.9) + Vec2::new(-1.0, 2.0);
            assert_eq!(moved.contains(q), want, "moved {p:?}");
        }
    }

    #[test]
    fn contains_on_rays_through_joints() {
        // At zero incidence the circle's joints are its extreme points and the rounded square has
        // horizontal sides: rays at the joints' heights must count each joint once and ignore the
        // horizontal sides. Truth: distance to the arcs' centres' hull (a point or a box) below R.
        for shape in [Shape::Circle, Shape::square()] {
            let o = build(&shape, AREA, centre(), 0.0).unwrap();
            let arcs: Vec<(Vec2, f64)> = o
                .pieces()
                .iter()
                .filter_map(|p| if let Piece::Arc { centre, radius, .. } = *p { Some((centre, radius)) } else { None })
                .collect();
            let (mut clo, mut chi) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(-f64::INFINITY));
            for &(c, _) in &arcs {
                clo = clo.inf(&c);
                chi = chi.sup(&c);
            }
            let r = arcs[0].1;
            let (lo, hi) = o.bounds();
            let mut heights: Vec<f64> = o.pieces().iter().map(|p| p.start().y).collect();
            heights.extend([lo.y + 1e-12 * r, hi.y - 1e-12 * r, centre().y]);
            for &y in &heights {
                for k in 0..=400 {
                    let p = Vec2::new(lo.x - 0.1 * r + (hi.x - lo.x + 0.2 * r) * k as f64 / 400.0, y);
                    let dist = (p - p.sup(&clo).inf(&chi)).norm() - r;
                    if dist.abs() < 1e-9 * r {
                        continue;
                    }
                    assert_eq!(o.contains(p), dist < 0.0, "{shape:?}: {p:?} at distance {dist:e}");
                }
            }
        }
    }

    /// `meets_arc` against dense sampling, for random films (straight and bent, long and short)
    /// around every shape: a film whose ends lie outside and whose dense samples go deeper than
    /// 1e-6 inside meets the outline; one whose samples all stay 1e-6 clear does not. Films that
    /// graze within 1e-6 are left out (the samples cannot tell).
    #[test]
    fn arcs_meet_the_outline_exactly_where_dense_samples_say() {
        let mut rng = Rng(0x5eed_ab1e);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let (lo, hi) = o.bounds();
            let size = (hi - lo).norm();
            let (mut met, mut clear) = (0, 0);
            for _ in 0..400 {
                let pick = |rng: &mut Rng| {
                    lo + (hi - lo).component_mul(&Vec2::new(rng.next(), rng.next())) * 1.6 - (hi - lo) * 0.3
                };
                let a = pick(&mut rng);
                let chord = pick(&mut rng) - a;
                let phi = (rng.next() - 0.5) * 2.0;
                if o.signed_distance(a) < 1e-6 || o.signed_distance(a + chord) < 1e-6 {
                    continue;
                }
                let deepest = (1..4000)
                    .map(|k| o.signed_distance(a + crate::geometry::arc::point_at(chord, phi, k as f64 / 4000.0)))
                    .fold(f64::INFINITY, f64::min);
                if deepest.abs() < 1e-6 * size {
                    continue;
                }
                let meets = o.meets_arc(a, chord, phi, 0.0);
                assert_eq!(meets, deepest < 0.0, "{name}: a {a:?} chord {chord:?} phi {phi}: deepest {deepest:e}");
                if meets { met += 1 } else { clear += 1 }
            }
            assert!(met > 20 && clear > 20, "{name}: {met} films meet it, {clear} clear");
        }
    }

    /// A straight film across the thin tail of an aerofoil, between any two of 32 samples along
    /// it, meets the outline; a film that ends on the outline, at right angles, meets it at that
    /// end only, which the end gap leaves out.
    #[test]
    fn a_film_across_a_thin_tail_meets_it_and_one_ending_on_the_outline_does_not() {
        let o = built(&Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.05, theta1: PI / 6.0 });
        let (lo, hi) = o.bounds();
        // The tail is the point of the outline furthest from its centroid.
        let c = o.centroid();
        let per = o.perimeter();
        let tail = (0..20000)
            .map(|k| o.point(per * k as f64 / 20000.0))
            .max_by(|p, q| (p - c).norm().total_cmp(&(q - c).norm()))
            .unwrap();
        let inward = (c - tail) / (c - tail).norm();
        let across = Vec2::new(-inward.y, inward.x);
        let at = tail + inward * 1e-4 * (hi - lo).norm();
        let span = 0.5 * (hi - lo).norm();
        // The tail midway between samples 15 and 16.
        let (a, chord) = (at - across * (2.0 * span * 15.5 / 32.0), across * 2.0 * span);
        let inside = (1..32).filter(|&k| o.contains(a + chord * (k as f64 / 32.0))).count();
        assert_eq!(inside, 0, "the test film should cross between the samples");
        assert!(o.meets_arc(a, chord, 0.0, 1e-9 * chord.norm()));
        assert!(o.meets_arc(a, chord, 0.05, 1e-9 * chord.norm()) || o.meets_arc(a, chord, -0.05, 1e-9 * chord.norm()));
        for k in 0..16 {
            let s = per * k as f64 / 16.0;
            let (p, n) = (o.point(s), o.normal(s));
            let chord = n * 0.2 * (hi - lo).norm();
            assert!(!o.meets_arc(p, chord, 0.0, 1e-9 * chord.norm()), "the film from s = {s} out along the normal");
            assert!(
                o.meets_arc(p, -chord, 0.0, 1e-9 * chord.norm()) || o.contains(p - chord * 0.5),
                "inward from s = {s}"
            );
        }
    }

    #[test]
    fn signed_distance_is_negative_inside() {
        let o = built(&Shape::Circle);
        let r = (AREA / PI).sqrt();
        let mut rng = Rng(43);
        for _ in 0..500 {
            let p = centre() + Vec2::new(rng.next() - 0.5, rng.next() - 0.5) * (6.0 * r);
            let want = (p - centre()).norm() - r;
            let got = o.signed_distance(p);
            assert!((got - want).abs() < 1e-15, "{p:?}: {got} vs {want}");
        }
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let per = o.perimeter();
            let min_radius = o.pieces().iter().map(|p| 1.0 / p.curvature().abs()).fold(f64::INFINITY, f64::min);
            for _ in 0..100 {
                let s = rng.next() * per;
                // Within the smallest radius of curvature the nearest point is the foot of the normal.
                for delta in [0.3 * min_radius, 1e-9 * min_radius, -1e-9 * min_radius, -0.3 * min_radius] {
                    let got = o.signed_distance(o.point(s) + o.normal(s) * delta);
                    assert!((got - delta).abs() < 1e-15 + 1e-12 * delta.abs(), "{name}: {got} vs {delta}");
                }
                let p = o.point(s) + Vec2::new(rng.next() - 0.5, rng.next() - 0.5) * min_radius;
                assert_eq!(o.signed_distance(p) < 0.0, o.contains(p), "{name}: sign at {p:?}");
            }
        }
    }

    #[test]
    fn normal_integral_over_a_contact_is_the_rotated_chord() {
        // Midpoint rule with 20000 nodes per contact; on smooth stretches the error is ~ L^3 k / n^2,
        // joint kinks in the curvature only cost O(h^2) per joint.
        let mut rng = Rng(3);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            for (sa, sb) in random_contacts(&o, &mut rng, 8) {
                let len = (sb - sa).rem_euclid(o.perimeter());
                let n = 100_000;
                let h = len / n as f64;
                let integral: Vec2 = (0..n).map(|k| o.normal(sa + (k as f64 + 0.5) * h) * h).sum();
                let c = o.point(sb) - o.point(sa);
                let rotated = Vec2::new(c.y, -c.x);
                // Midpoint rule: |n''| = k^2, error at most L h^2 kmax^2 / 24 (plus rounding).
                let tol = 2.0 * len * h * h * kmax(&o).powi(2) / 24.0 + 10.0 * n as f64 * f64::EPSILON * len;
                assert!((integral - rotated).norm() < tol, "{name}: {integral:?} vs {rotated:?}");
            }
        }
    }

    #[test]
    fn project_finds_points_on_and_off_the_outline() {
        let mut rng = Rng(13);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let per = o.perimeter();
            let min_radius = o.pieces().iter().map(|p| 1.0 / p.curvature().abs()).fold(f64::INFINITY, f64::min);
            for _ in 0..50 {
                let s = rng.next() * per;
                let diff = |t: f64| {
                    let d = (t - s).rem_euclid(per);
                    d.min(per - d)
                };
                assert!(diff(o.project(o.point(s))) < 1e-9 * per, "{name}: on");
                for delta in [0.3 * min_radius, -0.3 * min_radius] {
                    let p = o.point(s) + o.normal(s) * delta;
                    assert!(diff(o.project(p)) < 1e-9 * per, "{name}: off by {delta}");
                }
            }
        }
    }

    #[test]
    fn transformations_preserve_geometry() {
        let o = built(&Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.75, theta1: PI / 6.0 });
        let about = Vec2::new(-0.2, 1.0);
        let r = o.rotated(1.1, about);
        assert!((r.area() - o.area()).abs() < 1e-15 && (r.perimeter() - o.perimeter()).abs() < 1e-15);
        assert!((r.centroid() - (about + rotate(o.centroid() - about, 1.1))).norm() < 1e-14);
        let k = o.scaled(2.0, about);
        assert!((k.area() - 4.0 * o.area()).abs() < 1e-14);
        assert!((k.point(2.0 * 0.1) - (about + (o.point(0.1) - about) * 2.0)).norm() < 1e-14);
        let t = o.translated(Vec2::new(0.1, -0.3));
        assert!((t.centroid() - o.centroid() - Vec2::new(0.1, -0.3)).norm() < 1e-14);
        for x in [r, k, t] {
            Outline::new(x.pieces().to_vec()).unwrap();
        }
    }

    fn triangle(a: Vec2, b: Vec2, c: Vec2) -> Vec<Piece> {
        vec![Piece::Segment { from: a, to: b }, Piece::Segment { from: b, to: c }, Piece::Segment { from: c, to: a }]
    }

    #[test]
    fn validation_names_what_is_wrong() {
        let circle = circle_pieces(Vec2::new(0.2, 0.1), 0.5);
        assert!(Outline::new(circle.clone()).is_ok());
        // Open: a quarter arc moved.
        let mut open = circle.clone();
        if let Piece::Arc { centre, .. } = &mut open[2] {
            centre.x += 1e-9;
        }
        assert!(matches!(Outline::new(open), Err(OutlineError::Open { index: 1, next: 2, .. })));
        // Kink: a triangle is closed but not tangent-continuous.
        let tri = triangle(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0));
        assert!(matches!(Outline::new(tri), Err(OutlineError::Kink { index: 0, next: 1, .. })));
        // Clockwise: the circle run backwards.
        let cw: Vec<Piece> = circle
            .iter()
            .rev()
            .map(|p| match *p {
                Piece::Arc { centre, radius, start_angle, sweep } => {
                    Piece::Arc { centre, radius, start_angle: start_angle + sweep, sweep: -sweep }
                }
                s => s,
            })
            .collect();
        assert!(matches!(Outline::new(cw), Err(OutlineError::Clockwise { .. })));
        // Self-intersecting: the circle run twice (arcs 0 and 4 coincide) ...
        let twice: Vec<Piece> = circle.iter().chain(circle.iter()).copied().collect();
        assert!(matches!(Outline::new(twice), Err(OutlineError::SelfIntersecting { first: 0, .. })));
        // ... and a smooth figure eight (its loops turn opposite ways, signed area 0): it crosses
        // itself, which is what is reported, not a clockwise turn.
        let (h, c) = (std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::SQRT_2);
        let eight = vec![
            Piece::Segment { from: Vec2::new(-h, h), to: Vec2::new(h, -h) },
            Piece::Arc { centre: Vec2::new(c, 0.0), radius: 1.0, start_angle: -0.75 * PI, sweep: 1.5 * PI },
            Piece::Segment { from: Vec2::new(h, h), to: Vec2::new(-h, -h) },
            Piece::Arc { centre: Vec2::new(-c, 0.0), radius: 1.0, start_angle: -0.25 * PI, sweep: -1.5 * PI },
        ];
        assert!(Outline::unchecked(eight.clone()).area().abs() < 1e-12);
        assert!(matches!(Outline::new(eight), Err(OutlineError::SelfIntersecting { first: 0, second: 2, .. })));
        // ... and a bent stadium bent so far that its caps cross.
        let crossing = asymmetric_aerofoil(1.0, 0.5, 3.0).unwrap();
        match Outline::new(crossing) {
            Err(OutlineError::SelfIntersecting { first: 1, second: 3, .. }) => {}
            other => panic!("expected caps 1 and 3 to cross, got {other:?}"),
        }
        // Degenerate pieces.
        let mut zero = circle.clone();
        if let Piece::Arc { radius, .. } = &mut zero[3] {
            *radius = 0.0;
        }
        assert!(matches!(Outline::new(zero), Err(OutlineError::Degenerate { index: 3, .. })));
        assert!(matches!(Outline::new(vec![]), Err(OutlineError::Empty)));
        // Messages name the pieces.
        let msg = Outline::new(triangle(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("piece 0") && msg.contains("piece 1"), "{msg}");
    }
}
