//! Films as exact circular arcs.
//!
//! A film is given by its chord `c = b - a` (end `b` already shifted to the periodic image that
//! the film reaches) and its signed half-angle `phi` in `(-pi, pi)`: the half of the angle the arc
//! subtends at its centre. `phi = 0` is a straight film; `phi > 0` bulges to the *right* of the
//! direction `a -> b`. Every length, area and curvature in foamflow comes from this module, so
//! that the solver, the forces and the exports agree to the last bit.
//!
//! With `d = |c|`:
//! - length `L = d g(phi)`, `g = phi / sin(phi)`
//! - segment area between chord and arc `A = d^2 h(phi)`, `h = (phi - sin phi cos phi) / (4 sin^2 phi)`
//! - curvature `kappa = 2 sin(phi) / d`
//!
//! `g` and `h` cancel catastrophically near `phi = 0`; below [`SERIES_LIMIT`] they and their first
//! two derivatives come from Taylor series (to 30th order) whose coefficients are derived at start-up
//! by power-series arithmetic from the series of sine and cosine, so no coefficient is typed by hand.

use nalgebra::{Matrix3, Matrix5, Vector2, Vector3, Vector5};
use std::sync::OnceLock;

pub type Vec2 = Vector2<f64>;

/// Below this |phi| the closed forms lose digits (relative error about eps / phi^2) and the series
/// are used; at 0.5 the series' first omitted term is below 1e-20 relative.
pub const SERIES_LIMIT: f64 = 0.5;

/// Number of even-power terms kept in each series (powers phi^0 .. phi^(2 TERMS - 2)).
const TERMS: usize = 16;

/// The shape functions of one arc and their first two derivatives in `phi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeFunctions {
    /// `g = phi / sin(phi)`: length over chord.
    pub g: f64,
    pub dg: f64,
    pub ddg: f64,
    /// `h = (phi - sin cos) / (4 sin^2)`: segment area over chord squared.
    pub h: f64,
    pub dh: f64,
    pub ddh: f64,
}

/// Taylor coefficients in powers of phi^2: `g(phi) = sum G[k] phi^(2k)`, `h(phi) = phi sum H[k] phi^(2k)`.
struct SeriesCoefficients {
    g: [f64; TERMS],
    h: [f64; TERMS],
}

fn series() -> &'static SeriesCoefficients {
    static COEFFS: OnceLock<SeriesCoefficients> = OnceLock::new();
    COEFFS.get_or_init(|| {
        // Series in t = phi^2 of sin(phi)/phi, cos(phi), and (phi - sin cos)/phi^3.
        let mut sinc = [0.0; TERMS + 1];
        let mut cos = [0.0; TERMS + 1];
        let mut fact = 1.0f64; // (2k)!
        for k in 0..=TERMS {
            if k > 0 {
                fact *= (2 * k - 1) as f64 * (2 * k) as f64;
            }
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            cos[k] = sign / fact;
            sinc[k] = sign / (fact * (2 * k + 1) as f64);
        }
        // sin cos / phi = sin(2 phi) / (2 phi) = sum sinc[k] (2 phi)^(2k)
        // (phi - sin cos)/phi^3 = -sum_{k>=1} sinc[k] 4^k phi^(2k-2)
        let mut num = [0.0; TERMS];
        let mut four_k = 1.0;
        for k in 1..=TERMS {
            four_k *= 4.0;
            num[k - 1] = -sinc[k] * four_k;
        }
        // sin^2/phi^2 = (sinc)^2
        let sinc2 = mul(&sinc[..TERMS], &sinc[..TERMS]);
        let g = recip(&sinc[..TERMS]);
        let inv_sinc2 = recip(&sinc2);
        let mut h = mul(&num, &inv_sinc2);
        for c in h.iter_mut() {
            *c /= 4.0;
        }
        let _ = cos;
        SeriesCoefficients { g, h }
    })
}

/// Product of two truncated power series.
fn mul(a: &[f64], b: &[f64]) -> [f64; TERMS] {
    let mut out = [0.0; TERMS];
    for i in 0..TERMS {
        for j in 0..TERMS - i {
            out[i + j] += a[i] * b[j];
        }
    }
    out
}

/// Reciprocal of a truncated power series with nonzero constant term.
fn recip(a: &[f64]) -> [f64; TERMS] {
    let mut out = [0.0; TERMS];
    out[0] = 1.0 / a[0];
    for n in 1..TERMS {
        let s: f64 = (1..=n).map(|k| a[k] * out[n - k]).sum();
        out[n] = -s / a[0];
    }
    out
}

/// `SERIES_CUTOFF[n - 3]`: the largest `t = phi^2` at which `n` terms of the series suffice. The
/// coefficients fall like `pi^(-2k)` (the functions are singular at `phi = pi`), so the omitted
/// part of a second derivative is about `n^2 (t / pi^2)^(n - 2)` of its leading term; the cut-offs
/// keep that below 1e-21 (`pi^2 (1e-21 / n^2)^(1 / (n - 2))`), far under the rounding.
const SERIES_CUTOFF: [f64; TERMS - 2] = [
    1.096623e-21,
    7.802607e-11,
    3.375357e-07,
    2.265813e-05,
    2.859305e-04,
    1.560521e-03,
    5.268161e-03,
    1.316133e-02,
    2.688721e-02,
    4.769397e-02,
    7.632621e-02,
    1.130520e-01,
    1.577531e-01,
    2.100306e-01,
];

/// Number of series terms needed at `t = phi^2` (nearly straight films, the common case, need
/// about half of them).
fn terms_for(t: f64) -> usize {
    SERIES_CUTOFF.iter().position(|&c| t <= c).map_or(TERMS, |i| i + 3)
}

/// Evaluate `sum c[k] t^k` and its first two derivatives in phi, where t = phi^2 and the series
/// is multiplied by phi^odd (0 or 1), with as many terms as `phi` needs ([`terms_for`]).
fn eval_even_series(c: &[f64; TERMS], phi: f64, odd: bool) -> (f64, f64, f64) {
    eval_even_series_terms(c, phi, odd, terms_for(phi * phi))
}

/// [`eval_even_series`] with the first `terms` terms.
fn eval_even_series_terms(c: &[f64; TERMS], phi: f64, odd: bool, terms: usize) -> (f64, f64, f64) {
    // f(phi) = phi^odd * S(t); S' = dS/dt.
    let t = phi * phi;
    let (mut s, mut ds, mut dds) = (0.0, 0.0, 0.0);
    for k in (0..terms).rev() {
        dds = dds * t + ds * 2.0;
        ds = ds * t + s;
        s = s * t + c[k];
    }
    // Horner above yields s = S(t), ds = S'(t), dds = S''(t) (scaled consistently).
    // d/dphi S(t) = 2 phi S', d2/dphi2 S(t) = 2 S' + 4 phi^2 S''.
    let d1 = 2.0 * phi * ds;
    let d2 = 2.0 * ds + 4.0 * t * dds;
    if odd {
        // f = phi S: f' = S + phi dS, f'' = 2 dS + phi d2S
        (phi * s, s + phi * d1, 2.0 * d1 + phi * d2)
    } else {
        (s, d1, d2)
    }
}

impl ShapeFunctions {
    pub fn at(phi: f64) -> Self {
        if phi.abs() < SERIES_LIMIT { Self::by_series(phi) } else { Self::closed_form(phi) }
    }

    fn by_series(phi: f64) -> Self {
        {
            let c = series();
            let (g, dg, ddg) = eval_even_series(&c.g, phi, false);
            let (h, dh, ddh) = eval_even_series(&c.h, phi, true);
            ShapeFunctions { g, dg, ddg, h, dh, ddh }
        }
    }

    fn closed_form(phi: f64) -> Self {
        let (s, co) = phi.sin_cos();
        let s2 = s * s;
        let w = s - phi * co; // sin - phi cos
        let g = phi / s;
        let dg = w / s2;
        // g'' = csc (phi (cot^2 + csc^2) - 2 cot)
        let ddg = (phi * (co * co + 1.0) - 2.0 * s * co) / (s2 * s);
        let h = (phi - s * co) / (4.0 * s2);
        let dh = w / (2.0 * s2 * s);
        // h' = w / (2 s^3), w' = phi s: h'' = (phi s^2 - 3 w cos) / (2 s^4)
        let ddh = (phi * s2 - 3.0 * w * co) / (2.0 * s2 * s2);
        ShapeFunctions { g, dg, ddg, h, dh, ddh }
    }
}

/// A value with its gradient and Hessian in the arc's three local variables `(c_x, c_y, phi)`.
#[derive(Clone, Copy, Debug)]
pub struct Local3 {
    pub value: f64,
    pub grad: Vector3<f64>,
    pub hess: Matrix3<f64>,
}

/// Arc length `d g(phi)` with exact first and second derivatives in `(c, phi)`.
pub fn length_derivatives(chord: Vec2, phi: f64) -> Local3 {
    length_derivatives_with(chord, &ShapeFunctions::at(phi))
}

/// [`length_derivatives`] and [`segment_area_derivatives`] of one film, sharing its shape
/// functions (the assembler needs both for every film).
pub fn length_and_segment_derivatives(chord: Vec2, phi: f64) -> (Local3, Local3) {
    let f = ShapeFunctions::at(phi);
    (length_derivatives_with(chord, &f), segment_area_derivatives_with(chord, &f))
}

fn length_derivatives_with(chord: Vec2, f: &ShapeFunctions) -> Local3 {
    let d = chord.norm();
    let u = chord / d;
    let p = (Matrix3::identity() - Vector3::new(u.x, u.y, 0.0) * Vector3::new(u.x, u.y, 0.0).transpose()) * (f.g / d);
    let mut hess = p;
    hess[(2, 2)] = d * f.ddg;
    hess[(0, 2)] = f.dg * u.x;
    hess[(1, 2)] = f.dg * u.y;
    hess[(2, 0)] = f.dg * u.x;
    hess[(2, 1)] = f.dg * u.y;
    Local3 { value: d * f.g, grad: Vector3::new(f.g * u.x, f.g * u.y, d * f.dg), hess }
}

/// Segment area `|c|^2 h(phi)` (positive on the right of the chord direction) with exact first
/// and second derivatives in `(c, phi)`.
pub fn segment_area_derivatives(chord: Vec2, phi: f64) -> Local3 {
    segment_area_derivatives_with(chord, &ShapeFunctions::at(phi))
}

fn segment_area_derivatives_with(chord: Vec2, f: &ShapeFunctions) -> Local3 {
    let d2 = chord.norm_squared();
    let mut hess = Matrix3::zeros();
    hess[(0, 0)] = 2.0 * f.h;
    hess[(1, 1)] = 2.0 * f.h;
    hess[(2, 2)] = d2 * f.ddh;
    hess[(0, 2)] = 2.0 * f.dh * chord.x;
    hess[(1, 2)] = 2.0 * f.dh * chord.y;
    hess[(2, 0)] = hess[(0, 2)];
    hess[(2, 1)] = hess[(1, 2)];
    Local3 { value: d2 * f.h, grad: Vector3::new(2.0 * f.h * chord.x, 2.0 * f.h * chord.y, d2 * f.dh), hess }
}

/// The first-moment shape function of a segment and its first two derivatives in `phi`.
///
/// In the chord frame (origin at the chord midpoint, `t` along the right-hand normal
/// `n = (u_y, -u_x)`, `u = c / d`) the signed segment region has `integral t dA = d^3 q(phi)`:
/// the first moment about the circle centre is `A * 4 R sin^3 / (3 (2 phi - sin 2 phi)) = d^3 / 12`
/// for every `phi` (with `A = R^2 (phi - sin cos)`, `R = d / (2 sin)`), and the centre lies at
/// `t = -R cos(phi)`, so `q = 1/12 - h cot(phi) / 2 = 1/12 - cos (phi - sin cos) / (8 sin^3)`.
/// `q` is even, `q = phi^2/60 + ...`; below [`SERIES_LIMIT`] it comes from its series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MomentShape {
    pub q: f64,
    pub dq: f64,
    pub ddq: f64,
}

/// Series of `q(phi) = phi^2 sum Q[k] phi^(2k)` (built from the series of `h`, cos and sinc).
fn moment_series() -> &'static [f64; TERMS] {
    static COEFFS: OnceLock<[f64; TERMS]> = OnceLock::new();
    COEFFS.get_or_init(|| {
        let mut sinc = [0.0; TERMS];
        let mut cos = [0.0; TERMS];
        let mut fact = 1.0f64;
        for k in 0..TERMS {
            if k > 0 {
                fact *= (2 * k - 1) as f64 * (2 * k) as f64;
            }
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            cos[k] = sign / fact;
            sinc[k] = sign / (fact * (2 * k + 1) as f64);
        }
        // h cot = (h / phi) * cos / (sin / phi): an even series P with P[0] = 1/6; q = -(P - 1/6) / 2.
        let p = mul(&mul(&series().h, &cos), &recip(&sinc));
        let mut q = [0.0; TERMS];
        for k in 0..TERMS - 1 {
            q[k] = -0.5 * p[k + 1];
        }
        q
    })
}

impl MomentShape {
    pub fn at(phi: f64) -> Self {
        if phi.abs() < SERIES_LIMIT { Self::by_series(phi) } else { Self::closed_form(phi) }
    }

    fn by_series(phi: f64) -> Self {
        // q = t Q(t), t = phi^2: evaluate Q with its phi-derivatives, then multiply by phi^2.
        let (s, d1, d2) = eval_even_series(moment_series(), phi, false);
        let t = phi * phi;
        MomentShape { q: t * s, dq: 2.0 * phi * s + t * d1, ddq: 2.0 * s + 4.0 * phi * d1 + t * d2 }
    }

    fn closed_form(phi: f64) -> Self {
        let (s, c) = phi.sin_cos();
        let s2 = s * s;
        let q = 1.0 / 12.0 - c * (phi - s * c) / (8.0 * s2 * s);
        // q' = (phi (1 + 2 cos^2) - 3 sin cos) / (8 sin^4)
        let u = phi * (1.0 + 2.0 * c * c) - 3.0 * s * c;
        let dq = u / (8.0 * s2 * s2);
        // u' = 4 sin (sin - phi cos): q'' = (sin^2 (sin - phi cos) - cos u) / (2 sin^5)
        let ddq = (s2 * (s - phi * c) - c * u) / (2.0 * s2 * s2 * s);
        MomentShape { q, dq, ddq }
    }
}

/// A value with its gradient and Hessian in five local variables `(a_x, a_y, c_x, c_y, phi)`.
#[derive(Clone, Copy, Debug)]
pub struct Local5 {
    pub value: f64,
    pub grad: Vector5<f64>,
    pub hess: Matrix5<f64>,
}

/// First x-moment `integral x dA` of the segment between the chord (from `a` to `a + chord`) and
/// the arc, signed like [`segment_area`]:
/// `M = |c|^2 (h(phi) (a_x + c_x / 2) + q(phi) c_y)` (area times the chord midpoint's x, plus the
/// moment about the chord, `d^3 q` along `n`, whose x-component is `c_y / d`).
pub fn segment_moment_x(a: Vec2, chord: Vec2, phi: f64) -> f64 {
    let h = ShapeFunctions::at(phi).h;
    let q = MomentShape::at(phi).q;
    chord.norm_squared() * (h * (a.x + 0.5 * chord.x) + q * chord.y)
}

/// [`segment_moment_x`] with exact first and second derivatives in `(a_x, a_y, c_x, c_y, phi)`.
pub fn segment_moment_x_derivatives(a: Vec2, chord: Vec2, phi: f64) -> Local5 {
    let f = ShapeFunctions::at(phi);
    let g = MomentShape::at(phi);
    let (cx, cy) = (chord.x, chord.y);
    let d2 = chord.norm_squared();
    let m = a.x + 0.5 * cx;
    let value = d2 * (f.h * m + g.q * cy);
    let grad = Vector5::new(
        f.h * d2,
        0.0,
        f.h * (2.0 * cx * m + 0.5 * d2) + 2.0 * g.q * cx * cy,
        2.0 * f.h * cy * m + g.q * (2.0 * cy * cy + d2),
        d2 * (f.dh * m + g.dq * cy),
    );
    let mut hess = Matrix5::zeros();
    let mut set = |i: usize, j: usize, v: f64| {
        hess[(i, j)] = v;
        hess[(j, i)] = v;
    };
    set(0, 2, 2.0 * f.h * cx);
    set(0, 3, 2.0 * f.h * cy);
    set(0, 4, f.dh * d2);
    set(2, 2, 2.0 * f.h * (m + cx) + 2.0 * g.q * cy);
    set(2, 3, f.h * cy + 2.0 * g.q * cx);
    set(3, 3, 2.0 * f.h * m + 6.0 * g.q * cy);
    set(2, 4, f.dh * (2.0 * cx * m + 0.5 * d2) + 2.0 * g.dq * cx * cy);
    set(3, 4, 2.0 * f.dh * cy * m + g.dq * (2.0 * cy * cy + d2));
    set(4, 4, d2 * (f.ddh * m + g.ddq * cy));
    Local5 { value, grad, hess }
}

/// Arc length.
pub fn length(chord: Vec2, phi: f64) -> f64 {
    chord.norm() * shape_values(phi).0
}

/// Signed area between the chord and the arc, positive when the arc bulges to the right of `a -> b`.
pub fn segment_area(chord: Vec2, phi: f64) -> f64 {
    chord.norm_squared() * shape_values(phi).1
}

/// Length and signed segment area together (one shape evaluation).
pub fn length_and_segment_area(chord: Vec2, phi: f64) -> (f64, f64) {
    let (g, h) = shape_values(phi);
    (chord.norm() * g, chord.norm_squared() * h)
}

/// `(g, h)` of [`ShapeFunctions`] without their derivatives (for values only: energies, areas).
fn shape_values(phi: f64) -> (f64, f64) {
    if phi.abs() < SERIES_LIMIT {
        let c = series();
        let t = phi * phi;
        let (mut g, mut h) = (0.0, 0.0);
        for k in (0..terms_for(t)).rev() {
            g = g * t + c.g[k];
            h = h * t + c.h[k];
        }
        (g, phi * h)
    } else {
        let (s, co) = phi.sin_cos();
        (phi / s, (phi - s * co) / (4.0 * s * s))
    }
}

/// Signed curvature `2 sin(phi) / d`: positive when the arc bulges to the right of `a -> b`, i.e.
/// when the bubble on the left has the higher pressure (Laplace: `p_left - p_right = gamma kappa`).
pub fn curvature(chord: Vec2, phi: f64) -> f64 {
    2.0 * phi.sin() / chord.norm()
}

/// Unit tangent of the arc at its start `a`, pointing into the film.
pub fn tangent_at_start(chord: Vec2, phi: f64) -> Vec2 {
    // A bulge to the right (phi > 0) leaves `a` turned clockwise by phi from the chord.
    rotate(chord / chord.norm(), -phi)
}

/// Unit tangent of the arc at its end `b`, pointing into the film (away from `b`).
pub fn tangent_at_end(chord: Vec2, phi: f64) -> Vec2 {
    -rotate(chord / chord.norm(), phi)
}

/// Point on the arc at parameter `t` in `[0, 1]` (by angle), relative to the start `a`.
pub fn point_at(chord: Vec2, phi: f64, t: f64) -> Vec2 {
    // Sagitta-free form: the arc point at angle fraction t is a + chord-frame coordinates.
    if phi.abs() < 1e-12 {
        return chord * t;
    }
    let (centre, _) = centre(Vec2::zeros(), chord, phi);
    let start = -centre;
    let angle = 2.0 * phi * t; // about a centre on the left, a -> b runs counter-clockwise
    centre + rotate(start, angle)
}

/// The centre of the arc from `a` with chord `chord` and half-angle `phi != 0`, and its signed
/// radius `|chord| / (2 sin phi)`: the centre lies at the chord's midpoint minus the right-hand
/// normal times `r cos phi` (on the left for `phi > 0`, where the arc bulges right), so that the
/// arc runs from `a` through the angle `2 phi` about it.
pub fn centre(a: Vec2, chord: Vec2, phi: f64) -> (Vec2, f64) {
    let d = chord.norm();
    let u = chord / d;
    let n = Vec2::new(u.y, -u.x); // right-hand normal: phi > 0 bulges this way
    let r = d / (2.0 * phi.sin());
    (a + chord * 0.5 - n * (r * phi.cos()), r)
}

pub fn rotate(v: Vec2, angle: f64) -> Vec2 {
    let (s, c) = angle.sin_cos();
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// z-component of the cross product.
pub fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The value-only shape functions equal the full ones (same series and closed forms).
    #[test]
    fn shape_values_match_shape_functions() {
        for i in -300..=300 {
            let phi = i as f64 * 0.01;
            let (g, h) = shape_values(phi);
            let f = ShapeFunctions::at(phi);
            assert!((g - f.g).abs() <= 2.0 * f64::EPSILON * f.g.abs(), "g at {phi}");
            assert!((h - f.h).abs() <= 2.0 * f64::EPSILON * f.h.abs().max(f64::MIN_POSITIVE), "h at {phi}");
        }
    }

    /// The shortened series agree with all 16 terms to round-off (4 ulps), values and both
    /// derivatives, across the series range.
    #[test]
    fn shortened_series_match_the_full_ones() {
        let full = |c: &[f64; TERMS], phi: f64, odd: bool| eval_even_series_terms(c, phi, odd, TERMS);
        let c = series();
        let mut worst = 0.0f64;
        for i in 1..=5000 {
            let phi = SERIES_LIMIT * (i as f64 / 5000.0).powi(3);
            for (coeffs, odd) in [(&c.g, false), (&c.h, true), (moment_series(), false)] {
                let a = eval_even_series(coeffs, phi, odd);
                let b = full(coeffs, phi, odd);
                for (x, y) in [(a.0, b.0), (a.1, b.1), (a.2, b.2)] {
                    worst = worst.max((x - y).abs() / y.abs().max(f64::MIN_POSITIVE));
                }
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "shortened series differ by {worst:e}");
    }

    #[test]
    fn series_matches_closed_form_where_both_hold() {
        // The closed forms lose about C eps / phi^2 relative to cancellation (C of order 10 for the
        // second derivatives), the series' truncation is below 1e-15 relative up to |phi| = 0.8,
        // so all six functions agree to 100 eps / phi^2.
        for &phi in &[0.2f64, -0.3, 0.45, 0.5, -0.6, 0.8] {
            let a = ShapeFunctions::by_series(phi);
            let b = ShapeFunctions::closed_form(phi);
            for (x, y) in [(a.g, b.g), (a.dg, b.dg), (a.ddg, b.ddg), (a.h, b.h), (a.dh, b.dh), (a.ddh, b.ddh)] {
                let tol = 100.0 * f64::EPSILON / (phi * phi);
                assert!((x - y).abs() <= tol * y.abs().max(1e-3), "phi {phi}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn series_leading_terms() {
        // Known expansions: g = 1 + phi^2/6 + 7 phi^4/360, h = phi/6 + phi^3/45 + phi^5/315.
        let c = series();
        assert!((c.g[0] - 1.0).abs() < 1e-16);
        assert!((c.g[1] - 1.0 / 6.0).abs() < 1e-16);
        assert!((c.g[2] - 7.0 / 360.0).abs() < 1e-16);
        assert!((c.h[0] - 1.0 / 6.0).abs() < 1e-16);
        assert!((c.h[1] - 1.0 / 45.0).abs() < 1e-16);
        assert!((c.h[2] - 1.0 / 315.0).abs() < 1e-16);
    }

    #[test]
    fn shape_derivatives_match_finite_differences() {
        // Central differences with step 1e-5 are accurate to about 1e-9 relative.
        for &phi in &[-2.9, -1.5, -0.6, -0.49, -0.1, 0.0, 1e-7, 0.3, 0.51, 1.2, 2.5, 3.1] {
            let e = 1e-6;
            let p = ShapeFunctions::at(phi + e);
            let m = ShapeFunctions::at(phi - e);
            let f = ShapeFunctions::at(phi);
            // Truncation error e^2 f(3)/6 relative to each function's own scale stays below 1e-7,
            // even at phi = 3.1 where the derivatives grow like 1/sin^4.
            let close = |fd: f64, exact: f64| (fd - exact).abs() < 1e-7 * (1.0 + exact.abs());
            assert!(close((p.g - m.g) / (2.0 * e), f.dg), "dg {phi}");
            assert!(close((p.dg - m.dg) / (2.0 * e), f.ddg), "ddg {phi}");
            assert!(close((p.h - m.h) / (2.0 * e), f.dh), "dh {phi}");
            assert!(close((p.dh - m.dh) / (2.0 * e), f.ddh), "ddh {phi}");
        }
    }

    #[test]
    fn local_derivatives_match_finite_differences() {
        let chord = Vec2::new(0.031, -0.012);
        for &phi in &[-1.3, -0.2, 0.0, 0.05, 0.7, 2.2] {
            for which in 0..2 {
                let f = |x: Vector3<f64>| {
                    let c = Vec2::new(x[0], x[1]);
                    if which == 0 { length_derivatives(c, x[2]) } else { segment_area_derivatives(c, x[2]) }
                };
                let x0 = Vector3::new(chord.x, chord.y, phi);
                let l = f(x0);
                for i in 0..3 {
                    let e = 1e-6;
                    let mut xp = x0;
                    xp[i] += e;
                    let mut xm = x0;
                    xm[i] -= e;
                    let (p, m) = (f(xp), f(xm));
                    let scale = 1.0 + l.grad.norm();
                    assert!(((p.value - m.value) / (2.0 * e) - l.grad[i]).abs() < 1e-7 * scale);
                    let hscale = 1.0 + l.hess.norm();
                    for j in 0..3 {
                        let fd = (p.grad[j] - m.grad[j]) / (2.0 * e);
                        assert!((fd - l.hess[(j, i)]).abs() < 1e-6 * hscale, "hess {which} {i}{j} phi {phi}");
                    }
                }
            }
        }
    }

    #[test]
    fn laplace_law_from_stationarity() {
        // d/dphi (gamma L - dp A) = 0 exactly when dp = gamma * curvature (see module docs).
        let chord = Vec2::new(0.02, 0.01);
        for &phi in &[-2.0, -0.3, 0.01, 0.4, 1.7] {
            let l = length_derivatives(chord, phi);
            let a = segment_area_derivatives(chord, phi);
            let dp = l.grad[2] / a.grad[2];
            assert!((dp - curvature(chord, phi)).abs() < 1e-10 * (1.0 + dp.abs()));
        }
    }

    #[test]
    fn arc_points_and_tangents_are_consistent() {
        let chord = Vec2::new(0.3, 0.1);
        for &phi in &[-1.0, 0.4, 2.0] {
            assert!((point_at(chord, phi, 0.0)).norm() < 1e-14);
            assert!((point_at(chord, phi, 1.0) - chord).norm() < 1e-14);
            // Midpoint lies on the right of the chord for phi > 0 at sagitta distance.
            let mid = point_at(chord, phi, 0.5);
            let d = chord.norm();
            let sag = d / 2.0 * (phi / 2.0).tan();
            let right = Vec2::new(chord.y, -chord.x) / d;
            assert!((mid - chord * 0.5 - right * sag).norm() < 1e-13);
            let t0 = tangent_at_start(chord, phi);
            let fd = point_at(chord, phi, 1e-7) / (point_at(chord, phi, 1e-7).norm());
            assert!((t0 - fd).norm() < 1e-6);
            let t1 = tangent_at_end(chord, phi);
            let q = point_at(chord, phi, 1.0 - 1e-7) - chord;
            assert!((t1 - q / q.norm()).norm() < 1e-6);
            // Length by summing small chords.
            let n = 20000;
            let mut s = 0.0;
            for k in 0..n {
                s += (point_at(chord, phi, (k + 1) as f64 / n as f64) - point_at(chord, phi, k as f64 / n as f64))
                    .norm();
            }
            assert!((s - length(chord, phi)).abs() < 1e-8);
        }
    }
    /// Signed area and x-moment of the polygon a -> arc points -> b (closed by the chord), with
    /// `n` arc pieces; the orientation makes its area match `segment_area` in sign.
    fn polygonised_segment(a: Vec2, chord: Vec2, phi: f64, n: usize) -> (f64, f64) {
        let pts: Vec<Vec2> = (0..=n).map(|k| a + point_at(chord, phi, k as f64 / n as f64)).collect();
        let (mut area, mut mom) = (0.0, 0.0);
        for k in 0..pts.len() {
            // Relative to a for accuracy; the moment is shifted back by a.x * area.
            let (u, v) = (pts[k] - a, pts[(k + 1) % pts.len()] - a);
            let w = cross(u, v);
            area += 0.5 * w;
            mom += (u.x + v.x) * w / 6.0;
        }
        // The polygon runs along the arc from a to b and back along the chord: for phi > 0 the
        // region is on the left of b -> a, so the polygon is counter-clockwise, like the sign of
        // `segment_area`.
        (area, mom + a.x * area)
    }

    #[test]
    fn moment_series_matches_closed_form_where_both_hold() {
        // q'' of the closed form cancels worst (its numerator is O(phi^5) from O(phi) terms):
        // relative round-off about 10 eps / phi^4; 200 eps / phi^4 has margin.
        for &phi in &[0.2f64, -0.3, 0.45, 0.5, -0.6, 0.8] {
            let a = MomentShape::by_series(phi);
            let b = MomentShape::closed_form(phi);
            let tol = 200.0 * f64::EPSILON / phi.powi(4);
            for (x, y) in [(a.q, b.q), (a.dq, b.dq), (a.ddq, b.ddq)] {
                assert!((x - y).abs() <= tol * y.abs(), "phi {phi}: {x} vs {y}");
            }
        }
        // Leading terms: q = phi^2/60 + ..., and smooth across the switch.
        let c = moment_series();
        assert!((c[0] - 1.0 / 60.0).abs() < 1e-17);
        let (lo, hi) = (MomentShape::at(SERIES_LIMIT * (1.0 - 1e-15)), MomentShape::at(SERIES_LIMIT));
        assert!((lo.q - hi.q).abs() < 1e-15 * hi.q);
        assert!((lo.dq - hi.dq).abs() < 1e-14 * hi.dq);
        assert!((lo.ddq - hi.ddq).abs() < 1e-13 * hi.ddq);
    }

    #[test]
    fn moment_shape_derivatives_match_finite_differences() {
        for &phi in &[-2.9, -1.5, -0.6, -0.49, -0.1, 0.0, 1e-7, 0.3, 0.51, 1.2, 2.5, 3.0] {
            let e = 1e-6;
            let (p, m, f) = (MomentShape::at(phi + e), MomentShape::at(phi - e), MomentShape::at(phi));
            let close = |fd: f64, exact: f64| (fd - exact).abs() < 1e-7 * (1.0 + exact.abs());
            assert!(close((p.q - m.q) / (2.0 * e), f.dq), "dq {phi}");
            assert!(close((p.dq - m.dq) / (2.0 * e), f.ddq), "ddq {phi}");
        }
    }

    #[test]
    fn segment_moment_matches_numerical_integration() {
        // Polygonised with n and 2n pieces; the error is c2/n^2 + c4/n^4 + ..., so Richardson
        // extrapolation leaves O(1/n^4) ~ 1e-16 relative; round-off of the sums about 1e-13.
        let a = Vec2::new(1.7, -0.4);
        for &chord in &[Vec2::new(0.3, 0.1), Vec2::new(-0.05, 0.21), Vec2::new(0.0, -0.7)] {
            for &phi in &[-2.8, -1.0, -0.3, 1e-3, 0.2, 0.49, 0.51, 1.4, 2.9] {
                let n = 4000;
                let (a1, m1) = polygonised_segment(a, chord, phi, n);
                let (a2, m2) = polygonised_segment(a, chord, phi, 2 * n);
                let area = (4.0 * a2 - a1) / 3.0;
                let mom = (4.0 * m2 - m1) / 3.0;
                let exact_a = segment_area(chord, phi);
                // The arc points carry round-off eps R (R = d / (2 sin phi), large for small phi): an
                // absolute floor 1e-12 d^2 (times the lever arm for moments) on top of 1e-10 relative.
                let d2 = chord.norm_squared();
                let lever = a.norm() + chord.norm();
                assert!((area - exact_a).abs() < 1e-10 * exact_a.abs() + 1e-12 * d2, "area {phi}: {area} vs {exact_a}");
                let exact = segment_moment_x(a, chord, phi);
                let tol = 1e-10 * exact.abs() + 1e-12 * d2 * lever;
                assert!((mom - exact).abs() < tol, "moment {chord:?} {phi}: {mom} vs {exact}");
                // The moment about a vertical line through the midpoint: centroid offset only.
                let mid = a + chord * 0.5;
                let own = exact - mid.x * exact_a;
                // (the part that the series carries: it is ~ d^3 phi^2 / 60 for small phi)
                let shifted = a - Vec2::new(mid.x, 0.0);
                let (_, o1) = polygonised_segment(shifted, chord, phi, n);
                let (_, o2) = polygonised_segment(shifted, chord, phi, 2 * n);
                let o = (4.0 * o2 - o1) / 3.0;
                assert!(
                    (own - o).abs() < 1e-10 * own.abs() + 1e-12 * d2 * chord.norm(),
                    "own {chord:?} {phi}: {own} vs {o}"
                );
            }
        }
    }

    #[test]
    fn segment_moment_derivatives_match_finite_differences() {
        let a0 = Vec2::new(0.8, 0.3);
        let chord = Vec2::new(0.031, -0.012);
        for &phi in &[-1.3, -0.2, 0.0, 0.05, 0.4999, 0.5, 0.7, 2.2] {
            let x0 = Vector5::new(a0.x, a0.y, chord.x, chord.y, phi);
            let f = |x: Vector5<f64>| segment_moment_x_derivatives(Vec2::new(x[0], x[1]), Vec2::new(x[2], x[3]), x[4]);
            let l = f(x0);
            assert!((l.value - segment_moment_x(a0, chord, phi)).abs() <= 1e-16 * (1.0 + l.value.abs()));
            for i in 0..5 {
                let e = 1e-6;
                let mut xp = x0;
                xp[i] += e;
                let mut xm = x0;
                xm[i] -= e;
                let (p, m) = (f(xp), f(xm));
                let scale = 1e-3 + l.grad.norm();
                assert!(((p.value - m.value) / (2.0 * e) - l.grad[i]).abs() < 1e-8 * scale, "grad {i} phi {phi}");
                let hscale = 1e-3 + l.hess.norm();
                for j in 0..5 {
                    let fd = (p.grad[j] - m.grad[j]) / (2.0 * e);
                    assert!((fd - l.hess[(j, i)]).abs() < 1e-7 * hscale, "hess {i}{j} phi {phi}");
                }
            }
        }
    }
}
