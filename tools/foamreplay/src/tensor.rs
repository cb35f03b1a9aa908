//! Symmetric 2 x 2 tensors: the texture M = <l (x) l> of the bubble links and the strain
//! U = (log M - log M0) / 2 (Aubouy et al. 2003; Graner et al. 2008), which need the eigenvalues
//! and the matrix logarithm, in closed form.

/// `[[xx, xy], [xy, yy]]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub xy: f64,
    pub yy: f64,
}

impl Sym2 {
    /// `l (x) l`.
    pub fn outer(l: [f64; 2]) -> Sym2 {
        Sym2 { xx: l[0] * l[0], xy: l[0] * l[1], yy: l[1] * l[1] }
    }

    pub fn add(&mut self, o: Sym2) {
        self.xx += o.xx;
        self.xy += o.xy;
        self.yy += o.yy;
    }

    pub fn scaled(self, k: f64) -> Sym2 {
        Sym2 { xx: k * self.xx, xy: k * self.xy, yy: k * self.yy }
    }

    pub fn trace(self) -> f64 {
        self.xx + self.yy
    }

    /// Eigenvalues (larger first) and the angle of the larger one's eigenvector from the x axis
    /// (radians, in (-pi/2, pi/2]).
    pub fn eigen(self) -> (f64, f64, f64) {
        let mean = 0.5 * (self.xx + self.yy);
        let half = 0.5 * (self.xx - self.yy);
        let r = half.hypot(self.xy);
        let angle = 0.5 * self.xy.atan2(half);
        (mean + r, mean - r, angle)
    }

    /// The matrix logarithm; `None` unless both eigenvalues are positive.
    pub fn log(self) -> Option<Sym2> {
        let (a, b, angle) = self.eigen();
        if !(a > 0.0 && b > 0.0 && a.is_finite()) {
            return None;
        }
        let (la, lb) = (a.ln(), b.ln());
        // R diag(la, lb) R^T with R the rotation by `angle`.
        let (s, c) = angle.sin_cos();
        let (half_sum, half_diff) = (0.5 * (la + lb), 0.5 * (la - lb));
        let (c2, s2) = (c * c - s * s, 2.0 * s * c);
        Some(Sym2 { xx: half_sum + half_diff * c2, xy: half_diff * s2, yy: half_sum - half_diff * c2 })
    }

    /// The inverse; `None` if singular.
    pub fn inverse(self) -> Option<Sym2> {
        let det = self.xx * self.yy - self.xy * self.xy;
        (det != 0.0 && det.is_finite()).then(|| Sym2 { xx: self.yy / det, xy: -self.xy / det, yy: self.xx / det })
    }

    /// `a b + b a` (symmetric for symmetric a and b).
    pub fn anticommutator(a: Sym2, b: Sym2) -> Sym2 {
        Sym2 {
            xx: 2.0 * (a.xx * b.xx + a.xy * b.xy),
            xy: a.xx * b.xy + a.xy * b.yy + b.xx * a.xy + b.xy * a.yy,
            yy: 2.0 * (a.xy * b.xy + a.yy * b.yy),
        }
    }

    /// Size of the trace-free part, sqrt(((xx - yy) / 2)^2 + xy^2): for a strain, the shear
    /// magnitude (half the difference of the eigenvalues).
    pub fn deviator_norm(self) -> f64 {
        (0.5 * (self.xx - self.yy)).hypot(self.xy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_of_a_rotated_diagonal_tensor() {
        // R diag(e^2, e^-1) R^T, R by 30 degrees: log = R diag(2, -1) R^T.
        let (s, c) = (30f64.to_radians().sin(), 30f64.to_radians().cos());
        let (a, b) = (2f64.exp(), (-1f64).exp());
        let m = Sym2 { xx: a * c * c + b * s * s, xy: (a - b) * s * c, yy: a * s * s + b * c * c };
        let l = m.log().unwrap();
        // Tolerance: a few ulps of the largest entry (e^2) lost in the eigen decomposition.
        assert!((l.xx - (2.0 * c * c - s * s)).abs() < 1e-14, "{l:?}");
        assert!((l.xy - 3.0 * s * c).abs() < 1e-14, "{l:?}");
        assert!((l.yy - (2.0 * s * s - c * c)).abs() < 1e-14, "{l:?}");
        let (_, _, angle) = m.eigen();
        assert!((angle - 30f64.to_radians()).abs() < 1e-14);
        assert_eq!(Sym2 { xx: 1.0, xy: 2.0, yy: 1.0 }.log(), None, "eigenvalues 3 and -1");
        // [[2, 1], [1, 3]]^-1 = [[3, -1], [-1, 2]] / 5; with [[1, 0], [0, 0]]: a b + b a = [[4, 1], [1, 0]].
        let a = Sym2 { xx: 2.0, xy: 1.0, yy: 3.0 };
        assert_eq!(a.inverse(), Some(Sym2 { xx: 0.6, xy: -0.2, yy: 0.4 }));
        assert_eq!(Sym2::anticommutator(a, Sym2 { xx: 1.0, xy: 0.0, yy: 0.0 }), Sym2 { xx: 4.0, xy: 1.0, yy: 0.0 });
    }
}
