//! The sparse symmetric KKT matrix and its LDL^T factorisation (faer, supernodal).
//!
//! The pattern is fixed for a given topology: [`KktPattern::new`] takes the (row, col) list of the
//! lower triangle in assembly order, computes a fill-reducing ordering (AMD) and the symbolic
//! factorisation once, and a map from each assembled entry to its slot. Each Newton step only
//! scatters values and refactorises numerically.
//!
//! Inertia: the matrix `[[H, J^T], [J, 0]]` has the inertia of a constrained minimum (n positive,
//! m negative pivots) exactly when H is positive definite on the null space of J. faer's LDL^T
//! (no pivoting, fill-reducing order) gives D, whose signs are that inertia (Sylvester); when it
//! is wrong, the caller shifts H and refactorises (see `solver::relax`).
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::simplicial;
use faer::sparse::linalg::cholesky::supernodal::{self, SupernodalLdltRef, SymbolicSupernodalCholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};

/// Symbolic structure of one topology's KKT matrix.
pub struct KktPattern {
    n: usize,
    n_primal: usize,
    /// `perm[i]` = position of unknown `i` in elimination order.
    perm: Vec<usize>,
    /// Lower-triangular CSC (in permuted indices) for the numeric factorisation.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Slot in `values` of each assembled entry.
    slot: Vec<usize>,
    /// Whether each permuted unknown is primal (a position or shape) rather than a pressure.
    is_primal: Vec<bool>,
    symbolic: SymbolicSupernodalCholesky<usize>,
    l_values: Vec<f64>,
    values: Vec<f64>,
    buffer: MemBuffer,
    rhs: Vec<f64>,
    /// Primal shift currently added to `values`.
    applied_shift: f64,
    refine: Refinement,
}

/// Scratch vectors of the refined solve, kept so that a Newton step allocates nothing.
#[derive(Default)]
struct Refinement {
    original: Vec<f64>,
    correction: Vec<f64>,
    xp: Vec<f64>,
    yp: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum KktError {
    #[error("symbolic analysis failed: {0:?}")]
    Symbolic(faer::sparse::FaerError),
}

impl KktPattern {
    /// `entries`: (row, col) with row >= col of every assembled value, in assembly order
    /// (duplicates allowed, they add up). Unknowns `0..n_primal` are positions and shapes,
    /// `n_primal..n` pressures. Every diagonal entry must be present.
    ///
    /// `ordering`: an elimination order to reuse (`perm[i]` = position of unknown `i`), e.g. the
    /// previous topology's after a T1, which keeps the unknowns and nearly keeps the pattern; any
    /// order is valid, a stale one only costs some fill. `None` computes AMD.
    pub fn new(
        n: usize,
        n_primal: usize,
        entries: &[(usize, usize)],
        ordering: Option<&[usize]>,
    ) -> Result<Self, KktError> {
        let perm = match ordering {
            Some(p) if p.len() == n => p.to_vec(),
            _ => amd_ordering(n, n_primal, entries)?,
        };
        // Lower pattern in permuted indices, and its transpose (the upper pattern) for the
        // symbolic analysis.
        let permuted = |&(r, c): &(usize, usize)| {
            let (pr, pc) = (perm[r], perm[c]);
            if pr >= pc { (pr, pc) } else { (pc, pr) }
        };
        let (col_ptr, row_idx) = csc_pattern(n, entries.iter().map(permuted));
        let (up_ptr, up_idx) = csc_pattern(n, entries.iter().map(permuted).map(|(hi, lo)| (lo, hi)));
        let slot = entries
            .iter()
            .map(|&(r, c)| {
                let (pr, pc) = (perm[r], perm[c]);
                let (hi, lo) = if pr >= pc { (pr, pc) } else { (pc, pr) };
                let col = &row_idx[col_ptr[lo]..col_ptr[lo + 1]];
                col_ptr[lo] + col.binary_search(&hi).expect("entry in pattern")
            })
            .collect();
        let upper_sym = SymbolicSparseColMatRef::new_checked(n, n, &up_ptr, None, &up_idx);
        let symbolic = {
            let req = StackReq::any_of(&[
                simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(n, up_idx.len()),
                supernodal::factorize_supernodal_symbolic_cholesky_scratch::<usize>(n),
            ]);
            let mut buf = MemBuffer::new(req);
            let mut etree = vec![0isize; n];
            let mut col_counts = vec![0usize; n];
            let etree = simplicial::prefactorize_symbolic_cholesky(
                &mut etree,
                &mut col_counts,
                upper_sym,
                MemStack::new(&mut buf),
            );
            supernodal::factorize_supernodal_symbolic_cholesky(
                upper_sym,
                etree,
                &col_counts,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(KktError::Symbolic)?
        };
        let mut is_primal = vec![false; n];
        for (i, &p) in perm.iter().enumerate() {
            is_primal[p] = i < n_primal;
        }
        let req = StackReq::any_of(&[
            supernodal::factorize_supernodal_numeric_ldlt_scratch::<usize, f64>(
                &symbolic,
                Par::Seq,
                Default::default(),
            ),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let l_values = vec![0.0; symbolic.len_val()];
        let values = vec![0.0; row_idx.len()];
        Ok(KktPattern {
            n,
            n_primal,
            perm,
            col_ptr,
            row_idx,
            slot,
            is_primal,
            symbolic,
            l_values,
            values,
            buffer: MemBuffer::new(req),
            rhs: vec![0.0; n],
            applied_shift: 0.0,
            refine: Refinement::default(),
        })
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
            self.values[s] += v;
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
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx),
            &self.values,
        );
        // No dynamic regularisation: faer's dense kernel replaces wrong-signed negative pivots
        // without counting them, so the inertia is read off D below instead.
        let reg = LdltRegularization::<f64> {
            dynamic_regularization_signs: None,
            dynamic_regularization_delta: 0.0,
            dynamic_regularization_epsilon: 0.0,
        };
        let result = supernodal::factorize_supernodal_numeric_ldlt(
            &mut self.l_values,
            a,
            reg,
            &self.symbolic,
            Par::Seq,
            MemStack::new(&mut self.buffer),
            Default::default(),
        );
        if result.is_err() {
            // An exactly zero pivot: singular in this order, certainly not a usable minimum.
            return Ok(self.n);
        }
        // Sylvester: the signs of D are the inertia, so a minimum shows exactly as many negative
        // pivots as there are pressures, wherever they fall in the elimination order.
        let lref = SupernodalLdltRef::new(&self.symbolic, &self.l_values);
        let mut negative = 0usize;
        for s in 0..self.symbolic.n_supernodes() {
            let val = lref.supernode(s).val();
            for j in 0..val.ncols() {
                let d = val[(j, j)];
                if !d.is_finite() {
                    return Ok(self.n);
                }
                if d < 0.0 {
                    negative += 1;
                }
            }
        }
        Ok(negative.abs_diff(self.n - self.n_primal))
    }

    /// Solve `K x = b` in place with the current factorisation (unpermuted indices).
    pub fn solve(&mut self, b: &mut [f64]) {
        for (i, &p) in self.perm.iter().enumerate() {
            self.rhs[p] = b[i];
        }
        let lref = SupernodalLdltRef::new(&self.symbolic, &self.l_values);
        lref.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.rhs, self.n, 1),
            Par::Seq,
            MemStack::new(&mut self.buffer),
        );
        for (i, &p) in self.perm.iter().enumerate() {
            b[i] = self.rhs[p];
        }
    }

    /// Solve `K x = b` and refine: LDL^T without pivoting on a saddle-point matrix loses digits
    /// (pressures and positions differ in scale by the bubble size), and one or two refinement
    /// sweeps restore them, so that Newton reaches areas to round-off.
    pub fn solve_refined(&mut self, b: &mut [f64], sweeps: usize) {
        let mut original = std::mem::take(&mut self.refine.original);
        let mut r = std::mem::take(&mut self.refine.correction);
        original.clear();
        original.extend_from_slice(b);
        r.resize(self.n, 0.0);
        self.solve(b);
        let scale = original.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for _ in 0..sweeps {
            self.residual(&original, b, &mut r);
            // A residual at round-off level of the right-hand side cannot be refined further.
            if r.iter().fold(0.0f64, |m, x| m.max(x.abs())) <= 4.0 * f64::EPSILON * scale {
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

/// Approximate minimum degree order of the symmetric pattern of `entries`.
/// A constraint row (zero diagonal) is never eliminated before one of its primal neighbours
/// (which would be an exact zero pivot): such rows are postponed until one is (this leaves
/// AMD's order unchanged when it already satisfies this).
fn amd_ordering(n: usize, n_primal: usize, entries: &[(usize, usize)]) -> Result<Vec<usize>, KktError> {
    let (full_ptr, full_idx) = csc_pattern(
        n,
        entries.iter().flat_map(|&(r, c)| [(r, c), (c, r)].into_iter().take(if r == c { 1 } else { 2 })),
    );
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let a = SymbolicSparseColMatRef::new_checked(n, n, &full_ptr, None, &full_idx);
    let req = amd::order_scratch::<usize>(n, full_idx.len());
    let mut buf = MemBuffer::new(req);
    amd::order(&mut fwd, &mut inv, a, amd::Control::default(), MemStack::new(&mut buf)).map_err(KktError::Symbolic)?;
    // fwd[k] = unknown eliminated k-th, inv[i] = position of unknown i.
    let mut ready = vec![false; n];
    let mut pending = Vec::new();
    let mut order = Vec::with_capacity(n);
    for &u in &fwd {
        if u < n_primal {
            order.push(u);
            for &w in &full_idx[full_ptr[u]..full_ptr[u + 1]] {
                ready[w] = true;
            }
            let mut k = 0;
            while k < pending.len() {
                if ready[pending[k]] {
                    order.push(pending.remove(k));
                } else {
                    k += 1;
                }
            }
        } else if ready[u] {
            order.push(u);
        } else {
            pending.push(u);
        }
    }
    order.extend(pending);
    for (k, &u) in order.iter().enumerate() {
        inv[u] = k;
    }
    Ok(inv)
}

/// CSC pattern (column pointers, sorted unique row indices) of the (row, col) pairs, by a
/// counting sort: no per-column allocation, linear in the number of pairs.
fn csc_pattern(n: usize, pairs: impl Iterator<Item = (usize, usize)> + Clone) -> (Vec<usize>, Vec<usize>) {
    let mut ptr = vec![0usize; n + 1];
    for (_, c) in pairs.clone() {
        ptr[c + 1] += 1;
    }
    for j in 0..n {
        ptr[j + 1] += ptr[j];
    }
    let mut fill = ptr.clone();
    let mut idx = vec![0usize; ptr[n]];
    for (r, c) in pairs {
        idx[fill[c]] = r;
        fill[c] += 1;
    }
    // Sort and deduplicate each column in place, compacting as we go.
    let mut out = 0;
    let mut start = 0;
    for j in 0..n {
        let end = ptr[j + 1];
        idx[start..end].sort_unstable();
        let col_start = out;
        for k in start..end {
            if out == col_start || idx[out - 1] != idx[k] {
                idx[out] = idx[k];
                out += 1;
            }
        }
        start = end;
        ptr[j + 1] = out;
    }
    idx.truncate(out);
    (ptr, idx)
}
