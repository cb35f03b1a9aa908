//! Solves with the factorisation of [`KktPattern`]: the supernodal triangular solves (with their
//! AVX2 build), and the refined solves that restore the digits LDL^T without pivoting loses.

use super::KktPattern;
#[cfg(target_arch = "x86_64")]
use super::has_avx2;
use super::numeric::{NumericScratch, combine_columns};

/// Scratch vectors of the refined solve, kept so that a Newton step allocates nothing.
#[derive(Default)]
pub(super) struct Refinement {
    original: Vec<f64>,
    correction: Vec<f64>,
    xp: Vec<f64>,
    yp: Vec<f64>,
}

impl KktPattern {
    /// Solve `K x = b` in place with the current factorisation (unpermuted indices).
    pub fn solve(&mut self, b: &mut [f64]) {
        for (i, &p) in self.perm.iter().enumerate() {
            self.rhs[p] = b[i];
        }
        self.solve_permuted();
        for (i, &p) in self.perm.iter().enumerate() {
            b[i] = self.rhs[p];
        }
    }

    /// `L D L^T x = rhs` in place (permuted indices), supernode by supernode in plain loops over
    /// faer's storage (each supernode's columns stored column-major, the diagonal block's rows
    /// then the pattern's). faer's own solve calls dense kernels per supernode, whose overhead
    /// dominates on the few-column supernodes of a 2D foam: this takes half its time here.
    fn solve_permuted(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the features were detected on this processor.
            return unsafe { self.solve_permuted_avx2() };
        }
        self.solve_permuted_portable()
    }

    /// [`KktPattern::solve_permuted`] compiled for AVX2 (the same result to the last bit, see
    /// [`KktPattern::factorise_numeric_avx2`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn solve_permuted_avx2(&mut self) {
        self.solve_permuted_portable()
    }

    #[inline(always)]
    pub(super) fn solve_permuted_portable(&mut self) {
        let sym = &self.symbolic;
        let (begin, end) = (sym.supernode_begin(), sym.supernode_end());
        let (row_ptr, val_ptr, pattern_rows) = (sym.col_ptr_for_row_idx(), sym.col_ptr_for_val(), sym.row_idx());
        let NumericScratch { gathered, weights, .. } = &mut self.numeric;
        let (l, x) = (&self.l_values[..], &mut self.rhs[..]);
        let supernode = |s: usize| {
            let (start, m) = (begin[s], end[s] - begin[s]);
            let pattern = &pattern_rows[row_ptr[s]..row_ptr[s + 1]];
            (start, m, pattern, &l[val_ptr[s]..val_ptr[s] + (m + pattern.len()) * m])
        };
        // Unit lower triangle, supernode by supernode: its diagonal block, then the rows below
        // lose L_below times the block's solved unknowns.
        for s in 0..sym.n_supernodes() {
            let (start, m, pattern, panel) = supernode(s);
            let rows = m + pattern.len();
            for j in 0..m {
                let xj = x[start + j];
                for (xi, &v) in x[start + j + 1..start + m].iter_mut().zip(&panel[j * rows + j + 1..j * rows + m]) {
                    *xi -= v * xj;
                }
            }
            if !pattern.is_empty() {
                weights[..m].copy_from_slice(&x[start..start + m]);
                let below = &mut gathered[..pattern.len()];
                combine_columns(below, panel, rows, m, &weights[..m]);
                for (&r, &u) in pattern.iter().zip(below.iter()) {
                    x[r] -= u;
                }
            }
        }
        // D, on the diagonal of each supernode's block.
        for s in 0..sym.n_supernodes() {
            let (start, m, pattern, panel) = supernode(s);
            let rows = m + pattern.len();
            for j in 0..m {
                x[start + j] /= panel[j * rows + j];
            }
        }
        // The transpose, backwards: each block's unknowns gather from the rows below it (already
        // solved), then from the block's later unknowns.
        for s in (0..sym.n_supernodes()).rev() {
            let (start, m, pattern, panel) = supernode(s);
            let rows = m + pattern.len();
            let below = &mut gathered[..pattern.len()];
            for (g, &r) in below.iter_mut().zip(pattern) {
                *g = x[r];
            }
            for j in (0..m).rev() {
                let column = &panel[j * rows..(j + 1) * rows];
                let within = dot(&column[j + 1..m], &x[start + j + 1..start + m]);
                x[start + j] -= dot(&column[m..], below) + within;
            }
        }
    }

    /// Solve `K x = b` and refine: LDL^T without pivoting on a saddle-point matrix loses digits
    /// (pressures and positions differ in scale by the bubble size), and one or two refinement
    /// sweeps restore them, so that Newton reaches areas to round-off.
    pub fn solve_refined(&mut self, b: &mut [f64], sweeps: usize) {
        self.refined(b, sweeps, 0.0);
    }

    /// [`KktPattern::solve_refined`] for a Newton increment, whose right-hand side is the current
    /// residual (the Lagrangian's gradient and the constraint errors): refinement stops as soon
    /// as the residual is below `relative` times the right-hand side in each block (primal and
    /// dual apart, their scales differ). A step solved to 1e-10 of the residual it removes
    /// leaves a linear error far below the quadratic one, so the first solve nearly always
    /// suffices; the sweeps remain for the ill-conditioned systems that need them.
    pub fn solve_increment(&mut self, b: &mut [f64], sweeps: usize, relative: f64) {
        self.refined(b, sweeps, relative);
    }

    /// Solve `K x = b` in place for the matrix scattered since the last factorisation, using
    /// that factorisation (of an earlier, nearby matrix) as the preconditioner of up to
    /// `max_sweeps` refinement sweeps. Whether the residual fell below `accuracy` (primal,
    /// dual) times the right-hand side in each block, with every solve (the first included)
    /// cutting the error by at least `max_rate` and fast enough to get there within the sweeps:
    /// then the number of solves made; if not, `None` (as soon as it is clear), and `b` holds
    /// no solution.
    pub fn solve_preconditioned(
        &mut self,
        b: &mut [f64],
        max_sweeps: usize,
        accuracy: [f64; 2],
        max_rate: f64,
    ) -> Option<usize> {
        let mut original = std::mem::take(&mut self.refine.original);
        let mut r = std::mem::take(&mut self.refine.correction);
        original.clear();
        original.extend_from_slice(b);
        r.clear();
        r.extend_from_slice(b);
        let np = self.n_primal;
        let scale = max_abs(&original);
        // Each block's residual in units of what it must reach (a block whose right-hand side
        // is zero is measured against the whole one).
        let goal = |v: &[f64], accuracy: f64| accuracy * if max_abs(v) > 0.0 { max_abs(v) } else { scale };
        let (primal_goal, dual_goal) = (goal(&original[..np], accuracy[0]), goal(&original[np..], accuracy[1]));
        let error = |r: &[f64]| (max_abs(&r[..np]) / primal_goal).max(max_abs(&r[np..]) / dual_goal);
        let mut last = error(&original);
        let mut solves = None;
        b.iter_mut().for_each(|x| *x = 0.0);
        for k in 1..=max_sweeps + 1 {
            self.solve(&mut r);
            for (x, d) in b.iter_mut().zip(&r) {
                *x += d;
            }
            self.residual(&original, b, &mut r);
            let e = error(&r);
            if e <= 1.0 || max_abs(&r) <= 4.0 * f64::EPSILON * scale {
                solves = Some(k);
                break;
            }
            // Too slow, or at this rate not there within the sweeps left.
            let rate = e / last;
            if rate > max_rate || e * rate.powi((max_sweeps + 1 - k) as i32) > 1.0 {
                break;
            }
            last = e;
        }
        self.refine.original = original;
        self.refine.correction = r;
        solves
    }

    fn refined(&mut self, b: &mut [f64], sweeps: usize, relative: f64) {
        let mut original = std::mem::take(&mut self.refine.original);
        let mut r = std::mem::take(&mut self.refine.correction);
        original.clear();
        original.extend_from_slice(b);
        r.resize(self.n, 0.0);
        self.solve(b);
        let scale = max_abs(&original);
        let np = self.n_primal;
        let (primal_scale, dual_scale) = (max_abs(&original[..np]), max_abs(&original[np..]));
        for _ in 0..sweeps {
            self.residual(&original, b, &mut r);
            // A residual at round-off level of the right-hand side cannot be refined further.
            if max_abs(&r) <= 4.0 * f64::EPSILON * scale
                || (max_abs(&r[..np]) <= relative * primal_scale && max_abs(&r[np..]) <= relative * dual_scale)
            {
                break;
            }
            self.solve(&mut r);
            for (x, d) in b.iter_mut().zip(&r) {
                *x += d;
            }
        }
        self.refine.original = original;
        self.refine.correction = r;
    }

    /// `out = rhs - K x` with the factorised (shifted) matrix.
    fn residual(&mut self, rhs: &[f64], x: &[f64], out: &mut [f64]) {
        let Refinement { xp, yp, .. } = &mut self.refine;
        xp.resize(self.n, 0.0);
        for (i, &p) in self.perm.iter().enumerate() {
            xp[p] = x[i];
        }
        yp.clear();
        yp.resize(self.n, 0.0);
        for j in 0..self.n {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[k];
                let v = self.values[k];
                yp[i] += v * xp[j];
                if i != j {
                    yp[j] += v * xp[i];
                }
            }
        }
        for (i, &p) in self.perm.iter().enumerate() {
            out[i] = rhs[i] - yp[p];
        }
    }
}

/// Largest absolute value (0 for an empty slice).
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// `a . b` with eight partial sums (the order of the additions is fixed, so the result is
/// reproducible; the partial sums let the products run in parallel).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    const LANES: usize = 8;
    let whole = a.len() / LANES * LANES;
    let mut sum = [0.0f64; LANES];
    for (x, y) in a[..whole].chunks_exact(LANES).zip(b[..whole].chunks_exact(LANES)) {
        for ((s, &u), &v) in sum.iter_mut().zip(x).zip(y) {
            *s += u * v;
        }
    }
    let rest: f64 = a[whole..].iter().zip(&b[whole..]).map(|(u, v)| u * v).sum();
    ((sum[0] + sum[4]) + (sum[1] + sum[5])) + ((sum[2] + sum[6]) + (sum[3] + sum[7])) + rest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::kkt::tests::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A factorisation of a matrix preconditions the solve with a nearby one: with each value
    /// changed by up to 1e-4 (relative) the refinement converges to the new matrix's solution
    /// (to the accuracy asked, 1e-10 here, against the dense solve), and reports how many
    /// solves it took; with values changed by 50 % it is refused (None), without touching the
    /// factor, which still solves the original system.
    #[test]
    fn kept_factorisation_preconditions_a_nearby_matrix() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (n_primal, m) in [(40, 10), (300, 60)] {
            for saddle in [false, true] {
                let pairs = random_pairs(n_primal, m, saddle, &mut rng);
                let sys = System::new(n_primal + m, n_primal, &pairs, saddle, &mut rng);
                let mut p = KktPattern::new(sys.n, n_primal, &sys.entries, None).unwrap();
                let b = rhs(sys.n, &mut rng);
                assert_eq!(solve(&mut p, &sys, &b).0, 0);
                let perturbed = |size: f64, rng: &mut ChaCha8Rng| {
                    let mut near = sys.clone();
                    near.values.iter_mut().for_each(|v| *v *= 1.0 + size * (2.0 * rng.random::<f64>() - 1.0));
                    near
                };
                let near = perturbed(1e-4, &mut rng);
                p.scatter(&near.values);
                let mut x = b.clone();
                let solves = p.solve_preconditioned(&mut x, 8, [1e-10, 1e-10], 0.1);
                let solves = solves.unwrap_or_else(|| panic!("{n_primal} + {m}, saddle {saddle}: refused"));
                assert!(solves >= 2, "a changed matrix needs refinement ({solves} solves)");
                let e = rel_diff(&x, &near.dense_solve(&b));
                // Asked for 1e-10 of the right-hand side; the solution's error is that times the
                // condition number (these matrices are diagonally dominant: order 10).
                assert!(e < 1e-8, "{n_primal} + {m}, saddle {saddle}: {e:e}");
                let far = perturbed(0.5, &mut rng);
                p.scatter(&far.values);
                let mut y = b.clone();
                assert_eq!(p.solve_preconditioned(&mut y, 8, [1e-10, 1e-10], 0.1), None, "far matrix accepted");
                p.scatter(&sys.values);
                let mut z = b.clone();
                p.solve(&mut z);
                assert!(rel_diff(&z, &sys.dense_solve(&b)) < 1e-10, "the factor was changed");
            }
        }
    }
}
