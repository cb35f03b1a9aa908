//! Contact integrals: the area and the first moment of the region between a stretch of the
//! outline and its chord, with their gradients and Hessians in the stretch's end points (the
//! obstacle's contribution to a bubble's area and to the forces).

use super::piece::sigma_minus_sin;
use super::{Outline, Piece};
use crate::geometry::Vec2;
use crate::geometry::arc::cross;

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

impl Outline {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::arc;
    use crate::geometry::outline::tests::*;
    use crate::geometry::outline::{Shape, build};
    use std::f64::consts::{PI, TAU};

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
}
