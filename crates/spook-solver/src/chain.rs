//! The direct solve of a chain's Schur complement: one fused pass down the chain and one back.

use vsim_math::{Real, Vec3};

use crate::graph::Analysis;
use crate::tree::PIVOT_TOL;
use crate::{Row, SpookError};

/// Bit of [`ChainLdl::link`]: position `p` shares a dynamic body with position `p + 1`.
const LINKED: u8 = 1;
/// Bit of [`ChainLdl::link`]: row `p`'s block on that body is its second (`b`).
const OWN_B: u8 = 2;
/// Bit of [`ChainLdl::link`]: row `p + 1`'s block on that body is its second (`b`).
const NEXT_B: u8 = 4;

/// Tridiagonal `L D Lᵀ` of a chain's Schur complement `D = G M⁻¹ Gᵀ + Sigma` in path order
/// (rows numbered along the chain, so that position `p` shares a body only with `p - 1` and
/// `p + 1`), for linear-only rows (particles).
///
/// One forward pass per row forms the right-hand side `b_p = q_p - G_p v`, the diagonal
/// `D_pp`, the coupling `e_p = D_{p,p-1} = w_B u_{p-1,B} · u_{p,B}` (`B` the shared body) and
/// eliminates at once (Thomas algorithm):
///
/// ```text
/// l_p = e_p / d_{p-1},   d_p = D_pp - l_p e_p,   y_p = b_p - l_p y_{p-1}
/// ```
///
/// and one backward pass substitutes and applies the impulses:
///
/// ```text
/// lambda_p = y_p / d_p - l_{p+1} lambda_{p+1},   v_b += w_b u_{p,b} lambda_p  (both bodies)
/// ```
///
/// Each pass reads every row once (no separate assembly, permutation, residual or impulse
/// pass; the arrays it keeps are `l`, `d`, `y`: 24 bytes a row). A pivot
/// `d_p <= PIVOT_TOL D_pp` marks a dependent row (a chain laid straight between two pins): the
/// solve then takes the minimum-norm least-squares path of the generic factor (the right-hand
/// side projected onto the range of `D`, the result onto its complement), in extra passes.
#[derive(Clone, Debug)]
pub(crate) struct ChainLdl {
    /// `perm[p]`: the row at path position `p`.
    perm: Vec<u32>,
    /// `perm` is the identity (a rope): rows are read in place.
    identity: bool,
    /// Per position: [`LINKED`], [`OWN_B`], [`NEXT_B`] bits toward position `p + 1`.
    link: Vec<u8>,
    /// `l[p] = L_{p,p-1}` (0 at `p = 0`, across a break of the chain and below a zero pivot).
    l: Vec<Real>,
    /// Pivots (0 = dependent row).
    d: Vec<Real>,
    /// Forward-substituted right-hand side, then the solution (path order).
    y: Vec<Real>,
    /// Zero pivots of the last factorisation (capacity `n`: recording never allocates).
    null_pivots: Vec<u32>,
    /// Scratch for a null vector.
    z: Vec<Real>,
}

#[inline]
fn slot_b(row: &Row, b: bool) -> (u32, Vec3) {
    match (&row.b, b) {
        (Some(blk), true) => (blk.body, blk.linear),
        _ => (row.a.body, row.a.linear),
    }
}

impl ChainLdl {
    /// The path order of a chain's rows, or `None` when the rows do not form paths (not a
    /// [`crate::GraphShape::Chain`], or a row with both blocks on one body).
    pub(crate) fn build(rows: &[Row], an: &Analysis) -> Option<Self> {
        let n = rows.len();
        if rows
            .iter()
            .any(|r| r.b.as_ref().is_some_and(|b| b.body == r.a.body))
        {
            return None;
        }
        // The (at most two) rows on each dynamic body.
        let mut on_body: std::collections::BTreeMap<u32, [u32; 2]> = Default::default();
        for k in 0..n {
            for s in 0..an.n_dyn[k] as usize {
                let e = on_body.entry(an.dyn_bodies[k][s]).or_insert([u32::MAX; 2]);
                if e[0] == u32::MAX {
                    e[0] = k as u32;
                } else if e[1] == u32::MAX {
                    e[1] = k as u32;
                } else {
                    return None;
                }
            }
        }
        // Each row's neighbours (rows sharing a dynamic body) and that body.
        let mut nb = vec![[(u32::MAX, u32::MAX); 2]; n];
        let mut deg = vec![0usize; n];
        for (&body, rs) in &on_body {
            if rs[1] == u32::MAX {
                continue;
            }
            for (x, y) in [(rs[0], rs[1]), (rs[1], rs[0])] {
                let x = x as usize;
                if deg[x] == 2 {
                    return None;
                }
                nb[x][deg[x]] = (y, body);
                deg[x] += 1;
            }
        }
        let mut seen = vec![false; n];
        let mut perm = Vec::with_capacity(n);
        let mut link = vec![0u8; n];
        for start in 0..n {
            if seen[start] || deg[start] > 1 {
                continue;
            }
            let mut cur = start;
            seen[cur] = true;
            perm.push(cur as u32);
            loop {
                let next = nb[cur][..deg[cur]]
                    .iter()
                    .copied()
                    .find(|&(r, _)| !seen[r as usize]);
                let Some((r, body)) = next else { break };
                let p = perm.len() - 1;
                link[p] = LINKED
                    | if rows[cur].a.body == body { 0 } else { OWN_B }
                    | if rows[r as usize].a.body == body {
                        0
                    } else {
                        NEXT_B
                    };
                cur = r as usize;
                seen[cur] = true;
                perm.push(r);
            }
        }
        if perm.len() != n {
            return None; // a loop
        }
        let identity = perm.iter().enumerate().all(|(p, &k)| p == k as usize);
        Some(Self {
            perm,
            identity,
            link,
            l: vec![0.0; n],
            d: vec![0.0; n],
            y: vec![0.0; n],
            null_pivots: Vec::with_capacity(n),
            z: vec![0.0; n],
        })
    }

    /// Rows found dependent in the last factorisation.
    pub(crate) fn null_count(&self) -> usize {
        self.null_pivots.len()
    }

    #[inline]
    fn row<'r>(&self, rows: &'r [Row], p: usize) -> &'r Row {
        if self.identity {
            &rows[p]
        } else {
            &rows[self.perm[p] as usize]
        }
    }

    /// Forms `b = q - G v`, factors `D` and solves `D lambda = b`, writing each row's `lambda`
    /// and applying `v += M⁻¹ Gᵀ lambda`. Rows' angular parts are ignored (the caller checks).
    ///
    /// # Errors
    /// [`SpookError::NotPositiveDefinite`] for a negative or non-finite pivot (row numbering).
    pub(crate) fn solve_rows(
        &mut self,
        rows: &mut [Row],
        inv_mass: &[Real],
        v: &mut [Vec3],
    ) -> Result<(), SpookError> {
        let n = self.d.len();
        self.null_pivots.clear();
        // Mutant `chain_coupling_sign`: the off-diagonal coupling with the wrong sign.
        #[cfg(feature = "mutation")]
        let coupling_sign: Real = if vsim_math::mutation::is("chain_coupling_sign") {
            -1.0
        } else {
            1.0
        };
        #[cfg(not(feature = "mutation"))]
        let coupling_sign: Real = 1.0;
        // Forward: assemble, eliminate, substitute.
        let (mut d_prev, mut y_prev) = (0.0, 0.0);
        let (mut w_carry, mut u_carry) = (0.0, Vec3::ZERO);
        let mut link_prev = 0u8;
        for p in 0..n {
            let row = self.row(rows, p);
            let (ia, ua) = (row.a.body as usize, row.a.linear);
            let wa = inv_mass[ia];
            let mut gv = ua.dot(v[ia]);
            let mut dkk = row.sigma + wa * ua.dot(ua);
            if let Some(b) = &row.b {
                let ib = b.body as usize;
                let wb = inv_mass[ib];
                gv += b.linear.dot(v[ib]);
                dkk += wb * b.linear.dot(b.linear);
            }
            let bk = row.q - gv;
            let d0 = dkk;
            let mut l = 0.0;
            let mut y = bk;
            if link_prev & LINKED != 0 && d_prev != 0.0 {
                let (_, u) = slot_b(row, link_prev & NEXT_B != 0);
                let e = coupling_sign * (w_carry * u_carry.dot(u));
                l = e / d_prev;
                dkk -= e * l;
                y -= l * y_prev;
            }
            let link = self.link[p];
            if link & LINKED != 0 {
                let (body, u) = slot_b(row, link & OWN_B != 0);
                w_carry = inv_mass[body as usize];
                u_carry = u;
            }
            if dkk.is_finite() && d0 > 0.0 && dkk <= PIVOT_TOL * d0 {
                dkk = 0.0;
                self.null_pivots.push(p as u32);
            } else if !(dkk.is_finite() && dkk > 0.0) {
                return Err(SpookError::NotPositiveDefinite {
                    row: self.perm[p] as usize,
                    pivot: dkk,
                });
            }
            self.l[p] = l;
            self.d[p] = dkk;
            self.y[p] = y;
            (d_prev, y_prev, link_prev) = (dkk, y, link);
        }
        if !self.null_pivots.is_empty() {
            return self.solve_rows_dependent(rows, inv_mass, v);
        }
        // Backward: substitute, write lambda, apply the impulses.
        let (mut x_next, mut l_next) = (0.0, 0.0);
        for p in (0..n).rev() {
            let x = self.y[p] / self.d[p] - l_next * x_next;
            let k = if self.identity {
                p
            } else {
                self.perm[p] as usize
            };
            let row = &mut rows[k];
            row.lambda = x;
            apply(row, inv_mass, v, x);
            (x_next, l_next) = (x, self.l[p]);
        }
        Ok(())
    }

    /// The dependent-row path of [`ChainLdl::solve_rows`] after its forward pass (the factor
    /// is complete; `v` untouched): `b` again, projected, substituted, projected, applied.
    fn solve_rows_dependent(
        &mut self,
        rows: &mut [Row],
        inv_mass: &[Real],
        v: &mut [Vec3],
    ) -> Result<(), SpookError> {
        for p in 0..self.d.len() {
            let row = self.row(rows, p);
            let mut gv = row.a.linear.dot(v[row.a.body as usize]);
            if let Some(b) = &row.b {
                gv += b.linear.dot(v[b.body as usize]);
            }
            self.y[p] = row.q - gv;
        }
        self.substitute();
        for p in 0..self.d.len() {
            let k = self.perm[p] as usize;
            let x = self.y[p];
            let row = &mut rows[k];
            row.lambda = x;
            apply(row, inv_mass, v, x);
        }
        Ok(())
    }

    /// `y <- D⁺ y` with the current factor (path order), minimum-norm on a singular `D`.
    fn substitute(&mut self) {
        let n = self.d.len();
        if !self.null_pivots.is_empty() {
            self.project_out_null();
        }
        for p in 1..n {
            self.y[p] -= self.l[p] * self.y[p - 1];
        }
        for p in 0..n {
            self.y[p] = if self.d[p] == 0.0 {
                0.0
            } else {
                self.y[p] / self.d[p]
            };
        }
        for p in (0..n.saturating_sub(1)).rev() {
            self.y[p] -= self.l[p + 1] * self.y[p + 1];
        }
        if !self.null_pivots.is_empty() {
            self.project_out_null();
        }
    }

    /// Solves `D x = b` (row numbering) in place with the current factor.
    pub(crate) fn solve(&mut self, b: &mut [Real]) {
        for (p, &k) in self.perm.iter().enumerate() {
            self.y[p] = b[k as usize];
        }
        self.substitute();
        for (p, &k) in self.perm.iter().enumerate() {
            b[k as usize] = self.y[p];
        }
    }

    /// Removes from `y` its component along each zero pivot's null vector `z = L⁻ᵀ e_j`
    /// (`z_j = 1`, `z_i = -l_{i+1} z_{i+1}` for `i < j` up to the chain's break; `D z = 0`).
    /// The null vectors lie on disjoint segments between pins, so one pass each is exact.
    fn project_out_null(&mut self) {
        for t in 0..self.null_pivots.len() {
            let j = self.null_pivots[t] as usize;
            self.z.fill(0.0);
            self.z[j] = 1.0;
            for i in (0..j).rev() {
                let zi = -self.l[i + 1] * self.z[i + 1];
                if zi == 0.0 {
                    break;
                }
                self.z[i] = zi;
            }
            let zz: Real = self.z.iter().map(|x| x * x).sum();
            let zy: Real = self.z.iter().zip(&self.y).map(|(a, b)| a * b).sum();
            let c = zy / zz;
            for (y, z) in self.y.iter_mut().zip(&self.z) {
                *y -= c * z;
            }
        }
    }
}

/// `v += M⁻¹ G_kᵀ x` for a linear-only row.
#[inline]
fn apply(row: &Row, inv_mass: &[Real], v: &mut [Vec3], x: Real) {
    let ia = row.a.body as usize;
    v[ia] += row.a.linear * (inv_mass[ia] * x);
    if let Some(b) = &row.b {
        let ib = b.body as usize;
        v[ib] += b.linear * (inv_mass[ib] * x);
    }
}
