use std::collections::BTreeSet;

use vsim_math::{Mat3, Real};

use crate::graph::Analysis;
use crate::row::{Block, block_coupling, row_diag};
use crate::{Row, SpookError};

/// One off-diagonal contribution `G_ka M_b^-1 G_lb^T` of a shared body to `D`.
#[derive(Clone, Copy, Debug)]
struct Coupling {
    entry: u32,
    ra: u32,
    sa: u8,
    rb: u32,
    sb: u8,
}

/// Sparse `L D L^T` of the Schur complement in leaves-first order (Baraff 1996).
///
/// Rows are permuted into the elimination order of [`crate::GraphShape`] analysis. For a
/// loop-free constraint graph every eliminated row's later neighbours share one body and so
/// already form a clique: the factor has exactly the pattern of `D` (no fill-in), and factoring
/// and solving cost `O(sum_b deg_b^2)`, i.e. `O(n)` for a chain, whose `D` is tridiagonal:
///
/// ```text
/// d_j     = D_jj - sum_{i<j} L_ji^2 d_i          (one term for a chain)
/// L_ij    = (D_ij - sum_{k<j} L_ik L_jk d_k) / d_j
/// L y = b,  x = L^-T (y / d)
/// ```
///
/// Graphs with loops are factored too, with the fill computed symbolically at build time.
/// The pattern, the coupling list that assembles `D` from the rows, and the update list are
/// built once; a step only fills numbers into them (no allocation).
#[derive(Clone, Debug)]
pub(crate) struct TreeLdl {
    order: Vec<u32>,
    col_start: Vec<u32>,
    col_rows: Vec<u32>,
    lval: Vec<Real>,
    dval: Vec<Real>,
    couplings: Vec<Coupling>,
    upd_start: Vec<u32>,
    updates: Vec<[u32; 3]>,
    work: Vec<Real>,
    /// `D_jj` as assembled (before elimination), per position: the scale of the pivot floor.
    diag0: Vec<Real>,
    pub fill_in: usize,
    /// Zero pivots of the last factorisation (elimination positions; capacity `n`, so
    /// recording them never allocates).
    null_pivots: Vec<u32>,
    /// Scratch for a null vector.
    zbuf: Vec<Real>,
}

/// Relative pivot below which a row counts as dependent: `d_j <= PIVOT_TOL D_jj`, `D_jj` the
/// row's own diagonal before elimination.
///
/// `d_j / D_jj` is the squared sine of the angle between row `j` and the span of the rows
/// eliminated before it (in the `M^-1` metric). Rounding leaves it near `1e-16` on a truly
/// dependent row (a chain laid straight between two pins); a stiff but regular island, a chain
/// ending on a mass `R` times its links', has `d_j / D_jj ~ 1/(2R)`, above the threshold for
/// every `R < 5e11`. A floor (raising the pivot to a small compliance instead) does not work
/// here: the regularised solve's multiplier grows as `1/floor` along the null vector and its
/// rounding error as `eps_mach / floor^2`, which moves bodies for any floor below ~1e-6.
pub(crate) const PIVOT_TOL: Real = 1e-12;

#[inline]
fn slot(row: &Row, s: u8) -> &Block {
    if s == 0 {
        &row.a
    } else {
        row.b.as_ref().unwrap_or(&row.a)
    }
}

impl TreeLdl {
    pub(crate) fn build(rows: &[Row], an: &Analysis) -> Self {
        let n = rows.len();
        let mut pos = vec![0usize; n];
        for (p, &k) in an.order.iter().enumerate() {
            pos[k] = p;
        }
        // Adjacency of D over positions: rows sharing a dynamic body.
        let mut by_body: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
        for k in 0..n {
            for s in 0..an.n_dyn[k] as usize {
                by_body.entry(an.dyn_bodies[k][s]).or_default().push(k);
            }
        }
        let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        for rs in by_body.values() {
            for (i, &k) in rs.iter().enumerate() {
                for &l in &rs[i + 1..] {
                    if k != l {
                        adj[pos[k]].insert(pos[l]);
                        adj[pos[l]].insert(pos[k]);
                    }
                }
            }
        }
        let original: usize = adj.iter().map(BTreeSet::len).sum::<usize>() / 2;
        // Symbolic elimination.
        let mut col_start = vec![0u32; n + 1];
        let mut col_rows = Vec::new();
        for p in 0..n {
            let later: Vec<usize> = adj[p].range(p + 1..).copied().collect();
            for (i, &a) in later.iter().enumerate() {
                for &b in &later[i + 1..] {
                    adj[a].insert(b);
                    adj[b].insert(a);
                }
            }
            col_rows.extend(later.iter().map(|&q| q as u32));
            col_start[p + 1] = col_rows.len() as u32;
        }
        let fill_in = col_rows.len() - original;
        let find = |i: usize, j: usize| -> u32 {
            // entry (i, j), i > j, in column j
            let (s, e) = (col_start[j] as usize, col_start[j + 1] as usize);
            let off = col_rows[s..e]
                .binary_search(&(i as u32))
                .expect("symbolic pattern holds every entry");
            (s + off) as u32
        };
        let mut couplings = Vec::new();
        for (&body, rs) in &by_body {
            for (i, &k) in rs.iter().enumerate() {
                for &l in &rs[i + 1..] {
                    if k == l {
                        continue;
                    }
                    let (pk, pl) = (pos[k], pos[l]);
                    let entry = find(pk.max(pl), pk.min(pl));
                    let sa = u8::from(rows[k].a.body != body);
                    let sb = u8::from(rows[l].a.body != body);
                    couplings.push(Coupling {
                        entry,
                        ra: k as u32,
                        sa,
                        rb: l as u32,
                        sb,
                    });
                }
            }
        }
        couplings.sort_by_key(|c| (c.entry, c.ra, c.rb));
        let mut upd_start = vec![0u32; n + 1];
        let mut updates = Vec::new();
        for j in 0..n {
            let (s, e) = (col_start[j] as usize, col_start[j + 1] as usize);
            for ea in s..e {
                for eb in ea + 1..e {
                    let (ia, ib) = (col_rows[ea] as usize, col_rows[eb] as usize);
                    updates.push([find(ib, ia), ea as u32, eb as u32]);
                }
            }
            upd_start[j + 1] = updates.len() as u32;
        }
        let nnz = col_rows.len();
        Self {
            order: an.order.iter().map(|&k| k as u32).collect(),
            col_start,
            col_rows,
            lval: vec![0.0; nnz],
            dval: vec![0.0; n],
            couplings,
            upd_start,
            updates,
            work: vec![0.0; n],
            diag0: vec![0.0; n],
            fill_in,
            null_pivots: Vec::with_capacity(n),
            zbuf: vec![0.0; n],
        }
    }

    /// Assembles `D` from the rows and factors it.
    ///
    /// A pivot `d_j <= PIVOT_TOL D_jj` (rounding level: row `j` depends on the rows eliminated
    /// before it) is taken as exactly zero: its column of `L` is dropped and its position is
    /// recorded, so that [`TreeLdl::solve`] returns the minimum-norm least-squares solution.
    pub(crate) fn factor(
        &mut self,
        rows: &[Row],
        inv_mass: &[Real],
        inv_inertia: &[Mat3],
    ) -> Result<(), SpookError> {
        for (p, &k) in self.order.iter().enumerate() {
            self.dval[p] = row_diag(&rows[k as usize], inv_mass, inv_inertia);
            self.diag0[p] = self.dval[p];
        }
        self.null_pivots.clear();
        self.lval.fill(0.0);
        for c in &self.couplings {
            let x = slot(&rows[c.ra as usize], c.sa);
            let y = slot(&rows[c.rb as usize], c.sb);
            self.lval[c.entry as usize] += block_coupling(x, y, inv_mass, inv_inertia);
        }
        let n = self.dval.len();
        for j in 0..n {
            let dj = self.dval[j];
            let (s, e) = (self.col_start[j] as usize, self.col_start[j + 1] as usize);
            if dj.is_finite() && self.diag0[j] > 0.0 && dj <= PIVOT_TOL * self.diag0[j] {
                // Dependent row: PSD means its whole remaining column is rounding too.
                self.dval[j] = 0.0;
                self.lval[s..e].fill(0.0);
                self.null_pivots.push(j as u32);
                continue;
            }
            if !(dj.is_finite() && dj > 0.0) {
                return Err(SpookError::NotPositiveDefinite {
                    row: self.order[j] as usize,
                    pivot: dj,
                });
            }
            for idx in s..e {
                let a = self.lval[idx];
                let l = a / dj;
                self.lval[idx] = l;
                self.dval[self.col_rows[idx] as usize] -= a * l;
            }
            let (us, ue) = (self.upd_start[j] as usize, self.upd_start[j + 1] as usize);
            for u in us..ue {
                let [t, ea, eb] = self.updates[u];
                self.lval[t as usize] -= self.lval[ea as usize] * self.lval[eb as usize] * dj;
            }
        }
        Ok(())
    }

    /// Rows found dependent in the last factorisation (zero pivots; 0 when `D` is definite).
    pub(crate) fn null_count(&self) -> usize {
        self.null_pivots.len()
    }

    /// The null vector `z = L^-T e_j` of zero pivot `j` (elimination numbering) into `zbuf`:
    /// `D z = L diag(d) L^T z = L d_j e_j = 0`. Returns `|z|^2`.
    fn null_vector(&mut self, j: usize) -> Real {
        let z = &mut self.zbuf;
        z.fill(0.0);
        z[j] = 1.0;
        for i in (0..j).rev() {
            let (s, e) = (self.col_start[i] as usize, self.col_start[i + 1] as usize);
            let mut acc = 0.0;
            for idx in s..e {
                acc -= self.lval[idx] * z[self.col_rows[idx] as usize];
            }
            z[i] = acc;
        }
        z.iter().map(|x| x * x).sum()
    }

    /// Removes from `w` (elimination numbering) its component along each zero pivot's null
    /// vector, one after the other (exact when the null vectors are orthogonal, as on a chain,
    /// where each lies on its own segment between pins).
    fn project_out_null(&mut self) {
        for t in 0..self.null_pivots.len() {
            let j = self.null_pivots[t] as usize;
            let zz = self.null_vector(j);
            let zw: Real = self.zbuf.iter().zip(&self.work).map(|(a, b)| a * b).sum();
            let c = zw / zz;
            for (w, z) in self.work.iter_mut().zip(&self.zbuf) {
                *w -= c * z;
            }
        }
    }

    /// Solves `D x = b` with the current factor; `b` and the result are in row numbering.
    ///
    /// When `D` is singular (zero pivots), `b` is first projected onto the range of `D` and the
    /// result onto its complement: `x` is the minimum-norm least-squares solution (for
    /// orthogonal null vectors), and `G^T x` is what a consistent `b` would give.
    pub(crate) fn solve(&mut self, b: &mut [Real]) {
        let n = self.dval.len();
        for (p, &k) in self.order.iter().enumerate() {
            self.work[p] = b[k as usize];
        }
        if !self.null_pivots.is_empty() {
            self.project_out_null();
        }
        let w = &mut self.work;
        for j in 0..n {
            let (s, e) = (self.col_start[j] as usize, self.col_start[j + 1] as usize);
            let bj = w[j];
            for idx in s..e {
                w[self.col_rows[idx] as usize] -= self.lval[idx] * bj;
            }
        }
        for j in 0..n {
            w[j] = if self.dval[j] == 0.0 {
                0.0
            } else {
                w[j] / self.dval[j]
            };
        }
        for j in (0..n).rev() {
            let (s, e) = (self.col_start[j] as usize, self.col_start[j + 1] as usize);
            let mut acc = w[j];
            for idx in s..e {
                acc -= self.lval[idx] * w[self.col_rows[idx] as usize];
            }
            w[j] = acc;
        }
        if !self.null_pivots.is_empty() {
            self.project_out_null();
        }
        for (p, &k) in self.order.iter().enumerate() {
            b[k as usize] = self.work[p];
        }
    }
}
