//! The numeric side of [`KktPattern`]: the supernodal LDL^T without pivoting over faer's
//! storage, its AVX2 build and the run-time dispatch, and the inertia it reveals.

#[cfg(target_arch = "x86_64")]
use super::has_avx2;
use super::{KktError, KktPattern};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;

/// Scratch of [`KktPattern::factorise_numeric`], sized by the symbolic factorisation.
pub(super) struct NumericScratch {
    /// Supernode of each (permuted) column.
    supernode_of: Vec<usize>,
    /// Row in the current supernode's panel of each of its rows (its columns, then its pattern).
    local: Vec<usize>,
    /// Link lists of the supernodes waiting to update a later one, and where each has got to in
    /// its pattern.
    head: Vec<usize>,
    next: Vec<usize>,
    position: Vec<usize>,
    /// One update column (at most a panel's height), and the weights L[c][k] d_k that make it.
    pub(super) gathered: Vec<f64>,
    pub(super) weights: Vec<f64>,
}

impl NumericScratch {
    pub(super) fn new(symbolic: &SymbolicSupernodalCholesky<usize>) -> Self {
        let supernodes = symbolic.n_supernodes();
        let mut supernode_of = vec![0; symbolic.nrows()];
        let (mut widest, mut tallest) = (0, 0);
        for s in 0..supernodes {
            let (start, end) = (symbolic.supernode_begin()[s], symbolic.supernode_end()[s]);
            supernode_of[start..end].iter_mut().for_each(|x| *x = s);
            widest = widest.max(end - start);
            tallest =
                tallest.max(end - start + symbolic.col_ptr_for_row_idx()[s + 1] - symbolic.col_ptr_for_row_idx()[s]);
        }
        NumericScratch {
            supernode_of,
            local: vec![0; symbolic.nrows()],
            head: vec![0; supernodes],
            next: vec![0; supernodes],
            position: vec![0; supernodes],
            gathered: vec![0.0; tallest],
            weights: vec![0.0; widest],
        }
    }
}

impl KktPattern {
    /// Factorise the scattered matrix with `primal_shift` added to every primal diagonal entry,
    /// and return how far the inertia is from that of a minimum (0: exactly `n - n_primal`
    /// negative pivots and no zero pivot).
    pub fn factorise(&mut self, primal_shift: f64) -> Result<usize, KktError> {
        let change = primal_shift - self.applied_shift;
        if change != 0.0 {
            for j in 0..self.n {
                if self.is_primal[j] {
                    // The diagonal is the first (smallest-row) entry of its lower column.
                    let d = self.col_ptr[j];
                    debug_assert_eq!(self.row_idx[d], j);
                    self.values[d] += change;
                }
            }
            self.applied_shift = primal_shift;
        }
        // Sylvester: the signs of D are the inertia, so a minimum shows exactly as many negative
        // pivots as there are pressures, wherever they fall in the elimination order. A zero or
        // non-finite pivot: singular in this order, certainly not a usable minimum.
        let Some(negative) = self.factorise_numeric() else { return Ok(self.n) };
        Ok(negative.abs_diff(self.n - self.n_primal))
    }

    /// The numeric LDL^T of the scattered (shifted) matrix into faer's supernodal storage, and
    /// the number of negative pivots; `None` at a zero or non-finite pivot.
    ///
    /// Left-looking, in plain loops: each supernode gathers its columns of the matrix, subtracts
    /// the updates of the earlier supernodes whose pattern reaches its columns (found by link
    /// lists: a supernode waits in the list of the next supernode its pattern reaches), then
    /// factorises its dense panel (diagonal block and the rows below) without pivoting. The
    /// supernodes of a 2D foam have a few columns and a few dozen rows, where faer's dense kernels
    /// per supernode (packing, dispatch) cost more than the arithmetic: this takes half its time.
    fn factorise_numeric(&mut self) -> Option<usize> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the features were detected on this processor.
            return unsafe { self.factorise_numeric_avx2() };
        }
        self.factorise_numeric_portable()
    }

    /// [`KktPattern::factorise_numeric`] compiled for AVX2: the same operations in the same
    /// order (Rust never contracts a product and a sum into a fused multiply-add by itself), so
    /// the same result to the last bit, with wider vectors.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn factorise_numeric_avx2(&mut self) -> Option<usize> {
        self.factorise_numeric_portable()
    }

    #[inline(always)]
    fn factorise_numeric_portable(&mut self) -> Option<usize> {
        let sym = &self.symbolic;
        let (begin, end) = (sym.supernode_begin(), sym.supernode_end());
        let (row_ptr, val_ptr, pattern_rows) = (sym.col_ptr_for_row_idx(), sym.col_ptr_for_val(), sym.row_idx());
        let NumericScratch { supernode_of, local, head, next, position, gathered, weights } = &mut self.numeric;
        const NONE: usize = usize::MAX;
        head.fill(NONE);
        let l = &mut self.l_values[..];
        let mut negative = 0;
        for t in 0..sym.n_supernodes() {
            let (t0, t1) = (begin[t], end[t]);
            let m = t1 - t0;
            let pattern = &pattern_rows[row_ptr[t]..row_ptr[t + 1]];
            let rows = m + pattern.len();
            for (i, r) in (t0..t1).chain(pattern.iter().copied()).enumerate() {
                local[r] = i;
            }
            let (done, rest) = l.split_at_mut(val_ptr[t]);
            let panel = &mut rest[..rows * m];
            panel.fill(0.0);
            // The matrix's lower columns (every row of them is in the panel's pattern).
            for j in t0..t1 {
                let col = &mut panel[(j - t0) * rows..(j - t0 + 1) * rows];
                for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                    let i = self.row_idx[k];
                    col[local[i]] += self.values[k];
                }
            }
            // Updates of the earlier supernodes that reach these columns.
            let mut s = std::mem::replace(&mut head[t], NONE);
            while s != NONE {
                let s_next = next[s];
                let ms = end[s] - begin[s];
                let s_pattern = &pattern_rows[row_ptr[s]..row_ptr[s + 1]];
                let s_rows = ms + s_pattern.len();
                let ls = &done[val_ptr[s]..val_ptr[s] + s_rows * ms];
                let first = position[s];
                let mut last = first;
                while last < s_pattern.len() && s_pattern[last] < t1 {
                    last += 1;
                }
                for c in first..last {
                    // Column s_pattern[c] of t loses L_s[rows >= c] D_s L_s[c]^T.
                    let target = &mut panel[(s_pattern[c] - t0) * rows..(s_pattern[c] - t0 + 1) * rows];
                    if ms == 1 {
                        // Most supernodes (a film's shape, a lone vertex coordinate): one column.
                        let w = ls[1 + c] * ls[0];
                        for (&r, &v) in s_pattern[c..].iter().zip(&ls[1 + c..]) {
                            target[local[r]] -= v * w;
                        }
                        continue;
                    }
                    for (k, w) in weights[..ms].iter_mut().enumerate() {
                        *w = ls[k * s_rows + ms + c] * ls[k * s_rows + k];
                    }
                    let below = &mut gathered[..s_pattern.len() - c];
                    combine_columns(below, ls, s_rows, ms + c, &weights[..ms]);
                    for (&r, &g) in s_pattern[c..].iter().zip(below.iter()) {
                        target[local[r]] -= g;
                    }
                }
                position[s] = last;
                if last < s_pattern.len() {
                    let u = supernode_of[s_pattern[last]];
                    next[s] = head[u];
                    head[u] = s;
                }
                s = s_next;
            }
            // The dense panel, column by column: L[i][j] = (A[i][j] - sum_k L[i][k] d_k L[j][k]) / d_j.
            for j in 0..m {
                let (left, right) = panel.split_at_mut(j * rows);
                let col = &mut right[..rows];
                for (k, w) in weights[..j].iter_mut().enumerate() {
                    *w = left[k * rows + j] * left[k * rows + k];
                }
                let update = &mut gathered[..rows - j];
                combine_columns(update, left, rows, j, &weights[..j]);
                for (x, &u) in col[j..].iter_mut().zip(update.iter()) {
                    *x -= u;
                }
                let d = col[j];
                if d == 0.0 || !d.is_finite() {
                    return None;
                }
                negative += usize::from(d < 0.0);
                let inverse = 1.0 / d;
                col[j + 1..].iter_mut().for_each(|x| *x *= inverse);
            }
            if let Some(&r) = pattern.first() {
                position[t] = 0;
                let u = supernode_of[r];
                next[t] = head[u];
                head[u] = t;
            }
        }
        Some(negative)
    }
}

/// `out[q] = sum_k weights[k] * columns[k * stride + start + q]`: a combination of the columns of
/// a column-major panel, eight rows at a time so that the partial sums stay in registers (one
/// load per multiply-add, against three for column-by-column updates in memory).
#[inline(always)]
pub(super) fn combine_columns(out: &mut [f64], columns: &[f64], stride: usize, start: usize, weights: &[f64]) {
    const LANES: usize = 8;
    let whole = out.len() / LANES * LANES;
    let (blocks, rest) = out.split_at_mut(whole);
    for (b, block) in blocks.chunks_exact_mut(LANES).enumerate() {
        let mut sum = [0.0f64; LANES];
        for (k, &w) in weights.iter().enumerate() {
            let column = &columns[k * stride + start + b * LANES..][..LANES];
            for (s, &v) in sum.iter_mut().zip(column) {
                *s += v * w;
            }
        }
        block.copy_from_slice(&sum);
    }
    let (quarter, rest) = rest.split_at_mut(rest.len() / 4 * 4);
    if !quarter.is_empty() {
        let mut sum = [0.0f64; 4];
        for (k, &w) in weights.iter().enumerate() {
            let column = &columns[k * stride + start + whole..][..4];
            for (s, &v) in sum.iter_mut().zip(column) {
                *s += v * w;
            }
        }
        quarter.copy_from_slice(&sum);
    }
    let whole = whole + quarter.len();
    for (q, x) in rest.iter_mut().enumerate() {
        *x = weights.iter().enumerate().map(|(k, &w)| columns[k * stride + start + whole + q] * w).sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::kkt::has_avx2;
    use crate::solver::kkt::tests::*;
    use faer::sparse::SymbolicSparseColMatRef;
    use faer::sparse::linalg::cholesky::supernodal;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The factorisation written here agrees with faer's own supernodal LDL^T of the same matrix
    /// on the same symbolic structure (this also pins the storage layout the solves read), to
    /// 1e-12 of the largest value of L: both are exact eliminations in the same order, differing
    /// only in the order of the additions. The random systems are dense enough for supernodes of
    /// many columns, several descendants each and a dense root.
    #[test]
    fn factorisation_agrees_with_faers() {
        use faer::Par;
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
        use faer::sparse::SparseColMatRef;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (n_primal, m) in [(40, 10), (300, 60), (600, 150)] {
            for saddle in [false, true] {
                let pairs = random_pairs(n_primal, m, saddle, &mut rng);
                let sys = System::new(n_primal + m, n_primal, &pairs, saddle, &mut rng);
                let mut p = KktPattern::new(sys.n, n_primal, &sys.entries, None).unwrap();
                p.scatter(&sys.values);
                assert_eq!(p.factorise(0.0).unwrap(), 0);
                let widest = (0..p.symbolic.n_supernodes())
                    .map(|s| p.symbolic.supernode_end()[s] - p.symbolic.supernode_begin()[s])
                    .max()
                    .unwrap();
                assert!(widest >= 8, "{n_primal} + {m}: widest supernode {widest}");
                let mut faers = vec![0.0; p.l_values.len()];
                let a = SparseColMatRef::new(
                    SymbolicSparseColMatRef::new_checked(p.n, p.n, &p.col_ptr, None, &p.row_idx),
                    &p.values,
                );
                let scratch = supernodal::factorize_supernodal_numeric_ldlt_scratch::<usize, f64>(
                    &p.symbolic,
                    Par::Seq,
                    Default::default(),
                );
                let mut buffer = MemBuffer::new(scratch);
                let regularization = LdltRegularization::<f64> {
                    dynamic_regularization_signs: None,
                    dynamic_regularization_delta: 0.0,
                    dynamic_regularization_epsilon: 0.0,
                };
                supernodal::factorize_supernodal_numeric_ldlt(
                    &mut faers,
                    a,
                    regularization,
                    &p.symbolic,
                    Par::Seq,
                    MemStack::new(&mut buffer),
                    Default::default(),
                )
                .unwrap();
                // faer leaves the strict upper part of each diagonal block zero, as this does.
                let scale = faers.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let worst = p.l_values.iter().zip(&faers).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                assert!(worst <= 1e-12 * scale, "{n_primal} + {m}, saddle {saddle}: {worst:e} of {scale:e}");
            }
        }
    }

    /// The AVX2 builds of the factorisation and of the solves give the portable builds' results
    /// to the last bit (same operations in the same order), so a run does not depend on the
    /// processor it runs on.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vector_builds_match_the_portable_ones_bit_for_bit() {
        if !has_avx2() {
            // The only backing of "the same results on any x86-64 processor": under CI (`CI` set
            // to anything but empty, 0 or false) it must run.
            let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"));
            assert!(!ci, "no AVX2 here: the bit-for-bit comparison cannot run, and under CI no test may skip");
            eprintln!("SKIPPED: no AVX2 here, nothing to compare");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let pairs = random_pairs(300, 60, true, &mut rng);
        let sys = System::new(360, 300, &pairs, true, &mut rng);
        let b = rhs(sys.n, &mut rng);
        let mut p = KktPattern::new(sys.n, 300, &sys.entries, None).unwrap();
        p.scatter(&sys.values);
        let portable = p.factorise_numeric_portable();
        let (l_portable, mut x_portable) = (p.l_values.clone(), b.clone());
        p.rhs.copy_from_slice(&x_portable);
        p.solve_permuted_portable();
        x_portable.copy_from_slice(&p.rhs);
        // SAFETY: the features were detected above.
        let vector = unsafe { p.factorise_numeric_avx2() };
        assert_eq!(portable, vector);
        assert!(p.l_values.iter().zip(&l_portable).all(|(a, b)| a.to_bits() == b.to_bits()));
        p.rhs.copy_from_slice(&b);
        // SAFETY: as above.
        unsafe { p.solve_permuted_avx2() };
        assert!(p.rhs.iter().zip(&x_portable).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
