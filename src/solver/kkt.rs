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
//! things make that cheap. Grouping the entries by column ([`Columns`]), the costliest part
//! (the entry list is over twice the pattern, each placement a cache miss), is done once
//! and serves both the attempt to keep the factor and the analysis. And an order whose fill has
//! grown by more than [`FILL_GROWTH`] is replaced by a fresh AMD order: the relaxation of a
//! Voronoi foam makes hundreds of T1s, and a stale order soon doubled L at 20,000 bubbles.
//!
//! Inertia: the matrix `[[H, J^T], [J, 0]]` has the inertia of a constrained minimum (n positive,
//! m negative pivots) exactly when H is positive definite on the null space of J. faer's LDL^T
//! (no pivoting, fill-reducing order) gives D, whose signs are that inertia (Sylvester); when it
//! is wrong, the caller shifts H and refactorises (see `solver::relax`).
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::simplicial;
use faer::sparse::linalg::cholesky::supernodal::{self, SymbolicSupernodalCholesky};
use faer::sparse::SymbolicSparseColMatRef;

/// A reused elimination order is given up for a fresh AMD one when L would have more than this
/// many times the nonzeros it had in the analysis that computed the order: a stale order's fill
/// grows with every swap, and the factorisations (their cost grows faster than the fill) soon
/// cost more than the fresh order, whatever the count of reuses.
const FILL_GROWTH: f64 = 1.2;

/// When two adjacent supernodes are merged (faer's rule: `(columns, fraction of explicit zeros)`
/// thresholds, either one satisfied): less than faer's default (4, 1.0), (16, 0.8), because
/// [`KktPattern::factorise_numeric`] has little overhead per supernode, so explicit zeros cost
/// more than they save. Measured with `foamflow bench`: the factorisation at 725 bubbles 1.65 ms
/// (1.66 to 1.71 with the default), at 10,000 bubbles 10.8 ms (20.0).
const SUPERNODE_RELAXATION: &[(usize, f64)] = &[(2, 1.0), (8, 0.5), (48, 0.1), (usize::MAX, 0.05)];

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

/// Enough of the analysed pattern to tell in O(row length) whether an entry lies in its filled
/// graph F (the structure of L): by Liu's row-subtree theorem, L[r][c] (r > c) is structurally
/// nonzero exactly when c lies on the elimination-tree path from some j with A[r][j] != 0, j < r,
/// up to r; that is, when c is an ancestor of (or is) such a j with j <= c. Ancestry is an
/// interval test on postorder numbers. The faer symbolic factor cannot answer this itself: its
/// supernodes are relaxed (merged with explicit zeros), so its structure is a superset of F, and
/// an entry in that superset but outside F would change the elimination tree.
struct Fill {
    /// Rows of the analysed lower pattern, in permuted indices: columns `j <= r` of row `r` at
    /// `row_col[row_ptr[r]..row_ptr[r + 1]]`, sorted (the CSC of the upper triangle).
    row_ptr: Vec<usize>,
    row_col: Vec<usize>,
    /// Postorder number of each node of the elimination tree...
    post: Vec<usize>,
    /// ...and the smallest postorder number in its subtree: `d` is a descendant of (or is) `a`
    /// exactly when `first[a] <= post[d] <= post[a]`.
    first: Vec<usize>,
}

impl Fill {
    /// `parent[j]`: the elimination tree (negative for a root), `parent[j] > j`.
    fn new(row_ptr: Vec<usize>, row_col: Vec<usize>, parent: &[isize]) -> Self {
        let n = parent.len();
        let parent_of = |j: usize| usize::try_from(parent[j]).ok();
        // Children as linked lists, then an iterative depth-first walk numbering nodes on exit.
        let (mut head, mut next) = (vec![usize::MAX; n], vec![usize::MAX; n]);
        for j in (0..n).rev() {
            if let Some(p) = parent_of(j) {
                next[j] = head[p];
                head[p] = j;
            }
        }
        let mut post = vec![0usize; n];
        let mut stack = Vec::new();
        let mut count = 0;
        for root in (0..n).filter(|&j| parent_of(j).is_none()) {
            stack.push(root);
            while let Some(&top) = stack.last() {
                let child = head[top];
                if child == usize::MAX {
                    stack.pop();
                    post[top] = count;
                    count += 1;
                } else {
                    head[top] = next[child];
                    stack.push(child);
                }
            }
        }
        // Children have smaller indices than their parent: one ascending sweep is bottom-up.
        let mut first = post.clone();
        for j in 0..n {
            if let Some(p) = parent_of(j) {
                first[p] = first[p].min(first[j]);
            }
        }
        Fill { row_ptr, row_col, post, first }
    }

    /// Whether the lower entry (`r`, `c`), `r >= c`, in permuted indices, lies in L's structure.
    fn contains(&self, r: usize, c: usize) -> bool {
        if r == c {
            return true;
        }
        let (lo, hi) = (self.first[c], self.post[c]);
        self.row_col[self.row_ptr[r]..self.row_ptr[r + 1]]
            .iter()
            .take_while(|&&j| j <= c)
            .any(|&j| (lo..=hi).contains(&self.post[j]))
    }
}

/// Scratch vectors of the refined solve, kept so that a Newton step allocates nothing.
#[derive(Default)]
struct Refinement {
    original: Vec<f64>,
    correction: Vec<f64>,
    xp: Vec<f64>,
    yp: Vec<f64>,
}

/// Scratch of [`KktPattern::factorise_numeric`], sized by the symbolic factorisation.
struct NumericScratch {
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
    gathered: Vec<f64>,
    weights: Vec<f64>,
}

impl NumericScratch {
    fn new(symbolic: &SymbolicSupernodalCholesky<usize>) -> Self {
        let supernodes = symbolic.n_supernodes();
        let mut supernode_of = vec![0; symbolic.nrows()];
        let (mut widest, mut tallest) = (0, 0);
        for s in 0..supernodes {
            let (start, end) = (symbolic.supernode_begin()[s], symbolic.supernode_end()[s]);
            supernode_of[start..end].iter_mut().for_each(|x| *x = s);
            widest = widest.max(end - start);
            tallest = tallest.max(end - start + symbolic.col_ptr_for_row_idx()[s + 1] - symbolic.col_ptr_for_row_idx()[s]);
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
    /// `entries`: (row, col) with row >= col of every assembled value, in assembly order
    /// (duplicates allowed, they add up). Unknowns `0..n_primal` are positions and shapes,
    /// `n_primal..n` pressures. Every diagonal entry must be present.
    ///
    /// `ordering`: an elimination order to reuse (`perm[i]` = position of unknown `i`), e.g. the
    /// previous topology's after a T1, which keeps the unknowns and nearly keeps the pattern; any
    /// order is valid, a stale one only costs some fill. It is replaced by AMD's if it would put a
    /// pressure before all its neighbours (an exact zero pivot). `None` computes AMD.
    pub fn new(
        n: usize,
        n_primal: usize,
        entries: &[(usize, usize)],
        ordering: Option<&[usize]>,
    ) -> Result<Self, KktError> {
        if let Some(perm) = ordering.filter(|p| p.len() == n) {
            let columns = Columns::new(n, perm, entries);
            if columns.order_is_valid(perm, n_primal) {
                return Ok(Self::analyse(n_primal, perm.to_vec(), &columns, None)?.expect("no fill limit"));
            }
        }
        let perm = amd_ordering(n, n_primal, entries)?;
        let columns = Columns::new(n, &perm, entries);
        Ok(Self::analyse(n_primal, perm, &columns, None)?.expect("no fill limit"))
    }

    /// Take the entry list of a new topology (same conventions as [`KktPattern::new`]) and keep
    /// as much of the analysis as is still valid: the symbolic factorisation when the unknowns
    /// are the same and every entry lies in the factor's structure (see the module
    /// documentation), else a fresh analysis: in the current elimination order when
    /// `reuse_order`, the order is valid for the new entries and its fill has grown by at most
    /// [`FILL_GROWTH`], else in a new AMD order. Values must be scattered again afterwards.
    pub fn update(
        &mut self,
        n: usize,
        n_primal: usize,
        entries: &[(usize, usize)],
        reuse_order: bool,
    ) -> Result<Reanalysis, KktError> {
        if n != self.n {
            *self = Self::new(n, n_primal, entries, None)?;
            return Ok(Reanalysis::Fresh);
        }
        // The grouping of the entries by column serves both the attempt to keep the factor and,
        // in the same order, the fresh analysis.
        let columns = Columns::new(n, &self.perm, entries);
        if !columns.order_is_valid(&self.perm, n_primal) {
            *self = Self::new(n, n_primal, entries, None)?;
            return Ok(Reanalysis::Fresh);
        }
        if n_primal == self.n_primal
            && let Some(done) = self.remap(&columns)
        {
            return Ok(done);
        }
        if reuse_order
            && let Some(pattern) = Self::analyse(n_primal, self.perm.clone(), &columns, Some(self.order_fill))?
        {
            *self = pattern;
            return Ok(Reanalysis::ReusedOrder);
        }
        *self = Self::new(n, n_primal, entries, None)?;
        Ok(Reanalysis::Fresh)
    }

    /// Whether [`KktPattern::update`] would keep the symbolic factorisation for these entries.
    pub fn covers(&self, n: usize, n_primal: usize, entries: &[(usize, usize)]) -> bool {
        if n != self.n || n_primal != self.n_primal {
            return false;
        }
        let columns = Columns::new(n, &self.perm, entries);
        columns.order_is_valid(&self.perm, n_primal)
            && columns.match_pattern(&self.col_ptr, &self.row_idx, &mut vec![0; entries.len()], |r, c| {
                self.fill.contains(r, c)
            })
    }

    /// Map the entries (grouped in the current order) on to the stored pattern, widening it by
    /// the entries it lacks when they all lie in the factor's structure; `None` (nothing
    /// changed) when one does not.
    fn remap(&mut self, columns: &Columns) -> Option<Reanalysis> {
        let mut slot = vec![u32::MAX; columns.len()];
        let mut extra = Vec::new();
        let covered = columns.match_pattern(&self.col_ptr, &self.row_idx, &mut slot, |r, c| {
            extra.push((r, c));
            self.fill.contains(r, c)
        });
        if !covered {
            return None;
        }
        if extra.is_empty() {
            self.slot = slot;
            return Some(Reanalysis::Mapped);
        }
        // `extra` comes column by column: merge it into the stored columns.
        extra.sort_unstable_by_key(|&(r, c)| (c, r));
        extra.dedup();
        let mut col_ptr = Vec::with_capacity(self.n + 1);
        let mut row_idx = Vec::with_capacity(self.row_idx.len() + extra.len());
        col_ptr.push(0);
        let mut next = extra.iter().peekable();
        for j in 0..self.n {
            let start = row_idx.len();
            row_idx.extend_from_slice(&self.row_idx[self.col_ptr[j]..self.col_ptr[j + 1]]);
            while let Some(&(r, _)) = next.next_if(|&&(_, c)| c == j) {
                row_idx.push(r);
            }
            row_idx[start..].sort_unstable();
            col_ptr.push(row_idx.len());
        }
        let all_found = columns.match_pattern(&col_ptr, &row_idx, &mut slot, |_, _| false);
        assert!(all_found, "the widened pattern has every entry");
        self.col_ptr = col_ptr;
        self.row_idx = row_idx;
        self.slot = slot;
        self.values.clear();
        self.values.resize(self.row_idx.len(), 0.0);
        self.applied_shift = 0.0;
        Some(Reanalysis::Extended)
    }

    /// The symbolic analysis of the entries grouped in the order `perm`. With `reference` (the
    /// number of nonzeros of L in the analysis that computed this order), `None` when the order
    /// has gone stale: L would have more than [`FILL_GROWTH`] times as many.
    fn analyse(
        n_primal: usize,
        perm: Vec<usize>,
        columns: &Columns,
        reference: Option<usize>,
    ) -> Result<Option<Self>, KktError> {
        let n = perm.len();
        // Lower pattern in permuted indices, and its transpose (the upper pattern, sorted rows)
        // for the symbolic analysis.
        let (col_ptr, row_idx, slot) = columns.compress();
        let (up_ptr, up_idx) = transpose(n, &col_ptr, &row_idx);
        let upper_sym = SymbolicSparseColMatRef::new_checked(n, n, &up_ptr, None, &up_idx);
        let mut etree = vec![0isize; n];
        let mut col_counts = vec![0usize; n];
        let req = StackReq::any_of(&[
            simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(n, up_idx.len()),
            supernodal::factorize_supernodal_symbolic_cholesky_scratch::<usize>(n),
        ]);
        let mut buf = MemBuffer::new(req);
        let tree =
            simplicial::prefactorize_symbolic_cholesky(&mut etree, &mut col_counts, upper_sym, MemStack::new(&mut buf));
        // The column counts are the exact size of L: cheap to know before the supernodes.
        let factor_nnz: usize = col_counts.iter().sum();
        if reference.is_some_and(|r| factor_nnz as f64 > FILL_GROWTH * r as f64) {
            return Ok(None);
        }
        let symbolic = supernodal::factorize_supernodal_symbolic_cholesky(
            upper_sym,
            tree,
            &col_counts,
            MemStack::new(&mut buf),
            faer::sparse::linalg::SymbolicSupernodalParams { relax: Some(SUPERNODE_RELAXATION) },
        )
        .map_err(KktError::Symbolic)?;
        let fill = Fill::new(up_ptr, up_idx, &etree);
        let mut is_primal = vec![false; n];
        for (i, &p) in perm.iter().enumerate() {
            is_primal[p] = i < n_primal;
        }
        let numeric = NumericScratch::new(&symbolic);
        let l_values = vec![0.0; symbolic.len_val()];
        let values = vec![0.0; row_idx.len()];
        Ok(Some(KktPattern {
            n,
            n_primal,
            perm,
            col_ptr,
            row_idx,
            slot,
            is_primal,
            symbolic,
            fill,
            l_values,
            values,
            numeric,
            rhs: vec![0.0; n],
            applied_shift: 0.0,
            refine: Refinement::default(),
            order_fill: reference.unwrap_or(factor_nnz),
        }))
    }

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
    unsafe fn solve_permuted_avx2(&mut self) {
        self.solve_permuted_portable()
    }

    #[inline(always)]
    fn solve_permuted_portable(&mut self) {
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

/// Whether this processor runs the AVX2 builds of the factorisation and the solves.
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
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

/// `out[q] = sum_k weights[k] * columns[k * stride + start + q]`: a combination of the columns of
/// a column-major panel, eight rows at a time so that the partial sums stay in registers (one
/// load per multiply-add, against three for column-by-column updates in memory).
#[inline(always)]
fn combine_columns(out: &mut [f64], columns: &[f64], stride: usize, start: usize, weights: &[f64]) {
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

/// Approximate minimum degree order of the symmetric pattern of `entries`.
/// A constraint row (zero diagonal) is never eliminated before one of its primal neighbours
/// (which would be an exact zero pivot): such rows are postponed until one is (this leaves
/// AMD's order unchanged when it already satisfies this).
fn amd_ordering(n: usize, n_primal: usize, entries: &[(usize, usize)]) -> Result<Vec<usize>, KktError> {
    let (full_ptr, full_idx) = symmetric_pattern(n, entries);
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

/// Full symmetric pattern of `entries`: column j is its upper part (rows < j, the transpose's
/// column) followed by its lower part (rows >= j), so it comes out sorted.
fn symmetric_pattern(n: usize, entries: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>) {
    let identity: Vec<usize> = (0..n).collect();
    let (lo_ptr, lo_idx, _) = Columns::new(n, &identity, entries).compress();
    let (up_ptr, up_idx) = transpose(n, &lo_ptr, &lo_idx);
    let mut full_ptr = Vec::with_capacity(n + 1);
    let mut full_idx = Vec::with_capacity(2 * lo_idx.len());
    full_ptr.push(0);
    for j in 0..n {
        full_idx.extend(up_idx[up_ptr[j]..up_ptr[j + 1]].iter().filter(|&&i| i < j));
        full_idx.extend_from_slice(&lo_idx[lo_ptr[j]..lo_ptr[j + 1]]);
        full_ptr.push(full_idx.len());
    }
    (full_ptr, full_idx)
}

/// Assembled entries grouped by column of the lower triangle in some elimination order, by a
/// counting sort: linear in the number of entries, with no per-column allocation. The entry list
/// has duplicates (they add up) and is several times longer than the pattern, and placing its
/// entries in their columns is a scattered write each (cache misses), so this is the costly part
/// of an analysis: one pass to count, one to place, with each entry's row and number packed in
/// one 8-byte item.
struct Columns {
    /// Entries of column `j` at `items[ptr[j]..ptr[j + 1]]`: (row, index in the entry list).
    ptr: Vec<usize>,
    items: Vec<(u32, u32)>,
    /// Whether each (permuted) unknown has a neighbour before it in the order.
    preceded: Vec<bool>,
}

impl Columns {
    fn new(n: usize, perm: &[usize], entries: &[(usize, usize)]) -> Self {
        assert!(n < u32::MAX as usize && entries.len() < u32::MAX as usize, "KKT system too large");
        let mut ptr = vec![0usize; n + 1];
        for &(r, c) in entries {
            ptr[perm[r].min(perm[c]) + 1] += 1;
        }
        for j in 0..n {
            ptr[j + 1] += ptr[j];
        }
        let mut next = ptr.clone();
        let mut items = vec![(0u32, 0u32); entries.len()];
        let mut preceded = vec![false; n];
        for (e, &(r, c)) in entries.iter().enumerate() {
            let (pr, pc) = (perm[r], perm[c]);
            let (hi, lo) = if pr >= pc { (pr, pc) } else { (pc, pr) };
            items[next[lo]] = (hi as u32, e as u32);
            next[lo] += 1;
            preceded[hi] |= hi != lo;
        }
        Columns { ptr, items, preceded }
    }

    fn n(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Number of entries.
    fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether the order puts every pressure (unknowns `n_primal..`, permuted by `perm`) after at
    /// least one of its neighbours. A pressure row has a zero diagonal, so eliminated before all
    /// its neighbours it would be an exact zero pivot; a reused order must be checked against
    /// each new pattern, since a topological change moves entries.
    fn order_is_valid(&self, perm: &[usize], n_primal: usize) -> bool {
        perm[n_primal.min(perm.len())..].iter().all(|&p| self.preceded[p])
    }

    /// The CSC pattern (column pointers, sorted unique rows) and the slot of each entry in it.
    fn compress(&self) -> (Vec<usize>, Vec<usize>, Vec<u32>) {
        let n = self.n();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(self.items.len() / 2);
        let mut slot = vec![0u32; self.items.len()];
        // `seen[i] == j`: row i already in column j; `at[i]`: its position there.
        let (mut seen, mut at) = (vec![usize::MAX; n], vec![0u32; n]);
        col_ptr.push(0);
        for j in 0..n {
            let (start, group) = (row_idx.len(), &self.items[self.ptr[j]..self.ptr[j + 1]]);
            for &(i, _) in group {
                let i = i as usize;
                if seen[i] != j {
                    seen[i] = j;
                    row_idx.push(i);
                }
            }
            row_idx[start..].sort_unstable();
            for (k, &i) in row_idx[start..].iter().enumerate() {
                at[i] = (start + k) as u32;
            }
            for &(i, e) in group {
                slot[e as usize] = at[i as usize];
            }
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx, slot)
    }

    /// Find each entry's slot in the CSC pattern (`col_ptr`, `row_idx`), same order. An entry
    /// not in it is passed to `missing(row, col)`; false if that returns false for one (the
    /// slots are then incomplete).
    fn match_pattern(
        &self,
        col_ptr: &[usize],
        row_idx: &[usize],
        slot: &mut [u32],
        mut missing: impl FnMut(usize, usize) -> bool,
    ) -> bool {
        let n = self.n();
        let (mut seen, mut at) = (vec![usize::MAX; n], vec![0u32; n]);
        for j in 0..n {
            for k in col_ptr[j]..col_ptr[j + 1] {
                seen[row_idx[k]] = j;
                at[row_idx[k]] = k as u32;
            }
            for &(i, e) in &self.items[self.ptr[j]..self.ptr[j + 1]] {
                let i = i as usize;
                if seen[i] == j {
                    slot[e as usize] = at[i];
                } else if !missing(i, j) {
                    return false;
                }
            }
        }
        true
    }
}

/// The transpose of a CSC pattern; its columns come out sorted.
fn transpose(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut ptr = vec![0usize; n + 1];
    for &i in row_idx {
        ptr[i + 1] += 1;
    }
    for j in 0..n {
        ptr[j + 1] += ptr[j];
    }
    let mut next = ptr.clone();
    let mut idx = vec![0usize; row_idx.len()];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            idx[next[i]] = j;
            next[i] += 1;
        }
    }
    (ptr, idx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{AreaDistribution, FoamSpec, voronoi_foam};
    use crate::geometry::domain::{Domain, YBoundary};
    use crate::network::Network;
    use crate::solver::assemble::Evaluation;
    use crate::solver::dofs::{DofMap, Pin};
    use crate::solver::{REFINEMENT_SWEEPS, SolverOptions, relax};
    use crate::topology;
    use nalgebra::{DMatrix, DVector};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A symmetric system as the assembler gives it: lower entries (duplicates add up), values.
    #[derive(Clone)]
    struct System {
        n: usize,
        n_primal: usize,
        entries: Vec<(usize, usize)>,
        values: Vec<f64>,
    }

    impl System {
        /// `[[H, J^T], [J, -C]]` with the off-diagonal couplings `pairs` (random values, some
        /// split in two entries), H diagonally dominant (positive definite) and C diagonally
        /// dominant positive, or C = 0 when `saddle` (then `pairs` has no constraint pair).
        /// Quasi-definite matrices factorise in any order, with n_primal positive and n - n_primal
        /// negative pivots.
        fn new(n: usize, n_primal: usize, pairs: &[(usize, usize)], saddle: bool, rng: &mut ChaCha8Rng) -> Self {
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

        fn dense_solve(&self, b: &[f64]) -> Vec<f64> {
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
    fn random_pairs(n_primal: usize, m: usize, saddle: bool, rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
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

    fn solve(p: &mut KktPattern, sys: &System, b: &[f64]) -> (usize, Vec<f64>) {
        p.scatter(&sys.values);
        let wrong = p.factorise(0.0).unwrap();
        let mut x = b.to_vec();
        p.solve_refined(&mut x, REFINEMENT_SWEEPS);
        (wrong, x)
    }

    fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
    }

    fn rhs(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..n).map(|_| rng.random::<f64>() - 0.5).collect()
    }

    /// Whether the stored pattern holds the lower entry (`hi`, `lo`), permuted indices.
    fn stored(p: &KktPattern, hi: usize, lo: usize) -> bool {
        p.row_idx[p.col_ptr[lo]..p.col_ptr[lo + 1]].binary_search(&hi).is_ok()
    }

    /// Unknown at each elimination position.
    fn inverse(perm: &[usize]) -> Vec<usize> {
        let mut inv = vec![0; perm.len()];
        for (i, &p) in perm.iter().enumerate() {
            inv[p] = i;
        }
        inv
    }

    /// Off-diagonal couplings (unpermuted) inside the factor's structure but not stored.
    fn fill_only(p: &KktPattern) -> Vec<(usize, usize)> {
        let inv = inverse(&p.perm);
        let mut out = Vec::new();
        for hi in 0..p.n {
            for lo in 0..hi {
                if p.fill.contains(hi, lo) && !stored(p, hi, lo) {
                    let (a, b) = (inv[hi], inv[lo]);
                    out.push((a.max(b), a.min(b)));
                }
            }
        }
        out
    }

    /// The stored pattern as unpermuted lower entries.
    fn stored_entries(p: &KktPattern) -> Vec<(usize, usize)> {
        let inv = inverse(&p.perm);
        let mut out = Vec::new();
        for lo in 0..p.n {
            for &hi in &p.row_idx[p.col_ptr[lo]..p.col_ptr[lo + 1]] {
                let (a, b) = (inv[hi], inv[lo]);
                out.push((a.max(b), a.min(b)));
            }
        }
        out
    }

    fn same_symbolic(a: &KktPattern, b: &KktPattern) -> bool {
        let (a, b) = (&a.symbolic, &b.symbolic);
        a.supernode_begin() == b.supernode_begin()
            && a.supernode_end() == b.supernode_end()
            && a.col_ptr_for_row_idx() == b.col_ptr_for_row_idx()
            && a.col_ptr_for_val() == b.col_ptr_for_val()
            && a.row_idx() == b.row_idx()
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
                let scratch =
                    supernodal::factorize_supernodal_numeric_ldlt_scratch::<usize, f64>(&p.symbolic, Par::Seq, Default::default());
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
            eprintln!("no AVX2 here: nothing to compare");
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

    /// `Fill::contains` against a plain symbolic elimination of the permuted pattern.
    #[test]
    fn fill_test_matches_symbolic_elimination() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for (n_primal, m) in [(30, 8), (80, 20)] {
            let pairs = random_pairs(n_primal, m, false, &mut rng);
            let sys = System::new(n_primal + m, n_primal, &pairs, false, &mut rng);
            let n = sys.n;
            for ordering in [None, Some((0..n).rev().collect::<Vec<_>>())] {
                let p = KktPattern::new(n, n_primal, &sys.entries, ordering.as_deref()).unwrap();
                let mut g = vec![vec![false; n]; n];
                for &(r, c) in &sys.entries {
                    let (a, b) = (p.perm[r], p.perm[c]);
                    g[a.max(b)][a.min(b)] = true;
                }
                for k in 0..n {
                    let below: Vec<usize> = (k + 1..n).filter(|&i| g[i][k]).collect();
                    for (x, &i) in below.iter().enumerate() {
                        for &j in &below[..x] {
                            g[i][j] = true;
                        }
                    }
                }
                for (hi, row) in g.iter().enumerate() {
                    for (lo, &filled) in row.iter().enumerate().take(hi) {
                        assert_eq!(p.fill.contains(hi, lo), filled, "({hi}, {lo})");
                    }
                }
            }
        }
    }

    /// New entries inside L's structure: the factor is kept, the solution is that of a fresh
    /// analysis, and the kept symbolic factorisation is exactly a fresh one of the union pattern.
    #[test]
    fn covered_pattern_change_keeps_the_factor_and_the_solution() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (n_primal, m) in [(40, 10), (150, 40)] {
            let pairs = random_pairs(n_primal, m, false, &mut rng);
            let sys0 = System::new(n_primal + m, n_primal, &pairs, false, &mut rng);
            let n = sys0.n;
            let mut p = KktPattern::new(n, n_primal, &sys0.entries, None).unwrap();
            let candidates = fill_only(&p);
            assert!(candidates.len() >= 4, "some fill to play with");
            // Drop a few couplings, add a few fill positions.
            // (Only primal couplings go: each constraint keeps its neighbours, so the order stays
            // valid.)
            let mut pairs1: Vec<(usize, usize)> = pairs
                .iter()
                .copied()
                .enumerate()
                .filter(|&(k, (r, _))| r >= n_primal || k % 7 != 3)
                .map(|(_, e)| e)
                .collect();
            for k in 0..4 {
                pairs1.push(candidates[k * candidates.len() / 4]);
            }
            let sys1 = System::new(n, n_primal, &pairs1, false, &mut rng);
            assert_eq!(p.update(n, n_primal, &sys1.entries, true).unwrap(), Reanalysis::Extended);
            let b = rhs(n, &mut rng);
            let (wrong, x) = solve(&mut p, &sys1, &b);
            assert_eq!(wrong, 0);
            let order = p.ordering().to_vec();
            for ordering in [Some(&order[..]), None] {
                let mut fresh = KktPattern::new(n, n_primal, &sys1.entries, ordering).unwrap();
                let e = rel_diff(&x, &solve(&mut fresh, &sys1, &b).1);
                assert!(e < 1e-12, "against a fresh analysis (same order: {}): {e:e}", ordering.is_some());
            }
            assert!(rel_diff(&x, &sys1.dense_solve(&b)) < 1e-12);
            // What faer requires: the symbolic factorisation is that of the stored pattern.
            let union = KktPattern::new(n, n_primal, &stored_entries(&p), Some(&order)).unwrap();
            assert_eq!(union.perm, order);
            assert!(same_symbolic(&union, &p));
            // Back to the first system: every entry has its slot now.
            assert_eq!(p.update(n, n_primal, &sys0.entries, true).unwrap(), Reanalysis::Mapped);
            let (wrong, x0) = solve(&mut p, &sys0, &b);
            assert_eq!(wrong, 0);
            assert!(rel_diff(&x0, &sys0.dense_solve(&b)) < 1e-12);
        }
    }

    #[test]
    fn uncovered_pattern_change_is_analysed_afresh() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (n_primal, m) = (60, 15);
        let pairs = random_pairs(n_primal, m, false, &mut rng);
        let sys0 = System::new(n_primal + m, n_primal, &pairs, false, &mut rng);
        let n = sys0.n;
        for reuse in [true, false] {
            let mut p = KktPattern::new(n, n_primal, &sys0.entries, None).unwrap();
            let order = p.ordering().to_vec();
            // A coupling of the first two unknowns eliminated that L does not have.
            let inv = inverse(&order);
            let (hi, lo) = (1..n)
                .flat_map(|hi| (0..hi).map(move |lo| (hi, lo)))
                .find(|&(hi, lo)| !p.fill.contains(hi, lo))
                .expect("L is not full");
            let mut pairs1 = pairs.clone();
            pairs1.push((inv[hi].max(inv[lo]), inv[hi].min(inv[lo])));
            let sys1 = System::new(n, n_primal, &pairs1, false, &mut rng);
            assert!(!p.covers(n, n_primal, &sys1.entries));
            let done = p.update(n, n_primal, &sys1.entries, reuse).unwrap();
            assert_eq!(done, if reuse { Reanalysis::ReusedOrder } else { Reanalysis::Fresh });
            if reuse {
                assert_eq!(p.ordering(), &order[..]);
            }
            let b = rhs(n, &mut rng);
            let (wrong, x) = solve(&mut p, &sys1, &b);
            assert_eq!(wrong, 0);
            assert!(rel_diff(&x, &sys1.dense_solve(&b)) < 1e-12);
        }
    }

    /// A change that makes the reused order fill L far beyond its fresh fill gets a new order.
    #[test]
    fn a_stale_order_is_replaced() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (n_primal, m) = (120, 10);
        let n = n_primal + m;
        // A chain (no fill in a good order), constraints on a few links each.
        let mut pairs: Vec<(usize, usize)> = (1..n_primal).map(|i| (i, i - 1)).collect();
        for k in 0..m {
            pairs.push((n_primal + k, 12 * k));
            pairs.push((n_primal + k, 12 * k + 5));
        }
        let sys0 = System::new(n, n_primal, &pairs, false, &mut rng);
        let mut p = KktPattern::new(n, n_primal, &sys0.entries, None).unwrap();
        // A star on the primal unknown eliminated first: in that order its neighbours fill in.
        let centre = (0..n_primal).min_by_key(|&i| p.perm[i]).unwrap();
        let mut pairs1 = pairs.clone();
        pairs1.extend((0..n_primal).filter(|&i| i != centre).map(|i| (i.max(centre), i.min(centre))));
        pairs1.sort_unstable();
        pairs1.dedup();
        let sys1 = System::new(n, n_primal, &pairs1, false, &mut rng);
        let stale = KktPattern::new(n, n_primal, &sys1.entries, Some(&p.perm)).unwrap();
        assert!(stale.order_fill as f64 > FILL_GROWTH * p.order_fill as f64, "the old order fills in");
        assert_eq!(p.update(n, n_primal, &sys1.entries, true).unwrap(), Reanalysis::Fresh);
        assert!(p.order_fill < stale.order_fill);
        let b = rhs(n, &mut rng);
        let (wrong, x) = solve(&mut p, &sys1, &b);
        assert_eq!(wrong, 0);
        assert!(rel_diff(&x, &sys1.dense_solve(&b)) < 1e-12);
    }

    #[test]
    fn new_unknowns_are_analysed_afresh() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let pairs = random_pairs(50, 12, true, &mut rng);
        let sys0 = System::new(62, 50, &pairs, true, &mut rng);
        let mut p = KktPattern::new(62, 50, &sys0.entries, None).unwrap();
        let pairs1 = random_pairs(48, 12, true, &mut rng);
        let sys1 = System::new(60, 48, &pairs1, true, &mut rng);
        assert_eq!(p.update(60, 48, &sys1.entries, true).unwrap(), Reanalysis::Fresh);
        let b = rhs(60, &mut rng);
        let (wrong, x) = solve(&mut p, &sys1, &b);
        assert_eq!(wrong, 0);
        assert!(rel_diff(&x, &sys1.dense_solve(&b)) < 1e-12);
    }

    /// A reused order must keep every pressure after one of its neighbours: when the new
    /// pattern moves a pressure's couplings after it, neither the factor nor the order is kept.
    #[test]
    fn an_order_that_would_give_a_zero_pivot_is_replaced() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let (n_primal, m) = (60, 15);
        let pairs = random_pairs(n_primal, m, true, &mut rng);
        let sys0 = System::new(n_primal + m, n_primal, &pairs, true, &mut rng);
        let n = sys0.n;
        let mut p = KktPattern::new(n, n_primal, &sys0.entries, None).unwrap();
        let perm = p.ordering().to_vec();
        let q = (n_primal..n).min_by_key(|&q| perm[q]).unwrap();
        let later: Vec<usize> = (0..n_primal).filter(|&i| perm[i] > perm[q]).take(2).collect();
        assert_eq!(later.len(), 2, "primal unknowns after the first pressure");
        let mut pairs1: Vec<(usize, usize)> = pairs.iter().copied().filter(|&(r, _)| r != q).collect();
        pairs1.extend(later.iter().map(|&i| (q, i)));
        let sys1 = System::new(n, n_primal, &pairs1, true, &mut rng);
        assert!(!Columns::new(n, &perm, &sys1.entries).order_is_valid(&perm, n_primal));
        assert_eq!(p.update(n, n_primal, &sys1.entries, true).unwrap(), Reanalysis::Fresh);
        assert!(Columns::new(n, &p.perm, &sys1.entries).order_is_valid(&p.perm, n_primal));
        let b = rhs(n, &mut rng);
        let (wrong, x) = solve(&mut p, &sys1, &b);
        assert_eq!(wrong, 0);
        assert!(rel_diff(&x, &sys1.dense_solve(&b)) < 1e-12);
        // Given directly, such an order is replaced as well.
        let direct = KktPattern::new(n, n_primal, &sys1.entries, Some(&perm)).unwrap();
        assert_ne!(direct.perm, perm);
    }

    fn relaxed_foam() -> (Network, Vec<f64>) {
        let spec = FoamSpec {
            domain: Domain { lx: 1.0, y: YBoundary::Walls { width: 0.6 } },
            bubbles: 40,
            seed: 3,
            lloyd_steps: 2,
            areas: AreaDistribution::Polydisperse { spread: 0.2 },
            gamma: 1.0,
        };
        let mut net = voronoi_foam(&spec).unwrap();
        let report = relax(&mut net, &SolverOptions::default()).unwrap();
        (net, report.pressures)
    }

    fn foam_system(net: &Network, p: &[f64]) -> (System, Vec<f64>) {
        let dofs = DofMap::new(net, Pin { x: true, y: false });
        let mut ev = Evaluation::new();
        ev.evaluate(net, &dofs, p);
        let mut b = ev.grad_energy.clone();
        b.extend(ev.area_error.iter().take(dofs.n - dofs.n_primal));
        (System { n: dofs.n, n_primal: dofs.n_primal, entries: ev.entries, values: ev.values }, b)
    }

    /// T1s on a relaxed foam: whatever `update` does, the solution is that of a fresh analysis;
    /// with the pattern analysed on the union of both topologies, the T1 keeps the factor.
    #[test]
    fn t1s_on_a_foam_solve_like_fresh_analyses() {
        let (net, pressures) = relaxed_foam();
        let (sys0, _) = foam_system(&net, &pressures);
        let (n, n_primal) = (sys0.n, sys0.n_primal);
        let new_length = topology::NEW_FILM_FACTOR * SolverOptions::default().t1_length;
        let mut swaps = 0;
        for f in 0..net.films.len() {
            let Some(plan) = topology::plan_t1(&net, f) else { continue };
            let mut swapped = net.clone();
            topology::apply_t1(&mut swapped, &plan, new_length);
            let (sys1, b) = foam_system(&swapped, &pressures);
            assert_eq!((sys1.n, sys1.n_primal), (n, n_primal), "a T1 keeps the unknowns");
            let mut fresh = KktPattern::new(n, n_primal, &sys1.entries, None).unwrap();
            let (_, expected) = solve(&mut fresh, &sys1, &b);
            let mut p = KktPattern::new(n, n_primal, &sys0.entries, None).unwrap();
            p.update(n, n_primal, &sys1.entries, true).unwrap();
            let e = rel_diff(&solve(&mut p, &sys1, &b).1, &expected);
            assert!(e < 1e-12, "film {f}: {e:e}");
            // Analysed on both patterns (the second one's entries as explicit zeros).
            let mut both = sys0.clone();
            both.entries.extend_from_slice(&sys1.entries);
            both.values.extend(sys1.values.iter().map(|_| 0.0));
            let mut p = KktPattern::new(n, n_primal, &both.entries, None).unwrap();
            assert_eq!(p.update(n, n_primal, &sys1.entries, true).unwrap(), Reanalysis::Mapped);
            let e = rel_diff(&solve(&mut p, &sys1, &b).1, &expected);
            assert!(e < 1e-12, "film {f}, union pattern: {e:e}");
            assert_eq!(p.update(n, n_primal, &sys0.entries, true).unwrap(), Reanalysis::Mapped);
            swaps += 1;
            if swaps == 12 {
                break;
            }
        }
        assert!(swaps >= 6, "only {swaps} T1s possible");
    }
}

