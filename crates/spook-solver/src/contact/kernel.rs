//! The data-oriented projected Gauss–Seidel kernel of the Gauss–Seidel islands.
//!
//! # Layout
//!
//! - **Solver bodies**: one compact array of [`SolverBody`] (linear and angular velocity,
//!   inverse mass and scalar inverse inertia: 64 bytes, one cache line), gathered from
//!   [`ContactBodies`] once per solve, plus one all-zero dummy body at the end that padding
//!   lanes point at; written back (dynamic bodies only) at the end. A serial solve without
//!   rotation sweeps 32-byte [`LinBody`] copies instead (velocity and inverse mass: twice as
//!   many bodies per cache line).
//! - **Rows**: structure-of-arrays in blocks of [`LANES`] rows ([`Block`]), prepared once per
//!   solve: body indices, normal `n`, the tangents `t1`, `t2 = n × t1`, the normal row's `q`,
//!   `Sigma`, `1/D_kk`, the friction block's `1/K_t`, `mu` and the impulses in the tangent
//!   basis; with rotation, in a separate array ([`BlockRot`]), the levers and each side's
//!   `r/I` (the angular factor of `J M⁻¹`). A sweep reads these and the solver bodies only: no
//!   index indirection and no branch besides the clamps (padding lanes have every coefficient
//!   0 and change nothing).
//! - **Lanes**: a block's rows are solved `W` at a time in packed registers ([`F`], `pulp`'s
//!   safe wrappers of the packed instructions), `W = 4` with AVX2 and 1 on the scalar
//!   fallback, the sweep compiled for both and picked at run time ([`pulp::Arch::dispatch`],
//!   safe code). Every operation is a lane-wise IEEE one in a fixed order (no fused
//!   multiply-add; maxima as compare and select), so both widths give the same bits (tested).
//!   The friction disc's root and division are skipped for a lane group whose every lane is
//!   surely inside its disc or has no normal impulse (the scale is then exactly 1 or 0: the
//!   same bits).
//! - **Static bodies are read-only in a sweep**: the solver bodies are numbered dynamic ones
//!   first, then one write-only trash slot, the static bodies and the padding dummy; a row's
//!   write to a side above the trash goes to the trash ([`write_slot`]). A static body's
//!   velocity never changes (`v ± 0 dP`), but writing it back made every later row against
//!   the same body (the pit's walls and floor are one body) wait for that store.
//! - **Colours** (Box2D v3's constraint graph colouring): each row takes, in row order, the
//!   lowest of [`COLOURS`] colours in which neither of its dynamic bodies is used yet; a static
//!   body (inverse mass and inertia 0) joins no colour, so a colour's rows share no dynamic
//!   body and can be solved in any order or at once. Rows for which every colour is taken go
//!   to an overflow group of one-row blocks, solved last, in row order. A sweep runs the
//!   colours in order, each colour's blocks in row order.
//! - **Load**: the colouring depends on the rows' solver-body pairs alone, so a solve whose
//!   rows join the same pairs in the same order as the last one (a settled pile from step to
//!   step) reuses it; the rows are read once in row order and each written to its lane (one
//!   write cursor per colour), the impulses read back the same way.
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
//! p = lambda_t - u / K_t,          lambda_t <- p (mu lambda_n / max(|p|, mu lambda_n))   (the disc)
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

/// A body as the kernel sees it (64 bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct SolverBody {
    pub v: [Real; 3],
    pub inv_m: Real,
    pub w: [Real; 3],
    pub inv_i: Real,
}

/// A body of a solve without rotation (32 bytes, two to a cache line: the pit's bodies stay
/// in the core's second-level cache).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct LinBody {
    pub v: [Real; 3],
    pub inv_m: Real,
}

impl Store for &mut [LinBody] {
    #[inline(always)]
    fn get(&self, i: usize) -> SolverBody {
        let b = self[i];
        SolverBody {
            v: b.v,
            inv_m: b.inv_m,
            w: [0.0; 3],
            inv_i: 0.0,
        }
    }
    #[inline(always)]
    fn set_vel<const ROT: bool>(&mut self, i: usize, b: &SolverBody) {
        self[i].v = b.v;
    }
}

/// [`LANES`] rows, structure-of-arrays.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Block {
    a: [u32; LANES],
    b: [u32; LANES],
    n: [[Real; LANES]; 3],
    t: [[Real; LANES]; 3],
    t2: [[Real; LANES]; 3],
    q: [Real; LANES],
    sigma: [Real; LANES],
    inv_dn: [Real; LANES],
    inv_kt: [Real; LANES],
    mu: [Real; LANES],
    ln: [Real; LANES],
    l1: [Real; LANES],
    l2: [Real; LANES],
}

/// The rotation terms of a [`Block`]'s rows, kept apart so that a solve without rotation
/// never loads them: the levers and the precomputed `r/I` of each side (`J M⁻¹`'s angular
/// factor).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct BlockRot {
    ra: [Real; LANES],
    rb: [Real; LANES],
    ka: [Real; LANES],
    kb: [Real; LANES],
}

const NO_ROT: BlockRot = BlockRot {
    ra: [0.0; LANES],
    rb: [0.0; LANES],
    ka: [0.0; LANES],
    kb: [0.0; LANES],
};

/// The constants of a sweep.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cx {
    /// The mutant `friction_box`.
    boxed: bool,
    /// The write-only slot: every solver body index above it (the static bodies and the
    /// padding dummy) is written here instead ([`write_slot`]).
    trash: usize,
}

/// Where the sweep writes body `i`: its own slot if dynamic (`i < trash`), else the trash.
/// A static body's velocity never changes in a sweep (`v ± 0 dP`), but a store to it would
/// make the next row reading it wait for that store's data: the rows against the ground all
/// share one static body, and that chain serialised the blocks holding them.
#[inline(always)]
fn write_slot(i: usize, cx: Cx) -> usize {
    i.min(cx.trash)
}

/// Read and write access to the solver bodies.
pub(crate) trait Store {
    fn get(&self, i: usize) -> SolverBody;
    /// Writes the velocities (with `ROT` also the angular velocity) only: the inverse masses
    /// are constant during a solve.
    fn set_vel<const ROT: bool>(&mut self, i: usize, b: &SolverBody);
}

impl Store for &mut [SolverBody] {
    #[inline(always)]
    fn get(&self, i: usize) -> SolverBody {
        self[i]
    }
    #[inline(always)]
    fn set_vel<const ROT: bool>(&mut self, i: usize, b: &SolverBody) {
        let t = &mut self[i];
        t.v = b.v;
        if ROT {
            t.w = b.w;
        }
    }
}

/// The kernel's buffers (reused: they only grow).
#[derive(Clone, Debug, Default)]
pub(crate) struct Kernel {
    pub bodies: Vec<SolverBody>,
    /// The bodies of a serial solve without rotation.
    lin: Vec<LinBody>,
    pub blocks: Vec<Block>,
    /// The blocks' rotation terms (empty without rotation).
    rot_blocks: Vec<BlockRot>,
    /// The block position `LANES * block + lane` of each row of the last load (in `idx`
    /// order).
    pos: Vec<u32>,
    /// The rows' solver-body pairs of this load, and those the colouring was made for.
    pairs: Vec<[u32; 2]>,
    coloured_pairs: Vec<[u32; 2]>,
    coloured_trash: usize,
    /// Rows per colour (the overflow last) of the colouring.
    colour_count: Vec<usize>,
    /// Colour every load afresh instead of reusing the last colouring for the same pairs (the
    /// same bits; for benchmarks).
    pub fresh_colours: bool,
    /// Blocks of colour `c`: `colour_start[c]..colour_start[c + 1]`; group `COLOURS` is the
    /// overflow.
    pub colour_start: Vec<usize>,
    mask: Vec<u32>,
    colour_of: Vec<u8>,
    cursor: Vec<usize>,
    /// Residual contributions per block (last sweep).
    xi: Vec<Real>,
    /// Solver body slot of each body: the dynamic ones `0..trash` in body order, then the
    /// write-only trash slot, the static bodies, and the all-zero padding dummy last.
    slot: Vec<u32>,
    /// The trash slot (the number of dynamic bodies).
    trash: usize,
    rot: bool,
    /// Solve each block one row after the other ([`solve_block`]) instead of lane-parallel
    /// ([`solve_block_lanes`]); the same bits.
    pub one_row_at_a_time: bool,
    /// Sweep with one lane (the scalar form) whatever the CPU has; the same bits (tested).
    pub narrow: bool,
    /// Threads (feature `parallel`): each colour's blocks in fixed chunks of [`CHUNK`] on
    /// rayon, the bodies in atomic cells (plain loads and stores: within a colour no dynamic
    /// body is written by two rows; a static body is only rewritten with its own bits).
    #[cfg(feature = "parallel")]
    pub parallel: bool,
    #[cfg(feature = "parallel")]
    atomic: par::AtomicBodies,
    #[cfg(feature = "mutation")]
    boxed: bool,
}

#[inline]
fn dynamic(bodies: &ContactBodies<'_>, i: usize) -> bool {
    bodies.inv_mass[i] > 0.0 || bodies.inv_inertia.get(i).is_some_and(|&w| w > 0.0)
}

impl Kernel {
    /// Room for a load of `rows` rows over `bodies` bodies: the per-body and per-row buffers
    /// at their largest for that size, the blocks for every colour's rows packed
    /// (`rows / LANES + COLOURS + 1`; a load whose rows overflow the 32 colours, one row a
    /// block, may grow them), with `rotation` the blocks' rotation terms.
    pub fn reserve(&mut self, rows: usize, bodies: usize, rotation: bool) {
        self.slot.reserve(bodies);
        self.bodies.reserve(bodies + 2);
        self.mask.reserve(bodies + 2);
        self.lin.reserve(bodies + 2);
        for v in [&mut self.pairs, &mut self.coloured_pairs] {
            v.reserve(rows);
        }
        self.pos.reserve(rows);
        self.colour_of.reserve(rows);
        self.colour_count.reserve(COLOURS + 1);
        self.colour_start.reserve(COLOURS + 2);
        self.cursor.reserve(COLOURS + 1);
        let blocks = rows.div_ceil(LANES) + COLOURS + 1;
        self.blocks.reserve(blocks);
        self.xi.reserve(blocks);
        if rotation {
            self.rot_blocks.reserve(blocks);
        }
    }

    /// Colours the rows `idx` (prepared, warm start applied) and gathers them and the bodies.
    ///
    /// The colouring is a function of the rows' solver-body pairs alone (and of which bodies
    /// are dynamic, part of the numbering): when that sequence equals the last load's (a
    /// settled pile from step to step) the last colouring is reused as is. The rows are then
    /// read once in `idx` order and each written to its lane; the writes go to one cursor per
    /// colour, so both sides stream.
    pub fn load(&mut self, r: &ContactRows, bodies: &ContactBodies<'_>, idx: &[u32]) {
        let nb = bodies.inv_mass.len();
        self.rot = bodies.rotates();
        #[cfg(feature = "mutation")]
        {
            self.boxed = vsim_math::mutation::is("friction_box");
        }
        self.slot.clear();
        self.slot.resize(nb, 0);
        let mut nd = 0u32;
        for i in 0..nb {
            if dynamic(bodies, i) {
                self.slot[i] = nd;
                nd += 1;
            }
        }
        self.trash = nd as usize;
        let mut ns = nd + 1;
        for i in 0..nb {
            if !dynamic(bodies, i) {
                self.slot[i] = ns;
                ns += 1;
            }
        }
        self.bodies.clear();
        self.bodies.resize(nb + 2, SolverBody::default());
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
            self.bodies[self.slot[i] as usize] = SolverBody {
                v: v.to_array(),
                inv_m,
                w: w.to_array(),
                inv_i,
            };
        }
        let dummy = nb as u32 + 1;
        // The per-row buffers take the rows' capacity at once (a caller that reserves its rows,
        // as the rigid systems do, then never sees them grow inside a step).
        let cap = r.a.capacity();
        self.pairs.clear();
        self.pairs.reserve(cap);
        self.coloured_pairs
            .reserve(cap.saturating_sub(self.coloured_pairs.len()));
        self.pos.reserve(cap.saturating_sub(self.pos.len()));
        self.colour_of
            .reserve(cap.saturating_sub(self.colour_of.len()));
        self.pairs.extend(idx.iter().map(|&k| {
            [
                self.slot[r.a[k as usize] as usize],
                self.slot[r.b[k as usize] as usize],
            ]
        }));
        let same = !self.fresh_colours
            && !self.pos.is_empty()
            && self.coloured_trash == self.trash
            && self.coloured_pairs == self.pairs;
        if !same {
            self.colour();
            // A copy, not a swap: each buffer keeps its own capacity (no allocation once both
            // have grown to the largest solve).
            self.coloured_pairs.clone_from(&self.pairs);
            self.coloured_trash = self.trash;
        }
        let nblocks = self.colour_start[COLOURS + 1];
        let pad = Block {
            a: [dummy; LANES],
            b: [dummy; LANES],
            ..Block::default()
        };
        // Every lane is written below: the rows' lanes by the rows, the others (each colour's
        // last block, the overflow's one-row blocks) as padding. So the blocks are not cleared
        // first: a settled pile's loads rewrite its blocks in place, with no fill pass over
        // them.
        self.blocks.resize(nblocks, pad);
        if self.rot {
            self.rot_blocks.resize(nblocks, NO_ROT);
        } else {
            self.rot_blocks.clear();
        }
        for c in 0..=COLOURS {
            let (s0, s1) = (
                self.colour_start[c] * LANES,
                self.colour_start[c + 1] * LANES,
            );
            let used = if c < COLOURS { self.colour_count[c] } else { 1 };
            let step = if c < COLOURS { s1 - s0 } else { LANES };
            for first in (s0..s1).step_by(step.max(1)) {
                for p in first + used..first + step {
                    let (blk, lane) = (p / LANES, p % LANES);
                    let bl = &mut self.blocks[blk];
                    bl.a[lane] = dummy;
                    bl.b[lane] = dummy;
                    for d in 0..3 {
                        bl.n[d][lane] = 0.0;
                        bl.t[d][lane] = 0.0;
                        bl.t2[d][lane] = 0.0;
                    }
                    for x in [
                        &mut bl.q,
                        &mut bl.sigma,
                        &mut bl.inv_dn,
                        &mut bl.inv_kt,
                        &mut bl.mu,
                        &mut bl.ln,
                        &mut bl.l1,
                        &mut bl.l2,
                    ] {
                        x[lane] = 0.0;
                    }
                    if self.rot {
                        let br = &mut self.rot_blocks[blk];
                        for x in [&mut br.ra, &mut br.rb, &mut br.ka, &mut br.kb] {
                            x[lane] = 0.0;
                        }
                    }
                }
            }
        }
        self.xi.clear();
        self.xi.resize(nblocks, 0.0);
        for (&k, &p) in idx.iter().zip(&self.pos) {
            let (k, p) = (k as usize, p as usize);
            let (blk, lane) = (p / LANES, p % LANES);
            let n = r.n[k];
            let t1 = n.any_orthonormal_pair().0;
            let t2 = n.cross(t1);
            let lt = r.lambda_t[k];
            let (sa, sb) = (self.slot[r.a[k] as usize], self.slot[r.b[k] as usize]);
            let bl = &mut self.blocks[blk];
            bl.a[lane] = sa;
            bl.b[lane] = sb;
            for d in 0..3 {
                bl.n[d][lane] = n[d];
                bl.t[d][lane] = t1[d];
                bl.t2[d][lane] = t2[d];
            }
            bl.q[lane] = r.q[k];
            bl.sigma[lane] = r.sigma[k];
            bl.inv_dn[lane] = r.inv_dn[k];
            bl.inv_kt[lane] = r.inv_kt[k];
            bl.mu[lane] = r.mu[k];
            bl.ln[lane] = r.lambda_n[k];
            bl.l1[lane] = lt.dot(t1);
            bl.l2[lane] = lt.dot(t2);
            if self.rot {
                let br = &mut self.rot_blocks[blk];
                let (ra, rb) = (r.ra[k], r.rb[k]);
                br.ra[lane] = ra;
                br.rb[lane] = rb;
                // The solver bodies' `inv_i` are these values; the 8-byte array stays in
                // cache where the 64-byte bodies do not.
                br.ka[lane] = bodies.inv_inertia[r.a[k] as usize] * ra;
                br.kb[lane] = bodies.inv_inertia[r.b[k] as usize] * rb;
            }
        }
    }

    /// Greedy colouring of the rows' solver-body pairs `self.pairs` in row order: each row's
    /// block position (`pos`) and the colours' block ranges (`colour_start`).
    fn colour(&mut self) {
        let trash = self.trash as u32;
        self.mask.clear();
        self.mask.resize(self.bodies.len(), 0);
        self.colour_of.clear();
        let mut count = [0usize; COLOURS + 1];
        for &[a, b] in &self.pairs {
            let (da, db) = (a < trash, b < trash);
            let (a, b) = (a as usize, b as usize);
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
        self.colour_count.clear();
        self.colour_count.extend_from_slice(&count);
        self.colour_start.clear();
        self.colour_start.push(0);
        for (c, &n) in count.iter().enumerate() {
            let nblk = if c < COLOURS { n.div_ceil(LANES) } else { n };
            let last = self.colour_start[c];
            self.colour_start.push(last + nblk);
        }
        // Each row's lane: row order within a colour (the overflow: one row per block).
        self.cursor.clear();
        self.cursor
            .extend(self.colour_start[..=COLOURS].iter().map(|&s| s * LANES));
        self.pos.clear();
        for &c in &self.colour_of {
            let c = c as usize;
            self.pos.push(self.cursor[c] as u32);
            self.cursor[c] += if c < COLOURS { 1 } else { LANES };
        }
    }

    /// Runs `iterations` sweeps; returns `sqrt(sum (D_kk dlambda_n)^2)` of the last one
    /// (summed per block, then over blocks in block order).
    pub fn solve(&mut self, iterations: u32) -> Real {
        #[cfg(feature = "parallel")]
        if self.parallel && rayon::current_num_threads() > 1 && self.blocks.len() >= par::MIN_BLOCKS
        {
            self.atomic.load(&self.bodies);
            for it in 0..iterations {
                let last = it + 1 == iterations;
                self.sweep_parallel(last);
            }
            self.atomic.store(&mut self.bodies);
            if iterations == 0 {
                return 0.0;
            }
            return self.xi.iter().sum::<Real>().sqrt();
        }
        if self.rot {
            for it in 0..iterations {
                let last = it + 1 == iterations;
                self.sweep(last);
            }
        } else {
            self.lin.clear();
            self.lin.extend(self.bodies.iter().map(|b| LinBody {
                v: b.v,
                inv_m: b.inv_m,
            }));
            for it in 0..iterations {
                let last = it + 1 == iterations;
                let (form, cx) = ((self.one_row_at_a_time, false, last), self.cx());
                dispatch(
                    self.narrow,
                    SweepOp {
                        form,
                        blocks: &mut self.blocks,
                        rot_blocks: &[],
                        xi: &mut self.xi,
                        store: &mut self.lin[..],
                        cx,
                    },
                );
            }
            for (b, l) in self.bodies.iter_mut().zip(&self.lin) {
                b.v = l.v;
            }
        }
        if iterations == 0 {
            return 0.0;
        }
        self.xi.iter().sum::<Real>().sqrt()
    }

    /// Whether the mutant `friction_box` is on.
    #[inline]
    fn boxed(&self) -> bool {
        #[cfg(feature = "mutation")]
        return self.boxed;
        #[cfg(not(feature = "mutation"))]
        false
    }

    /// The sweep's constants.
    #[inline]
    fn cx(&self) -> Cx {
        Cx {
            boxed: self.boxed(),
            trash: self.trash,
        }
    }

    /// One sweep over every colour in order, one thread.
    pub fn sweep(&mut self, resid: bool) {
        let cx = self.cx();
        let store: &mut [SolverBody] = &mut self.bodies;
        let (form, blocks, rb, xi) = (
            (self.one_row_at_a_time, self.rot, resid),
            &mut self.blocks,
            &self.rot_blocks,
            &mut self.xi,
        );
        dispatch(
            self.narrow,
            SweepOp {
                form,
                blocks,
                rot_blocks: rb,
                xi,
                store,
                cx,
            },
        );
    }

    /// One sweep with each colour's blocks on threads (the overflow group serially); the same
    /// arithmetic as [`Kernel::sweep`], so the same bits.
    #[cfg(feature = "parallel")]
    fn sweep_parallel(&mut self, resid: bool) {
        use rayon::prelude::*;
        let cx = self.cx();
        let cells: &[par::AtomicBody] = &self.atomic.0;
        let form = (self.one_row_at_a_time, self.rot, resid);
        let rot = self.rot;
        let narrow = self.narrow;
        for c in 0..=COLOURS {
            let (s0, s1) = (self.colour_start[c], self.colour_start[c + 1]);
            let blocks = &mut self.blocks[s0..s1];
            let rb: &[BlockRot] = if rot { &self.rot_blocks[s0..s1] } else { &[] };
            let xi = &mut self.xi[s0..s1];
            if c == COLOURS || s1 - s0 <= par::CHUNK {
                dispatch(
                    narrow,
                    SweepOp {
                        form,
                        blocks,
                        rot_blocks: rb,
                        xi,
                        store: cells,
                        cx,
                    },
                );
            } else {
                blocks
                    .par_chunks_mut(par::CHUNK)
                    .zip(xi.par_chunks_mut(par::CHUNK))
                    .enumerate()
                    .for_each(|(i, (b, x))| {
                        let rb = if rot {
                            &rb[i * par::CHUNK..i * par::CHUNK + b.len()]
                        } else {
                            &[]
                        };
                        dispatch(
                            narrow,
                            SweepOp {
                                form,
                                blocks: b,
                                rot_blocks: rb,
                                xi: x,
                                store: cells,
                                cx,
                            },
                        );
                    });
            }
        }
    }

    /// Writes the impulses back to the rows (in `idx` order, the order of the last
    /// [`Kernel::load`]) and the velocities of the dynamic bodies back.
    pub fn store(&self, r: &mut ContactRows, bodies: &mut ContactBodies<'_>, idx: &[u32]) {
        for (&k, &p) in idx.iter().zip(&self.pos) {
            let (k, p) = (k as usize, p as usize);
            let (blk, lane) = (&self.blocks[p / LANES], p % LANES);
            let n = Vec3::new(blk.n[0][lane], blk.n[1][lane], blk.n[2][lane]);
            let t1 = Vec3::new(blk.t[0][lane], blk.t[1][lane], blk.t[2][lane]);
            let t2 = n.cross(t1);
            r.lambda_n[k] = blk.ln[lane];
            r.lambda_t[k] = blk.l1[lane] * t1 + blk.l2[lane] * t2;
        }
        let nb = bodies.inv_mass.len();
        for i in 0..nb {
            if !dynamic(bodies, i) {
                continue;
            }
            let sb = &self.bodies[self.slot[i] as usize];
            bodies.v[i] = Vec3::from_array(sb.v);
            if self.rot {
                bodies.omega[i] = Vec3::from_array(sb.w);
            }
        }
    }
}

/// The solver bodies in atomic cells, for the threads of one colour.
#[cfg(feature = "parallel")]
mod par {
    use super::{SolverBody, Store};
    use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
    use vsim_math::Real;

    /// Blocks per task: fixed, so the split never depends on the thread count (and the
    /// results never do: a colour's blocks are independent).
    pub(crate) const CHUNK: usize = 64;
    /// Below this many blocks the sweeps stay on the calling thread.
    pub(crate) const MIN_BLOCKS: usize = 512;

    #[derive(Debug, Default)]
    pub(crate) struct AtomicBody([AtomicU64; 8]);

    #[derive(Debug, Default)]
    pub(crate) struct AtomicBodies(pub Vec<AtomicBody>);

    impl Clone for AtomicBodies {
        fn clone(&self) -> Self {
            Self(
                self.0
                    .iter()
                    .map(|b| {
                        AtomicBody(std::array::from_fn(|i| {
                            AtomicU64::new(b.0[i].load(Relaxed))
                        }))
                    })
                    .collect(),
            )
        }
    }

    impl AtomicBodies {
        pub(crate) fn load(&mut self, bodies: &[SolverBody]) {
            self.0
                .resize_with(bodies.len().max(self.0.len()), AtomicBody::default);
            for (cell, b) in self.0.iter().zip(bodies) {
                let x = [
                    b.v[0], b.v[1], b.v[2], b.inv_m, b.w[0], b.w[1], b.w[2], b.inv_i,
                ];
                for (c, x) in cell.0.iter().zip(x) {
                    c.store(x.to_bits(), Relaxed);
                }
            }
        }

        pub(crate) fn store(&self, bodies: &mut [SolverBody]) {
            let st: &[AtomicBody] = &self.0;
            for (i, b) in bodies.iter_mut().enumerate() {
                *b = Store::get(&st, i);
            }
        }
    }

    #[inline(always)]
    fn f(a: &AtomicU64) -> Real {
        Real::from_bits(a.load(Relaxed))
    }

    impl Store for &[AtomicBody] {
        #[inline(always)]
        fn get(&self, i: usize) -> SolverBody {
            let c = &self[i].0;
            SolverBody {
                v: [f(&c[0]), f(&c[1]), f(&c[2])],
                inv_m: f(&c[3]),
                w: [f(&c[4]), f(&c[5]), f(&c[6])],
                inv_i: f(&c[7]),
            }
        }
        #[inline(always)]
        fn set_vel<const ROT: bool>(&mut self, i: usize, b: &SolverBody) {
            let c = &self[i].0;
            for d in 0..3 {
                c[d].store(b.v[d].to_bits(), Relaxed);
                if ROT {
                    c[4 + d].store(b.w[d].to_bits(), Relaxed);
                }
            }
        }
    }
}

/// Sweeps `blocks` in order in the form `(one_row_at_a_time, rotation, residual)`;
/// `rot_blocks` is empty without rotation.
#[inline(always)]
fn sweep_blocks<S: Store, V: Simd>(
    simd: V,
    form: (bool, bool, bool),
    blocks: &mut [Block],
    rot_blocks: &[BlockRot],
    xi: &mut [Real],
    s: &mut S,
    cx: Cx,
) {
    match form {
        (true, true, true) => {
            sweep_form::<S, V, true, true, true>(simd, blocks, rot_blocks, xi, s, cx)
        }
        (true, true, false) => {
            sweep_form::<S, V, true, true, false>(simd, blocks, rot_blocks, xi, s, cx)
        }
        (true, false, true) => {
            sweep_form::<S, V, true, false, true>(simd, blocks, rot_blocks, xi, s, cx)
        }
        (true, false, false) => {
            sweep_form::<S, V, true, false, false>(simd, blocks, rot_blocks, xi, s, cx);
        }
        (false, true, true) => {
            sweep_form::<S, V, false, true, true>(simd, blocks, rot_blocks, xi, s, cx)
        }
        (false, true, false) => {
            sweep_form::<S, V, false, true, false>(simd, blocks, rot_blocks, xi, s, cx);
        }
        (false, false, true) => {
            sweep_form::<S, V, false, false, true>(simd, blocks, rot_blocks, xi, s, cx);
        }
        (false, false, false) => {
            sweep_form::<S, V, false, false, false>(simd, blocks, rot_blocks, xi, s, cx);
        }
    }
}

#[inline(always)]
fn sweep_form<S: Store, V: Simd, const ONE: bool, const ROT: bool, const RESID: bool>(
    simd: V,
    blocks: &mut [Block],
    rot_blocks: &[BlockRot],
    xi: &mut [Real],
    s: &mut S,
    cx: Cx,
) {
    if ROT {
        for ((blk, br), x) in blocks.iter_mut().zip(rot_blocks).zip(xi.iter_mut()) {
            *x = if ONE {
                solve_block::<S, true, RESID>(blk, br, s, cx)
            } else {
                solve_block_lanes::<S, V, true, RESID>(simd, blk, br, s, cx)
            };
        }
    } else {
        for (blk, x) in blocks.iter_mut().zip(xi.iter_mut()) {
            *x = if ONE {
                solve_block::<S, false, RESID>(blk, &NO_ROT, s, cx)
            } else {
                solve_block_lanes::<S, V, false, RESID>(simd, blk, &NO_ROT, s, cx)
            };
        }
    }
}

/// The operations on one row, shared by both forms of a block (so their bits agree).
///
/// The tangential relative velocity is taken before the normal impulse is applied: a sphere
/// contact's normal impulse changes the relative velocity along `n` only (`t·n = 0`, no
/// angular part), so Gauss–Seidel within the contact needs no second read, and the normal and
/// friction impulse changes go to the bodies as one `dP = dl n + d1 t1 + d2 t2`.
#[derive(Clone, Copy)]
struct RowIn {
    n: [Real; 3],
    t1: [Real; 3],
    t2: [Real; 3],
    ra: Real,
    rb: Real,
    ka: Real,
    kb: Real,
    q: Real,
    sigma: Real,
    inv_dn: Real,
    inv_kt: Real,
    mu: Real,
    ln: Real,
    l1: Real,
    l2: Real,
}

/// `1 - 2⁻⁵⁰`: `s < lim² INSIDE` (each product rounded) implies `sqrt(s) <= lim` (rounded).
const INSIDE: Real = 1.0 - 1.0 / (1u64 << 50) as Real;

/// The friction disc's scale `min(1, lim / |p|)` without a branch: `lim / max(|p|, lim)` is
/// `lim / |p|` outside the disc and `lim / lim = 1` (exactly) inside; the floor
/// `f64::MIN_POSITIVE` keeps `lim = |p| = 0` at 0 instead of `0/0`.
#[inline(always)]
fn disc_scale(len: Real, lim: Real) -> Real {
    let d = if len > lim { len } else { lim };
    let d = if d > Real::MIN_POSITIVE {
        d
    } else {
        Real::MIN_POSITIVE
    };
    lim / d
}

/// Normal and friction impulses of one row from the relative velocity `du = v_b - v_a` and
/// `sw = r_b w_b + r_a w_a` (zero without rotation): `(ln, l1, l2, dP, e^2)`.
#[inline(always)]
fn row_impulse<const ROT: bool, const RESID: bool>(
    r: &RowIn,
    du: [Real; 3],
    sw: [Real; 3],
    boxed: bool,
) -> (Real, Real, Real, [Real; 3], Real) {
    let (n, t1, t2) = (r.n, r.t1, r.t2);
    let vn = n[0] * du[0] + n[1] * du[1] + n[2] * du[2];
    let mut u1 = t1[0] * du[0] + t1[1] * du[1] + t1[2] * du[2];
    let mut u2 = t2[0] * du[0] + t2[1] * du[1] + t2[2] * du[2];
    if ROT {
        u1 -= t2[0] * sw[0] + t2[1] * sw[1] + t2[2] * sw[2];
        u2 += t1[0] * sw[0] + t1[1] * sw[1] + t1[2] * sw[2];
    }
    let res = vn + r.sigma * r.ln - r.q;
    let x = r.ln - res * r.inv_dn;
    // `max(x, 0)` with a NaN going to 0, as `f64::max` does, in one instruction.
    let new = if x > 0.0 { x } else { 0.0 };
    let dl = new - r.ln;
    let mut e2 = 0.0;
    if RESID && r.inv_dn > 0.0 {
        let e = dl / r.inv_dn;
        e2 = e * e;
    }
    let mut p1 = r.l1 - u1 * r.inv_kt;
    let mut p2 = r.l2 - u2 * r.inv_kt;
    let lim = r.mu * new;
    // Mutant `friction_box`: each tangent component clamped on its own (a box, the pyramid
    // model) instead of the impulse to the disc.
    if boxed {
        p1 = p1.clamp(-lim, lim);
        p2 = p2.clamp(-lim, lim);
    } else {
        let f = disc_scale((p1 * p1 + p2 * p2).sqrt(), lim);
        p1 *= f;
        p2 *= f;
    }
    let (d1, d2) = (p1 - r.l1, p2 - r.l2);
    let dp = [
        dl * n[0] + (d1 * t1[0] + d2 * t2[0]),
        dl * n[1] + (d1 * t1[1] + d2 * t2[1]),
        dl * n[2] + (d1 * t1[2] + d2 * t2[2]),
    ];
    (new, p1, p2, dp, e2)
}

/// The angular change direction `n × dP = d1 t2 - d2 t1` (the normal part has none).
#[inline(always)]
fn spin(r: &RowIn, d1: Real, d2: Real) -> [Real; 3] {
    [
        d1 * r.t2[0] - d2 * r.t1[0],
        d1 * r.t2[1] - d2 * r.t1[1],
        d1 * r.t2[2] - d2 * r.t1[2],
    ]
}

#[inline(always)]
fn row_in(blk: &Block, br: &BlockRot, l: usize) -> RowIn {
    RowIn {
        n: [blk.n[0][l], blk.n[1][l], blk.n[2][l]],
        t1: [blk.t[0][l], blk.t[1][l], blk.t[2][l]],
        t2: [blk.t2[0][l], blk.t2[1][l], blk.t2[2][l]],
        ra: br.ra[l],
        rb: br.rb[l],
        ka: br.ka[l],
        kb: br.kb[l],
        q: blk.q[l],
        sigma: blk.sigma[l],
        inv_dn: blk.inv_dn[l],
        inv_kt: blk.inv_kt[l],
        mu: blk.mu[l],
        ln: blk.ln[l],
        l1: blk.l1[l],
        l2: blk.l2[l],
    }
}

/// Applies `dP` (on `b`, `-dP` on `a`) and the spin change to the two bodies.
#[inline(always)]
fn apply<const ROT: bool>(
    ba: &mut SolverBody,
    bb: &mut SolverBody,
    r: &RowIn,
    dp: [Real; 3],
    c: [Real; 3],
) {
    for d in 0..3 {
        bb.v[d] += bb.inv_m * dp[d];
        ba.v[d] -= ba.inv_m * dp[d];
    }
    if ROT {
        for d in 0..3 {
            bb.w[d] -= r.kb * c[d];
            ba.w[d] -= r.ka * c[d];
        }
    }
}

#[inline(always)]
fn rel(ba: &SolverBody, bb: &SolverBody, r: &RowIn) -> ([Real; 3], [Real; 3]) {
    let du = [bb.v[0] - ba.v[0], bb.v[1] - ba.v[1], bb.v[2] - ba.v[2]];
    let sw = [
        r.rb * bb.w[0] + r.ra * ba.w[0],
        r.rb * bb.w[1] + r.ra * ba.w[1],
        r.rb * bb.w[2] + r.ra * ba.w[2],
    ];
    (du, sw)
}

/// Solves the rows of one block lane after lane; returns the block's `sum (D_kk dl)^2` when
/// `RESID`.
#[inline(always)]
pub(crate) fn solve_block<S: Store, const ROT: bool, const RESID: bool>(
    blk: &mut Block,
    br: &BlockRot,
    s: &mut S,
    cx: Cx,
) -> Real {
    let mut xi = [0.0; LANES];
    for l in 0..LANES {
        let (ia, ib) = (blk.a[l] as usize, blk.b[l] as usize);
        let (mut ba, mut bb) = (s.get(ia), s.get(ib));
        let r = row_in(blk, br, l);
        let (du, sw) = rel(&ba, &bb, &r);
        let (ln, p1, p2, dp, e2) = row_impulse::<ROT, RESID>(&r, du, sw, cx.boxed);
        let c = spin(&r, p1 - r.l1, p2 - r.l2);
        blk.ln[l] = ln;
        blk.l1[l] = p1;
        blk.l2[l] = p2;
        xi[l] = e2;
        apply::<ROT>(&mut ba, &mut bb, &r, dp, c);
        s.set_vel::<ROT>(write_slot(ia, cx), &ba);
        s.set_vel::<ROT>(write_slot(ib, cx), &bb);
    }
    (xi[0] + xi[1]) + (xi[2] + xi[3])
}

/// `V::F64_LANES` lanes of `f64` in one packed register of the instruction set `V`: 4 with
/// AVX2 (`pulp::x86::V3`, chosen at run time, [`SweepOp`]), 1 on the scalar fallback. The
/// operations are `pulp`'s safe wrappers of the packed IEEE instructions, lane-wise only (no
/// fused multiply-add), so every width gives the same bits. (Plain `[f64; 4]` arrays left
/// the packing to LLVM, which chose 2-lane registers, spilled, and branched per lane in the
/// maxima.)
#[derive(Clone, Copy)]
struct F<V: Simd>(V, V::f64s);

use pulp::Simd;

impl<V: Simd> F<V> {
    /// Lanes `W h .. W h + W` of a block array (`W = V::F64_LANES`).
    #[inline(always)]
    fn at(s: V, a: &[Real; LANES], h: usize) -> Self {
        let w = V::F64_LANES;
        F(
            s,
            pulp::bytemuck::pod_read_unaligned(pulp::bytemuck::cast_slice(&a[w * h..w * h + w])),
        )
    }
    /// The lanes `f(0) .. f(W - 1)`.
    #[inline(always)]
    fn gather(s: V, f: impl Fn(usize) -> Real) -> Self {
        let a: [Real; LANES] = core::array::from_fn(|l| if l < V::F64_LANES { f(l) } else { 0.0 });
        Self::at(s, &a, 0)
    }
    #[inline(always)]
    fn put(self, a: &mut [Real; LANES], h: usize) {
        let w = V::F64_LANES;
        pulp::bytemuck::cast_slice_mut::<Real, u8>(&mut a[w * h..w * h + w])
            .copy_from_slice(pulp::bytemuck::bytes_of(&self.1));
    }
    /// The lanes as an array (the first `W` entries).
    #[inline(always)]
    fn lanes(self) -> [Real; LANES] {
        let mut a = [0.0; LANES];
        self.put(&mut a, 0);
        a
    }
    /// `if self > o { self } else { o }` per lane (`maxpd`: a NaN in `self` gives `o`).
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        let s = self.0;
        F(
            s,
            s.select_f64s(s.greater_than_f64s(self.1, o.1), self.1, o.1),
        )
    }
    /// `if c > 0 { self } else { 0 }` per lane.
    #[inline(always)]
    fn where_pos(self, c: Self) -> Self {
        let s = self.0;
        let z = s.splat_f64s(0.0);
        F(s, s.select_f64s(s.greater_than_f64s(c.1, z), self.1, z))
    }
    #[inline(always)]
    fn splat(s: V, x: Real) -> Self {
        F(s, s.splat_f64s(x))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F(self.0, self.0.sqrt_f64s(self.1))
    }
    /// `clamp(lo, hi)` per lane (`max(lo)` then `min(hi)`, as `f64::clamp` for ordered input).
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        let s = self.0;
        let x = s.select_f64s(s.less_than_f64s(self.1, lo.1), lo.1, self.1);
        F(s, s.select_f64s(s.greater_than_f64s(x, hi.1), hi.1, x))
    }
}

macro_rules! f_op {
    ($tr:ident, $f:ident, $g:ident) => {
        impl<V: Simd> core::ops::$tr for F<V> {
            type Output = F<V>;
            #[inline(always)]
            fn $f(self, o: F<V>) -> F<V> {
                F(self.0, self.0.$g(self.1, o.1))
            }
        }
    };
}
f_op!(Add, add, add_f64s);
f_op!(Sub, sub, sub_f64s);
f_op!(Mul, mul, mul_f64s);
f_op!(Div, div, div_f64s);

impl<V: Simd> core::ops::Neg for F<V> {
    type Output = F<V>;
    #[inline(always)]
    fn neg(self) -> F<V> {
        F(self.0, self.0.neg_f64s(self.1))
    }
}

/// A sweep as a [`pulp::WithSimd`] operation: `pulp::Arch::dispatch` runs it compiled for the
/// widest instruction set the CPU has (AVX2 on `x86_64-v3`, else scalar; detected
/// at run time, safe code only), with the lane width [`F`] of its registers.
pub(crate) struct SweepOp<'a, S: Store> {
    pub form: (bool, bool, bool),
    pub blocks: &'a mut [Block],
    pub rot_blocks: &'a [BlockRot],
    pub xi: &'a mut [Real],
    pub store: S,
    pub cx: Cx,
}

impl<S: Store> pulp::WithSimd for SweepOp<'_, S> {
    type Output = ();
    #[inline(always)]
    fn with_simd<V: pulp::Simd>(self, simd: V) {
        let SweepOp {
            form,
            blocks,
            rot_blocks,
            xi,
            mut store,
            cx,
        } = self;
        if LANES % V::F64_LANES == 0 {
            sweep_blocks(simd, form, blocks, rot_blocks, xi, &mut store, cx);
        } else {
            sweep_blocks(
                pulp::Scalar::new(),
                form,
                blocks,
                rot_blocks,
                xi,
                &mut store,
                cx,
            );
        }
    }
}

/// Runs a sweep with the CPU's widest lanes, or with one (`narrow`: the scalar form).
#[inline]
fn dispatch<S: Store>(narrow: bool, op: SweepOp<'_, S>) {
    if narrow {
        pulp::Scalar::new().vectorize(op);
    } else {
        pulp::Arch::new().dispatch(op);
    }
}

/// The same block as [`solve_block`], lane-parallel: `W` lanes at a time ([`F`]), their
/// bodies gathered into structure-of-arrays first, each phase run over the lanes, the bodies
/// scattered back. Every lane does [`row_impulse`]'s operations in its order, so the bits
/// equal [`solve_block`]'s (tested): the lanes share no dynamic body.
#[inline(always)]
pub(crate) fn solve_block_lanes<S: Store, V: Simd, const ROT: bool, const RESID: bool>(
    simd: V,
    blk: &mut Block,
    br: &BlockRot,
    s: &mut S,
    cx: Cx,
) -> Real {
    let mut xi = [0.0; LANES];
    for h in 0..LANES / V::F64_LANES {
        solve_lanes::<S, V, ROT, RESID>(simd, blk, br, s, cx, h).put(&mut xi, h);
    }
    (xi[0] + xi[1]) + (xi[2] + xi[3])
}

/// `[e(0), e(1), e(2)]` for an expression `e(d)` (unrolled in place; `array::map` is not
/// always inlined).
macro_rules! xyz {
    ($d:ident => $e:expr) => {
        [
            {
                let $d = 0;
                $e
            },
            {
                let $d = 1;
                $e
            },
            {
                let $d = 2;
                $e
            },
        ]
    };
}

/// Lanes `W h .. W h + W` of a block (`W = V::F64_LANES`).
#[inline(always)]
fn solve_lanes<S: Store, V: Simd, const ROT: bool, const RESID: bool>(
    sd: V,
    blk: &mut Block,
    br: &BlockRot,
    s: &mut S,
    cx: Cx,
    h: usize,
) -> F<V> {
    let w = V::F64_LANES;
    let ia: [usize; LANES] = core::array::from_fn(|l| blk.a[(w * h + l) % LANES] as usize);
    let ib: [usize; LANES] = core::array::from_fn(|l| blk.b[(w * h + l) % LANES] as usize);
    let x: [SolverBody; LANES] = core::array::from_fn(|l| {
        if l < w {
            s.get(ia[l])
        } else {
            SolverBody::default()
        }
    });
    let y: [SolverBody; LANES] = core::array::from_fn(|l| {
        if l < w {
            s.get(ib[l])
        } else {
            SolverBody::default()
        }
    });
    let at = |a: &[Real; LANES]| F::<V>::at(sd, a, h);
    let mut va = xyz!(d => F::gather(sd, |l| x[l].v[d]));
    let mut vb = xyz!(d => F::gather(sd, |l| y[l].v[d]));
    let n = xyz!(d => at(&blk.n[d]));
    let t1 = xyz!(d => at(&blk.t[d]));
    let t2 = xyz!(d => at(&blk.t2[d]));
    let du = xyz!(d => vb[d] - va[d]);
    let vn = n[0] * du[0] + n[1] * du[1] + n[2] * du[2];
    let mut u1 = t1[0] * du[0] + t1[1] * du[1] + t1[2] * du[2];
    let mut u2 = t2[0] * du[0] + t2[1] * du[1] + t2[2] * du[2];
    let zero = F::splat(sd, 0.0);
    let (mut wa, mut wb) = ([zero; 3], [zero; 3]);
    if ROT {
        wa = xyz!(d => F::gather(sd, |l| x[l].w[d]));
        wb = xyz!(d => F::gather(sd, |l| y[l].w[d]));
        let (ra, rb) = (at(&br.ra), at(&br.rb));
        let sw = xyz!(d => rb * wb[d] + ra * wa[d]);
        u1 = u1 - (t2[0] * sw[0] + t2[1] * sw[1] + t2[2] * sw[2]);
        u2 = u2 + (t1[0] * sw[0] + t1[1] * sw[1] + t1[2] * sw[2]);
    }
    let ln = at(&blk.ln);
    let inv_dn = at(&blk.inv_dn);
    let res = vn + at(&blk.sigma) * ln - at(&blk.q);
    let new = (ln - res * inv_dn).max(zero);
    let dl = new - ln;
    let mut xi = zero;
    if RESID {
        let e = dl / inv_dn;
        xi = (e * e).where_pos(inv_dn);
    }
    new.put(&mut blk.ln, h);
    let (o1, o2) = (at(&blk.l1), at(&blk.l2));
    let inv_kt = at(&blk.inv_kt);
    let mut p1 = o1 - u1 * inv_kt;
    let mut p2 = o2 - u2 * inv_kt;
    let lim = at(&blk.mu) * new;
    if cx.boxed {
        p1 = p1.clamp(-lim, lim);
        p2 = p2.clamp(-lim, lim);
    } else {
        // `disc_scale` on every lane, `lim / max(sqrt(s), lim, MIN_POSITIVE)`: exactly 1 for
        // a lane surely inside its disc (`s < lim² (1 - 2⁻⁵⁰)` gives `sqrt(s) <= lim` after
        // rounding, and `lim² > 0` gives `lim > MIN_POSITIVE`) and exactly 0 for `lim = 0`.
        // When every lane is one of these (a resting pile's sticking contacts) the root and
        // the division, the sweep's longest latencies, are skipped; the same bits either way.
        let s2 = p1 * p1 + p2 * p2;
        let one = F::splat(sd, 1.0);
        let inside = sd.less_than_f64s(s2.1, (lim * lim * F::splat(sd, INSIDE)).1);
        let none = sd.equal_f64s(lim.1, zero.1);
        let fast = sd.or_m64s(inside, none);
        let f = if sd.reduce_min_f64s(sd.select_f64s(fast, one.1, zero.1)) == 1.0 {
            F(sd, sd.select_f64s(none, zero.1, one.1))
        } else {
            lim / s2.sqrt().max(lim).max(F::splat(sd, Real::MIN_POSITIVE))
        };
        p1 = p1 * f;
        p2 = p2 * f;
    }
    p1.put(&mut blk.l1, h);
    p2.put(&mut blk.l2, h);
    let (d1, d2) = (p1 - o1, p2 - o2);
    let ma = F::gather(sd, |l| x[l].inv_m);
    let mb = F::gather(sd, |l| y[l].inv_m);
    for d in 0..3 {
        let dp = dl * n[d] + (d1 * t1[d] + d2 * t2[d]);
        vb[d] = vb[d] + mb * dp;
        va[d] = va[d] - ma * dp;
    }
    if ROT {
        let (ka, kb) = (at(&br.ka), at(&br.kb));
        for d in 0..3 {
            let c = d1 * t2[d] - d2 * t1[d];
            wb[d] = wb[d] - kb * c;
            wa[d] = wa[d] - ka * c;
        }
    }
    let (va, vb, wa, wb) = (
        va.map(F::lanes),
        vb.map(F::lanes),
        wa.map(F::lanes),
        wb.map(F::lanes),
    );
    let body = |v: &[[Real; LANES]; 3], w: &[[Real; LANES]; 3], l: usize| SolverBody {
        v: [v[0][l], v[1][l], v[2][l]],
        inv_m: 0.0,
        w: [w[0][l], w[1][l], w[2][l]],
        inv_i: 0.0,
    };
    for l in 0..w {
        s.set_vel::<ROT>(write_slot(ia[l], cx), &body(&va, &wa, l));
        s.set_vel::<ROT>(write_slot(ib[l], cx), &body(&vb, &wb, l));
    }
    xi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::rows::ContactRow;
    use vsim_math::SplitMix64;

    /// A random pile-like problem: `n` rotating bodies, `m` rows between random pairs (every
    /// fifth against the static body `n`), friction, random targets and warm starts.
    fn problem(
        n: usize,
        m: usize,
        seed: u64,
    ) -> (ContactRows, Vec<Vec3>, Vec<Real>, Vec<Vec3>, Vec<Real>) {
        let mut rng = SplitMix64::new(seed);
        let mut w: Vec<Real> = (0..n).map(|_| 1.0 / rng.uniform(0.5, 2.0)).collect();
        w.push(0.0);
        let mut ii: Vec<Real> = (0..n).map(|_| 1.0 / rng.uniform(0.01, 0.1)).collect();
        ii.push(0.0);
        let v: Vec<Vec3> = (0..=n)
            .map(|i| {
                if i == n {
                    Vec3::ZERO
                } else {
                    rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                }
            })
            .collect();
        let om: Vec<Vec3> = (0..=n)
            .map(|i| {
                if i == n {
                    Vec3::ZERO
                } else {
                    rng.uniform_vec(Vec3::splat(-3.0), Vec3::splat(3.0))
                }
            })
            .collect();
        let mut r = ContactRows::default();
        for k in 0..m {
            let a = if k % 5 == 0 {
                n as u32
            } else {
                (rng.next_u64() % n as u64) as u32
            };
            let mut b = (rng.next_u64() % n as u64) as u32;
            if a == b {
                b = (b + 1) % n as u32;
            }
            let nrm = rng
                .uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                .normalize();
            r.push(&ContactRow {
                a,
                b,
                n: nrm,
                ra: rng.uniform(0.05, 0.15),
                rb: rng.uniform(0.05, 0.15),
                q: rng.uniform(-0.5, 1.0),
                sigma: 1e-6,
                mu: if k % 7 == 0 { 0.0 } else { 0.5 },
                bounce: None,
                lambda_n: rng.uniform(0.0, 1.0),
                lambda_t: rng.uniform_vec(Vec3::splat(-0.3), Vec3::splat(0.3)),
            });
        }
        (r, v, w, om, ii)
    }

    type Out = (Vec<Real>, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, Real);

    fn run(seed: u64, rot: bool, one_row: bool, narrow: bool) -> Out {
        let mut k = Kernel {
            one_row_at_a_time: one_row,
            narrow,
            ..Kernel::default()
        };
        run_on(&mut k, seed, rot)
    }

    /// Solves `problem(300, 900, seed)` with the kernel `k` (its buffers and colouring as the
    /// last solve left them).
    fn run_on(k: &mut Kernel, seed: u64, rot: bool) -> Out {
        let (mut r, mut v, w, mut om, ii) = problem(300, 900, seed);
        if !rot {
            om.clear();
        }
        let ii = if rot { ii } else { Vec::new() };
        let mut bodies = ContactBodies {
            v: &mut v,
            inv_mass: &w,
            omega: &mut om,
            inv_inertia: &ii,
        };
        r.prepare(&bodies);
        let idx: Vec<u32> = (0..r.len() as u32).collect();
        crate::contact::pgs::warm(&mut r, &mut bodies, &idx);
        k.load(&r, &bodies, &idx);
        // Every colour's rows share no dynamic body.
        for c in 0..COLOURS {
            let mut seen = vec![false; k.bodies.len()];
            for blk in &k.blocks[k.colour_start[c]..k.colour_start[c + 1]] {
                for l in 0..LANES {
                    for body in [blk.a[l] as usize, blk.b[l] as usize] {
                        let sb = k.bodies[body];
                        assert_eq!(body < k.trash, sb.inv_m > 0.0 || sb.inv_i > 0.0);
                        if body < k.trash {
                            assert!(!seen[body], "colour {c}: body {body} twice");
                            seen[body] = true;
                        }
                    }
                }
            }
        }
        let xi = k.solve(20);
        k.store(&mut r, &mut bodies, &idx);
        (r.lambda_n, r.lambda_t, v, om, xi)
    }

    fn same_bits(a: &Out, b: &Out) -> bool {
        let bits =
            |x: &[Real], y: &[Real]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
        let bits3 = |x: &[Vec3], y: &[Vec3]| {
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|(p, q)| bits(&p.to_array(), &q.to_array()))
        };
        a.0.len() == b.0.len()
            && bits(&a.0, &b.0)
            && bits3(&a.1, &b.1)
            && bits3(&a.2, &b.2)
            && bits3(&a.3, &b.3)
            && a.4.to_bits() == b.4.to_bits()
    }

    /// A kernel that reuses its colouring (the same rows again) or must not (other rows, the
    /// same count) gives the bits of a fresh kernel.
    #[test]
    fn a_reused_colouring_gives_the_bits_of_a_fresh_one() {
        for rot in [false, true] {
            let mut k = Kernel::default();
            let first = run_on(&mut k, 1, rot);
            assert!(same_bits(&first, &run(1, rot, false, false)));
            let pairs = k.coloured_pairs.clone();
            let again = run_on(&mut k, 1, rot);
            assert!(same_bits(&again, &first), "rot {rot}: reused");
            let other = run_on(&mut k, 2, rot);
            assert_ne!(k.coloured_pairs, pairs);
            assert!(
                same_bits(&other, &run(2, rot, false, false)),
                "rot {rot}: recoloured"
            );
        }
    }

    #[test]
    fn lanes_and_one_row_at_a_time_give_the_same_bits() {
        for rot in [false, true] {
            for seed in 0..3 {
                let a = run(seed, rot, false, false);
                let b = run(seed, rot, true, false);
                assert!(
                    a.0.iter()
                        .zip(&b.0)
                        .all(|(x, y)| x.to_bits() == y.to_bits())
                );
                assert!(a.1 == b.1 && a.2 == b.2 && a.3 == b.3);
                assert_eq!(a.4.to_bits(), b.4.to_bits());
                assert!(a.4.is_finite() && a.0.iter().all(|&l| l >= 0.0));
            }
        }
    }

    /// Rows on disjoint body pairs, then rows of single bodies against the static one: the
    /// colouring keeps every body's rows in row order (pairs in colour 0, the wall rows in
    /// colour 1), which is all a Gauss–Seidel result depends on, so the kernel must match the
    /// per-row reference sweep in row order to rounding, rotation and friction included.
    #[test]
    fn independent_rows_match_the_per_row_reference() {
        for rot in [false, true] {
            let (mut r0, v, w, om, ii) = problem(200, 0, 9);
            let mut rng = SplitMix64::new(4);
            for k in 0..150u32 {
                let (a, b) = if k < 100 {
                    (2 * k, 2 * k + 1)
                } else {
                    (200, 2 * (k - 100))
                };
                let (a, b) = if k >= 100 && k % 2 == 0 {
                    (b, a)
                } else {
                    (a, b)
                };
                r0.push(&ContactRow {
                    a,
                    b,
                    n: rng
                        .uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                        .normalize(),
                    ra: rng.uniform(0.05, 0.15),
                    rb: rng.uniform(0.05, 0.15),
                    q: rng.uniform(-0.5, 1.0),
                    sigma: 1e-6,
                    mu: 0.5,
                    bounce: None,
                    lambda_n: rng.uniform(0.0, 1.0),
                    lambda_t: rng.uniform_vec(Vec3::splat(-0.3), Vec3::splat(0.3)),
                });
            }
            let (om, ii) = if rot {
                (om, ii)
            } else {
                (Vec::new(), Vec::new())
            };
            let run = |reference: bool| {
                let (mut r, mut v, mut om) = (r0.clone(), v.clone(), om.clone());
                let mut bodies = ContactBodies {
                    v: &mut v,
                    inv_mass: &w,
                    omega: &mut om,
                    inv_inertia: &ii,
                };
                r.prepare(&bodies);
                let idx: Vec<u32> = (0..r.len() as u32).collect();
                crate::contact::pgs::warm(&mut r, &mut bodies, &idx);
                if reference {
                    for _ in 0..3 {
                        crate::contact::pgs::sweep(&mut r, &mut bodies, &idx, true);
                    }
                } else {
                    let mut k = Kernel::default();
                    k.load(&r, &bodies, &idx);
                    k.solve(3);
                    k.store(&mut r, &mut bodies, &idx);
                }
                (r.lambda_n, r.lambda_t, v, om)
            };
            let (a, b) = (run(true), run(false));
            let close = |x: Vec3, y: Vec3| (x - y).length() <= 1e-12 * (1.0 + x.length());
            for k in 0..a.0.len() {
                assert!(
                    (a.0[k] - b.0[k]).abs() <= 1e-12 * (1.0 + a.0[k]),
                    "rot {rot} row {k}"
                );
                assert!(
                    close(a.1[k], b.1[k]),
                    "rot {rot} row {k}: {} vs {}",
                    a.1[k],
                    b.1[k]
                );
            }
            assert!(
                a.2.iter().zip(&b.2).all(|(x, y)| close(*x, *y)),
                "rot {rot}: v"
            );
            assert!(
                a.3.iter().zip(&b.3).all(|(x, y)| close(*x, *y)),
                "rot {rot}: omega"
            );
        }
    }

    /// The widest lanes the CPU has (AVX2's four where present) and the one-lane form give
    /// the same bits: the operations are lane-wise IEEE ones in the same order.
    #[test]
    fn every_lane_width_gives_the_same_bits() {
        for rot in [false, true] {
            for seed in 0..3 {
                let a = run(seed, rot, false, false);
                let b = run(seed, rot, false, true);
                assert!(
                    a.0.iter()
                        .zip(&b.0)
                        .all(|(x, y)| x.to_bits() == y.to_bits())
                );
                assert!(a.1 == b.1 && a.2 == b.2 && a.3 == b.3);
                assert_eq!(a.4.to_bits(), b.4.to_bits());
            }
        }
    }

    #[test]
    fn friction_stays_in_its_disc_and_tangent() {
        let (lam_n, lam_t, _, _, _) = run(5, true, false, false);
        let (r, _, _, _, _) = problem(300, 900, 5);
        for k in 0..r.len() {
            let lim = r.mu[k] * lam_n[k];
            assert!(lam_t[k].length() <= lim * (1.0 + 1e-12) + 1e-300, "row {k}");
            assert!(lam_t[k].dot(r.n[k]).abs() <= 1e-12 * (1.0 + lim), "row {k}");
        }
    }
}
