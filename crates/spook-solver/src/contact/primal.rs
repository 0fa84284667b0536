//! Normal and friction impulses of one island together, by Newton's method on the primal
//! (velocity) problem in body space: the joint contact solve for bodies without rotation.
//!
//! # The problem
//!
//! Every contact `c` between bodies `a` and `b` (normal `n`, relative velocity
//! `u = v_b - v_a`) has a normal row with `Sigma_n = max(Sigma, floor (w_a + w_b))` and a
//! friction disc with `Sigma_t = floor (w_a + w_b)` and bound `L = mu lambda_n'`, `lambda_n'`
//! the normal impulse of the previous pass (of the last step in the first pass). The
//! impulses as functions of the velocity are
//!
//! ```text
//! lambda_n(u) = max(z_n, 0),                              z_n = (q - n·u) / Sigma_n
//! lambda_t(u) = z_t if |z_t| <= L, else L z_t / |z_t|,    z_t = -(I - n nᵀ) u / Sigma_t
//! ```
//!
//! (SPOOK's row `G v + Sigma lambda = q` where the bound is not active, the projection onto
//! the bound where it is), and the island's constrained velocity minimises the convex,
//! continuously differentiable
//!
//! ```text
//! f(v) = ½ (v - v*)ᵀ M (v - v*) + sum_c psi_c(u_c),    psi_c'(u) = -(lambda_n(u) n + lambda_t(u))
//! ```
//!
//! (`v*` the velocities without the island's impulses): `grad f = M (v - v*) - Gᵀ lambda(v)`
//! vanishes exactly when `v = v* + M⁻¹ Gᵀ lambda` with `lambda` satisfying every row's
//! complementarity condition — the dual's disc-constrained quadratic program
//! `min ½ λᵀ (G M⁻¹ Gᵀ + Sigma) λ - bᵀ λ` over the same bounds, whose Karush–Kuhn–Tucker
//! conditions these are. This is the primal Newton method of MuJoCo (E. Todorov,
//! *Convex and analytically-invertible dynamics with contacts and constraints*, ICRA 2014)
//! with SPOOK's `Sigma` as the softness. Its Hessian
//!
//! ```text
//! H = M + sum_c Gᵀ_c C_c G_c,   C_c = n nᵀ / Sigma_n                       (if z_n > 0)
//!                                   + P_t / Sigma_t                       (|z_t| <= L: sticking)
//!                                   + (L/|z_t|) (P_t - t̂ t̂ᵀ) / Sigma_t    (sliding, t̂ = z_t/|z_t|)
//! ```
//!
//! lives on the **bodies** (3 unknowns each), not on the rows: a settled pile of 1 000 spheres
//! has 3 000 unknowns in a body graph of ~3 neighbours per sphere, where the row-space matrix
//! of the same contacts has ~7 800 rows coupled through every shared body. `H` is factored by
//! the sparse `L D Lᵀ` of [`super::sparse`] with the ordering computed on the body graph (one
//! node per body, expanded to its 3 unknowns); the symbolic analysis is kept while the
//! island's rows are the same pairs. `H` is positive definite (`M` is), every pivot at least
//! the body's mass.
//!
//! # One pass
//!
//! 1. `v` starts at the velocities on entry (the warm start's impulses applied).
//! 2. Newton direction `H d = -grad f`.
//! 3. Exact line search: `phi'(alpha) = dᵀ grad f(v + alpha d)` is monotone in `alpha`;
//!    its root is found by safeguarded Newton/bisection, from `alpha = 1`.
//! 4. Stop when `|M⁻¹ grad f|` (a velocity) is at most `1e-9` of the island's velocity scale,
//!    or when the full step was taken, no contact changed its regime (separated, sticking,
//!    sliding) and none slides (`f` is quadratic there: the minimum is reached); or
//!    at the rounding floor (`1/Sigma` amplifies the rounding of `G v`: ~3e-9 measured on the
//!    pile), a round with no regime change whose gradient stopped shrinking.
//!
//! An island whose pass runs out of rounds is restored to its entry state (the iterate's
//! `(q - G v) / Sigma` can be far from the solution) and reported unconverged.
//!
//! # Measured (issue 11)
//!
//! On the 1000x sphere on the settled 1000-sphere pile at mu = 1 (985 bodies, 2 448 rows):
//! the first pass settles in ~20 rounds, the second stalls (gradient 6.8e3 -> 5.9e3 in 60
//! rounds; with friction as a box aligned with last step's friction instead of the disc,
//! ~1 900 rounds, the third pass more than 1 300): about one regime change per round, as an
//! active-set method, since `1/Sigma` is ~1e8 times the mass and a Newton direction is good
//! only up to its first kink. At ~60 ms per round (2 955
//! unknowns, 91 300 nonzeros in `L`) that is minutes per step: not a solver for that scene
//! yet. On small islands (the incline tests, random islands of 12 bodies) it meets the
//! contact conditions in a few rounds per pass.
//!
//! # Other methods tried on that scene (session 6, not kept)
//!
//! Each was run on the first steps of the 1000x sphere at mu = 1 (985 bodies, ~2 470 rows,
//! the same body-space factor, ~9 ms per factorisation with its solves on the loaded 2-core
//! machine, load ~10); the code is in the branch history (the commit "experiment (issue 11,
//! reverted in the next commit)" with `crates/rigid/examples/heavy_probe.rs`):
//!
//! - **Block principal pivoting** (Júdice–Pires, `p = 3`, Murty's single change as the
//!   safeguard) on the regimes of a box friction aligned with the warm start's friction,
//!   the model solved exactly per round with iterative refinement (the model's gradient
//!   falls from ~1e7 to ~3e-9 in 1–3 refinement solves, so the regime tests are not
//!   rounding noise). Frictionless (the first pass, no warm start) it settles in **8 rounds**
//!   (608, 354, 185, 71, 11, 4, 1, 0 regime changes). With friction it does not: the first
//!   round flips ~1 740 of ~2 470 contacts (3 300 friction axes leave the sticking set), the
//!   next ones alternate 700–2 900 axes between sticking and clamped, Murty's rule then
//!   2-cycles; deferring clamped-to-sticking changes while any axis still clamps only
//!   brings the count from 1 740 to ~1 040 in 40 rounds.
//! - **Proximal point** (each row softened by `s_p (w_a + w_b)` around the previous pass's
//!   impulse, exact at the fixed point): at `s_p` = 0.1 and 1 block pivoting still stalls
//!   at 50–200 changes per round, and the heavy sphere's load mode has the small Delassus
//!   eigenvalue of its 1/1000 inverse mass, so the outer iteration would contract by
//!   ~`s_p / (s_p + 1e-3)` per pass.
//! - **Projected Newton on the dual** (Bertsekas, as `direct.rs`, box bounds, the free
//!   face's optimum solved in body space): frictionless it reaches the KKT tolerance in 19
//!   rounds; with friction ~5 000 rows are free on 2 955 body unknowns, the face's Newton
//!   step moves the multipliers along that null space (cost only `Sigma |lambda|^2`), the
//!   feasible ray is ~5e-11 and the accepted projected steps 1e-7..1e-6: the KKT residual
//!   stays at 0.6–1.0 m/s over 60 rounds (the same at friction floors 1e-5 and 1e-3).
//! - **Smoothing Newton with continuation** (CHKS smoothing of `max(z, 0)` and of the box
//!   clamp, width `kappa` shrinking by 10 per level, exact line search): frictionless 42
//!   rounds from scratch; with friction the exact line search takes steps of 1e-5..1e-4 at
//!   every level: the smoothing acts in impulse space, so in velocity space the kinks stay
//!   `kappa Sigma` wide.
//!
//! All four settle the normals alone in a few rounds; friction at SPOOK's tiny softness
//! on a statically indeterminate pile (more sticking rows than body unknowns) defeats each.
//! What is left untried: an interior-point method on the dual cone program (the oracle's
//! Clarabel solves the same configuration's statics in ~30 iterations), and static-friction
//! anchors (a position-level target for sticking contacts, so that a softer friction row
//! converges without creep).
//!
//! # Rotation
//!
//! With rotation each body has 6 unknowns `(v, omega)`, a contact's Jacobian gains the
//! levers `-(r x n)`, `-(r x t)` and the Hessian blocks become 6 x 6 (`H = M + sum Gᵀ C G`
//! with the inertia in `M`); the body-graph ordering carries over unchanged with block size 6
//! (`SparseLdl::analyse_blocks(.., 6)`), and rolling friction needs no new row. Not done: the
//! method does not converge on the pile without rotation yet.
//!
//! The impulses are always feasible (`lambda_n >= 0`, `|lambda_t| <= L`) since they are
//! projections. The passes update `L = mu
//! lambda_n` (a fixed point for Coulomb's law with the normal impulses it produces); at the
//! end the velocities are set to `v* + M⁻¹ Gᵀ lambda` exactly (momentum is exchanged only
//! through the impulses).

use vsim_math::{Real, Vec3};

use super::rows::{ContactBodies, ContactRows};
use super::sparse::{SparseLdl, SymCsc};

const NONE: u32 = u32::MAX;
/// Convergence of a pass: `|M⁻¹ grad f|_inf <= TOL * scale`.
const TOL: Real = 1e-9;
/// The passes stop when no bound `mu lambda_n` moved by more than this share of the largest.
const FIXED_POINT_TOL: Real = 1e-10;
/// A round whose gradient no longer shrinks (and no row changed regime) ends the pass when
/// it is within this factor of the tolerance.
const ROUNDING_FLOOR: Real = 1e3;
/// Line-search evaluations per round.
const LINE_STEPS: u32 = 40;
/// Smallest compliance floor of the primal solve (relative to `w_a + w_b`): the Hessian's
/// constraint part is `1 / Sigma`, so `Sigma` must be positive.
pub(crate) const MIN_FLOOR: Real = 1e-8;

/// The analysed body-space pattern of one island and its factor.
#[derive(Clone, Debug, Default)]
pub(crate) struct PrimalFactor {
    key: Vec<[u32; 2]>,
    /// Global index of each local dynamic body.
    bodies: Vec<u32>,
    /// Per contact: local a, local b (`NONE` if static).
    la: Vec<u32>,
    lb: Vec<u32>,
    /// Per contact: position of a's / b's block in column a / b, and of the other's.
    paa: Vec<u32>,
    pbb: Vec<u32>,
    /// Block (a, b): in column b at `pab`; block (b, a) in column a at `pba`.
    pab: Vec<u32>,
    pba: Vec<u32>,
    /// Body graph (CSR, sorted, with the diagonal): the neighbours of each local body.
    nb_start: Vec<usize>,
    nb: Vec<u32>,
    graph: SymCsc,
    h: SymCsc,
    ldl: SparseLdl,
    all: Vec<bool>,
}

impl PrimalFactor {
    /// Nonzeros of the factor `L`.
    pub fn factor_nnz(&self) -> usize {
        self.ldl.factor_nnz()
    }
}

/// Working buffers of the primal solve.
#[derive(Clone, Debug, Default)]
pub(crate) struct PrimalScratch {
    local: Vec<u32>,
    count: Vec<usize>,
    /// Local velocities: `v*`, current `v`, direction `d`, gradient.
    vstar: Vec<Vec3>,
    entry: Vec<Vec3>,
    v: Vec<Vec3>,
    d: Vec<Vec3>,
    grad: Vec<Vec3>,
    x: Vec<Real>,
    /// Per contact: bound `L`, compliances.
    lim: Vec<Real>,
    sn: Vec<Real>,
    st: Vec<Real>,
    /// Per contact regime at the last gradient: bit 0 normal row active, bit 1 friction
    /// sticking (inside the disc), bit 2 sliding.
    regime: Vec<u8>,
    /// Per contact: damping of the bound update and its last step.
    beta: Vec<Real>,
    last: Vec<Real>,
}

/// What one island's primal solve did.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PrimalOutcome {
    pub analysed: bool,
    pub factorisations: u32,
    pub rounds: u32,
    pub converged: bool,
    /// The bound update ended at its fixed point within the passes.
    pub fixed_point: bool,
}

/// The impulse on `b` of contact `k` at relative velocity `u`, and its regime.
#[inline]
fn impulse(r: &ContactRows, k: usize, u: Vec3, lim: Real, sn: Real, st: Real) -> (Vec3, u8) {
    let n = r.n[k];
    let un = n.dot(u);
    let zn = (r.q[k] - un) / sn;
    let mut reg = 0u8;
    let mut p = Vec3::ZERO;
    if zn > 0.0 {
        p = zn * n;
        reg |= 1;
    }
    if r.mu[k] > 0.0 && lim > 0.0 {
        let zt = -(u - un * n) / st;
        let len = zt.length();
        if len <= lim {
            p += zt;
            reg |= 2;
        } else {
            p += zt * (lim / len);
            reg |= 4;
        }
    }
    (p, reg)
}

/// `Δuᵀ C Δu` of contact `k` at relative velocity `u` (the curvature of `psi` along `du`).
#[inline]
fn curvature(r: &ContactRows, k: usize, u: Vec3, du: Vec3, lim: Real, sn: Real, st: Real) -> Real {
    let n = r.n[k];
    let un = n.dot(u);
    let dn = n.dot(du);
    let mut c = 0.0;
    if (r.q[k] - un) / sn > 0.0 {
        c += dn * dn / sn;
    }
    if r.mu[k] > 0.0 && lim > 0.0 {
        let zt = -(u - un * n) / st;
        let dt = du - dn * n;
        let len = zt.length();
        if len <= lim {
            c += dt.length_squared() / st;
        } else {
            let th = zt / len;
            let dth = dt.dot(th);
            c += (lim / len) * (dt.length_squared() - dth * dth) / st;
        }
    }
    c
}

/// The contact matrix `C` (symmetric 3×3, as three columns) at relative velocity `u`.
#[inline]
fn contact_matrix(r: &ContactRows, k: usize, u: Vec3, lim: Real, sn: Real, st: Real) -> [Vec3; 3] {
    let n = r.n[k];
    let un = n.dot(u);
    let mut c = [Vec3::ZERO; 3];
    let outer = |c: &mut [Vec3; 3], a: Vec3, s: Real| {
        c[0] += a * (s * a.x);
        c[1] += a * (s * a.y);
        c[2] += a * (s * a.z);
    };
    if (r.q[k] - un) / sn > 0.0 {
        outer(&mut c, n, 1.0 / sn);
    }
    if r.mu[k] > 0.0 && lim > 0.0 {
        let zt = -(u - un * n) / st;
        let len = zt.length();
        // P_t = I - n nᵀ.
        let (s, slide) = if len <= lim {
            (1.0 / st, false)
        } else {
            (lim / (len * st), true)
        };
        for (i, ci) in c.iter_mut().enumerate() {
            let mut e = Vec3::ZERO;
            e[i] = s;
            *ci += e;
        }
        outer(&mut c, n, -s);
        if slide {
            outer(&mut c, zt / len, -s);
        }
    }
    c
}

/// Relative velocity `v_b - v_a` of contact `c` (row `k`) at the local velocities `v`
/// (a static body: its own velocity in `bv`).
#[inline]
fn rel(f: &PrimalFactor, r: &ContactRows, v: &[Vec3], bv: &[Vec3], c: usize, k: usize) -> Vec3 {
    let vb = if f.lb[c] == NONE {
        bv[r.b[k] as usize]
    } else {
        v[f.lb[c] as usize]
    };
    let va = if f.la[c] == NONE {
        bv[r.a[k] as usize]
    } else {
        v[f.la[c] as usize]
    };
    vb - va
}

impl PrimalFactor {
    /// Rebuilds the body graph, the pattern of `H` and its analysis if the island's rows
    /// differ from the cached ones; returns whether it did.
    fn ensure_pattern(
        &mut self,
        r: &ContactRows,
        w: &[Real],
        isl: &[u32],
        s: &mut PrimalScratch,
    ) -> bool {
        let same = self.key.len() == isl.len()
            && isl
                .iter()
                .zip(&self.key)
                .all(|(&k, key)| *key == [r.a[k as usize], r.b[k as usize]]);
        if same {
            return false;
        }
        self.key.clear();
        self.key
            .extend(isl.iter().map(|&k| [r.a[k as usize], r.b[k as usize]]));
        s.local.clear();
        s.local.resize(w.len(), NONE);
        self.bodies.clear();
        self.la.clear();
        self.lb.clear();
        for &k in isl {
            let mut lab = [NONE; 2];
            for (slot, body) in [r.a[k as usize], r.b[k as usize]].into_iter().enumerate() {
                if w[body as usize] > 0.0 {
                    if s.local[body as usize] == NONE {
                        s.local[body as usize] = self.bodies.len() as u32;
                        self.bodies.push(body);
                    }
                    lab[slot] = s.local[body as usize];
                }
            }
            self.la.push(lab[0]);
            self.lb.push(lab[1]);
        }
        let nl = self.bodies.len();
        // Body graph: count (with duplicates), fill, sort and deduplicate per body.
        s.count.clear();
        s.count.resize(nl + 1, 1);
        for (&a, &b) in self.la.iter().zip(&self.lb) {
            if a != NONE && b != NONE {
                s.count[a as usize] += 1;
                s.count[b as usize] += 1;
            }
        }
        self.nb_start.clear();
        self.nb_start.push(0);
        for l in 0..nl {
            let last = self.nb_start[l];
            self.nb_start.push(last + s.count[l]);
        }
        self.nb.clear();
        self.nb.resize(self.nb_start[nl], NONE);
        s.count.clear();
        s.count.extend_from_slice(&self.nb_start[..nl]);
        for l in 0..nl {
            self.nb[s.count[l]] = l as u32;
            s.count[l] += 1;
        }
        for (&a, &b) in self.la.iter().zip(&self.lb) {
            if a != NONE && b != NONE {
                self.nb[s.count[a as usize]] = b;
                s.count[a as usize] += 1;
                self.nb[s.count[b as usize]] = a;
                s.count[b as usize] += 1;
            }
        }
        let mut out = 0;
        let mut start = 0;
        for l in 0..nl {
            let end = self.nb_start[l + 1];
            self.nb[start..end].sort_unstable();
            self.nb_start[l] = out;
            let mut prev = NONE;
            for p in start..end {
                let x = self.nb[p];
                if x != prev {
                    self.nb[out] = x;
                    out += 1;
                    prev = x;
                }
            }
            start = end;
        }
        self.nb_start[nl] = out;
        self.nb.truncate(out);
        // Block positions of each contact.
        let pos = |nb: &[u32], st: &[usize], col: u32, row: u32| -> u32 {
            let c = col as usize;
            let seg = &nb[st[c]..st[c + 1]];
            seg.binary_search(&row).map_or(NONE, |p| p as u32)
        };
        self.paa.clear();
        self.pbb.clear();
        self.pab.clear();
        self.pba.clear();
        for c in 0..isl.len() {
            let (a, b) = (self.la[c], self.lb[c]);
            let st = &self.nb_start;
            self.paa.push(if a == NONE {
                NONE
            } else {
                pos(&self.nb, st, a, a)
            });
            self.pbb.push(if b == NONE {
                NONE
            } else {
                pos(&self.nb, st, b, b)
            });
            let both = a != NONE && b != NONE;
            self.pab
                .push(if both { pos(&self.nb, st, b, a) } else { NONE });
            self.pba
                .push(if both { pos(&self.nb, st, a, b) } else { NONE });
        }
        // The body graph as a pattern (for the ordering) and H's scalar pattern: column
        // 3j + c holds, for each neighbour block i (sorted), rows 3i, 3i + 1, 3i + 2.
        let g = &mut self.graph;
        g.n = nl;
        g.col_start.clear();
        g.col_start.extend_from_slice(&self.nb_start);
        g.row_idx.clear();
        g.row_idx.extend_from_slice(&self.nb);
        g.val.clear();
        let h = &mut self.h;
        h.n = 3 * nl;
        h.col_start.clear();
        h.col_start.push(0);
        h.row_idx.clear();
        for j in 0..nl {
            for _ in 0..3 {
                for &i in &self.nb[self.nb_start[j]..self.nb_start[j + 1]] {
                    h.row_idx.extend([3 * i, 3 * i + 1, 3 * i + 2]);
                }
                h.col_start.push(h.row_idx.len());
            }
        }
        h.val.clear();
        h.val.resize(h.row_idx.len(), 0.0);
        self.all.clear();
        self.all.resize(3 * nl, true);
        self.ldl.analyse_blocks(&self.h, &self.graph, 3);
        true
    }

    /// Adds the symmetric block `c` (columns) at block position `p` of block column `j`.
    #[inline]
    fn add_block(&mut self, j: u32, p: u32, c: &[Vec3; 3], sign: Real) {
        for (col, cc) in c.iter().enumerate() {
            let base = self.h.col_start[3 * j as usize + col] + 3 * p as usize;
            self.h.val[base] += sign * cc.x;
            self.h.val[base + 1] += sign * cc.y;
            self.h.val[base + 2] += sign * cc.z;
        }
    }
}

/// One island's normal and friction impulses by `passes` primal Newton passes (module docs).
/// `floor` is the relative compliance floor (at least [`MIN_FLOOR`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve(
    r: &mut ContactRows,
    bodies: &mut ContactBodies<'_>,
    isl: &[u32],
    f: &mut PrimalFactor,
    s: &mut PrimalScratch,
    floor: Real,
    max_rounds: u32,
    passes: u32,
) -> PrimalOutcome {
    let w = bodies.inv_mass;
    let mut out = PrimalOutcome {
        analysed: f.ensure_pattern(r, w, isl, s),
        converged: true,
        ..PrimalOutcome::default()
    };
    let nl = f.bodies.len();
    let m = isl.len();
    let floor = floor.max(MIN_FLOOR);
    // Local velocities on entry, and v* (the island's impulses removed).
    s.v.clear();
    s.v.extend(f.bodies.iter().map(|&g| bodies.v[g as usize]));
    s.vstar.clone_from(&s.v);
    s.entry.clone_from(&s.v);
    s.lim.clear();
    s.sn.clear();
    s.st.clear();
    let mut scale: Real = 0.0;
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let p = r.lambda_n[k] * r.n[k] + r.lambda_t[k];
        let (a, b) = (f.la[c], f.lb[c]);
        if b != NONE {
            s.vstar[b as usize] -= r.wb[k] * p;
        }
        if a != NONE {
            s.vstar[a as usize] += r.wa[k] * p;
        }
        let wsum = r.wa[k] + r.wb[k];
        s.sn.push(r.sigma[k].max(floor * wsum));
        s.st.push(floor * wsum);
        s.lim.push(r.mu[k] * r.lambda_n[k].max(0.0));
        scale = scale.max(r.q[k].abs());
    }
    for v in &s.vstar {
        scale = scale.max(v.length());
    }
    let tol = TOL * scale + 1e-300;
    s.regime.clear();
    s.regime.resize(m, 0);
    s.beta.clear();
    s.beta.resize(m, 1.0);
    s.last.clear();
    s.last.resize(m, 0.0);
    // The Coulomb bounds reached their fixed point (only one pass: not asked).
    let mut fixed = passes <= 1;
    for pass in 0..passes {
        if pass > 0 {
            // Coulomb bounds from the normal impulses of the last pass, each contact's step
            // halved whenever it reverses (a Picard iteration, damped where it cycles).
            let mut change: Real = 0.0;
            let mut top: Real = 0.0;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c]);
                let step = r.mu[k] * p.dot(r.n[k]).max(0.0) - s.lim[c];
                if step * s.last[c] < 0.0 {
                    s.beta[c] *= 0.5;
                }
                s.last[c] = step;
                let lim = s.lim[c] + s.beta[c] * step;
                change = change.max(step.abs());
                top = top.max(lim);
                s.lim[c] = lim;
            }
            if change <= FIXED_POINT_TOL * top {
                fixed = true;
                break;
            }
        }
        let mut done = false;
        let mut prev = Real::INFINITY;
        for _ in 0..max_rounds {
            // Gradient (as M⁻¹ grad: a velocity) and the regimes at v.
            s.grad.clear();
            s.grad
                .extend(s.v.iter().zip(&s.vstar).map(|(v, vs)| *v - *vs));
            let mut changed = false;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (p, reg) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c]);
                changed |= reg != s.regime[c];
                s.regime[c] = reg;
                if f.lb[c] != NONE {
                    s.grad[f.lb[c] as usize] -= r.wb[k] * p;
                }
                if f.la[c] != NONE {
                    s.grad[f.la[c] as usize] += r.wa[k] * p;
                }
            }
            let gmax = s
                .grad
                .iter()
                .map(|g| g.abs().max_element())
                .fold(0.0, Real::max);
            // Converged: the tolerance; or the exact quadratic model's minimum reached; or the
            // rounding floor (`1/Sigma` amplifies the rounding of `G v`): no row changed its
            // regime and the gradient stopped shrinking, within ROUNDING_FLOOR of the tolerance.
            let floor_hit = !changed && gmax > 0.5 * prev && gmax <= ROUNDING_FLOOR * tol;
            prev = gmax;
            if gmax <= tol || (done && !changed) || floor_hit {
                done = true;
                break;
            }
            out.rounds += 1;
            // Assemble H (M plus each contact's C at v) and factor.
            f.h.val.fill(0.0);
            for l in 0..nl {
                let d = 1.0 / w[f.bodies[l] as usize];
                let base = 3 * l;
                let p = f.nb_start[l];
                let pos = f.nb[p..f.nb_start[l + 1]]
                    .binary_search(&(l as u32))
                    .unwrap_or(0);
                for col in 0..3 {
                    let at = f.h.col_start[base + col] + 3 * pos + col;
                    f.h.val[at] += d;
                }
            }
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let cm = contact_matrix(r, k, u, s.lim[c], s.sn[c], s.st[c]);
                let (a, b) = (f.la[c], f.lb[c]);
                if a != NONE {
                    f.add_block(a, f.paa[c], &cm, 1.0);
                }
                if b != NONE {
                    f.add_block(b, f.pbb[c], &cm, 1.0);
                }
                if a != NONE && b != NONE {
                    f.add_block(b, f.pab[c], &cm, -1.0);
                    f.add_block(a, f.pba[c], &cm, -1.0);
                }
            }
            f.ldl.factor(&f.h, &f.all);
            out.factorisations += 1;
            // Newton direction: H d = -grad f = -M (M⁻¹ grad f).
            s.x.clear();
            for l in 0..nl {
                let mass = 1.0 / w[f.bodies[l] as usize];
                let g = s.grad[l];
                s.x.extend([-mass * g.x, -mass * g.y, -mass * g.z]);
            }
            f.ldl.solve(&mut s.x);
            s.d.clear();
            s.d.extend((0..nl).map(|l| Vec3::new(s.x[3 * l], s.x[3 * l + 1], s.x[3 * l + 2])));
            // Exact line search on phi'(alpha) = dᵀ grad f(v + alpha d) (increasing).
            let dphi = |s: &PrimalScratch, alpha: Real| -> (Real, Real) {
                let mut g1 = 0.0;
                let mut g2 = 0.0;
                for l in 0..nl {
                    let mass = 1.0 / w[f.bodies[l] as usize];
                    let dl = s.d[l];
                    g1 += mass * dl.dot(s.v[l] + alpha * dl - s.vstar[l]);
                    g2 += mass * dl.length_squared();
                }
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let (a, b) = (f.la[c], f.lb[c]);
                    let da = if a == NONE {
                        Vec3::ZERO
                    } else {
                        s.d[a as usize]
                    };
                    let db = if b == NONE {
                        Vec3::ZERO
                    } else {
                        s.d[b as usize]
                    };
                    let du = db - da;
                    let u0 = rel(f, r, &s.v, bodies.v, c, k);
                    let u = u0 + alpha * du;
                    let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c]);
                    g1 -= du.dot(p);
                    g2 += curvature(r, k, u, du, s.lim[c], s.sn[c], s.st[c]);
                }
                (g1, g2)
            };
            let (d0, _) = dphi(s, 0.0);
            if d0 >= 0.0 {
                // No descent left: the rounding floor of this factor.
                done = true;
                break;
            }
            let (mut lo, mut hi) = (0.0, Real::INFINITY);
            let mut alpha: Real = 1.0;
            for _ in 0..LINE_STEPS {
                let (g1, g2) = dphi(s, alpha);
                if g1.abs() <= 1e-10 * -d0 {
                    break;
                }
                if g1 < 0.0 {
                    lo = alpha;
                } else {
                    hi = alpha;
                }
                let newton = alpha - g1 / g2;
                alpha = if g2 > 0.0 && newton > lo && newton < hi {
                    newton
                } else if hi.is_finite() {
                    0.5 * (lo + hi)
                } else {
                    2.0 * lo
                };
            }
            let full = alpha == 1.0;

            for l in 0..nl {
                s.v[l] += alpha * s.d[l];
            }
            // The quadratic model is exact when no row changes regime along the step and
            // none slides: a full step then lands on the minimum.
            // A sliding row's `psi` is not quadratic: only without one is the model exact.
            done = full && s.regime.iter().all(|&g| g & 4 == 0);
        }
        out.converged &= done;
    }
    out.fixed_point = fixed;
    if !out.converged {
        // Not settled: the iterate's impulses `(q - G v) / Sigma` may be far off; the entry
        // state is restored for the caller's fallback.
        for l in 0..nl {
            bodies.v[f.bodies[l] as usize] = s.entry[l];
        }
        return out;
    }
    // Impulses at the final velocities; velocities rebuilt from them.
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let u = rel(f, r, &s.v, bodies.v, c, k);
        let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c]);
        let ln = p.dot(r.n[k]).max(0.0);
        r.lambda_n[k] = ln;
        r.lambda_t[k] = p - p.dot(r.n[k]) * r.n[k];
    }
    for l in 0..nl {
        bodies.v[f.bodies[l] as usize] = s.vstar[l];
    }
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let p = r.lambda_n[k] * r.n[k] + r.lambda_t[k];
        if f.lb[c] != NONE {
            bodies.v[r.b[k] as usize] += r.wb[k] * p;
        }
        if f.la[c] != NONE {
            bodies.v[r.a[k] as usize] -= r.wa[k] * p;
        }
    }
    out
}
