//! The data-oriented projected Gauss–Seidel kernel of the Gauss–Seidel islands.
//!
//! # Layout
//!
//! - **Solver bodies**: one compact array of [`SolverBody`] (linear and angular velocity,
//!   inverse mass and scalar inverse inertia: 64 bytes, one cache line), gathered from
//!   [`ContactBodies`] once per solve, plus one all-zero dummy body at the end that padding
//!   lanes point at; written back (dynamic bodies only) at the end.
//! - **Rows**: structure-of-arrays in blocks of [`LANES`] rows ([`Block`]), prepared once per
//!   solve: body indices, normal `n`, first tangent `t1` (`t2 = n × t1`), levers, the normal
//!   row's `q`, `Sigma`, `1/D_kk`, the friction block's `1/K_t`, `mu` and the impulses in the
//!   tangent basis. A sweep reads these and the solver bodies only: no index indirection and no
//!   branch besides the clamps (padding lanes have every coefficient 0 and change nothing).
//! - **Colours** (Box2D v3's constraint graph colouring): each row takes, in row order, the
//!   lowest of [`COLOURS`] colours in which neither of its dynamic bodies is used yet; a static
//!   body (inverse mass and inertia 0) joins no colour, so a colour's rows share no dynamic
//!   body and can be solved in any order or at once. Rows for which every colour is taken go
//!   to an overflow group of one-row blocks, solved last, in row order. A sweep runs the
//!   colours in order, each colour's blocks in row order.
//!
//! Colouring changes the Gauss–Seidel order from row order to colour order (still a
//! projected Gauss–Seidel sweep: every row sees the latest velocities of its bodies). The
//! result is a deterministic function of the rows and bodies; the lanes of a block are
//! independent, so the lane-parallel and the one-row-at-a-time forms of a block give the
//! same bits (tested).
//!
//! # One row (normal row then friction disc, as in [`super::pgs`])
//!
//! ```text
//! r = n·(v_b - v_a) + Sigma lambda_n - q,     lambda_n <- max(lambda_n - r / D_kk, 0)
//! s = r_b w_b + r_a w_a
//! u_1 = t_1·(v_b - v_a) - t_2·s,   u_2 = t_2·(v_b - v_a) + t_1·s       (tangential velocity)
//! p = lambda_t - u / K_t,          lambda_t <- p min(1, mu lambda_n / |p|)   (the disc)
//! ```
//!
//! with `K_t = w_a + w_b + r_a²/I_a + r_b²/I_b`; the impulse changes are applied at once:
//! `v_b += w_b dP`, `v_a -= w_a dP`, `w_b -= r_b/I_b (n × dP)`, `w_a -= r_a/I_a (n × dP)`.

use vsim_math::{Real, Vec3};

use super::rows::{ContactBodies, ContactRows};

/// Rows per block.
pub(crate) const LANES: usize = 4;
/// Colours of the graph colouring (one bit each in a body's `u32` mask).
pub(crate) const COLOURS: usize = 32;
const NONE: u32 = u32::MAX;

/// A body as the kernel sees it (64 bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct SolverBody {
    pub v: [Real; 3],
    pub inv_m: Real,
    pub w: [Real; 3],
    pub inv_i: Real,
}

/// [`LANES`] rows, structure-of-arrays.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Block {
    a: [u32; LANES],
    b: [u32; LANES],
    n: [[Real; LANES]; 3],
    t: [[Real; LANES]; 3],
    ra: [Real; LANES],
    rb: [Real; LANES],
    q: [Real; LANES],
    sigma: [Real; LANES],
    inv_dn: [Real; LANES],
    inv_kt: [Real; LANES],
    mu: [Real; LANES],
    ln: [Real; LANES],
    l1: [Real; LANES],
    l2: [Real; LANES],
}

/// Read and write access to the solver bodies.
pub(crate) trait Store {
    fn get(&self, i: usize) -> SolverBody;
    fn set(&mut self, i: usize, b: SolverBody);
}

impl Store for &mut [SolverBody] {
    #[inline(always)]
    fn get(&self, i: usize) -> SolverBody {
        self[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, b: SolverBody) {
        self[i] = b;
    }
}

/// The kernel's buffers (reused: they only grow).
#[derive(Clone, Debug, Default)]
pub(crate) struct Kernel {
    pub bodies: Vec<SolverBody>,
    pub blocks: Vec<Block>,
    /// The row of each lane (`NONE` for padding).
    lane_rows: Vec<[u32; LANES]>,
    /// Blocks of colour `c`: `colour_start[c]..colour_start[c + 1]`; group `COLOURS` is the
    /// overflow.
    pub colour_start: Vec<usize>,
    mask: Vec<u32>,
    colour_of: Vec<u8>,
    cursor: Vec<usize>,
    /// Residual contributions per block (last sweep).
    xi: Vec<Real>,
    rot: bool,
    #[cfg(feature = "mutation")]
    boxed: bool,
}

#[inline]
fn dynamic(bodies: &ContactBodies<'_>, i: usize) -> bool {
    bodies.inv_mass[i] > 0.0 || bodies.inv_inertia.get(i).is_some_and(|&w| w > 0.0)
}

impl Kernel {
    /// Colours the rows `idx` (prepared, warm start applied) and gathers them and the bodies.
    pub fn load(&mut self, r: &ContactRows, bodies: &ContactBodies<'_>, idx: &[u32]) {
        let nb = bodies.inv_mass.len();
        self.rot = bodies.rotates();
        #[cfg(feature = "mutation")]
        {
            self.boxed = vsim_math::mutation::is("friction_box");
        }
        self.bodies.clear();
        for i in 0..nb {
            let (w, inv_i) = if self.rot {
                (bodies.omega[i], bodies.inv_inertia[i])
            } else {
                (Vec3::ZERO, 0.0)
            };
            let (mut v, inv_m) = (bodies.v[i], bodies.inv_mass[i]);
            let mut w = w;
            if !dynamic(bodies, i) {
                // A static body's velocity is only ever rewritten as `v ± 0 p`; with `-0.0`
                // components turned into `+0.0` that leaves its bits unchanged.
                v += Vec3::ZERO;
                w += Vec3::ZERO;
            }
            self.bodies.push(SolverBody {
                v: v.to_array(),
                inv_m,
                w: w.to_array(),
                inv_i,
            });
        }
        let dummy = nb as u32;
        self.bodies.push(SolverBody::default());
        // Greedy colouring in row order.
        self.mask.clear();
        self.mask.resize(nb, 0);
        self.colour_of.clear();
        let mut count = [0usize; COLOURS + 1];
        for &k in idx {
            let k = k as usize;
            let (a, b) = (r.a[k] as usize, r.b[k] as usize);
            let (da, db) = (dynamic(bodies, a), dynamic(bodies, b));
            let used = if da { self.mask[a] } else { 0 } | if db { self.mask[b] } else { 0 };
            let c = (!used).trailing_zeros() as usize;
            if c < COLOURS {
                if da {
                    self.mask[a] |= 1 << c;
                }
                if db {
                    self.mask[b] |= 1 << c;
                }
            }
            self.colour_of.push(c as u8);
            count[c] += 1;
        }
        self.colour_start.clear();
        self.colour_start.push(0);
        for (c, &n) in count.iter().enumerate() {
            let nblk = if c < COLOURS { n.div_ceil(LANES) } else { n };
            let last = self.colour_start[c];
            self.colour_start.push(last + nblk);
        }
        let nblocks = self.colour_start[COLOURS + 1];
        let pad = Block {
            a: [dummy; LANES],
            b: [dummy; LANES],
            ..Block::default()
        };
        self.blocks.clear();
        self.blocks.resize(nblocks, pad);
        self.lane_rows.clear();
        self.lane_rows.resize(nblocks, [NONE; LANES]);
        self.xi.clear();
        self.xi.resize(nblocks, 0.0);
        // Fill cursor per colour, in lanes.
        self.cursor.clear();
        self.cursor.extend(self.colour_start[..=COLOURS].iter().map(|&s| s * LANES));
        for (j, &k) in idx.iter().enumerate() {
            let c = self.colour_of[j] as usize;
            let (blk, lane) = if c < COLOURS {
                (self.cursor[c] / LANES, self.cursor[c] % LANES)
            } else {
                (self.cursor[c] / LANES, 0)
            };
            self.cursor[c] += if c < COLOURS { 1 } else { LANES };
            let k = k as usize;
            let n = r.n[k];
            let t1 = n.any_orthonormal_pair().0;
            let t2 = n.cross(t1);
            let lt = r.lambda_t[k];
            let bl = &mut self.blocks[blk];
            bl.a[lane] = r.a[k];
            bl.b[lane] = r.b[k];
            for d in 0..3 {
                bl.n[d][lane] = n[d];
                bl.t[d][lane] = t1[d];
            }
            bl.ra[lane] = r.ra[k];
            bl.rb[lane] = r.rb[k];
            bl.q[lane] = r.q[k];
            bl.sigma[lane] = r.sigma[k];
            bl.inv_dn[lane] = r.inv_dn[k];
            bl.inv_kt[lane] = r.inv_kt[k];
            bl.mu[lane] = r.mu[k];
            bl.ln[lane] = r.lambda_n[k];
            bl.l1[lane] = lt.dot(t1);
            bl.l2[lane] = lt.dot(t2);
            self.lane_rows[blk][lane] = k as u32;
        }
    }

    /// Runs `iterations` sweeps; returns `sqrt(sum (D_kk dlambda_n)^2)` of the last one
    /// (summed per block, then over blocks in block order).
    pub fn solve(&mut self, iterations: u32) -> Real {
        for it in 0..iterations {
            let last = it + 1 == iterations;
            self.sweep(last);
        }
        if iterations == 0 {
            return 0.0;
        }
        self.xi.iter().sum::<Real>().sqrt()
    }

    /// One sweep over every colour in order, one thread.
    pub fn sweep(&mut self, resid: bool) {
        let rot = self.rot;
        #[cfg(feature = "mutation")]
        let boxed = self.boxed;
        #[cfg(not(feature = "mutation"))]
        let boxed = false;
        let mut store: &mut [SolverBody] = &mut self.bodies;
        for (blk, xi) in self.blocks.iter_mut().zip(self.xi.iter_mut()) {
            let e = match (rot, resid) {
                (true, true) => solve_block::<_, true, true>(blk, &mut store, boxed),
                (true, false) => solve_block::<_, true, false>(blk, &mut store, boxed),
                (false, true) => solve_block::<_, false, true>(blk, &mut store, boxed),
                (false, false) => solve_block::<_, false, false>(blk, &mut store, boxed),
            };
            if resid {
                *xi = e;
            }
        }
    }

    /// Writes the impulses back to the rows and the velocities of the dynamic bodies back.
    pub fn store(&self, r: &mut ContactRows, bodies: &mut ContactBodies<'_>) {
        for (blk, lanes) in self.blocks.iter().zip(&self.lane_rows) {
            for (lane, &k) in lanes.iter().enumerate() {
                if k == NONE {
                    continue;
                }
                let k = k as usize;
                let n = Vec3::new(blk.n[0][lane], blk.n[1][lane], blk.n[2][lane]);
                let t1 = Vec3::new(blk.t[0][lane], blk.t[1][lane], blk.t[2][lane]);
                let t2 = n.cross(t1);
                r.lambda_n[k] = blk.ln[lane];
                r.lambda_t[k] = blk.l1[lane] * t1 + blk.l2[lane] * t2;
            }
        }
        let nb = bodies.inv_mass.len();
        for i in 0..nb {
            if !dynamic(bodies, i) {
                continue;
            }
            let sb = &self.bodies[i];
            bodies.v[i] = Vec3::from_array(sb.v);
            if self.rot {
                bodies.omega[i] = Vec3::from_array(sb.w);
            }
        }
    }
}

#[inline(always)]
fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Solves the rows of one block lane after lane; returns the block's `sum (D_kk dl)^2` when
/// `RESID`.
#[inline(always)]
pub(crate) fn solve_block<S: Store, const ROT: bool, const RESID: bool>(
    blk: &mut Block,
    s: &mut S,
    boxed: bool,
) -> Real {
    let mut xi = 0.0;
    for l in 0..LANES {
        let (ia, ib) = (blk.a[l] as usize, blk.b[l] as usize);
        let mut ba = s.get(ia);
        let mut bb = s.get(ib);
        let n = [blk.n[0][l], blk.n[1][l], blk.n[2][l]];
        // Normal row.
        let du = [bb.v[0] - ba.v[0], bb.v[1] - ba.v[1], bb.v[2] - ba.v[2]];
        let vn = dot(n, du);
        let ln = blk.ln[l];
        let res = vn + blk.sigma[l] * ln - blk.q[l];
        let new = (ln - res * blk.inv_dn[l]).max(0.0);
        let dl = new - ln;
        blk.ln[l] = new;
        if RESID && blk.inv_dn[l] > 0.0 {
            let e = dl / blk.inv_dn[l];
            xi += e * e;
        }
        for d in 0..3 {
            let p = dl * n[d];
            bb.v[d] += bb.inv_m * p;
            ba.v[d] -= ba.inv_m * p;
        }
        // Friction disc.
        let t1 = [blk.t[0][l], blk.t[1][l], blk.t[2][l]];
        let t2 = [
            n[1] * t1[2] - n[2] * t1[1],
            n[2] * t1[0] - n[0] * t1[2],
            n[0] * t1[1] - n[1] * t1[0],
        ];
        let (ra, rb) = (blk.ra[l], blk.rb[l]);
        let du = [bb.v[0] - ba.v[0], bb.v[1] - ba.v[1], bb.v[2] - ba.v[2]];
        let mut u1 = dot(t1, du);
        let mut u2 = dot(t2, du);
        if ROT {
            let sw = [
                rb * bb.w[0] + ra * ba.w[0],
                rb * bb.w[1] + ra * ba.w[1],
                rb * bb.w[2] + ra * ba.w[2],
            ];
            u1 -= dot(t2, sw);
            u2 += dot(t1, sw);
        }
        let (o1, o2) = (blk.l1[l], blk.l2[l]);
        let kt = blk.inv_kt[l];
        let mut p1 = o1 - u1 * kt;
        let mut p2 = o2 - u2 * kt;
        let lim = blk.mu[l] * new;
        let len = (p1 * p1 + p2 * p2).sqrt();
        // Mutant `friction_box`: each tangent component clamped on its own (a box, the
        // pyramid model) instead of the impulse to the disc.
        if boxed {
            p1 = p1.clamp(-lim, lim);
            p2 = p2.clamp(-lim, lim);
        } else {
            let f = if len > lim { lim / len } else { 1.0 };
            p1 *= f;
            p2 *= f;
        }
        blk.l1[l] = p1;
        blk.l2[l] = p2;
        let (d1, d2) = (p1 - o1, p2 - o2);
        for d in 0..3 {
            let dp = d1 * t1[d] + d2 * t2[d];
            bb.v[d] += bb.inv_m * dp;
            ba.v[d] -= ba.inv_m * dp;
        }
        if ROT {
            // n × dP = d1 t2 - d2 t1.
            for d in 0..3 {
                let c = d1 * t2[d] - d2 * t1[d];
                bb.w[d] -= bb.inv_i * rb * c;
                ba.w[d] -= ba.inv_i * ra * c;
            }
        }
        s.set(ia, ba);
        s.set(ib, bb);
    }
    xi
}
