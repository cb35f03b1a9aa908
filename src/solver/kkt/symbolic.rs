//! The pattern side of [`KktPattern`]: the fill-reducing order, the symbolic analysis, the map
//! from assembled entries to slots, and what a topological change keeps of them (see the
//! module documentation of [`super`]).

use super::numeric::NumericScratch;
use super::solve::Refinement;
use super::{KktError, KktPattern, Reanalysis};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::simplicial;
use faer::sparse::linalg::cholesky::supernodal;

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

/// Enough of the analysed pattern to tell in O(row length) whether an entry lies in its filled
/// graph F (the structure of L): by Liu's row-subtree theorem, L[r][c] (r > c) is structurally
/// nonzero exactly when c lies on the elimination-tree path from some j with A[r][j] != 0, j < r,
/// up to r; that is, when c is an ancestor of (or is) such a j with j <= c. Ancestry is an
/// interval test on postorder numbers. The faer symbolic factor cannot answer this itself: its
/// supernodes are relaxed (merged with explicit zeros), so its structure is a superset of F, and
/// an entry in that superset but outside F would change the elimination tree.
pub(super) struct Fill {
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
    pub(super) fn contains(&self, r: usize, c: usize) -> bool {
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
    use crate::solver::kkt::tests::*;
    use crate::solver::{SolverOptions, relax};
    use crate::topology;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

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

    /// Static condensation of the films' shape unknowns (eliminating each film's phi before the
    /// factorisation, 5,698 unknowns down to 3,500 at 725 bubbles) would gain nothing: the
    /// fill-reducing order already eliminates each phi before every unknown it couples to (its
    /// film's end vertices and two bubbles, the fewest neighbours of any unknown, so minimum
    /// degree takes it first), which is that condensation. So its column of L holds only those
    /// neighbours (no fill reaches it), and the films' columns are a small part of the
    /// factorisation's work (the sum of squared column counts): 7.5 % in this 40-bubble foam,
    /// 1.5 % at 725 bubbles, since the other columns' fill grows with the foam and theirs does not.
    #[test]
    fn the_order_eliminates_each_film_shape_before_its_neighbours() {
        let (net, pressures) = relaxed_foam();
        let dofs = DofMap::new(&net, Pin { x: true, y: false });
        let (sys, _) = foam_system(&net, &pressures);
        let p = KktPattern::new(sys.n, sys.n_primal, &sys.entries, None).unwrap();
        let mut is_film = vec![false; sys.n];
        dofs.film.iter().for_each(|&u| is_film[u] = true);
        let mut neighbours = vec![0usize; sys.n];
        let mut coupled = std::collections::HashSet::new();
        for &(r, c) in &sys.entries {
            if r == c || !coupled.insert((r.max(c), r.min(c))) {
                continue;
            }
            assert!(!(is_film[r] && is_film[c]), "two films' shapes never couple");
            if is_film[r] != is_film[c] {
                let (film, other) = if is_film[r] { (r, c) } else { (c, r) };
                assert!(p.perm[film] < p.perm[other], "film unknown {film} is eliminated after {other}");
                neighbours[film] += 1;
            }
        }
        let sym = &p.symbolic;
        let mut all_work = 0.0;
        for s in 0..sym.n_supernodes() {
            let (begin, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
            let below = sym.col_ptr_for_row_idx()[s + 1] - sym.col_ptr_for_row_idx()[s];
            all_work += (begin..end).map(|j| ((end - j + below) as f64).powi(2)).sum::<f64>();
        }
        let film_work: f64 = dofs.film.iter().map(|&u| ((1 + neighbours[u]) as f64).powi(2)).sum();
        assert!(dofs.film.iter().all(|&u| (1..=6).contains(&neighbours[u])), "{neighbours:?}");
        assert!(film_work < 0.1 * all_work, "the films' columns: {film_work:e} of {all_work:e}");
    }
}
