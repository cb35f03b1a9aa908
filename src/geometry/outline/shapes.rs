//! The shapes catalogue: the paper's obstacles (and an arc-spline ellipse, and any custom chain),
//! built at a given area, centroid and incidence.

use super::piece::unit;
use super::{Outline, OutlineError, Piece};
use crate::geometry::Vec2;
use crate::geometry::arc::{cross, rotate};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Obstacle shapes (Boulogne & Cox 2011, figure 1, and an ellipse). Lengths may be given in any unit: [`build`] rescales.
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

pub(super) fn circle_pieces(c: Vec2, r: f64) -> Vec<Piece> {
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

pub(super) fn asymmetric_aerofoil(r1: f64, r2: f64, theta1: f64) -> Result<Vec<Piece>, OutlineError> {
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
    use crate::geometry::outline::tests::*;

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
