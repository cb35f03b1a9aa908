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

use super::Vec2;
use super::arc::{cross, rotate};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Closure tolerance between consecutive pieces, relative to the outline's size (see [`Outline::new`]).
pub const CLOSURE_TOLERANCE: f64 = 1e-12;
/// Largest allowed angle (radians) between the end tangent of a piece and the start tangent of the next.
pub const TANGENT_TOLERANCE: f64 = 1e-9;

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

fn unit(a: f64) -> Vec2 {
    Vec2::new(a.cos(), a.sin())
}

/// `sigma - sin(sigma)`, accurate near 0 (series below |sigma| = 1).
fn sigma_minus_sin(sigma: f64) -> f64 {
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

/// `4 sin^3(sigma/2) - 3 cos(sigma/2) (sigma - sin sigma)`: a circular segment of radius `r` and
/// signed angle `sigma` has first moment `r^3 / 6` times this about its chord midpoint, along the
/// mid-radius. The closed form cancels like `sigma^5 / 40`, so below |sigma| = 2 a series is used.
fn segment_moment_defect(sigma: f64) -> f64 {
    let h = 0.5 * sigma;
    if sigma.abs() >= 2.0 {
        return 4.0 * h.sin().powi(3) - 3.0 * h.cos() * (sigma - sigma.sin());
    }
    // It equals 9/2 sin h + 1/2 sin 3h - 6 h cos h, whose h and h^3 terms vanish exactly:
    // sum_{k>=2} (-1)^k [(9 + 3^(2k+1))/2 - 6 (2k+1)] h^(2k+1) / (2k+1)!. The bracketed
    // coefficients over (2k+1)! fall off fast (0.8, 0.21, 0.027, ...), so no digits are lost.
    let h2 = h * h;
    let mut power = h2 * h2 * h / 120.0; // h^(2k+1) / (2k+1)!
    let mut three = 243.0f64; // 3^(2k+1)
    let mut sign = 1.0;
    let mut sum = 0.0f64;
    for k in 2..40 {
        let m = (2 * k + 1) as f64;
        let term = sign * (0.5 * (9.0 + three) - 6.0 * m) * power;
        sum += term;
        if term.abs() <= 1e-20 * sum.abs() {
            break;
        }
        power *= h2 / ((m + 1.0) * (m + 2.0));
        three *= 9.0;
        sign = -sign;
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
    fn chord(&self, t: f64, step: f64) -> Vec2 {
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
    fn winding(&self, p: Vec2) -> i32 {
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
    fn transformed(&self, about: Vec2, angle: f64, k: f64, shift: Vec2) -> Piece {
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
    fn contains(&self, p: Vec2, eps: f64) -> bool {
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
    /// The enclosed signed area is not positive.
    #[error("the chain is clockwise (signed area {area:e}); outlines must be counter-clockwise")]
    Clockwise { area: f64 },
    /// Pieces `first < second` meet at `(x, y)` away from their shared joint (if any).
    #[error("self-intersecting: piece {first} meets piece {second} at ({x}, {y})")]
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

/// Points where the underlying line/circle of two pieces meet (not yet filtered by the pieces'
/// extents). Coincident carriers are handled by the caller.
fn carrier_intersections(p: &Piece, q: &Piece, eps: f64) -> Vec<Vec2> {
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
fn adjacent_other_intersections(p: &Piece, q: &Piece) -> Vec<Vec2> {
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

fn same_circle(p: &Piece, q: &Piece, eps: f64) -> bool {
    match (*p, *q) {
        (Piece::Arc { centre: c1, radius: r1, .. }, Piece::Arc { centre: c2, radius: r2, .. }) => {
            (c1 - c2).norm() <= eps && (r1 - r2).abs() <= eps
        }
        _ => false,
    }
}

impl Outline {
    /// Validate a chain and build the outline. Checks, in order:
    /// - non-degenerate pieces (finite, positive length, positive radius, `0 < |sweep| < 2 pi`);
    /// - closed: each piece ends within `CLOSURE_TOLERANCE * scale` of the next one's start, where
    ///   `scale` = max(bounding-box diagonal of the end points, largest coordinate magnitude);
    /// - tangent-continuous to `TANGENT_TOLERANCE` rad at every joint;
    /// - counter-clockwise (positive exact area);
    /// - not self-intersecting: every pair of pieces is intersected exactly (line/circle algebra;
    ///   for adjacent pieces the shared joint is deflated out, so tangent joints are not reported).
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
        let area = outline.area();
        if area <= 0.0 {
            return Err(OutlineError::Clockwise { area });
        }
        outline.check_self_intersection(scale)?;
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

    /// Area of the region bounded by the outline stretch from `s_a` forward (ccw) to `s_b` (it
    /// runs across the start point when `s_b < s_a` modulo the perimeter) and the chord from
    /// `point(s_b)` back to `point(s_a)`, with its gradient and Hessian in `(s_a, s_b)`.
    ///
    /// Positive when the stretch bulges to the right of the chord direction
    /// `point(s_a) -> point(s_b)` (the outward side for a convex ccw outline). Equal `s_a`, `s_b`
    /// (modulo the perimeter) give an empty stretch (0). With `c = p_b - p_a`:
    /// `dA/ds_a = cross(c, t_a)/2`, `dA/ds_b = cross(c, t_b)/2`,
    /// `d2A/ds_a2 = cross(c, p''_a)/2`, `d2A/ds_b2 = cross(c, p''_b)/2`,
    /// `d2A/ds_a ds_b = -cross(t_a, t_b)/2` (one-sided curvature at joints, as [`Outline::point_dd`]).
    pub fn contact_area(&self, s_a: f64, s_b: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let per = self.perimeter();
        let len = (s_b - s_a).rem_euclid(per);
        let (mut i, mut t0) = self.locate(s_a);
        let pa = self.pieces[i].point_at(t0);
        let mut area = 0.0;
        let mut remaining = len;
        let n = self.pieces.len();
        let mut steps = 0;
        while remaining > 0.0 && steps <= n {
            let piece = &self.pieces[i];
            let l = piece.length();
            let t1 = (t0 + remaining).min(l);
            let q0 = piece.point_at(t0);
            let q1 = piece.point_at(t1);
            area += 0.5 * cross(q0 - pa, q1 - pa);
            if let Piece::Arc { radius, sweep, .. } = *piece {
                let sigma = sweep.signum() * (t1 - t0) / radius;
                area += 0.5 * radius * radius * sigma_minus_sin(sigma);
            }
            remaining -= t1 - t0;
            i = (i + 1) % n;
            t0 = 0.0;
            steps += 1;
        }
        // Sign: Green's theorem gives the loop (stretch, chord back) ccw-positive, i.e. positive
        // for a stretch on the right of the chord; the integral above is that loop's area.
        let pb = self.point(s_b);
        let (ta, tb) = (self.tangent(s_a), self.tangent(s_b));
        let (dda, ddb) = (self.point_dd(s_a), self.point_dd(s_b));
        let c = pb - pa;
        let grad = [0.5 * cross(c, ta), 0.5 * cross(c, tb)];
        let off = -0.5 * cross(ta, tb);
        let hess = [[0.5 * cross(c, dda), off], [off, 0.5 * cross(c, ddb)]];
        (area, grad, hess)
    }

    /// First moment `integral of x dA` of the region of [`Outline::contact_area`] (same stretch,
    /// chord and sign: positive when the stretch bulges to the right of `p_a -> p_b`, so that
    /// moment / area is the region's centroid x), with its gradient and Hessian in `(s_a, s_b)`.
    ///
    /// The value is `x_a A + integral of (x - x_a) dA`, both parts summed over a fan from `p_a`:
    /// per piece a triangle plus, on arcs, the circular segment between the arc and its chord
    /// (moment about the chord midpoint by [`segment_moment_defect`]). The fan's corners are
    /// accumulated from per-piece chords, so a short stretch (area ~ l^3 kappa / 12) keeps its
    /// relative accuracy; across a joint, two nearly parallel chords meet and the rounding of the
    /// pieces' angles (eps |angle|) limits it to about eps |angle| / (l kappa). With `c = p_b - p_a`, by Green (`integral of x^2/2 dy`) and the chord's
    /// closed form: `dM/ds_a = cross(c, t_a)/2 (x_a + c_x/3)`, `dM/ds_b = cross(c, t_b)/2 (x_a + 2 c_x/3)`
    /// (the swept thin triangles' areas times their centroids' x), and differentiating once more
    /// (one-sided curvature at joints, as [`Outline::point_dd`]). Empty stretches give 0.
    pub fn contact_moment_x(&self, s_a: f64, s_b: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let per = self.perimeter();
        let len = (s_b - s_a).rem_euclid(per);
        let (mut i, mut t0) = self.locate(s_a);
        let pa = self.pieces[i].point_at(t0);
        let n = self.pieces.len();
        // `w`: current fan corner relative to p_a; moments are about x = x_a.
        let mut w = Vec2::zeros();
        let (mut area, mut moment) = (0.0, 0.0);
        let mut remaining = len;
        let mut steps = 0;
        while remaining > 0.0 && steps <= n {
            let piece = &self.pieces[i];
            // Local lengths are taken as differences of `s` only once, so sigma keeps its digits.
            let step = remaining.min(piece.length() - t0);
            let d = piece.chord(t0, step);
            let triangle = 0.5 * cross(w, d);
            area += triangle;
            moment += triangle * (2.0 * w.x + d.x) / 3.0;
            if let Piece::Arc { radius, start_angle, sweep, .. } = *piece {
                let sigma = sweep.signum() * step / radius;
                let mid = start_angle + sweep.signum() * t0 / radius + 0.5 * sigma;
                let segment = 0.5 * radius * radius * sigma_minus_sin(sigma);
                area += segment;
                moment += segment * (w.x + 0.5 * d.x) + mid.cos() * radius.powi(3) * segment_moment_defect(sigma) / 6.0;
            }
            w += d;
            remaining -= step;
            i = (i + 1) % n;
            t0 = 0.0;
            steps += 1;
        }
        // The accumulated chord is p_b - p_a without the cancellation of subtracting the points.
        let c = w;
        let (ta, tb) = (self.tangent(s_a), self.tangent(s_b));
        let (dda, ddb) = (self.point_dd(s_a), self.point_dd(s_b));
        let (xa, xb) = (pa.x + c.x / 3.0, pa.x + 2.0 * c.x / 3.0);
        let (ca, cb) = (cross(c, ta), cross(c, tb));
        let grad = [0.5 * ca * xa, 0.5 * cb * xb];
        let off = 0.5 * cross(tb, ta) * xa + ca * tb.x / 6.0;
        let hess =
            [[0.5 * cross(c, dda) * xa + ca * ta.x / 3.0, off], [off, 0.5 * cross(c, ddb) * xb + cb * tb.x / 3.0]];
        (pa.x * area + moment, grad, hess)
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

/// Obstacle shapes (REFERENCE section 1). Lengths may be given in any unit: [`build`] rescales.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Circle (four quarter arcs).
    Circle,
    /// Square of side 2R with semicircles of radius R left and right: H = 2R.
    HorizontalStadium,
    /// The same, standing up: H = 4R.
    VerticalStadium,
    /// Square of side L with corner radius R = L * corner_fraction (paper: 1/8), `0 < f < 1/2`.
    RoundedSquare { corner_fraction: f64 },
    /// The rounded square rotated by pi/4 (corners pointing up/down/left/right).
    Diamond { corner_fraction: f64 },
    /// The paper's interpolation between a diamond and a circle (its figure 8a): a diamond of side
    /// L whose upstream (left) half is replaced by its inscribed circle, radius L/2; the two
    /// downstream sides stay tangent to that circle at +-45 degrees and meet in the diamond's
    /// corner, rounded to the radius `corner_fraction * L` (paper: 1/8), pointing downstream.
    /// Incidence pi turns the tip upstream.
    DiamondCircle { corner_fraction: f64 },
    /// Leading circle of radius r1 (left), trailing circle r2 (right), centres l apart on the
    /// axis, joined by tangent lines; needs `l > |r1 - r2|`.
    SymmetricAerofoil { r1: f64, r2: f64, l: f64 },
    /// Bent stadium: annular sector between radii r1 and r1 + 2 r2 spanning 2 theta1 about the
    /// vertical, capped by semicircles of radius r2; concave side down. Needs positive r1, r2,
    /// `0 < theta1 < pi` and non-overlapping caps.
    AsymmetricAerofoil { r1: f64, r2: f64, theta1: f64 },
    /// Flat underside tangent to a leading circle (radius `leading`) and a trailing circle
    /// (`trailing`), an upper arc of radius `upper` internally tangent to both, and total
    /// height (cross-section) `height`. Figure 7b of the paper: 0.41, 0.17, 3.46, 1.59 (units d_b).
    /// The three radii alone do not fix the shape; `height` is the fourth parameter.
    FlatBottomedAerofoil { leading: f64, trailing: f64, upper: f64, height: f64 },
    /// Convex polygon with corners given counter-clockwise, each corner replaced by an arc of
    /// `radius` tangent to both sides.
    RoundedPolygon { corners: Vec<Vec2>, radius: f64 },
    /// Ellipse with semi-axes `aspect : 1` (`aspect >= 1`, long axis along x before incidence),
    /// approximated by a tangent-continuous chain of circular arcs: every point of the chain lies
    /// within `tolerance * semi-major axis` of the ellipse with the same aspect, centre,
    /// orientation and area as the chain.
    Ellipse { aspect: f64, tolerance: f64 },
    /// Any outline: a closed, tangent-continuous, counter-clockwise, non-self-intersecting chain
    /// of pieces (validated by [`Outline::new`]; errors name the piece), then rescaled, turned and
    /// placed like the named shapes.
    Custom { pieces: Vec<Piece> },
}

impl Shape {
    /// The paper's rounded square (R = L/8).
    pub fn square() -> Shape {
        Shape::RoundedSquare { corner_fraction: 0.125 }
    }
    /// The paper's diamond (R = L/8).
    pub fn diamond() -> Shape {
        Shape::Diamond { corner_fraction: 0.125 }
    }
    /// Figure 7b's flat-bottomed aerofoil.
    pub fn flat_bottomed_figure_7b() -> Shape {
        Shape::FlatBottomedAerofoil { leading: 0.41, trailing: 0.17, upper: 3.46, height: 1.59 }
    }
}

fn shape_err<T>(msg: impl Into<String>) -> Result<T, OutlineError> {
    Err(OutlineError::Shape(msg.into()))
}

/// Arc on `centre`/`radius` from direction angle `a0` counter-clockwise to `a1`.
fn ccw_arc(centre: Vec2, radius: f64, a0: f64, a1: f64) -> Piece {
    let sweep = (a1 - a0).rem_euclid(TAU);
    Piece::Arc { centre, radius, start_angle: a0, sweep }
}

fn angle_of(v: Vec2) -> f64 {
    v.y.atan2(v.x)
}

/// The convex hull belt around circles given in ccw order: outer tangent segments from each circle
/// to the next, and ccw arcs on each circle between the incoming and outgoing tangent points.
/// Segments shorter than 1e-14 of the size are dropped (consecutive arcs then already meet tangentially).
fn belt(circles: &[(Vec2, f64)]) -> Result<Vec<Piece>, OutlineError> {
    let n = circles.len();
    if n < 2 {
        return shape_err("a belt needs at least two circles");
    }
    // Outward normal of the tangent line from circle i to circle i+1.
    let mut normals = Vec::with_capacity(n);
    let size: f64 = circles.iter().map(|c| c.0.norm() + c.1).fold(0.0, f64::max);
    for i in 0..n {
        let (ci, ri) = circles[i];
        let (cj, rj) = circles[(i + 1) % n];
        let d = cj - ci;
        let dist = d.norm();
        let a = (ri - rj) / dist;
        if !(a.abs() < 1.0) {
            return shape_err(format!("circle {i} and circle {} are nested, no common tangent", (i + 1) % n));
        }
        let u = d / dist;
        let w = Vec2::new(u.y, -u.x);
        normals.push(u * a + w * (1.0 - a * a).sqrt());
    }
    let mut pieces = vec![];
    for i in 0..n {
        let j = (i + 1) % n;
        let (ci, ri) = circles[i];
        let (cj, rj) = circles[j];
        let nrm = normals[i];
        let from = ci + nrm * ri;
        let to = cj + nrm * rj;
        if (to - from).norm() > 1e-14 * size {
            pieces.push(Piece::Segment { from, to });
        }
        pieces.push(ccw_arc(cj, rj, angle_of(nrm), angle_of(normals[j])));
    }
    Ok(pieces)
}

fn circle_pieces(c: Vec2, r: f64) -> Vec<Piece> {
    (0..4)
        .map(|k| Piece::Arc { centre: c, radius: r, start_angle: k as f64 * FRAC_PI_2 - FRAC_PI_2, sweep: FRAC_PI_2 })
        .collect()
}

fn positive(name: &str, x: f64) -> Result<(), OutlineError> {
    if x > 0.0 && x.is_finite() { Ok(()) } else { shape_err(format!("{name} must be positive and finite, got {x}")) }
}

fn rounded_square(f: f64) -> Result<Vec<Piece>, OutlineError> {
    if !(f > 0.0 && f < 0.5) {
        return shape_err(format!("corner fraction must be in (0, 1/2), got {f}"));
    }
    let h = 0.5 - f;
    belt(&[(Vec2::new(h, -h), f), (Vec2::new(h, h), f), (Vec2::new(-h, h), f), (Vec2::new(-h, -h), f)])
}

fn rounded_polygon(corners: &[Vec2], radius: f64) -> Result<Vec<Piece>, OutlineError> {
    positive("radius", radius)?;
    let n = corners.len();
    if n < 3 {
        return shape_err("a polygon needs at least three corners");
    }
    let mut circles = vec![];
    for i in 0..n {
        let prev = corners[(i + n - 1) % n];
        let here = corners[i];
        let next = corners[(i + 1) % n];
        let e0 = (here - prev).normalize();
        let e1 = (next - here).normalize();
        let turn = cross(e0, e1).atan2(e0.dot(&e1));
        if !(turn > 1e-12) {
            return shape_err(format!("corner {i} is not convex (corners must be counter-clockwise and convex)"));
        }
        // Tangent points lie r tan(turn/2) from the corner; the centre is inset along the bisector.
        let back = radius * (0.5 * turn).tan();
        let inward0 = Vec2::new(-e0.y, e0.x);
        circles.push((here - e0 * back + inward0 * radius, radius, back));
    }
    for i in 0..n {
        let j = (i + 1) % n;
        let side = (corners[j] - corners[i]).norm();
        if circles[i].2 + circles[j].2 > side * (1.0 + 1e-12) {
            return shape_err(format!("radius {radius} does not fit on the side from corner {i} to corner {j}"));
        }
    }
    belt(&circles.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>())
}

/// [`Shape::DiamondCircle`] for a diamond of side 2 (circle radius 1): the belt around the unit
/// circle and the tip circle of radius `r = 2 f`, whose centre lies `sqrt(2) (1 - r)` downstream so
/// that the common tangents make 45 degrees with the axis.
fn diamond_circle(corner_fraction: f64) -> Result<Vec<Piece>, OutlineError> {
    if !(corner_fraction > 0.0 && corner_fraction < 0.5) {
        return shape_err(format!("corner_fraction must be strictly between 0 and 0.5, got {corner_fraction}"));
    }
    let r = 2.0 * corner_fraction;
    belt(&[(Vec2::zeros(), 1.0), (Vec2::new(std::f64::consts::SQRT_2 * (1.0 - r), 0.0), r)])
}

fn asymmetric_aerofoil(r1: f64, r2: f64, theta1: f64) -> Result<Vec<Piece>, OutlineError> {
    positive("r1", r1)?;
    positive("r2", r2)?;
    if !(theta1 > 0.0 && theta1 < PI) {
        return shape_err(format!("theta1 must be in (0, pi), got {theta1}"));
    }
    let rm = r1 + r2;
    let (ar, al) = (FRAC_PI_2 - theta1, FRAC_PI_2 + theta1);
    let (cr, cl) = (unit(ar) * rm, unit(al) * rm);
    // Caps that cross (theta1 near pi) are reported by the self-intersection check in `Outline::new`.
    Ok(vec![
        Piece::Arc { centre: Vec2::zeros(), radius: r1 + 2.0 * r2, start_angle: ar, sweep: 2.0 * theta1 },
        Piece::Arc { centre: cl, radius: r2, start_angle: al, sweep: PI },
        Piece::Arc { centre: Vec2::zeros(), radius: r1, start_angle: al, sweep: -2.0 * theta1 },
        Piece::Arc { centre: cr, radius: r2, start_angle: ar + PI, sweep: PI },
    ])
}

fn flat_bottomed(a: f64, b: f64, u: f64, h: f64) -> Result<Vec<Piece>, OutlineError> {
    for (name, x) in [("leading", a), ("trailing", b), ("upper", u), ("height", h)] {
        positive(name, x)?;
    }
    if !(u > a && u > b) {
        return shape_err("the upper radius must exceed both edge radii");
    }
    if !(h > 2.0 * a && h > 2.0 * b && h < 2.0 * u) {
        return shape_err("height must exceed both edge diameters and be below the upper diameter");
    }
    let yc = h - u;
    let xa2 = (u - a).powi(2) - (yc - a).powi(2);
    let xb2 = (u - b).powi(2) - (yc - b).powi(2);
    if !(xa2 > 0.0 && xb2 > 0.0) {
        return shape_err("the upper arc cannot touch both edge circles with this height");
    }
    let cu = Vec2::new(xa2.sqrt(), yc);
    let c1 = Vec2::new(0.0, a);
    let c2 = Vec2::new(cu.x + xb2.sqrt(), b);
    let e1 = angle_of(c1 - cu);
    let e2 = angle_of(c2 - cu);
    let down = -FRAC_PI_2;
    Ok(vec![
        Piece::Segment { from: Vec2::new(0.0, 0.0), to: Vec2::new(c2.x, 0.0) },
        ccw_arc(c2, b, down, e2),
        ccw_arc(cu, u, e2, e1),
        ccw_arc(c1, a, e1, down),
    ])
}

/// Quarter of an arc-spline ellipse with semi-axes (a, 1), from (a, 0) to (0, 1), with `m` arcs:
/// tangent angles at uniformly spaced ellipse parameters, radii the ellipse's curvature radii at
/// the mid parameters, corrected (least change, weighted by the radii) so the quarter closes
/// exactly; mirrored into the other quadrants.
fn ellipse_pieces(a: f64, m: usize) -> Option<Vec<Piece>> {
    let b = 1.0;
    let psi = |t: f64| angle_of(Vec2::new(-a * t.sin(), b * t.cos()));
    let rho = |t: f64| (a * a * t.sin().powi(2) + b * b * t.cos().powi(2)).powf(1.5) / (a * b);
    let ts: Vec<f64> = (0..=m).map(|k| FRAC_PI_2 * k as f64 / m as f64).collect();
    let ps: Vec<f64> = ts.iter().map(|&t| psi(t)).collect();
    let mut r: Vec<f64> = (0..m).map(|k| rho(0.5 * (ts[k] + ts[k + 1]))).collect();
    // Displacement per unit radius of arc k: (sin p1 - sin p0, cos p0 - cos p1).
    let dk: Vec<Vec2> =
        (0..m).map(|k| Vec2::new(ps[k + 1].sin() - ps[k].sin(), ps[k].cos() - ps[k + 1].cos())).collect();
    let target = Vec2::new(-a, b);
    let got: Vec2 = (0..m).map(|k| dk[k] * r[k]).sum();
    let res = target - got;
    // r += W D^T (D W D^T)^-1 res, W = diag(r).
    let mut g = nalgebra::Matrix2::zeros();
    for k in 0..m {
        g += dk[k] * dk[k].transpose() * r[k];
    }
    let lam = g.try_inverse()? * res;
    for k in 0..m {
        r[k] += r[k] * dk[k].dot(&lam);
        if !(r[k] > 0.0) {
            return None;
        }
    }
    // Quarter arcs in the first quadrant, then mirrors: (x,y)->(-x,y) reversed, (-x,-y), (x,-y) reversed.
    let mut q1 = vec![];
    let mut p = Vec2::new(a, 0.0);
    for k in 0..m {
        let nrm = Vec2::new(ps[k].sin(), -ps[k].cos()); // outward normal (tangent rotated -90)
        let c = p - nrm * r[k];
        q1.push((c, r[k], angle_of(nrm), ps[k + 1] - ps[k]));
        p += dk[k] * r[k];
    }
    let mut pieces = vec![];
    for &(c, r, s, w) in &q1 {
        pieces.push(Piece::Arc { centre: c, radius: r, start_angle: s, sweep: w });
    }
    // Mirror in x (reverses the order): arc (c, s, w) -> centre (-cx, cy), angles pi - s - w ... .
    for &(c, r, s, w) in q1.iter().rev() {
        pieces.push(Piece::Arc { centre: Vec2::new(-c.x, c.y), radius: r, start_angle: PI - (s + w), sweep: w });
    }
    for &(c, r, s, w) in &q1 {
        pieces.push(Piece::Arc { centre: -c, radius: r, start_angle: s + PI, sweep: w });
    }
    for &(c, r, s, w) in q1.iter().rev() {
        pieces.push(Piece::Arc { centre: Vec2::new(c.x, -c.y), radius: r, start_angle: -(s + w), sweep: w });
    }
    Some(pieces)
}

/// Largest distance from the chain (sampled) to the ellipse with semi-axes (a, b) centred at the
/// origin, axes along x and y.
pub fn ellipse_deviation(outline: &Outline, centre: Vec2, incidence: f64, a: f64, b: f64) -> f64 {
    let per = outline.perimeter();
    let n = 64 * outline.pieces().len().max(16);
    let mut worst = 0.0f64;
    for k in 0..n {
        let q = rotate(outline.point(per * k as f64 / n as f64) - centre, -incidence);
        worst = worst.max(distance_to_ellipse(q, a, b));
    }
    worst
}

/// Distance from `q` to the ellipse `x^2/a^2 + y^2/b^2 = 1` (Newton on the parameter).
fn distance_to_ellipse(q: Vec2, a: f64, b: f64) -> f64 {
    let mut t = (q.y / b).atan2(q.x / a);
    for _ in 0..30 {
        let (s, c) = t.sin_cos();
        let e = Vec2::new(a * c, b * s) - q;
        let d1 = Vec2::new(-a * s, b * c);
        let d2 = Vec2::new(-a * c, -b * s);
        let f = e.dot(&d1);
        let fp = d1.dot(&d1) + e.dot(&d2);
        let step = f / fp;
        t -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    (Vec2::new(a * t.cos(), b * t.sin()) - q).norm()
}

/// Build `shape` with area `area`, centroid at `centre`, rotated by `incidence` (radians, ccw)
/// about the centroid. The result is validated by [`Outline::new`].
pub fn build(shape: &Shape, area: f64, centre: Vec2, incidence: f64) -> Result<Outline, OutlineError> {
    positive("area", area)?;
    let place = |pieces: Vec<Piece>| -> Result<Outline, OutlineError> {
        let raw = Outline::new(pieces)?;
        let k = (area / raw.area()).sqrt();
        let c = raw.centroid();
        let out = raw.map(c, incidence, k, centre - c);
        // Re-validate after the transformation (and correct the residual rounding of the centroid).
        let fix = centre - out.centroid();
        Outline::new(out.translated(fix).pieces)
    };
    match shape {
        Shape::Circle => place(circle_pieces(Vec2::zeros(), 1.0)),
        Shape::HorizontalStadium => place(belt(&[(Vec2::new(-1.0, 0.0), 1.0), (Vec2::new(1.0, 0.0), 1.0)])?),
        Shape::VerticalStadium => place(belt(&[(Vec2::new(0.0, -1.0), 1.0), (Vec2::new(0.0, 1.0), 1.0)])?),
        Shape::RoundedSquare { corner_fraction } => place(rounded_square(*corner_fraction)?),
        Shape::Diamond { corner_fraction } => place(
            rounded_square(*corner_fraction)?
                .iter()
                .map(|p| p.transformed(Vec2::zeros(), PI / 4.0, 1.0, Vec2::zeros()))
                .collect(),
        ),
        Shape::DiamondCircle { corner_fraction } => place(diamond_circle(*corner_fraction)?),
        Shape::SymmetricAerofoil { r1, r2, l } => {
            positive("r1", *r1)?;
            positive("r2", *r2)?;
            positive("l", *l)?;
            if *l <= (r1 - r2).abs() {
                return shape_err("l must exceed |r1 - r2| (one circle would contain the other)");
            }
            place(belt(&[(Vec2::zeros(), *r1), (Vec2::new(*l, 0.0), *r2)])?)
        }
        Shape::AsymmetricAerofoil { r1, r2, theta1 } => place(asymmetric_aerofoil(*r1, *r2, *theta1)?),
        Shape::FlatBottomedAerofoil { leading, trailing, upper, height } => {
            place(flat_bottomed(*leading, *trailing, *upper, *height)?)
        }
        Shape::RoundedPolygon { corners, radius } => place(rounded_polygon(corners, *radius)?),
        Shape::Custom { pieces } => place(pieces.clone()),
        Shape::Ellipse { aspect, tolerance } => {
            if !(*aspect >= 1.0 && aspect.is_finite()) {
                return shape_err(format!("aspect must be >= 1, got {aspect}"));
            }
            positive("tolerance", *tolerance)?;
            let mut m = 2;
            while m <= 4096 {
                if let Some(pieces) = ellipse_pieces(*aspect, m) {
                    let out = place(pieces)?;
                    // The reference ellipse has the chain's area.
                    let b = (area / (PI * aspect)).sqrt();
                    let a = aspect * b;
                    if ellipse_deviation(&out, centre, incidence, a, b) <= tolerance * a {
                        return Ok(out);
                    }
                }
                m *= 2;
            }
            shape_err(format!("could not reach ellipse tolerance {tolerance}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::arc;

    /// Small deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    const AREA: f64 = 0.03;

    fn centre() -> Vec2 {
        Vec2::new(0.5, 0.4)
    }

    fn all_shapes() -> Vec<(&'static str, Shape)> {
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

    fn built(shape: &Shape) -> Outline {
        build(shape, AREA, centre(), 0.3).unwrap()
    }

    /// Points at `n + 1` uniformly spaced arc lengths over `[s0, s0 + len]`.
    fn samples(o: &Outline, s0: f64, len: f64, n: usize) -> Vec<Vec2> {
        (0..=n).map(|k| o.point(s0 + len * k as f64 / n as f64)).collect()
    }

    /// Largest |curvature| of the outline.
    fn kmax(o: &Outline) -> f64 {
        o.pieces().iter().map(|p| p.curvature().abs()).fold(0.0, f64::max)
    }

    fn shoelace(ps: &[Vec2]) -> f64 {
        // Relative to the first point, so that far-away coordinates cost no digits.
        let o = ps[0];
        (0..ps.len()).map(|i| 0.5 * cross(ps[i] - o, ps[(i + 1) % ps.len()] - o)).sum()
    }

    #[test]
    fn every_shape_is_valid_with_exact_area_centroid_and_perimeter() {
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            // Validation passes again on the final pieces.
            Outline::new(o.pieces().to_vec()).unwrap();
            assert!((o.area() - AREA).abs() <= 1e-12 * AREA, "{name}: area {}", o.area());
            assert!((o.centroid() - centre()).norm() <= 1e-12, "{name}: centroid {:?}", o.centroid());
            // Independent perimeter and area: sum of small chords and a fine polygon. With chord
            // h and smallest radius r the errors are about P h^2 / (24 r^2) and A h^2/(12 r ...).
            let n = 400_000;
            let ps = samples(&o, 0.0, o.perimeter(), n);
            let chords: f64 = ps.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            assert!((chords - o.perimeter()).abs() < 1e-8, "{name}: perimeter {} vs {chords}", o.perimeter());
            let poly = shoelace(&ps[..n]);
            assert!((poly - o.area()).abs() < 1e-9 * AREA, "{name}: polygon area {poly} vs {}", o.area());
            // Tangent and position continuity at every joint.
            let pcs = o.pieces();
            for i in 0..pcs.len() {
                let j = (i + 1) % pcs.len();
                let (t0, t1) = (pcs[i].tangent_at(pcs[i].length()), pcs[j].tangent_at(0.0));
                assert!(cross(t0, t1).atan2(t0.dot(&t1)).abs() < 1e-9, "{name}: kink at joint {i}");
                assert!((pcs[i].end() - pcs[j].start()).norm() < 1e-14, "{name}: gap at joint {i}");
            }
            // Bounds contain every sample and are reached by them (to the sampling resolution).
            let (lo, hi) = o.bounds();
            let (mut slo, mut shi) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(-f64::INFINITY));
            for p in &ps {
                assert!(p.x >= lo.x - 1e-14 && p.y >= lo.y - 1e-14 && p.x <= hi.x + 1e-14 && p.y <= hi.y + 1e-14);
                slo = slo.inf(p);
                shi = shi.sup(p);
            }
            assert!((slo - lo).norm() < 1e-9 && (shi - hi).norm() < 1e-9, "{name}: bounds");
            // Normal is the tangent turned -90 degrees, point_dd is the curvature times the inward normal.
            let s = 0.37 * o.perimeter();
            let e = 1e-6;
            let fd = (o.point(s + e) - o.point(s - e)) / (2.0 * e);
            assert!((fd - o.tangent(s)).norm() < 1e-7, "{name}: tangent");
            let e = 1e-5;
            let fdd = (o.point(s + e) - o.point(s) * 2.0 + o.point(s - e)) / (e * e);
            assert!((fdd - o.point_dd(s)).norm() < 1e-4 * (1.0 + o.point_dd(s).norm()), "{name}: point_dd");
            assert!((o.normal(s).dot(&o.tangent(s))).abs() < 1e-15);
            assert!(cross(o.normal(s), o.tangent(s)) > 0.0);
        }
    }

    #[test]
    fn circle_contact_area_is_the_circular_segment() {
        let o = build(&Shape::Circle, AREA, centre(), 0.0).unwrap();
        let r = (AREA / PI).sqrt();
        assert!((o.perimeter() - TAU * r).abs() < 1e-15);
        let mut rng = Rng(7);
        for _ in 0..200 {
            let (sa, sb) = (rng.next() * 1.5 * o.perimeter() - 0.2, rng.next() * o.perimeter());
            let len = (sb - sa).rem_euclid(o.perimeter());
            let chord = o.point(sb) - o.point(sa);
            let want = arc::segment_area(chord, len / (2.0 * r));
            let (got, _, _) = o.contact_area(sa, sb);
            assert!((got - want).abs() <= 1e-13 * (r * r) + 1e-12 * want.abs(), "{got} vs {want}");
            assert!(got >= 0.0);
        }
        // A tiny contact keeps its relative accuracy (series branch).
        let (tiny, _, _) = o.contact_area(0.1, 0.1 + 1e-4 * r);
        let want = arc::segment_area(o.point(0.1 + 1e-4 * r) - o.point(0.1), 0.5e-4);
        assert!((tiny - want).abs() <= 1e-9 * want, "{tiny} vs {want}");
    }

    /// Random contacts, half of them starting or ending near a joint or running across s = 0.
    fn random_contacts(o: &Outline, rng: &mut Rng, count: usize) -> Vec<(f64, f64)> {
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

    #[test]
    fn contact_area_matches_a_fine_polygon() {
        let mut rng = Rng(11);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            for (sa, sb) in random_contacts(&o, &mut rng, 24) {
                let len = (sb - sa).rem_euclid(o.perimeter());
                // Polygon error: each chord h cuts off h^3 k / 12, so at most L h^2 kmax / 12.
                let n = 100_000;
                let ps = samples(&o, sa, len, n);
                let want = shoelace(&ps);
                let h = len / n as f64;
                let tol = 2.0 * len * h * h * kmax(&o) / 12.0 + 1e-15;
                let (got, _, _) = o.contact_area(sa, sb);
                assert!((got - want).abs() < tol, "{name}: ({sa}, {sb}) {got} vs {want}");
            }
            // Whole-perimeter limit and empty contact.
            let (z, _, _) = o.contact_area(0.3, 0.3);
            assert_eq!(z, 0.0);
            let (nearly, _, _) = o.contact_area(0.3, 0.3 - 1e-9);
            assert!((nearly - o.area()).abs() < 1e-8 * AREA, "{name}: nearly whole {nearly}");
        }
    }

    /// Central differences of a contact function `f(outline, s_a, s_b) -> (value, grad, hess)` on
    /// `count` random contacts of every shape, step e = 1e-6 P: truncation ~ e^2 |f'''| and rounding
    /// ~ eps f / e, both below 1e-9 of the scales used (`scale` ~ the value: A, or x A with x ~ 1
    /// for moments); contacts ending within 10 e of a joint are skipped, since the curvature
    /// (second derivative) jumps there. The Hessian must also be exactly symmetric.
    #[allow(clippy::needless_range_loop)]
    fn check_contact_derivatives(
        seed: u64,
        count: usize,
        f: impl Fn(&Outline, f64, f64) -> (f64, [f64; 2], [[f64; 2]; 2]),
    ) {
        let mut rng = Rng(seed);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let per = o.perimeter();
            let e = 1e-6 * per;
            let near_joint = |s: f64| {
                let s = s.rem_euclid(per);
                (0..=o.pieces().len()).any(|i| (s - o.piece_start(i)).abs() < 10.0 * e)
            };
            let scale_g = AREA / per;
            let scale_h = AREA / (per * per);
            for (sa, sb) in random_contacts(&o, &mut rng, count) {
                if near_joint(sa) || near_joint(sb) {
                    continue;
                }
                let (_, g, h) = f(&o, sa, sb);
                let f = |a: f64, b: f64| f(&o, a, b);
                let d = [
                    ((f(sa + e, sb).0 - f(sa - e, sb).0) / (2.0 * e), (f(sa + e, sb).1, f(sa - e, sb).1)),
                    ((f(sa, sb + e).0 - f(sa, sb - e).0) / (2.0 * e), (f(sa, sb + e).1, f(sa, sb - e).1)),
                ];
                for i in 0..2 {
                    assert!((d[i].0 - g[i]).abs() < 1e-7 * scale_g, "{name}: grad {i} {} vs {}", d[i].0, g[i]);
                    for j in 0..2 {
                        let fd = ((d[i].1).0[j] - (d[i].1).1[j]) / (2.0 * e);
                        assert!(
                            (fd - h[i][j]).abs() < 1e-5 * scale_h.max(h[i][j].abs()),
                            "{name}: hess {i}{j} {fd} vs {}",
                            h[i][j]
                        );
                    }
                }
                assert_eq!(h[0][1], h[1][0], "{name}: Hessian not symmetric");
            }
        }
    }

    #[test]
    fn contact_area_derivatives_match_central_differences() {
        check_contact_derivatives(5, 24, |o, a, b| o.contact_area(a, b));
    }

    /// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n from the Chebyshev-like guesses).
    fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
                let mut dp = 1.0;
                for _ in 0..100 {
                    let (mut p0, mut p1) = (1.0, x);
                    for k in 2..=n {
                        let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                        p0 = p1;
                        p1 = p2;
                    }
                    dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                    let dx = p1 / dp;
                    x -= dx;
                    if dx.abs() < 1e-16 {
                        break;
                    }
                }
                (x, 2.0 / ((1.0 - x * x) * dp * dp))
            })
            .collect()
    }

    /// Independent `(area, x moment)` of a contact region by Green's theorem along the curve,
    /// relative to p_a: area = loop integral of (u dv - v du)/2, moment about x_a = loop integral of
    /// u^2/2 dv, with `(u, v) = p - p_a`; the chord back to p_a adds 0 and `-v_b u_b^2 / 6`.
    /// Composite Gauss-Legendre (8 x 16 nodes) between joints, where the integrand is smooth.
    fn green_reference(o: &Outline, sa: f64, sb: f64) -> (f64, f64) {
        let per = o.perimeter();
        let len = (sb - sa).rem_euclid(per);
        let s0 = sa.rem_euclid(per);
        let mut cuts = vec![s0];
        for k in 0..3 {
            for i in 0..o.pieces().len() {
                let c = o.piece_start(i) + k as f64 * per;
                if c > s0 && c < s0 + len {
                    cuts.push(c);
                }
            }
        }
        cuts.push(s0 + len);
        cuts.sort_by(f64::total_cmp);
        let pa = o.point(sa);
        let rule = gauss_legendre(16);
        let (mut area, mut moment) = (0.0, 0.0);
        for w in cuts.windows(2) {
            let m = 8;
            let h = (w[1] - w[0]) / m as f64;
            for j in 0..m {
                let mid = w[0] + (j as f64 + 0.5) * h;
                for &(x, wt) in &rule {
                    let s = mid + 0.5 * h * x;
                    let (q, t) = (o.point(s) - pa, o.tangent(s));
                    area += 0.5 * h * wt * 0.5 * cross(q, t);
                    moment += 0.5 * h * wt * 0.5 * q.x * q.x * t.y;
                }
            }
        }
        let b = o.point(sb) - pa;
        moment -= b.y * b.x * b.x / 6.0;
        (area, pa.x * area + moment)
    }

    #[test]
    fn segment_moment_defect_series_meets_the_closed_form() {
        // Near |sigma| = 2 the closed form has lost at most a digit, so both must agree there; for
        // small sigma the leading term sigma^5 / 40 (parabolic segment, centroid 2/5 of the sag).
        for sigma in [1.5, 1.9, 1.999_999, -1.7] {
            let h = 0.5 * sigma;
            let closed = 4.0 * f64::sin(h).powi(3) - 3.0 * h.cos() * (sigma - f64::sin(sigma));
            let series = segment_moment_defect(sigma);
            assert!((series - closed).abs() < 1e-14 * closed.abs(), "{sigma}: {series} vs {closed}");
        }
        // Next term: the k = 3 coefficient -1056 / 7! over h^7 gives 1 - 11 sigma^2 / 168.
        let s = 1e-3f64;
        let lead = s.powi(5) / 40.0;
        assert!((segment_moment_defect(s) / lead - 1.0 + 11.0 * s * s / 168.0).abs() < 1e-13);
        assert_eq!(segment_moment_defect(0.0), 0.0);
    }

    #[test]
    fn contact_moment_matches_green_quadrature() {
        // The quadrature uses p(s) - p_a, whose eps |p| rounding makes its area and moment uncertain
        // by about eps |p| len (times |x| for the moment): ~1e-12 relative at len ~ 0.01 P, better
        // above. Gauss-Legendre truncation is far below that.
        let mut rng = Rng(17);
        let (mut worst, mut worst_long) = (0.0f64, 0.0f64);
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            let (lo, hi) = o.bounds();
            let pmax = lo.abs().max().max(hi.abs().max());
            for (sa, sb) in random_contacts(&o, &mut rng, 40) {
                let len = (sb - sa).rem_euclid(o.perimeter());
                let (area, want) = green_reference(&o, sa, sb);
                let (got, _, _) = o.contact_moment_x(sa, sb);
                let err = (got - want).abs() / want.abs();
                // Statistics only where the region is not a sliver of a segment (true value ~ 0).
                // Statistics only for regions that are not slivers (where the reference's rounding
                // dominates): all of them, and those also longer than 0.05 P.
                if area > 1e-3 * AREA {
                    worst = worst.max(err);
                    if len > 0.05 * o.perimeter() {
                        worst_long = worst_long.max(err);
                    }
                }
                let slack = 4.0 * f64::EPSILON * pmax * len;
                assert!((got - want).abs() < 1e-12 * want.abs() + slack * pmax, "{name}: ({sa}, {sb}) rel {err:e}");
                // The same region as contact_area.
                let (a, _, _) = o.contact_area(sa, sb);
                assert!((a - area).abs() < 1e-12 * area.abs() + slack, "{name}: area {a} vs {area}");
            }
            assert_eq!(o.contact_moment_x(0.3, 0.3), (0.0, [0.0; 2], [[0.0; 2]; 2]));
            let (nearly, _, _) = o.contact_moment_x(0.3, 0.3 - 1e-9);
            let whole = o.area() * o.centroid().x;
            assert!((nearly - whole).abs() < 1e-8 * whole, "{name}: nearly whole {nearly} vs {whole}");
        }
        eprintln!(
            "contact_moment_x vs quadrature, area > 1e-3 A: worst relative {worst:e}, also above 0.05 P {worst_long:e}"
        );
    }

    /// `(area, x moment)` of the circular segment cut from `o` (a circle) between `sa` and `sb`,
    /// from the segment's closed-form centroid `c + e_mid 4 r sin^3(sigma/2) / (3 (sigma - sin sigma))`.
    fn circle_segment_moment(o: &Outline, sa: f64, sb: f64) -> (f64, f64) {
        let Piece::Arc { centre, radius: r, .. } = o.pieces()[0] else { unreachable!() };
        let len = (sb - sa).rem_euclid(o.perimeter());
        let sigma = len / r;
        let e_mid = (o.point(sa + 0.5 * len) - centre) / r;
        let area = 0.5 * r * r * sigma_minus_sin(sigma);
        (area, area * centre.x + e_mid.x * 2.0 / 3.0 * r.powi(3) * (0.5 * sigma).sin().powi(3))
    }

    #[test]
    fn short_contact_moments_keep_their_digits() {
        // Stretches down to 1e-9 of the perimeter inside one piece: the moment keeps full relative
        // accuracy, where Green's integral of x^2/2 dy would cancel by a factor x / (l^2 kappa).
        let o = built(&Shape::Circle);
        let per = o.perimeter();
        let mut rng = Rng(23);
        let mut worst = 0.0f64;
        for &frac in &[1e-9, 1e-7, 1e-6, 1e-4, 1e-2, 0.3] {
            for _ in 0..50 {
                let sa = rng.next() * per;
                let sb = sa + frac * per;
                let (i, t) = o.locate(sa);
                if t + frac * per >= o.pieces()[i].length() {
                    continue;
                }
                let (area, want) = circle_segment_moment(&o, sa, sb);
                let (got, _, _) = o.contact_moment_x(sa, sb);
                let err = (got - want).abs() / want.abs();
                worst = worst.max(err);
                assert!(err < 1e-13, "{frac}: {got} vs {want} (rel {err:e})");
                assert!(((got / area) - want / area).abs() < 1e-15, "centroid");
            }
        }
        eprintln!("short contacts within a piece: worst relative error {worst:e}");
        // Across a joint the fan triangle of two nearly parallel chords costs ~ eps / (l kappa).
        let r = (AREA / PI).sqrt();
        worst = 0.0;
        for &frac in &[1e-6, 1e-4, 1e-2] {
            let l = frac * per;
            for i in 0..4 {
                let (sa, sb) = (o.piece_start(i) - 0.37 * l, o.piece_start(i) + 0.63 * l);
                let (_, want) = circle_segment_moment(&o, sa, sb);
                let (got, _, _) = o.contact_moment_x(sa, sb);
                let err = (got - want).abs() / want.abs();
                // Chord directions carry eps |angle| (angles up to ~2 pi) against a turn of l / r.
                assert!(err < 20.0 * f64::EPSILON * r / l + 1e-14, "joint {i}, {frac}: rel {err:e}");
                worst = worst.max(err * l / r);
            }
        }
        eprintln!("short contacts across a joint: worst relative error {worst:e} r / l");
        // Other shapes: short stretches inside one arc against that arc's segment; segments give 0.
        worst = 0.0;
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            for (i, piece) in o.pieces().iter().enumerate() {
                // The stretch as the arguments represent it: sa + l and the piece-local offset round.
                let sa = o.piece_start(i) + 0.41 * piece.length();
                let sb = sa + 1e-6 * o.perimeter();
                let (l, t) = (sb - sa, sa - o.piece_start(i));
                let (got, _, _) = o.contact_moment_x(sa, sb);
                match *piece {
                    Piece::Segment { .. } => assert_eq!(got, 0.0, "{name}: segment {i}"),
                    Piece::Arc { centre, radius, start_angle, sweep } => {
                        let sigma = sweep.signum() * l / radius;
                        let mid = start_angle + sweep.signum() * (t + 0.5 * l) / radius;
                        let area = 0.5 * radius * radius * sigma_minus_sin(sigma);
                        let want =
                            area * centre.x + mid.cos() * 2.0 / 3.0 * radius.powi(3) * (0.5 * sigma).sin().powi(3);
                        worst = worst.max((got - want).abs() / want.abs());
                        assert!((got - want).abs() < 1e-13 * want.abs(), "{name}: arc {i} {got} vs {want}");
                    }
                }
            }
        }
        eprintln!("1e-6 P inside single arcs of every shape: worst relative error {worst:e}");
    }

    #[test]
    fn diamond_circle_is_half_circle_half_diamond() {
        // Built at incidence 0: the circle's radius R is half the height; the straight sides run at
        // +-45 degrees and are tangent to the circle; the tip arc has radius f * L = 2 f R; the tip
        // lies R + sqrt(2) (R - r) + r from the circle's leftmost point. Round-off: 1e-12 of size.
        for f in [0.05, 0.125, 0.3] {
            let o = build(&Shape::DiamondCircle { corner_fraction: f }, AREA, centre(), 0.0).unwrap();
            let (lo, hi) = o.bounds();
            let r_big = 0.5 * (hi.y - lo.y);
            let r_tip = 2.0 * f * r_big;
            let tol = 1e-12 * r_big;
            let want_len = r_big + std::f64::consts::SQRT_2 * (r_big - r_tip) + r_tip;
            assert!(((hi.x - lo.x) - want_len).abs() < tol, "f {f}: length {} vs {want_len}", hi.x - lo.x);
            let (mut segments, mut radii) = (Vec::new(), Vec::new());
            for p in o.pieces() {
                match *p {
                    Piece::Segment { from, to } => segments.push(to - from),
                    Piece::Arc { radius, .. } => radii.push(radius),
                }
            }
            assert_eq!(segments.len(), 2, "f {f}");
            for d in &segments {
                assert!((d.x.abs() - d.y.abs()).abs() < tol, "f {f}: side {d:?} not at 45 degrees");
            }
            assert!(radii.iter().all(|&r| (r - r_big).abs() < tol || (r - r_tip).abs() < tol), "f {f}: {radii:?}");
            // The circle's centre lies R right of the leftmost point and on the axis; the tip
            // points downstream (right).
            let tip = o.point(o.project(Vec2::new(hi.x + 1.0, 0.5 * (lo.y + hi.y))));
            assert!((tip.y - 0.5 * (lo.y + hi.y)).abs() < tol && (tip.x - hi.x).abs() < tol);
            // Turned by pi, the same outline mirrored: the tip upstream.
            let flipped = build(&Shape::DiamondCircle { corner_fraction: f }, AREA, centre(), PI).unwrap();
            let (flo, fhi) = flipped.bounds();
            assert!(((fhi.x - flo.x) - want_len).abs() < tol);
            assert!((flipped.point(flipped.project(Vec2::new(flo.x - 1.0, centre().y))).x - flo.x).abs() < tol);
            assert!(((centre().x - flo.x) - (hi.x - centre().x)).abs() < tol, "f {f}: not mirrored");
        }
        assert!(build(&Shape::DiamondCircle { corner_fraction: 0.5 }, AREA, centre(), 0.0).is_err());
    }

    #[test]
    fn half_circle_moment_gives_the_half_disk_centroid() {
        let o = built(&Shape::Circle);
        let r = (AREA / PI).sqrt();
        let per = o.perimeter();
        let mut rng = Rng(29);
        for _ in 0..50 {
            let sa = rng.next() * 2.0 * per - 0.5 * per;
            let (m, _, _) = o.contact_moment_x(sa, sa + 0.5 * per);
            let (a, _, _) = o.contact_area(sa, sa + 0.5 * per);
            assert!((a - 0.5 * PI * r * r).abs() < 1e-15, "{a}");
            // The half disk right of the chord: its centroid is 4 r / (3 pi) out along the middle normal.
            let want = centre().x + o.normal(sa + 0.25 * per).x * 4.0 * r / (3.0 * PI);
            assert!((m / a - want).abs() < 1e-15, "{} vs {want}", m / a);
        }
    }

    #[test]
    fn contact_moment_shifts_by_the_area_under_translation() {
        // Moving the pieces rounds them by about eps |d|, which moves the region's boundary by as
        // much: the moment then changes by up to ~ eps |d| len |x| and the derivatives similarly.
        let mut rng = Rng(31);
        let mut worst = 0.0f64;
        for (name, shape) in all_shapes() {
            let o = built(&shape);
            for d in [Vec2::new(2.5, -1.3), Vec2::new(-0.5, 0.0), Vec2::new(40.0, 7.0)] {
                let moved = o.translated(d);
                let round = 8.0 * f64::EPSILON * d.norm() * (d.norm() + 1.0);
                for (sa, sb) in random_contacts(&o, &mut rng, 8) {
                    let len = (sb - sa).rem_euclid(o.perimeter());
                    let (m, g, h) = o.contact_moment_x(sa, sb);
                    let (a, ga, ha) = o.contact_area(sa, sb);
                    let (m2, g2, h2) = moved.contact_moment_x(sa, sb);
                    let want = m + d.x * a;
                    if a > 1e-3 * AREA {
                        worst = worst.max((m2 - want).abs() / (m.abs() + (d.x * a).abs()));
                    }
                    assert!((m2 - want).abs() <= 1e-12 * want.abs() + round * len, "{name}: {m2} vs {want} ({d:?})");
                    for i in 0..2 {
                        let want = g[i] + d.x * ga[i];
                        assert!((g2[i] - want).abs() <= 1e-12 * want.abs() + round, "{name}: grad {i}");
                        for j in 0..2 {
                            let want = h[i][j] + d.x * ha[i][j];
                            let tol = 1e-12 * want.abs() + round * kmax(&o);
                            assert!((h2[i][j] - want).abs() <= tol, "{name}: hess {i}{j}");
                        }
                    }
                }
            }
        }
        eprintln!("translation, area > 1e-3 A: worst deviation {worst:e} relative to |M| + |dx A|");
    }

    #[test]
    fn contact_moment_derivatives_match_central_differences() {
        check_contact_derivatives(37, 32, |o, a, b| o.contact_moment_x(a, b));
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
    fn ellipse_reaches_its_tolerance() {
        for &(aspect, tol) in &[(1.5, 1e-3), (2.0, 1e-5), (4.0, 1e-4)] {
            let o = build(&Shape::Ellipse { aspect, tolerance: tol }, AREA, centre(), 0.7).unwrap();
            let b = (AREA / (PI * aspect)).sqrt();
            let a = aspect * b;
            // Independent check: first-order distance |F| / |grad F| to the implicit ellipse.
            let mut worst = 0.0f64;
            for k in 0..200_000 {
                let q = rotate(o.point(o.perimeter() * k as f64 / 200_000.0) - centre(), -0.7);
                let f = q.x * q.x / (a * a) + q.y * q.y / (b * b) - 1.0;
                let g = Vec2::new(2.0 * q.x / (a * a), 2.0 * q.y / (b * b)).norm();
                worst = worst.max(f.abs() / g);
            }
            assert!(worst <= 1.01 * tol * a, "aspect {aspect}: deviation {} > {}", worst / a, tol);
            // Not wastefully fine: within a factor 16 of the tolerance (arc count doubles per step).
            assert!(worst >= tol * a / 64.0, "aspect {aspect}: {} pieces, deviation {}", o.pieces().len(), worst / a);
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

    #[test]
    fn impossible_shapes_are_refused() {
        let c = centre();
        let bad = [
            Shape::RoundedSquare { corner_fraction: 0.6 },
            Shape::Diamond { corner_fraction: 0.0 },
            Shape::SymmetricAerofoil { r1: 1.0, r2: 0.2, l: 0.5 },
            Shape::AsymmetricAerofoil { r1: 1.0, r2: 0.5, theta1: 3.0 },
            Shape::AsymmetricAerofoil { r1: -1.0, r2: 0.5, theta1: 0.5 },
            Shape::FlatBottomedAerofoil { leading: 0.41, trailing: 0.17, upper: 3.46, height: 0.5 },
            Shape::RoundedPolygon {
                corners: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)],
                radius: 0.5,
            },
            Shape::RoundedPolygon {
                corners: vec![Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(1.0, 0.3), Vec2::new(1.0, 2.0)],
                radius: 0.05,
            },
            Shape::RoundedPolygon {
                corners: vec![Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)],
                radius: 0.1,
            },
            Shape::Ellipse { aspect: 0.5, tolerance: 1e-3 },
        ];
        for s in &bad {
            assert!(build(s, AREA, c, 0.0).is_err(), "{s:?} should be refused");
        }
        // The paper's shapes have the stated cross-sections (ratios, at zero incidence).
        let h = |s: &Shape| {
            let (lo, hi) = build(s, AREA, c, 0.0).unwrap().bounds();
            (hi - lo).y
        };
        let r = (AREA / (4.0 + PI)).sqrt(); // stadium area 4 R^2 + pi R^2
        assert!((h(&Shape::HorizontalStadium) - 2.0 * r).abs() < 1e-14);
        assert!((h(&Shape::VerticalStadium) - 4.0 * r).abs() < 1e-14);
        let (r1, r2, t1) = (3.0, 0.75, PI / 6.0);
        let o = build(&Shape::AsymmetricAerofoil { r1, r2, theta1: t1 }, AREA, c, 0.0).unwrap();
        let raw = Outline::new(asymmetric_aerofoil(r1, r2, t1).unwrap()).unwrap();
        let k = (AREA / raw.area()).sqrt();
        let want = ((r1 + r2) * (1.0 - t1.cos()) + 2.0 * r2) * k;
        let (lo, hi) = o.bounds();
        assert!(((hi - lo).y - want).abs() < 1e-13, "{} vs {want}", (hi - lo).y);
        // Flat-bottomed aerofoil: its height parameter is the cross-section, underside flat.
        let f = Shape::flat_bottomed_figure_7b();
        let raw = Outline::new(flat_bottomed(0.41, 0.17, 3.46, 1.59).unwrap()).unwrap();
        let (lo, hi) = raw.bounds();
        assert!(((hi - lo).y - 1.59).abs() < 1e-13 && lo.y.abs() < 1e-15);
        assert!(h(&f) > 0.0);
    }
}
