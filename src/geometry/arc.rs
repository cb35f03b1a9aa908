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

use nalgebra::{Matrix3, Vector2, Vector3};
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

/// Evaluate `sum c[k] t^k` and its first two derivatives in phi, where t = phi^2 and the series
/// is multiplied by phi^odd (0 or 1).
fn eval_even_series(c: &[f64; TERMS], phi: f64, odd: bool) -> (f64, f64, f64) {
    // f(phi) = phi^odd * S(t); S' = dS/dt.
    let t = phi * phi;
    let (mut s, mut ds, mut dds) = (0.0, 0.0, 0.0);
    for k in (0..TERMS).rev() {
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
    let f = ShapeFunctions::at(phi);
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
    let f = ShapeFunctions::at(phi);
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

/// Arc length.
pub fn length(chord: Vec2, phi: f64) -> f64 {
    chord.norm() * ShapeFunctions::at(phi).g
}

/// Signed area between the chord and the arc, positive when the arc bulges to the right of `a -> b`.
pub fn segment_area(chord: Vec2, phi: f64) -> f64 {
    chord.norm_squared() * ShapeFunctions::at(phi).h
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
    let d = chord.norm();
    let u = chord / d;
    let n = Vec2::new(u.y, -u.x); // right-hand normal: phi > 0 bulges this way
    if phi.abs() < 1e-12 {
        return chord * t;
    }
    let r = d / (2.0 * phi.sin());
    // Centre at the chord midpoint minus n * r cos(phi) (on the left for phi > 0).
    let centre = chord * 0.5 - n * (r * phi.cos());
    let start = -centre;
    let angle = 2.0 * phi * t; // about a centre on the left, a -> b runs counter-clockwise
    centre + rotate(start, angle)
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
}
