//! Contact islands: connected components of the dynamic bodies joined by contact rows (a
//! static body joins nothing), found by union–find, rows grouped per island in first-row order.

use vsim_math::Real;

use super::rows::{ContactBodies, ContactRows};

/// Shape and size of one island, what `solver = "auto"` decides by.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct IslandInfo {
    /// Contact rows.
    pub rows: usize,
    /// Dynamic bodies.
    pub bodies: usize,
    /// Every body in at most two rows and no loop: `D` is tridiagonal.
    pub chain: bool,
    /// Largest over smallest mass of the island's dynamic bodies.
    pub mass_ratio: Real,
    /// Largest mass ratio across one contact, `max m_heavy / m_light` over the rows joining
    /// two dynamic bodies (1 when there are none): a heavy body on a light support, what
    /// slows projected Gauss–Seidel (docs/physics.md#auto-cost-model).
    pub contact_mass_ratio: Real,
    /// Entries of the normal rows' `D = G M⁻¹ Gᵀ` (both triangles and the diagonal):
    /// `rows + sum_b deg_b (deg_b - 1)` over the dynamic bodies `b` of degree `deg_b` (exact
    /// when no two rows join the same pair of bodies, else an upper bound).
    pub d_entries: usize,
    /// Some row has a restitution target (an impact in progress).
    pub bouncing: bool,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Islands {
    parent: Vec<u32>,
    island_of_root: Vec<u32>,
    stamp: Vec<u32>,
    deg: Vec<u32>,
    /// Island rows, grouped (CSR: `rows[start[i]..start[i + 1]]`), each group in row order.
    pub start: Vec<usize>,
    pub rows: Vec<u32>,
    pub row_island: Vec<u32>,
    pub info: Vec<IslandInfo>,
}

const NONE: u32 = u32::MAX;

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

#[inline]
fn dynamic(bodies: &ContactBodies<'_>, i: usize) -> bool {
    bodies.inv_mass[i] > 0.0 || bodies.inv_inertia.get(i).is_some_and(|&w| w > 0.0)
}

impl Islands {
    /// Number of islands.
    pub fn len(&self) -> usize {
        self.info.len()
    }

    /// Room for `rows` rows over `bodies` bodies: every buffer at its largest for that size
    /// (at most one island per row).
    pub fn reserve(&mut self, rows: usize, bodies: usize) {
        for v in [&mut self.parent, &mut self.island_of_root, &mut self.stamp] {
            v.reserve(bodies);
        }
        self.deg.reserve(bodies.max(rows));
        self.start.reserve(rows + 1);
        self.rows.reserve(rows);
        self.row_island.reserve(rows);
        self.info.reserve(rows);
    }

    /// Rows of island `i`.
    pub fn rows_of(&self, i: usize) -> &[u32] {
        &self.rows[self.start[i]..self.start[i + 1]]
    }

    pub fn build(&mut self, r: &ContactRows, bodies: &ContactBodies<'_>) {
        let nb = bodies.inv_mass.len();
        let m = r.len();
        self.parent.clear();
        self.parent.extend(0..nb as u32);
        for k in 0..m {
            let (a, b) = (r.a[k], r.b[k]);
            if dynamic(bodies, a as usize) && dynamic(bodies, b as usize) {
                let (ra, rb) = (find(&mut self.parent, a), find(&mut self.parent, b));
                if ra != rb {
                    // Lower root wins: deterministic.
                    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                    self.parent[hi as usize] = lo;
                }
            }
        }
        self.island_of_root.clear();
        self.island_of_root.resize(nb, NONE);
        self.row_island.clear();
        self.info.clear();
        for k in 0..m {
            let body = if dynamic(bodies, r.b[k] as usize) {
                r.b[k]
            } else {
                r.a[k]
            };
            let root = find(&mut self.parent, body) as usize;
            if self.island_of_root[root] == NONE {
                self.island_of_root[root] = self.info.len() as u32;
                self.info.push(IslandInfo::default());
            }
            let isl = self.island_of_root[root];
            self.row_island.push(isl);
            self.info[isl as usize].rows += 1;
        }
        let ni = self.info.len();
        self.start.clear();
        self.start.resize(ni + 1, 0);
        for i in 0..ni {
            self.start[i + 1] = self.start[i] + self.info[i].rows;
        }
        self.rows.clear();
        self.rows.resize(m, 0);
        // Reuse `deg` as the fill cursor.
        self.deg.clear();
        self.deg.extend(self.start[..ni].iter().map(|&s| s as u32));
        for k in 0..m {
            let isl = self.row_island[k] as usize;
            self.rows[self.deg[isl] as usize] = k as u32;
            self.deg[isl] += 1;
        }
        // Per-island shape: bodies, degrees, mass range.
        self.stamp.clear();
        self.stamp.resize(nb, NONE);
        self.deg.clear();
        self.deg.resize(nb, 0);
        for i in 0..ni {
            let (mut lo, mut hi) = (Real::INFINITY, 0.0 as Real);
            let mut nbod = 0;
            let mut two = 0;
            let mut max_deg = 0;
            let mut bouncing = false;
            let mut pair_ratio: Real = 1.0;
            let mut entries = 0;
            for &k in &self.rows[self.start[i]..self.start[i + 1]] {
                let k = k as usize;
                bouncing |= !r.bounce[k].is_nan();
                let mut dyn_count = 0;
                for body in [r.a[k] as usize, r.b[k] as usize] {
                    if !dynamic(bodies, body) {
                        continue;
                    }
                    dyn_count += 1;
                    if self.stamp[body] != i as u32 {
                        self.stamp[body] = i as u32;
                        self.deg[body] = 0;
                        nbod += 1;
                        let w = bodies.inv_mass[body];
                        let mass = if w > 0.0 { 1.0 / w } else { Real::INFINITY };
                        lo = lo.min(mass);
                        hi = hi.max(mass);
                    }
                    // deg (deg - 1) grows by 2 deg when deg rises by one.
                    entries += 2 * self.deg[body] as usize;
                    self.deg[body] += 1;
                    max_deg = max_deg.max(self.deg[body]);
                }
                if dyn_count == 2 {
                    two += 1;
                    let (wa, wb) = (
                        bodies.inv_mass[r.a[k] as usize],
                        bodies.inv_mass[r.b[k] as usize],
                    );
                    if wa > 0.0 && wb > 0.0 {
                        pair_ratio = pair_ratio.max(wa / wb).max(wb / wa);
                    }
                }
                entries += 1;
            }
            let info = &mut self.info[i];
            info.bodies = nbod;
            info.bouncing = bouncing;
            info.contact_mass_ratio = pair_ratio;
            info.d_entries = entries;
            // Connected by construction: a forest iff edges = nodes - 1.
            info.chain = max_deg <= 2 && two + 1 == nbod;
            info.mass_ratio = if lo > 0.0 && lo.is_finite() {
                hi / lo
            } else {
                1.0
            };
        }
    }
}
