//! Sparse `L D Lᵀ` of a symmetric matrix given in compressed columns: a minimum-degree
//! ordering, the elimination tree and column counts (symbolic analysis, reusable while the
//! pattern is unchanged), and an up-looking numeric factorisation with a pivot threshold.
//!
//! The numeric phase is T. A. Davis's LDL algorithm (*Algorithm 849: a concise sparse
//! Cholesky factorization package*, ACM TOMS 31(4), 2005): row `k` of `L` is found by walking
//! the elimination tree from the nonzeros of column `k` of the permuted upper triangle, and
//! computed by one sparse triangular solve,
//!
//! ```text
//! y        = A(0..k, k)                         (permuted)
//! solve    L(0..k,0..k) D z = y   over the row pattern of L(k, :)
//! L(k, i)  = z_i,   d_k = A_kk - sum_i L(k,i)² d_i
//! ```
//!
//! **Pivot threshold.** A pivot `d_k <= tau A_kk` (`tau` = [`PIVOT_TOL`]) marks row `k` as
//! linearly dependent on the rows eliminated before it (redundant contacts: a sphere squeezed
//! between more walls than it has degrees of freedom; a straight chain between pins). Its
//! inverse pivot is set to 0: the dependent row's own multiplier gets no independent part
//! (the solve returns the solution in which that row's multiplier is carried by the rows it
//! depends on), so a singular `D` never stops a run. With a consistent right-hand side every
//! row, the dependent ones included, is still satisfied.
//!
//! **Ordering.** Greedy minimum degree on the explicit elimination graph (Tinney–Walker /
//! George–Liu): eliminate a node of least current degree, join its neighbours into a clique.
//! Ties break by the lowest index, so the ordering is deterministic. On a chain or a tree of
//! contacts it finds an ordering with no fill; on a pyramid or a pile it keeps the fill near
//! that of AMD at the sizes we use (a few thousand rows). Buffers are kept between analyses
//! and only grow, so a re-analysis in steady state does not allocate either.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use vsim_math::Real;

/// Relative pivot threshold: a pivot at most `PIVOT_TOL` times its row's diagonal is treated
/// as zero (a dependent row).
pub const PIVOT_TOL: Real = 1e-10;

/// A symmetric matrix in compressed sparse columns, both triangles and the diagonal stored.
#[derive(Clone, Debug, Default)]
pub struct SymCsc {
    /// Order.
    pub n: usize,
    /// Column starts (`n + 1`).
    pub col_start: Vec<usize>,
    /// Row indices, sorted within each column.
    pub row_idx: Vec<u32>,
    /// Values.
    pub val: Vec<Real>,
}

impl SymCsc {
    /// `y = A x`.
    pub fn mul(&self, x: &[Real], y: &mut [Real]) {
        for j in 0..self.n {
            let mut s = 0.0;
            for p in self.col_start[j]..self.col_start[j + 1] {
                s += self.val[p] * x[self.row_idx[p] as usize];
            }
            y[j] = s;
        }
    }

    /// The diagonal entry of column `j` (0 if absent).
    #[must_use]
    pub fn diag(&self, j: usize) -> Real {
        for p in self.col_start[j]..self.col_start[j + 1] {
            if self.row_idx[p] as usize == j {
                return self.val[p];
            }
        }
        0.0
    }
}

/// Symbolic analysis and numeric factor of one pattern; every buffer is reused.
#[derive(Clone, Debug, Default)]
pub struct SparseLdl {
    n: usize,
    /// `perm[k]`: the original index eliminated `k`-th; `inv[perm[k]] = k`.
    perm: Vec<u32>,
    inv: Vec<u32>,
    parent: Vec<u32>,
    /// Column starts of `L` (strictly lower part), `n + 1`.
    lp: Vec<usize>,
    li: Vec<u32>,
    lx: Vec<Real>,
    /// `1/d_k` (0 for a dependent row).
    inv_d: Vec<Real>,
    /// Rows found dependent by the last factorisation.
    pub dependent: usize,
    // Scratch.
    lnz: Vec<usize>,
    flag: Vec<u32>,
    y: Vec<Real>,
    pattern: Vec<u32>,
    work: Vec<Real>,
    // Minimum-degree scratch.
    adj: Vec<Vec<u32>>,
    mark: Vec<u32>,
    done: Vec<bool>,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
}

const NONE: u32 = u32::MAX;

impl SparseLdl {
    /// Order of the last analysed pattern.
    #[must_use]
    pub fn order(&self) -> usize {
        self.n
    }

    /// Nonzeros of the strictly lower factor `L`.
    #[must_use]
    pub fn factor_nnz(&self) -> usize {
        self.lp.get(self.n).copied().unwrap_or(0)
    }

    /// Reserves every buffer for patterns of order up to `n` with at most `nnz_l` entries in
    /// `L` and at most `max_deg` off-diagonal entries per row of the elimination graph at any
    /// time (a tridiagonal pattern: `n - 1` and 2), so that analysing and factoring such a
    /// pattern never allocates.
    pub fn reserve(&mut self, n: usize, nnz_l: usize, max_deg: usize) {
        for v in [
            &mut self.perm,
            &mut self.inv,
            &mut self.parent,
            &mut self.flag,
            &mut self.pattern,
            &mut self.mark,
        ] {
            v.reserve(n);
        }
        for v in [&mut self.inv_d, &mut self.y, &mut self.work] {
            v.reserve(n);
        }
        self.lnz.reserve(n);
        self.lp.reserve(n + 1);
        self.li.reserve(nnz_l);
        self.lx.reserve(nnz_l);
        self.done.reserve(n);
        if self.adj.len() < n {
            self.adj.resize_with(n, Vec::new);
        }
        for row in &mut self.adj {
            row.reserve(max_deg);
        }
        self.heap.reserve(n * (max_deg + 1) + 1);
    }

    /// Multiply–adds of one numeric factorisation of the analysed pattern, `sum_i nnz(L(:, i))²`
    /// (column `i` of `L` updates each of the rows of its own pattern once), plus `n` for
    /// the pivots: the counted work of [`SparseLdl::factor`].
    #[must_use]
    pub fn factor_flops(&self) -> usize {
        (0..self.n)
            .map(|i| {
                let c = self.lp[i + 1] - self.lp[i];
                c * c
            })
            .sum::<usize>()
            + self.n
    }

    /// Symbolic analysis of the pattern of `a` (values unused): minimum-degree ordering,
    /// elimination tree, column counts of `L`.
    pub fn analyse(&mut self, a: &SymCsc) {
        self.n = a.n;
        self.min_degree(a);
        self.symbolic(a);
    }

    /// Symbolic analysis of `a`, whose unknowns come in blocks of `bs` consecutive ones
    /// with the block pattern `g` (one node per block, `a.n = bs g.n`): the minimum-degree
    /// ordering is found on `g` (a factor `bs²` fewer graph entries) and each block's
    /// unknowns are eliminated together, in order.
    pub fn analyse_blocks(&mut self, a: &SymCsc, g: &SymCsc, bs: usize) {
        debug_assert_eq!(a.n, bs * g.n);
        self.n = g.n;
        self.min_degree(g);
        let n = a.n;
        self.n = n;
        // Expand the block order (`perm` holds g's order; `inv` is rebuilt).
        let nb = g.n;
        self.inv.clear();
        self.inv.resize(n, 0);
        self.pattern.clear();
        self.pattern.extend_from_slice(&self.perm[..nb]);
        self.perm.clear();
        for k in 0..nb {
            let blk = self.pattern[k] as usize;
            for c in 0..bs {
                let orig = bs * blk + c;
                self.inv[orig] = self.perm.len() as u32;
                self.perm.push(orig as u32);
            }
        }
        self.symbolic(a);
    }

    /// Elimination tree, column counts and buffers for `a` in the order `perm`.
    fn symbolic(&mut self, a: &SymCsc) {
        let n = a.n;
        // Elimination tree and column counts (Davis, ldl_symbolic).
        self.parent.clear();
        self.parent.resize(n, NONE);
        self.lnz.clear();
        self.lnz.resize(n, 0);
        self.flag.clear();
        self.flag.resize(n, NONE);
        for k in 0..n {
            self.flag[k] = k as u32;
            let kk = self.perm[k] as usize;
            for p in a.col_start[kk]..a.col_start[kk + 1] {
                let mut i = self.inv[a.row_idx[p] as usize] as usize;
                if i >= k {
                    continue;
                }
                while self.flag[i] != k as u32 {
                    if self.parent[i] == NONE {
                        self.parent[i] = k as u32;
                    }
                    self.lnz[i] += 1;
                    self.flag[i] = k as u32;
                    i = self.parent[i] as usize;
                }
            }
        }
        self.lp.clear();
        self.lp.resize(n + 1, 0);
        for k in 0..n {
            self.lp[k + 1] = self.lp[k] + self.lnz[k];
        }
        let nnz = self.lp[n];
        self.li.clear();
        self.li.resize(nnz, 0);
        self.lx.clear();
        self.lx.resize(nnz, 0.0);
        self.inv_d.clear();
        self.inv_d.resize(n, 0.0);
        self.y.clear();
        self.y.resize(n, 0.0);
        self.pattern.clear();
        self.pattern.resize(n, 0);
        self.work.clear();
        self.work.resize(n, 0.0);
    }

    /// Greedy minimum degree on the explicit elimination graph; fills `perm` and `inv`.
    fn min_degree(&mut self, a: &SymCsc) {
        let n = a.n;
        if self.adj.len() < n {
            self.adj.resize_with(n, Vec::new);
        }
        for j in 0..n {
            let row = &mut self.adj[j];
            row.clear();
            for p in a.col_start[j]..a.col_start[j + 1] {
                let i = a.row_idx[p];
                if i as usize != j {
                    row.push(i);
                }
            }
        }
        self.mark.clear();
        self.mark.resize(n, NONE);
        self.done.clear();
        self.done.resize(n, false);
        self.heap.clear();
        for j in 0..n {
            self.heap
                .push(Reverse((self.adj[j].len() as u32, j as u32)));
        }
        self.perm.clear();
        self.inv.clear();
        self.inv.resize(n, 0);
        let mut nbrs = std::mem::take(&mut self.pattern);
        while let Some(Reverse((deg, p))) = self.heap.pop() {
            let pu = p as usize;
            if self.done[pu] || self.adj[pu].len() as u32 != deg {
                continue; // stale entry
            }
            self.done[pu] = true;
            self.inv[pu] = self.perm.len() as u32;
            self.perm.push(p);
            nbrs.clear();
            nbrs.extend(
                self.adj[pu]
                    .iter()
                    .copied()
                    .filter(|&u| !self.done[u as usize]),
            );
            // Join the neighbours into a clique: adj(u) <- adj(u) ∪ nbrs \ {eliminated, u}.
            // One pass drops the eliminated nodes (`p` among them: it is marked done above)
            // and marks the survivors; then the neighbours not yet adjacent are appended.
            // Eliminated nodes never come back, and `nbrs` holds none, so this is the same
            // list, in the same order, as removing `p`, appending, then dropping eliminated
            // nodes (`min_degree_reference` in the tests).
            for &u in &nbrs {
                let uu = u as usize;
                let row = &mut self.adj[uu];
                let (done, mark) = (&self.done, &mut self.mark);
                row.retain(|&x| {
                    let keep = !done[x as usize];
                    if keep {
                        mark[x as usize] = u;
                    }
                    keep
                });
                for &x in &nbrs {
                    if x != u && mark[x as usize] != u {
                        row.push(x);
                    }
                }
                self.heap.push(Reverse((row.len() as u32, u)));
            }
            self.adj[pu].clear();
        }
        self.pattern = nbrs;
    }

    /// Numeric `L D Lᵀ` of `a` (same pattern as analysed). Rows with `active[k] == false` are
    /// replaced by the identity (their couplings dropped) without changing the pattern, which
    /// is how the active-set loop removes a row. Returns the number of dependent rows.
    pub fn factor(&mut self, a: &SymCsc, active: &[bool]) -> usize {
        let n = self.n;
        let mut dependent = 0;
        for k in 0..n {
            self.y[k] = 0.0;
            let mut top = n;
            self.flag[k] = k as u32;
            self.lnz[k] = 0;
            let kk = self.perm[k] as usize;
            let act_k = active[kk];
            let mut akk = 1.0;
            for p in a.col_start[kk]..a.col_start[kk + 1] {
                let orig = a.row_idx[p] as usize;
                let mut i = self.inv[orig] as usize;
                if i > k {
                    continue;
                }
                let v = if i == k {
                    if act_k {
                        akk = a.val[p];
                        a.val[p]
                    } else {
                        1.0
                    }
                } else if act_k && active[orig] {
                    a.val[p]
                } else {
                    0.0
                };
                self.y[i] += v;
                let mut len = 0;
                while self.flag[i] != k as u32 {
                    self.pattern[len] = i as u32;
                    len += 1;
                    self.flag[i] = k as u32;
                    i = self.parent[i] as usize;
                }
                while len > 0 {
                    top -= 1;
                    len -= 1;
                    self.pattern[top] = self.pattern[len];
                }
            }
            let mut dk = self.y[k];
            self.y[k] = 0.0;
            for t in top..n {
                let i = self.pattern[t] as usize;
                let yi = self.y[i];
                self.y[i] = 0.0;
                let p2 = self.lp[i] + self.lnz[i];
                for p in self.lp[i]..p2 {
                    self.y[self.li[p] as usize] -= self.lx[p] * yi;
                }
                let l_ki = yi * self.inv_d[i];
                dk -= l_ki * yi;
                self.li[p2] = k as u32;
                self.lx[p2] = l_ki;
                self.lnz[i] += 1;
            }
            // Pivot threshold (see the module docs); NaN counts as dependent too.
            if dk > PIVOT_TOL * akk.abs() {
                self.inv_d[k] = 1.0 / dk;
            } else {
                self.inv_d[k] = 0.0;
                dependent += 1;
            }
        }
        self.dependent = dependent;
        dependent
    }

    /// Solves `L D Lᵀ x = b` in place (`b` in the original numbering).
    pub fn solve(&mut self, b: &mut [Real]) {
        let n = self.n;
        let x = &mut self.work;
        for k in 0..n {
            x[k] = b[self.perm[k] as usize];
        }
        for j in 0..n {
            let xj = x[j];
            for p in self.lp[j]..self.lp[j + 1] {
                x[self.li[p] as usize] -= self.lx[p] * xj;
            }
        }
        for j in 0..n {
            x[j] *= self.inv_d[j];
        }
        for j in (0..n).rev() {
            let mut s = x[j];
            for p in self.lp[j]..self.lp[j + 1] {
                s -= self.lx[p] * x[self.li[p] as usize];
            }
            x[j] = s;
        }
        for k in 0..n {
            b[self.perm[k] as usize] = x[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsim_math::SplitMix64;

    /// Dense symmetric matrix -> SymCsc (entries with |a| > 0).
    fn csc(a: &[Vec<Real>]) -> SymCsc {
        let n = a.len();
        let mut m = SymCsc {
            n,
            col_start: vec![0],
            ..SymCsc::default()
        };
        for j in 0..n {
            for i in 0..n {
                if a[i][j] != 0.0 {
                    m.row_idx.push(i as u32);
                    m.val.push(a[i][j]);
                }
            }
            m.col_start.push(m.row_idx.len());
        }
        m
    }

    /// A random sparse SPD matrix: a graph Laplacian plus a positive diagonal.
    fn random_spd(n: usize, seed: u64) -> Vec<Vec<Real>> {
        let mut rng = SplitMix64::new(seed);
        let mut a = vec![vec![0.0; n]; n];
        for _ in 0..3 * n {
            let i = (rng.next_u64() % n as u64) as usize;
            let j = (rng.next_u64() % n as u64) as usize;
            if i == j {
                continue;
            }
            let w = rng.uniform(0.1, 2.0);
            a[i][j] -= w;
            a[j][i] -= w;
            a[i][i] += w;
            a[j][j] += w;
        }
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += rng.uniform(0.01, 1.0);
        }
        a
    }

    #[test]
    fn solves_random_spd_to_rounding_against_dense_product() {
        for seed in 0..5 {
            let n = 60;
            let a = random_spd(n, seed);
            let m = csc(&a);
            let mut ldl = SparseLdl::default();
            ldl.analyse(&m);
            assert_eq!(ldl.factor(&m, &vec![true; n]), 0);
            let mut rng = SplitMix64::new(100 + seed);
            let x: Vec<Real> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut b = vec![0.0; n];
            m.mul(&x, &mut b);
            ldl.solve(&mut b);
            let err = x
                .iter()
                .zip(&b)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, Real::max);
            assert!(err < 1e-10, "seed {seed}: {err}");
            // The ordering is a permutation.
            let mut seen = ldl.perm.clone();
            seen.sort_unstable();
            assert!(seen.iter().enumerate().all(|(k, &p)| p as usize == k));
        }
    }

    #[test]
    fn block_ordering_solves_a_block_matrix_to_rounding() {
        // A random SPD pattern on 20 nodes, each expanded to a dense 3x3 block (blocks of a
        // graph Laplacian times a random SPD 3x3 plus a diagonal).
        let nb = 20;
        let g = random_spd(nb, 7);
        let mut rng = SplitMix64::new(8);
        let n = 3 * nb;
        let mut a = vec![vec![0.0; n]; n];
        for (i, row) in g.iter().enumerate() {
            for (j, &gij) in row.iter().enumerate() {
                if gij != 0.0 {
                    for r in 0..3 {
                        for c in 0..3 {
                            let s = if r == c { 1.0 } else { 0.3 };
                            a[3 * i + r][3 * j + c] = gij * s;
                        }
                    }
                }
            }
        }
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += rng.uniform(0.01, 1.0);
        }
        let m = csc(&a);
        let mut gm = csc(&g);
        gm.val.clear();
        let mut ldl = SparseLdl::default();
        ldl.analyse_blocks(&m, &gm, 3);
        assert_eq!(ldl.factor(&m, &vec![true; n]), 0);
        // Each block's unknowns are eliminated together, in order.
        for k in 0..nb {
            let first = ldl.perm[3 * k] as usize;
            assert_eq!(first % 3, 0);
            assert_eq!(ldl.perm[3 * k + 1] as usize, first + 1);
            assert_eq!(ldl.perm[3 * k + 2] as usize, first + 2);
        }
        let x: Vec<Real> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let mut b = vec![0.0; n];
        m.mul(&x, &mut b);
        ldl.solve(&mut b);
        let err = x
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, Real::max);
        assert!(err < 1e-10, "{err}");
    }

    /// The minimum degree as first written (two `retain` passes per neighbour), kept as the
    /// oracle of the ordering: same explicit elimination graph, same ties.
    fn min_degree_reference(a: &SymCsc) -> Vec<u32> {
        let n = a.n;
        let mut adj: Vec<Vec<u32>> = (0..n)
            .map(|j| {
                (a.col_start[j]..a.col_start[j + 1])
                    .map(|p| a.row_idx[p])
                    .filter(|&i| i as usize != j)
                    .collect()
            })
            .collect();
        let mut mark = vec![NONE; n];
        let mut done = vec![false; n];
        let mut heap: BinaryHeap<Reverse<(u32, u32)>> = (0..n)
            .map(|j| Reverse((adj[j].len() as u32, j as u32)))
            .collect();
        let mut perm = Vec::new();
        while let Some(Reverse((deg, p))) = heap.pop() {
            let pu = p as usize;
            if done[pu] || adj[pu].len() as u32 != deg {
                continue;
            }
            done[pu] = true;
            perm.push(p);
            let nbrs: Vec<u32> = adj[pu]
                .iter()
                .copied()
                .filter(|&u| !done[u as usize])
                .collect();
            for &u in &nbrs {
                let row = &mut adj[u as usize];
                row.retain(|&x| x != p);
                for &x in row.iter() {
                    mark[x as usize] = u;
                }
                for &x in &nbrs {
                    if x != u && mark[x as usize] != u {
                        row.push(x);
                    }
                }
                row.retain(|&x| !done[x as usize]);
                heap.push(Reverse((row.len() as u32, u)));
            }
            adj[pu].clear();
        }
        perm
    }

    #[test]
    fn minimum_degree_ordering_is_the_reference_one() {
        let mut ldl = SparseLdl::default();
        for (n, seed) in [(10, 1), (60, 2), (200, 3), (400, 4), (150, 5)] {
            let m = csc(&random_spd(n, seed));
            ldl.analyse(&m);
            assert_eq!(ldl.perm, min_degree_reference(&m), "n {n} seed {seed}");
        }
        // A denser one (many ties and large cliques): a 2-D grid Laplacian with diagonals.
        let side = 12;
        let n = side * side;
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..side {
            for j in 0..side {
                let k = i * side + j;
                a[k][k] = 9.0;
                for (di, dj) in [(0, 1), (1, 0), (1, 1)] {
                    if i + di < side && j + dj < side {
                        let l = (i + di) * side + j + dj;
                        a[k][l] = -1.0;
                        a[l][k] = -1.0;
                    }
                }
            }
        }
        let m = csc(&a);
        ldl.analyse(&m);
        assert_eq!(ldl.perm, min_degree_reference(&m));
    }

    #[test]
    fn tridiagonal_has_no_fill() {
        let n = 50;
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            a[i][i] = 2.0;
            if i + 1 < n {
                a[i][i + 1] = -1.0;
                a[i + 1][i] = -1.0;
            }
        }
        let mut ldl = SparseLdl::default();
        ldl.analyse(&csc(&a));
        assert_eq!(ldl.factor_nnz(), n - 1);
    }

    #[test]
    fn inactive_rows_decouple_and_dependent_rows_are_dropped() {
        // Rows 0 and 1 identical (rank one): the second is dependent.
        let a = vec![
            vec![2.0, 2.0, 1.0],
            vec![2.0, 2.0, 1.0],
            vec![1.0, 1.0, 3.0],
        ];
        let m = csc(&a);
        let mut ldl = SparseLdl::default();
        ldl.analyse(&m);
        assert_eq!(ldl.factor(&m, &[true; 3]), 1);
        // A consistent right-hand side is met by every row.
        let x = [0.5, 0.25, -1.0];
        let mut b = vec![0.0; 3];
        m.mul(&x, &mut b);
        let b0 = b.clone();
        ldl.solve(&mut b);
        let mut r = vec![0.0; 3];
        m.mul(&b, &mut r);
        for k in 0..3 {
            assert!((r[k] - b0[k]).abs() < 1e-12, "{r:?} vs {b0:?}");
            assert!(b[k].is_finite());
        }
        // Dropping row 2 leaves the identity there.
        assert_eq!(ldl.factor(&m, &[true, false, true]), 0);
        let mut b = vec![4.0, 7.0, 3.0];
        ldl.solve(&mut b);
        assert!((b[1] - 7.0).abs() < 1e-14);
        assert!((2.0 * b[0] + b[2] - 4.0).abs() < 1e-12 && (b[0] + 3.0 * b[2] - 3.0).abs() < 1e-12);
    }
}
