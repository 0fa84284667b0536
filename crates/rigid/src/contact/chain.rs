//! Exact solve of the normal rows of chain-shaped contact islands (a column of spheres).
//!
//! When every sphere of an island takes part in at most two contacts and the contacts form a
//! path (no cycle, no branch), the Schur complement of the island's normal rows,
//! `D = G M^-1 G^T + Sigma` (report eq. 3.11), is tridiagonal in path order:
//!
//! ```text
//! D_ii     = w_a(i) + w_b(i) + Sigma_i
//! D_i,i+1  = w_s (J_i,s · J_i+1,s),   s the sphere rows i and i+1 share, J = ±n
//! ```
//!
//! and symmetric positive definite, so its LDLᵀ (Thomas) factorisation without pivoting is
//! exact in `O(L)` at any mass ratio. The complementarity `lambda >= 0` is met by an active-set
//! loop: solve with every row active, drop the rows whose multiplier came out negative (they
//! separate), solve again; at most 8 rounds. Rows the loop dropped keep `lambda = 0`; the
//! Gauss–Seidel sweeps that follow (friction, other islands) see the result as a warm start.

use vsim_math::{Real, Vec3};

use super::contacts::Contact;

/// Scratch of the chain solver, allocated once.
#[derive(Clone, Debug, Default)]
pub(crate) struct ChainScratch {
    deg: Vec<u8>,
    rows_of: Vec<[u32; 2]>,
    visited: Vec<bool>,
    path: Vec<u32>,
    shared: Vec<u32>,
    active: Vec<bool>,
    diag: Vec<Real>,
    off: Vec<Real>,
    rhs: Vec<Real>,
    cp: Vec<Real>,
    lam: Vec<Real>,
}

impl ChainScratch {
    pub(crate) fn with_capacity(n: usize, contacts: usize) -> Self {
        Self {
            deg: vec![0; n + 1],
            rows_of: vec![[0; 2]; n + 1],
            visited: Vec::with_capacity(contacts),
            path: Vec::with_capacity(n + 2),
            shared: Vec::with_capacity(n + 2),
            active: Vec::with_capacity(n + 2),
            diag: Vec::with_capacity(n + 2),
            off: Vec::with_capacity(n + 2),
            rhs: Vec::with_capacity(n + 2),
            cp: Vec::with_capacity(n + 2),
            lam: Vec::with_capacity(n + 2),
        }
    }
}

/// The Jacobian block `J_k,body` of the normal row of `c` (`+n` for `b`, `-n` for `a`).
#[inline]
fn jac(c: &Contact, body: u32) -> Vec3 {
    if body == c.b { c.n } else { -c.n }
}

/// Solves the normal rows of every chain island exactly (see the module docs); `v` holds the
/// velocities with every current impulse applied. Returns the number of rows solved.
pub(crate) fn solve_chains(
    contacts: &mut [Contact],
    v: &mut [Vec3],
    w: &[Real],
    anchor: u32,
    s: &mut ChainScratch,
) -> usize {
    let n = anchor as usize;
    s.deg[..n].fill(0);
    for (k, c) in contacts.iter().enumerate() {
        for body in [c.a, c.b] {
            if body != anchor {
                let d = &mut s.deg[body as usize];
                if *d < 2 {
                    s.rows_of[body as usize][*d as usize] = k as u32;
                }
                *d = d.saturating_add(1).min(3);
            }
        }
    }
    s.visited.clear();
    s.visited.resize(contacts.len(), false);
    let mut solved = 0;
    for k in 0..contacts.len() {
        if s.visited[k] {
            continue;
        }
        // A path starts at a row with at most one neighbouring row.
        let c = &contacts[k];
        let mut nb = 0;
        let mut branch = false;
        for body in [c.a, c.b] {
            if body != anchor {
                let d = s.deg[body as usize];
                branch |= d > 2;
                nb += usize::from(d) - 1;
            }
        }
        if branch {
            s.visited[k] = true;
            continue;
        }
        if nb > 1 {
            continue; // interior row: reached from an end, or part of a cycle (left to PGS)
        }
        s.path.clear();
        s.shared.clear();
        let mut cur = k;
        let mut came = u32::MAX;
        let mut ok = true;
        loop {
            s.visited[cur] = true;
            s.path.push(cur as u32);
            let c = &contacts[cur];
            let mut next = None;
            for body in [c.a, c.b] {
                if body == anchor || body == came {
                    continue;
                }
                match s.deg[body as usize] {
                    1 => {}
                    2 => {
                        let [r0, r1] = s.rows_of[body as usize];
                        let other = if r0 as usize == cur { r1 } else { r0 };
                        next = Some((other as usize, body));
                    }
                    _ => ok = false,
                }
            }
            match next {
                Some((nx, body)) if ok && !s.visited[nx] => {
                    s.shared.push(body);
                    came = body;
                    cur = nx;
                }
                Some(_) => {
                    ok = false;
                    break;
                }
                None => break,
            }
        }
        if ok {
            solved += solve_path(contacts, v, w, s);
        }
    }
    solved
}

/// Active-set tridiagonal solve of one path (`s.path`, shared bodies `s.shared`).
fn solve_path(contacts: &mut [Contact], v: &mut [Vec3], w: &[Real], s: &mut ChainScratch) -> usize {
    let len = s.path.len();
    // Remove the path's normal impulses: v becomes M^-1 p plus friction and other rows.
    for &k in &s.path {
        let c = &mut contacts[k as usize];
        let (a, b) = (c.a as usize, c.b as usize);
        v[b] -= w[b] * c.lambda_n * c.n;
        v[a] += w[a] * c.lambda_n * c.n;
        c.lambda_n = 0.0;
    }
    s.active.clear();
    s.active.resize(len, true);
    s.rhs.clear();
    s.diag.clear();
    s.off.clear();
    for i in 0..len {
        let c = &contacts[s.path[i] as usize];
        let vn = c.n.dot(v[c.b as usize] - v[c.a as usize]);
        s.rhs.push(c.q - vn);
        s.diag.push(1.0 / c.inv_dn);
        if i + 1 < len {
            let body = s.shared[i];
            let d = &contacts[s.path[i + 1] as usize];
            s.off
                .push(w[body as usize] * jac(c, body).dot(jac(d, body)));
        }
    }
    s.lam.clear();
    s.lam.resize(len, 0.0);
    s.cp.clear();
    s.cp.resize(len, 0.0);
    for _round in 0..8 {
        // Thomas algorithm on the active rows (inactive rows decouple with lambda = 0).
        let act = &s.active;
        let d = |i: usize| if act[i] { s.diag[i] } else { 1.0 };
        let o = |i: usize| if act[i] && act[i + 1] { s.off[i] } else { 0.0 };
        let r = |i: usize| if act[i] { s.rhs[i] } else { 0.0 };
        let mut m = d(0);
        s.cp[0] = if len > 1 { o(0) / m } else { 0.0 };
        s.lam[0] = r(0) / m;
        for i in 1..len {
            let oi = o(i - 1);
            m = d(i) - oi * s.cp[i - 1];
            s.cp[i] = if i + 1 < len { o(i) / m } else { 0.0 };
            s.lam[i] = (r(i) - oi * s.lam[i - 1]) / m;
        }
        for i in (0..len - 1).rev() {
            s.lam[i] -= s.cp[i] * s.lam[i + 1];
        }
        let mut changed = false;
        for i in 0..len {
            if s.active[i] && s.lam[i] < 0.0 {
                s.active[i] = false;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    for i in 0..len {
        let lam = if s.active[i] { s.lam[i].max(0.0) } else { 0.0 };
        let c = &mut contacts[s.path[i] as usize];
        let (a, b) = (c.a as usize, c.b as usize);
        v[b] += w[b] * lam * c.n;
        v[a] -= w[a] * lam * c.n;
        c.lambda_n = lam;
    }
    len
}
