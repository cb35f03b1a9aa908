//! The geometry of a recorded network, written from the formulas of docs/physics.md and the
//! proto comments alone, without the solver's geometry: a defect there cannot hide itself here.
//!
//! Points are `[f64; 2]`. A film is its chord `c` (end shifted to the image it reaches) and its
//! signed half-angle `phi` (> 0 bulges to the right of start -> end).
use foamproto::v1::{Obstacle, outline_piece};
use std::f64::consts::{PI, TAU};

pub type P = [f64; 2];

pub fn add(a: P, b: P) -> P {
    [a[0] + b[0], a[1] + b[1]]
}

pub fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1]]
}

pub fn scale(a: P, k: f64) -> P {
    [a[0] * k, a[1] * k]
}

pub fn dot(a: P, b: P) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

pub fn cross(a: P, b: P) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

pub fn norm(a: P) -> f64 {
    a[0].hypot(a[1])
}

/// `v` turned counter-clockwise by `angle`.
pub fn rotate(v: P, angle: f64) -> P {
    let (s, c) = angle.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The angle between two vectors, in [0, pi] (atan2 keeps it accurate near 0 and pi).
pub fn angle_between(a: P, b: P) -> f64 {
    cross(a, b).abs().atan2(dot(a, b))
}

/// `sin(x) / x`; below |x| = 0.5 from its series (no cancellation: every term is smaller than
/// the first, and the terms alternate).
pub fn sinc(x: f64) -> f64 {
    if x.abs() >= 0.5 {
        return x.sin() / x;
    }
    let x2 = x * x;
    let (mut term, mut sum) = (1.0, 1.0);
    for k in 1..20 {
        term *= -x2 / ((2 * k) as f64 * (2 * k + 1) as f64);
        sum += term;
        if term.abs() < 1e-18 {
            break;
        }
    }
    sum
}

/// `x - sin(x)`, which cancels like `x^3 / 6`; below |x| = 1 from its series
/// `x^3/3! - x^5/5! + ...` (terms falling by x^2/20 at least).
pub fn x_minus_sin(x: f64) -> f64 {
    if x.abs() >= 1.0 {
        return x - x.sin();
    }
    let x2 = x * x;
    let mut term = x * x2 / 6.0;
    let mut sum = term;
    for k in 2..20 {
        term *= -x2 / ((2 * k) as f64 * (2 * k + 1) as f64);
        sum += term;
        if term.abs() <= 1e-18 * sum.abs() {
            break;
        }
    }
    sum
}

/// Arc length of a film: `d phi / sin(phi) = d / sinc(phi)`.
pub fn arc_length(chord: P, phi: f64) -> f64 {
    norm(chord) / sinc(phi)
}

/// Signed area between chord and arc, `d^2 (phi - sin phi cos phi) / (4 sin^2 phi)`, positive
/// for phi > 0 (the arc bulges to the right, the left bubble gains it). Written as
/// `d^2 (2 phi - sin 2 phi) / (8 phi^2 sinc^2 phi)` so that small phi keeps its digits.
pub fn segment_area(chord: P, phi: f64) -> f64 {
    let d2 = dot(chord, chord);
    if phi.abs() < 1e-100 {
        return d2 * phi / 6.0;
    }
    let s = sinc(phi);
    d2 * x_minus_sin(2.0 * phi) / (8.0 * phi * phi * s * s)
}

/// Signed curvature `2 sin(phi) / d` (positive when the left bubble has the higher pressure).
pub fn curvature(chord: P, phi: f64) -> f64 {
    2.0 * phi.sin() / norm(chord)
}

/// Unit tangents of a film at its start and at its end, each pointing into the film. A bulge to
/// the right leaves the start turned clockwise by phi from the chord and arrives at the end
/// turned counter-clockwise by phi.
pub fn end_tangents(chord: P, phi: f64) -> (P, P) {
    let u = scale(chord, 1.0 / norm(chord));
    (rotate(u, -phi), scale(rotate(u, phi), -1.0))
}

/// The point of a film at angle fraction `t` in [0, 1], relative to its start: with the centre
/// angle `theta` running from `-phi` to `phi`, the chord's midpoint plus `d/2 sin(theta)/sin(phi)`
/// along the chord and `d/2 (cos(theta) - cos(phi))/sin(phi)` to its right, the difference of
/// cosines written as the product `2 sin((phi + theta)/2) sin((phi - theta)/2)`, which does not
/// cancel at small angles (a straight film for phi = 0, the limit of both).
pub fn film_point(chord: P, phi: f64, t: f64) -> P {
    let d = norm(chord);
    let u = scale(chord, 1.0 / d);
    let right = [u[1], -u[0]];
    let x = 2.0 * t - 1.0;
    let (along, across) = if phi == 0.0 {
        (0.5 * d * x, 0.0)
    } else {
        let theta = phi * x;
        let across = d * (0.5 * (phi + theta)).sin() * (0.5 * (phi - theta)).sin() / phi.sin();
        (0.5 * d * theta.sin() / phi.sin(), across)
    };
    add(scale(chord, 0.5), add(scale(u, along), scale(right, across)))
}

/// One piece of the recorded outline.
#[derive(Clone, Copy, Debug)]
enum Piece {
    Segment {
        from: P,
        to: P,
    },
    /// `centre + radius (cos a, sin a)`, a from `start` to `start + sweep`.
    Arc {
        centre: P,
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl Piece {
    fn length(&self) -> f64 {
        match *self {
            Piece::Segment { from, to } => norm(sub(to, from)),
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Point and unit tangent (direction of travel) at local arc length `t`.
    fn at(&self, t: f64) -> (P, P) {
        match *self {
            Piece::Segment { from, to } => {
                let e = sub(to, from);
                let l = norm(e);
                let u = scale(e, 1.0 / l);
                (add(from, scale(u, t)), u)
            }
            Piece::Arc { centre, radius, start, sweep } => {
                let a = start + sweep.signum() * t / radius;
                let (s, c) = a.sin_cos();
                (add(centre, [radius * c, radius * s]), scale([-s, c], sweep.signum()))
            }
        }
    }

    fn start_point(&self) -> P {
        self.at(0.0).0
    }

    fn end_point(&self) -> P {
        match *self {
            Piece::Segment { to, .. } => to,
            Piece::Arc { centre, radius, start, sweep } => {
                let (s, c) = (start + sweep).sin_cos();
                add(centre, [radius * c, radius * s])
            }
        }
    }
}

/// Why a recorded outline cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OutlineError {
    #[error("the obstacle has no outline pieces")]
    Empty,
    #[error("outline piece {0} is empty (neither segment nor arc)")]
    NoPiece(usize),
    #[error("outline piece {0} has a non-finite or degenerate value")]
    Degenerate(usize),
}

/// The recorded obstacle outline, evaluated by arc length from its start, counter-clockwise.
#[derive(Clone, Debug)]
pub struct Outline {
    pieces: Vec<Piece>,
    /// Arc length at the start of each piece, then the perimeter.
    starts: Vec<f64>,
    /// The middle point of each piece (by arc length).
    middles: Vec<P>,
}

impl Outline {
    pub fn new(obstacle: &Obstacle) -> Result<Outline, OutlineError> {
        if obstacle.outline.is_empty() {
            return Err(OutlineError::Empty);
        }
        let mut pieces = Vec::with_capacity(obstacle.outline.len());
        for (i, p) in obstacle.outline.iter().enumerate() {
            let v = |v: Option<foamproto::v1::Vec2>| v.map_or([f64::NAN; 2], |v| [v.x, v.y]);
            let piece = match p.piece.as_ref().ok_or(OutlineError::NoPiece(i))? {
                outline_piece::Piece::Segment(s) => Piece::Segment { from: v(s.from), to: v(s.to) },
                outline_piece::Piece::Arc(a) => {
                    Piece::Arc { centre: v(a.centre), radius: a.radius, start: a.start_angle, sweep: a.sweep }
                }
            };
            let ok = match piece {
                Piece::Segment { from, to } => from.iter().chain(&to).all(|x| x.is_finite()) && from != to,
                Piece::Arc { centre, radius, start, sweep } => {
                    centre.iter().chain(&[start, sweep]).all(|x| x.is_finite())
                        && radius > 0.0
                        && radius.is_finite()
                        && sweep != 0.0
                }
            };
            if !ok {
                return Err(OutlineError::Degenerate(i));
            }
            pieces.push(piece);
        }
        let mut starts = Vec::with_capacity(pieces.len() + 1);
        let mut s = 0.0;
        for p in &pieces {
            starts.push(s);
            s += p.length();
        }
        starts.push(s);
        let middles = pieces.iter().map(|p| p.at(0.5 * p.length()).0).collect();
        Ok(Outline { pieces, starts, middles })
    }

    pub fn perimeter(&self) -> f64 {
        self.starts[self.pieces.len()]
    }

    /// Piece and local arc length of `s` (modulo the perimeter).
    fn locate(&self, s: f64) -> (usize, f64) {
        let s = s.rem_euclid(self.perimeter());
        let n = self.pieces.len();
        let i = self.starts[..n].partition_point(|&x| x <= s).saturating_sub(1);
        (i, (s - self.starts[i]).min(self.pieces[i].length()))
    }

    pub fn point(&self, s: f64) -> P {
        let (i, t) = self.locate(s);
        self.pieces[i].at(t).0
    }

    /// Outward unit normal at `s`: the counter-clockwise tangent turned by -90 degrees.
    pub fn normal(&self, s: f64) -> P {
        let (i, t) = self.locate(s);
        let u = self.pieces[i].at(t).1;
        [u[1], -u[0]]
    }

    /// How deep `p` lies inside the outline: the distance to its nearest point when `p` is on the
    /// inner side of the outward normal there, else 0.
    pub fn depth(&self, p: P) -> f64 {
        self.depth_and_distance(p).0
    }

    /// [`Outline::depth`] and the distance of `p` to the outline, from one nearest-point search.
    pub fn depth_and_distance(&self, p: P) -> (f64, f64) {
        let s = self.nearest(p);
        let q = self.point(s);
        let distance = norm(sub(p, q));
        (if dot(sub(p, q), self.normal(s)) < 0.0 { distance } else { 0.0 }, distance)
    }

    /// A radius about `c` that the whole outline lies within (a segment's farther end, an arc's
    /// centre distance plus its radius).
    pub fn reach(&self, c: P) -> f64 {
        self.pieces
            .iter()
            .map(|p| match *p {
                Piece::Segment { from, to } => norm(sub(from, c)).max(norm(sub(to, c))),
                Piece::Arc { centre, radius, .. } => norm(sub(centre, c)) + radius,
            })
            .fold(0.0, f64::max)
    }

    /// Largest gap between one piece's end and the next one's start (the chain must close).
    pub fn closure_gap(&self) -> f64 {
        let n = self.pieces.len();
        (0..n)
            .map(|i| norm(sub(self.pieces[i].end_point(), self.pieces[(i + 1) % n].start_point())))
            .fold(0.0, f64::max)
    }

    /// Enclosed area: a fan of triangles from the first point plus, on arcs, the circular
    /// segments `r^2 (sigma - sin sigma) / 2`.
    pub fn area(&self) -> f64 {
        let o = self.pieces[0].start_point();
        self.pieces
            .iter()
            .map(|p| {
                let tri = 0.5 * cross(sub(p.start_point(), o), sub(p.end_point(), o));
                match *p {
                    Piece::Segment { .. } => tri,
                    Piece::Arc { radius, sweep, .. } => tri + 0.5 * radius * radius * x_minus_sin(sweep),
                }
            })
            .sum()
    }

    /// Area between the outline stretch from `s_a` counter-clockwise to `s_b` and the chord
    /// `P(s_a) -> P(s_b)`: positive when the stretch lies right of the chord (a convex outline
    /// seen from outside). A fan from `P(s_a)` over the pieces the stretch covers, plus the
    /// circular segment of every arc part.
    pub fn stretch_area(&self, s_a: f64, s_b: f64) -> f64 {
        let per = self.perimeter();
        let mut remaining = (s_b - s_a).rem_euclid(per);
        let (mut i, mut t0) = self.locate(s_a);
        let pa = self.pieces[i].at(t0).0;
        let mut area = 0.0;
        let n = self.pieces.len();
        let mut visited = 0;
        while remaining > 0.0 && visited <= n {
            let piece = self.pieces[i];
            let t1 = (t0 + remaining).min(piece.length());
            let (q0, q1) = (piece.at(t0).0, piece.at(t1).0);
            area += 0.5 * cross(sub(q0, pa), sub(q1, pa));
            if let Piece::Arc { radius, sweep, .. } = piece {
                area += 0.5 * radius * radius * x_minus_sin(sweep.signum() * (t1 - t0) / radius);
            }
            remaining -= t1 - t0;
            i = (i + 1) % n;
            t0 = 0.0;
            visited += 1;
        }
        // The fan is the loop "stretch, then chord back", counter-clockwise positive: positive when
        // the stretch lies right of the chord's direction.
        area
    }

    /// Arc length of the point of the outline nearest `p` (per piece exactly: a segment's
    /// clamped projection, an arc's radial point if it lies on the arc, or its ends).
    pub fn nearest(&self, p: P) -> f64 {
        let n = self.pieces.len();
        let far2 = |i: usize| {
            let d = sub(self.middles[i], p);
            d[0] * d[0] + d[1] * d[1]
        };
        let mut best = (f64::INFINITY, 0.0);
        let consider_piece = |i: usize, best: &mut (f64, f64)| {
            let piece = self.pieces[i];
            let l = self.starts[i + 1] - self.starts[i];
            let mut consider = |t: f64| {
                let d = norm(sub(piece.at(t).0, p));
                if d < best.0 {
                    *best = (d, self.starts[i] + t);
                }
            };
            match piece {
                Piece::Segment { from, to } => {
                    let e = sub(to, from);
                    consider((dot(sub(p, from), e) / norm(e)).clamp(0.0, l));
                }
                Piece::Arc { centre, radius, start, sweep } => {
                    consider(0.0);
                    consider(l);
                    let q = sub(p, centre);
                    if q != [0.0, 0.0] {
                        let t = ((q[1].atan2(q[0]) - start) * sweep.signum()).rem_euclid(TAU);
                        if t <= sweep.abs() {
                            consider(t * radius);
                        }
                    }
                }
            }
        };
        // The piece whose middle is nearest first; then every point of a piece lies within half
        // its length of its middle, so a piece whose middle is farther than the best distance
        // so far plus that half cannot hold a nearer point and is skipped.
        let first = (0..n).min_by(|&a, &b| far2(a).total_cmp(&far2(b))).unwrap_or(0);
        consider_piece(first, &mut best);
        for i in (0..n).filter(|&i| i != first) {
            let r = best.0 + 0.5 * (self.starts[i + 1] - self.starts[i]);
            if far2(i) <= r * r {
                consider_piece(i, &mut best);
            }
        }
        best.1.rem_euclid(self.perimeter())
    }
}

/// Deviation of three directions from 120 degrees between neighbours: the largest
/// `|gap - 2 pi / 3|` over the three angular gaps between them, sorted around the circle.
pub fn plateau_deviation(t: [P; 3]) -> f64 {
    let mut a = t.map(|v| v[1].atan2(v[0]));
    a.sort_by(f64::total_cmp);
    let gaps = [a[1] - a[0], a[2] - a[1], a[0] + TAU - a[2]];
    gaps.iter().map(|g| (g - 2.0 * PI / 3.0).abs()).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foamproto::v1::{OutlinePiece, Vec2, outline_piece::Arc, outline_piece::Segment};

    fn circle(r: f64, c: P, start: f64) -> Outline {
        let piece = OutlinePiece {
            piece: Some(outline_piece::Piece::Arc(Arc {
                centre: Some(Vec2 { x: c[0], y: c[1] }),
                radius: r,
                start_angle: start,
                sweep: TAU,
            })),
        };
        Outline::new(&Obstacle { outline: vec![piece], ..Default::default() }).unwrap()
    }

    #[test]
    fn series_agree_with_closed_forms_where_both_are_accurate() {
        for x in [0.3f64, 0.49, 0.5, 0.9, 0.99] {
            assert!((sinc(x) - x.sin() / x).abs() < 1e-15);
            // The closed form errs by about eps * x (cancellation), the series by less.
            assert!((x_minus_sin(x) - (x - x.sin())).abs() < 4.0 * f64::EPSILON * x);
        }
        // Tiny angles: the leading terms.
        assert_eq!(sinc(1e-9), 1.0);
        assert!((x_minus_sin(1e-5) / (1e-15 / 6.0) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn arc_formulas_on_a_half_circle_and_a_straight_film() {
        // A half circle of radius 1 bulging right of (0,0) -> (2,0): phi = pi/2.
        let c = [2.0, 0.0];
        let phi = PI / 2.0;
        assert!((arc_length(c, phi) - PI).abs() < 1e-15);
        assert!((segment_area(c, phi) - PI / 2.0).abs() < 1e-15);
        assert!((curvature(c, phi) - 1.0).abs() < 1e-15);
        let (t0, t1) = end_tangents(c, phi);
        assert!(norm(sub(t0, [0.0, -1.0])) < 1e-15 && norm(sub(t1, [0.0, -1.0])) < 1e-15);
        assert_eq!(segment_area(c, 0.0), 0.0);
        assert_eq!(arc_length(c, 0.0), 2.0);
        // Small phi: area d^2 phi / 6 to first order, to relative phi^2 / ... accuracy.
        let a = segment_area([1.0, 0.0], 1e-6);
        assert!((a / (1e-6 / 6.0) - 1.0).abs() < 1e-11);
    }

    #[test]
    fn circle_outline_points_normals_areas_and_nearest() {
        let o = circle(0.5, [1.0, 2.0], 0.3);
        assert!((o.perimeter() - PI).abs() < 1e-15);
        assert!((o.area() - PI / 4.0).abs() < 1e-15);
        assert!(o.closure_gap() < 1e-15);
        let s = 0.7;
        let p = o.point(s);
        let n = o.normal(s);
        assert!(norm(sub(add([1.0, 2.0], scale(n, 0.5)), p)) < 1e-15);
        // Stretch over half the circle: half its area.
        assert!((o.stretch_area(0.2, 0.2 + PI / 2.0) - PI / 8.0).abs() < 1e-15);
        // Across the start point.
        assert!((o.stretch_area(PI - 0.1, 0.1) - o.stretch_area(0.5, 0.7)).abs() < 1e-15);
        assert!((o.nearest(add(p, scale(n, 0.1))) - s).abs() < 1e-14);
    }

    /// A stadium: a bottom segment from (0, 0) to (l, 0), a half circle of radius r up to (l, 2r),
    /// the top segment back to (0, 2r), a half circle down to the start.
    fn stadium(l: f64, r: f64) -> Outline {
        let v = |x: f64, y: f64| Some(Vec2 { x, y });
        let seg = |a, b| OutlinePiece { piece: Some(outline_piece::Piece::Segment(Segment { from: a, to: b })) };
        let arc = |c, start| OutlinePiece {
            piece: Some(outline_piece::Piece::Arc(Arc { centre: c, radius: r, start_angle: start, sweep: PI })),
        };
        let pieces = vec![
            seg(v(0.0, 0.0), v(l, 0.0)),
            arc(v(l, r), -PI / 2.0),
            seg(v(l, 2.0 * r), v(0.0, 2.0 * r)),
            arc(v(0.0, r), PI / 2.0),
        ];
        Outline::new(&Obstacle { outline: pieces, ..Default::default() }).unwrap()
    }

    #[test]
    fn stadium_outline_across_segments_and_arcs() {
        let (l, r) = (2.0, 0.5);
        let o = stadium(l, r);
        assert!(o.closure_gap() < 1e-15);
        assert!((o.perimeter() - (2.0 * l + TAU * r)).abs() < 1e-14);
        assert!((o.area() - (2.0 * r * l + PI * r * r)).abs() < 1e-14);
        // Along the bottom segment: no area; over the right half circle: half a disc; from the
        // middle of the bottom to the middle of the top: half the stadium.
        assert!(o.stretch_area(0.2, 1.5).abs() < 1e-15);
        assert!((o.stretch_area(l, l + PI * r) - PI * r * r / 2.0).abs() < 1e-14);
        let half = o.stretch_area(l / 2.0, l + PI * r + l / 2.0);
        assert!((half - o.area() / 2.0).abs() < 1e-14, "{half}");
        // Normals: down on the bottom, right at the right end; nearest points.
        assert!(norm(sub(o.normal(1.0), [0.0, -1.0])) < 1e-15);
        assert!(norm(sub(o.normal(l + PI * r / 2.0), [1.0, 0.0])) < 1e-15);
        assert!((o.nearest([1.0, -0.3]) - 1.0).abs() < 1e-15);
        assert!((o.nearest([l + 2.0, r]) - (l + PI * r / 2.0)).abs() < 1e-14);
    }

    #[test]
    fn film_points_lie_on_the_arc_and_depths_inside_a_stadium() {
        // The half circle of radius 1 bulging right of (0,0) -> (2,0): centre (1, 0).
        for t in [0.0, 0.1, 0.5, 0.77, 1.0] {
            let q = film_point([2.0, 0.0], PI / 2.0, t);
            assert!((norm(sub(q, [1.0, 0.0])) - 1.0).abs() < 1e-15, "{t}: {q:?}");
        }
        assert!(norm(sub(film_point([2.0, 0.0], PI / 2.0, 0.5), [1.0, -1.0])) < 1e-15);
        // Straight, and tiny angles keep their sagitta (d phi (1 - x^2) / 4, x = 2t - 1).
        assert!(norm(sub(film_point([2.0, 4.0], 0.0, 0.25), [0.5, 1.0])) < 1e-15);
        let q = film_point([1.0, 0.0], 1e-9, 0.3);
        assert!((q[1] + 0.25e-9 * 0.84).abs() < 1e-24 && (q[0] - 0.3).abs() < 1e-15, "{q:?}");
        let o = stadium(2.0, 0.5);
        assert!((o.depth([1.0, 0.2]) - 0.2).abs() < 1e-15);
        assert!((o.depth([2.3, 0.5]) - 0.2).abs() < 1e-15);
        assert_eq!(o.depth([1.0, -0.2]), 0.0);
        assert_eq!(o.depth([3.0, 0.5]), 0.0);
        // Every point lies within the reach about the centre.
        assert!((o.reach([1.0, 0.5]) - 1.5).abs() < 1e-15);
    }

    #[test]
    fn plateau_deviation_of_symmetric_and_skewed_triples() {
        let t = |a: f64| [a.cos(), a.sin()];
        assert!(plateau_deviation([t(0.1), t(0.1 + 2.0 * PI / 3.0), t(0.1 - 2.0 * PI / 3.0)]) < 1e-15);
        let d = plateau_deviation([t(0.0), t(2.0 * PI / 3.0 + 0.01), t(-2.0 * PI / 3.0)]);
        assert!((d - 0.01).abs() < 1e-14, "{d}");
    }
}
