//! The sparse symmetric KKT matrix and its LDL^T factorisation (supernodal).
//!
//! [`KktPattern::new`] takes the (row, col) list of the lower triangle in assembly order,
//! computes a fill-reducing ordering (AMD) and the symbolic factorisation (both faer's), and a
//! map from each assembled entry to its slot. Each Newton step only scatters values and
//! refactorises numerically; that factorisation and the triangular solves are written here, over
//! faer's supernodal storage, for the small supernodes of a 2D foam (see
//! [`KktPattern::factorise_numeric`]).
//!
//! A topological change keeps the pattern nearly unchanged (a T1 keeps every unknown and moves a
//! few entries), and [`KktPattern::update`] exploits it: the symbolic factorisation depends on the
//! pattern S only through its filled graph F(S) (the structure of L + L^T), and F(S') = F(S) for
//! every S' with S ⊆ S' ⊆ F(S) (filling a filled graph adds nothing). So when every new entry lies
//! in F of the analysed pattern, the stored pattern is widened to the union of old and new entries
//! (the old ones that disappeared stay as explicit zeros) and the symbolic factorisation is kept:
//! it is exactly what a fresh analysis of the union would compute (same elimination tree, column
//! counts and supernodes), so faer's requirement that the numeric factorisation be given the
//! pattern that was analysed holds. Only when an entry falls outside F is the analysis redone.
//!
//! How often that pays: a T1 of the film (u, v) couples u with v's former neighbours and v with
//! u's. F holds the first kind when v is eliminated before u and those neighbours, the second
//! when u is, so a T1 is almost never covered (`foamflow bench` samples the shortest films: none
//! of 16 at 725, 10,000 and 100,000 bubbles). Padding the analysed pattern with the entries that
//! T1s of the shortest films would add covers most of them, but in the default relaxation the
//! extra fill cost the factorisations at least as much time as it saved in analyses, so there is
//! none.
//! The kept factor serves a pattern seen again (`Mapped`: a quarter to a half of an analysis).
//!
//! So most topological changes are analysed afresh in the previous elimination order, and two
//! things make that cheap. Grouping the entries by column ([`Columns`](symbolic::Columns)), the costliest part
//! (the entry list is over twice the pattern, each placement a cache miss), is done once
//! and serves both the attempt to keep the factor and the analysis. And an order whose fill has
//! grown by more than [`FILL_GROWTH`](symbolic::FILL_GROWTH) is replaced by a fresh AMD order: the relaxation of a
//! Voronoi foam makes hundreds of T1s, and a stale order soon doubled L at 20,000 bubbles.
//!
//! Inertia: the matrix `[[H, J^T], [J, 0]]` has the inertia of a constrained minimum (n positive,
//! m negative pivots) exactly when H is positive definite on the null space of J. faer's LDL^T
//! (no pivoting, fill-reducing order) gives D, whose signs are that inertia (Sylvester); when it
//! is wrong, the caller shifts H and refactorises (see `solver::relax`).
//!
//! This file holds the type and its values; `symbolic` the pattern, ordering and analysis (and
//! what a T1 keeps of them), `numeric` the factorisation and inertia, `solve` the solves.

mod numeric;
mod solve;
mod symbolic;

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use numeric::NumericScratch;
use solve::Refinement;
use symbolic::Fill;

/// Symbolic structure of the KKT matrix of one topology (or of several that share a factor).
pub struct KktPattern {
    n: usize,
    n_primal: usize,
    /// `perm[i]` = position of unknown `i` in elimination order.
    perm: Vec<usize>,
    /// Lower-triangular CSC (in permuted indices) for the numeric factorisation: the pattern the
    /// symbolic factorisation was computed for, widened by [`KktPattern::update`] within its fill.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Slot in `values` of each assembled entry (32 bits: this is streamed at every scatter).
    slot: Vec<u32>,
    /// Whether each permuted unknown is primal (a position or shape) rather than a pressure.
    is_primal: Vec<bool>,
    symbolic: SymbolicSupernodalCholesky<usize>,
    fill: Fill,
    l_values: Vec<f64>,
    values: Vec<f64>,
    numeric: NumericScratch,
    rhs: Vec<f64>,
    /// Primal shift currently added to `values`.
    applied_shift: f64,
    refine: Refinement,
    /// Nonzeros of L in the analysis that computed the elimination order (fresh AMD, or the
    /// order given to [`KktPattern::new`]): the reference for the order's staleness.
    order_fill: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum KktError {
    #[error("symbolic analysis failed: {0:?}")]
    Symbolic(faer::sparse::FaerError),
}

/// What [`KktPattern::update`] had to do for a new entry list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reanalysis {
    /// Every entry already had a slot: only the entry-to-slot map was rebuilt.
    Mapped,
    /// Some entries were new but inside the factor's structure: the stored pattern was widened
    /// and the symbolic factorisation kept.
    Extended,
    /// A fresh symbolic analysis in the previous elimination order.
    ReusedOrder,
    /// A fresh symbolic analysis with a new AMD order.
    Fresh,
}

impl KktPattern {
    /// Number of values in the factor L (its size, with the supernodes' explicit zeros).
    pub fn factor_len(&self) -> usize {
        self.l_values.len()
    }

    /// The elimination order (`perm[i]` = position of unknown `i`), for reuse.
    pub fn ordering(&self) -> &[usize] {
        &self.perm
    }

    /// Scatter the assembled values (same order as the entries given to `new`) into the
    /// matrix; the primal shift starts at zero.
    pub fn scatter(&mut self, vals: &[f64]) {
        debug_assert_eq!(vals.len(), self.slot.len());
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for (&s, &v) in self.slot.iter().zip(vals) {
            self.values[s as usize] += v;
        }
        self.applied_shift = 0.0;
    }

    /// Mean |diagonal| of the primal block of the scattered matrix (without shift): the scale of
    /// the inertia shifts.
    pub fn primal_diagonal_scale(&self) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for j in (0..self.n).filter(|&j| self.is_primal[j]) {
            sum += (self.values[self.col_ptr[j]] - self.applied_shift).abs();
            count += 1;
        }
        sum / count.max(1) as f64
    }
}

/// Whether this processor runs the AVX2 builds of the factorisation and the solves.
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::REFINEMENT_SWEEPS;
    use nalgebra::{DMatrix, DVector};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A symmetric system as the assembler gives it: lower entries (duplicates add up), values.
    #[derive(Clone)]
    pub(super) struct System {
        pub(super) n: usize,
        pub(super) n_primal: usize,
        pub(super) entries: Vec<(usize, usize)>,
        pub(super) values: Vec<f64>,
    }

    impl System {
        /// `[[H, J^T], [J, -C]]` with the off-diagonal couplings `pairs` (random values, some
        /// split in two entries), H diagonally dominant (positive definite) and C diagonally
        /// dominant positive, or C = 0 when `saddle` (then `pairs` has no constraint pair).
        /// Quasi-definite matrices factorise in any order, with n_primal positive and n - n_primal
        /// negative pivots.
        pub(super) fn new(
            n: usize,
            n_primal: usize,
            pairs: &[(usize, usize)],
            saddle: bool,
            rng: &mut ChaCha8Rng,
        ) -> Self {
            let mut sys = System { n, n_primal, entries: Vec::new(), values: Vec::new() };
            let mut diagonal = vec![0.0; n];
            let mut off = Vec::new();
            for &(r, c) in pairs {
                assert_ne!(r, c);
                let v = rng.random::<f64>() - 0.5;
                if (r < n_primal) == (c < n_primal) {
                    diagonal[r] += v.abs();
                    diagonal[c] += v.abs();
                }
                if rng.random::<f64>() < 0.3 {
                    off.push((r, c, 0.25 * v));
                    off.push((r, c, 0.75 * v));
                } else {
                    off.push((r, c, v));
                }
            }
            for (i, d) in diagonal.iter().enumerate() {
                let v = if i < n_primal {
                    1.0 + d
                } else if saddle {
                    assert_eq!(*d, 0.0, "no constraint pair in a saddle system");
                    0.0
                } else {
                    -(0.5 + d)
                };
                sys.push(i, i, v);
            }
            for (r, c, v) in off {
                sys.push(r, c, v);
            }
            sys
        }

        fn push(&mut self, r: usize, c: usize, v: f64) {
            self.entries.push(if r >= c { (r, c) } else { (c, r) });
            self.values.push(v);
        }

        fn dense(&self) -> DMatrix<f64> {
            let mut a = DMatrix::zeros(self.n, self.n);
            for (&(r, c), &v) in self.entries.iter().zip(&self.values) {
                a[(r, c)] += v;
                if r != c {
                    a[(c, r)] += v;
                }
            }
            a
        }

        pub(super) fn dense_solve(&self, b: &[f64]) -> Vec<f64> {
            let x = self.dense().lu().solve(&DVector::from_column_slice(b)).expect("nonsingular");
            x.iter().copied().collect()
        }
    }

    /// Off-diagonal couplings of a random mesh-like graph on the primal unknowns (a ring with
    /// chords), each constraint coupled to a few primal unknowns, and some constraint pairs
    /// unless `saddle`. In a saddle system every constraint has primal unknowns of its own
    /// (disjoint sets, as with the bubbles' films): an elimination order that puts each
    /// constraint after one of its neighbours then never meets a singular leading block, which
    /// it could when two constraints hang on one primal unknown.
    pub(super) fn random_pairs(n_primal: usize, m: usize, saddle: bool, rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
        let mut pairs = Vec::new();
        for i in 0..n_primal {
            pairs.push(((i + 1) % n_primal, i));
            for _ in 0..2 {
                let j = rng.random_range(0..n_primal);
                if j != i {
                    pairs.push((i.max(j), i.min(j)));
                }
            }
        }
        let mut shuffled: Vec<usize> = (0..n_primal).collect();
        for i in (1..n_primal).rev() {
            shuffled.swap(i, rng.random_range(0..=i));
        }
        let chunk = n_primal / m;
        assert!(chunk >= 2, "two primal unknowns per constraint");
        for k in 0..m {
            for _ in 0..rng.random_range(2..6) {
                let i = if saddle {
                    shuffled[k * chunk + rng.random_range(0..chunk)]
                } else {
                    rng.random_range(0..n_primal)
                };
                pairs.push((n_primal + k, i));
            }
            if !saddle && k > 0 && rng.random::<f64>() < 0.3 {
                pairs.push((n_primal + k, n_primal + rng.random_range(0..k)));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        pairs
    }

    pub(super) fn solve(p: &mut KktPattern, sys: &System, b: &[f64]) -> (usize, Vec<f64>) {
        p.scatter(&sys.values);
        let wrong = p.factorise(0.0).unwrap();
        let mut x = b.to_vec();
        p.solve_refined(&mut x, REFINEMENT_SWEEPS);
        (wrong, x)
    }

    pub(super) fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
    }

    pub(super) fn rhs(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..n).map(|_| rng.random::<f64>() - 0.5).collect()
    }

    #[test]
    fn random_quasi_definite_systems_solve_with_the_right_inertia() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (n_primal, m) in [(5, 2), (40, 10), (120, 30), (300, 60)] {
            for saddle in [false, true] {
                let pairs = random_pairs(n_primal, m, saddle, &mut rng);
                let sys = System::new(n_primal + m, n_primal, &pairs, saddle, &mut rng);
                let mut p = KktPattern::new(sys.n, n_primal, &sys.entries, None).unwrap();
                let b = rhs(sys.n, &mut rng);
                let (wrong, x) = solve(&mut p, &sys, &b);
                assert_eq!(wrong, 0, "{n_primal} + {m}, saddle {saddle}: inertia off");
                let e = rel_diff(&x, &sys.dense_solve(&b));
                assert!(e < 1e-12, "{n_primal} + {m}, saddle {saddle}: {e:e}");
            }
        }
    }
}
