use vsim_math::Real;

use crate::Row;

/// Shape of the constraint graph (bodies of finite mass as nodes, rows as edges; a row's
/// blocks on pinned bodies do not connect anything), detected once when a solver is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GraphShape {
    /// No rows.
    Empty,
    /// Loop-free and no body has more than two rows: `D` is tridiagonal in elimination order.
    Chain,
    /// Loop-free: `D` factors leaves-first with no fill-in (Baraff 1996).
    Tree,
    /// Has loops (or repeated rows between one pair of bodies): factoring fills in.
    Loops,
}

/// Result of the leaves-first elimination analysis.
pub(crate) struct Analysis {
    pub shape: GraphShape,
    /// Elimination order: `order[p]` is the row eliminated `p`-th.
    pub order: Vec<usize>,
    /// Dynamic bodies of each row (those with positive inverse mass), at most 2.
    pub dyn_bodies: Vec<[u32; 2]>,
    pub n_dyn: Vec<u8>,
}

pub(crate) fn is_dynamic(inv_mass: &[Real], dyn_mask: &[bool], b: u32) -> bool {
    let b = b as usize;
    inv_mass[b] > 0.0 || dyn_mask.get(b).copied().unwrap_or(false)
}

/// Leaves-first elimination: a row is eliminated with no fill-in when it has one dynamic body,
/// or when one of its two bodies has no other remaining row (its neighbours in `D` then all share
/// the other body, so they already form a clique). Repeating until no such row is left orders a
/// forest completely; whatever remains lies on loops and is appended in index order.
///
/// `dyn_mask[b]` marks bodies that are dynamic through their inertia (6-DOF) even if
/// `inv_mass[b] == 0`; it may be empty.
pub(crate) fn analyse(rows: &[Row], inv_mass: &[Real], dyn_mask: &[bool]) -> Analysis {
    let n = rows.len();
    let nb = inv_mass.len();
    let mut dyn_bodies = vec![[u32::MAX; 2]; n];
    let mut n_dyn = vec![0u8; n];
    let mut deg = vec![0u32; nb];
    for (k, r) in rows.iter().enumerate() {
        for blk in std::iter::once(&r.a).chain(r.b.iter()) {
            let already = n_dyn[k] == 1 && dyn_bodies[k][0] == blk.body;
            if is_dynamic(inv_mass, dyn_mask, blk.body) && !already {
                dyn_bodies[k][n_dyn[k] as usize] = blk.body;
                n_dyn[k] += 1;
                deg[blk.body as usize] += 1;
            }
        }
    }
    // body -> rows (CSR), for finding the last remaining row of a body.
    let mut start = vec![0usize; nb + 1];
    for k in 0..n {
        for s in 0..n_dyn[k] as usize {
            start[dyn_bodies[k][s] as usize + 1] += 1;
        }
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut adj = vec![0usize; start[nb]];
    for k in 0..n {
        for s in 0..n_dyn[k] as usize {
            let b = dyn_bodies[k][s] as usize;
            adj[fill[b]] = k;
            fill[b] += 1;
        }
    }
    let eliminable =
        |k: usize, deg: &[u32]| n_dyn[k] < 2 || (0..2).any(|s| deg[dyn_bodies[k][s] as usize] == 1);
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut queue = std::collections::VecDeque::new();
    for k in 0..n {
        if eliminable(k, &deg) {
            queue.push_back(k);
        }
    }
    let max_deg = deg.iter().copied().max().unwrap_or(0);
    while let Some(k) = queue.pop_front() {
        if done[k] || !eliminable(k, &deg) {
            continue;
        }
        done[k] = true;
        order.push(k);
        for s in 0..n_dyn[k] as usize {
            let b = dyn_bodies[k][s] as usize;
            deg[b] -= 1;
            if deg[b] <= 1 {
                for &l in &adj[start[b]..start[b + 1]] {
                    if !done[l] {
                        queue.push_back(l);
                    }
                }
            }
        }
    }
    let shape = if n == 0 {
        GraphShape::Empty
    } else if order.len() < n {
        GraphShape::Loops
    } else if max_deg <= 2 {
        GraphShape::Chain
    } else {
        GraphShape::Tree
    };
    for k in 0..n {
        if !done[k] {
            order.push(k);
        }
    }
    Analysis {
        shape,
        order,
        dyn_bodies,
        n_dyn,
    }
}
