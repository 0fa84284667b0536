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
/// Full steps that do not lower the count of contacts changing regime before a
/// line-search round (Júdice–Pires' `p`).
fn block_budget() -> u32 { std::env::var("PROBE_BUDGET").map_or(3, |v| v.parse().unwrap()) }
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
    /// Per contact: first axis of the friction box (`Vec3::ZERO`: the disc).
    t1: Vec<Vec3>,
    /// Per contact: regime of the block-pivoting solve.
    piv: Vec<Pivot>,
    /// Per contact: the proximal anchor (last pass's impulse) and the proximal compliance.
    anchor: Vec<Vec3>,
    sp: Vec<Real>,
    /// Per contact (normal, t1, t2): multipliers, dual gradient, direction, free rows.
    lam: Vec<[Real; 3]>,
    g: Vec<[Real; 3]>,
    dl: Vec<[Real; 3]>,
    free: Vec<[bool; 3]>,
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
    /// Rounds that took the full (block-pivoting) step.
    pub full_steps: u32,
    pub converged: bool,
    /// The bound update ended at its fixed point within the passes.
    pub fixed_point: bool,
}

/// The impulse on `b` of contact `k` at relative velocity `u`, and its regime.
#[inline]
fn impulse(
    r: &ContactRows,
    k: usize,
    u: Vec3,
    lim: Real,
    sn: Real,
    st: Real,
    t1: Vec3,
) -> (Vec3, u8) {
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
        if t1 != Vec3::ZERO {
            // Box aligned with (t1, t2 = n × t1): each axis clamped to [-lim, lim].
            for (axis, t) in [t1, n.cross(t1)].into_iter().enumerate() {
                let z = -t.dot(u) / st;
                let (pz, code) = if z > lim {
                    (lim, 2u8)
                } else if z < -lim {
                    (-lim, 3)
                } else {
                    (z, 1)
                };
                p += pz * t;
                reg |= code << (3 + 2 * axis);
            }
            return (p, reg);
        }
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
#[allow(clippy::too_many_arguments)]
fn curvature(
    r: &ContactRows,
    k: usize,
    u: Vec3,
    du: Vec3,
    lim: Real,
    sn: Real,
    st: Real,
    t1: Vec3,
) -> Real {
    let n = r.n[k];
    let un = n.dot(u);
    let dn = n.dot(du);
    let mut c = 0.0;
    if (r.q[k] - un) / sn > 0.0 {
        c += dn * dn / sn;
    }
    if r.mu[k] > 0.0 && lim > 0.0 {
        if t1 != Vec3::ZERO {
            for t in [t1, n.cross(t1)] {
                if (t.dot(u) / st).abs() <= lim {
                    let dz = t.dot(du);
                    c += dz * dz / st;
                }
            }
            return c;
        }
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
fn contact_matrix(
    r: &ContactRows,
    k: usize,
    u: Vec3,
    lim: Real,
    sn: Real,
    st: Real,
    t1: Vec3,
) -> [Vec3; 3] {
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
        if t1 != Vec3::ZERO {
            for t in [t1, n.cross(t1)] {
                if (t.dot(u) / st).abs() <= lim {
                    outer(&mut c, t, 1.0 / st);
                }
            }
            return c;
        }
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
    block: bool,
    box_friction: bool,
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
    s.t1.clear();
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
        s.st.push(std::env::var("PROBE_TFLOOR").map_or(floor, |v| v.parse().unwrap()) * wsum);
        s.lim.push(r.mu[k] * r.lambda_n[k].max(0.0));
        s.t1.push(if box_friction {
            let lt = r.lambda_t[k];
            if lt.length() > 1e-12 * r.lambda_n[k].abs() && lt.length() > 0.0 {
                lt.normalize()
            } else {
                r.n[k].any_orthonormal_pair().0
            }
        } else {
            Vec3::ZERO
        });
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
                let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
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
        let mut best = usize::MAX;
        let mut budget = block_budget();
        for _ in 0..max_rounds {
            // Gradient (as M⁻¹ grad: a velocity) and the regimes at v.
            s.grad.clear();
            s.grad
                .extend(s.v.iter().zip(&s.vstar).map(|(v, vs)| *v - *vs));
            let mut changed = false;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (p, reg) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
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
                let cm = contact_matrix(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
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
                    let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
                    g1 -= du.dot(p);
                    g2 += curvature(r, k, u, du, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
                }
                (g1, g2)
            };
            // Block pivoting (Júdice–Pires): the full step to the model's minimum changes
            // the regime of every contact whose regime there differs, at once; taken while
            // the count of such contacts falls to a new low, or for BLOCK_BUDGET rounds
            // after the last low; else one line-search round (a monotone step, Murty's
            // single change in effect).
            if block {
                let mut mis = 0usize;
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let (a, b) = (f.la[c], f.lb[c]);
                    let da = if a == NONE { Vec3::ZERO } else { s.d[a as usize] };
                    let db = if b == NONE { Vec3::ZERO } else { s.d[b as usize] };
                    let u = rel(f, r, &s.v, bodies.v, c, k) + (db - da);
                    let (_, reg) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
                    mis += usize::from(reg != s.regime[c]);
                }
                if std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500 {
                    eprintln!("pass {pass} gmax {gmax:.3e} tol {tol:.1e} mis {mis} best {best} budget {budget}");
                }
                let full = if mis < best {
                    best = mis;
                    budget = block_budget();
                    true
                } else if budget > 0 {
                    budget -= 1;
                    true
                } else {
                    false
                };
                if full {
                    out.full_steps += 1;
                    for l in 0..nl {
                        s.v[l] += s.d[l];
                    }
                    done = mis == 0 && s.regime.iter().all(|&g| g & 4 == 0);
                    continue;
                }
            }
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
        let (p, _) = impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c]);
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

/// Regime of one contact in the block-pivoting solve: the normal row active, and per box axis
/// `0` sticking, `1` at `+L`, `-1` at `-L`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Pivot {
    normal: bool,
    axis: [i8; 2],
}

/// The impulse on `b` of contact `k` at relative velocity `u` under the assumed regime `g`
/// (the quadratic model's: an active normal row's `z_n` even where negative, a clamped axis
/// its bound), and the regime the block-pivoting rule gives at `u`.
#[inline]
#[allow(clippy::too_many_arguments)]
fn model_impulse(
    r: &ContactRows,
    k: usize,
    u: Vec3,
    lim: Real,
    sn: Real,
    st: Real,
    t1: Vec3,
    g: Pivot,
    anchor: Vec3,
    sp: Real,
) -> (Vec3, Pivot) {
    let n = r.n[k];
    let zn = (r.q[k] - n.dot(u) + sp * anchor.dot(n)) / sn;
    let mut p = Vec3::ZERO;
    let mut next = g;
    if g.normal {
        p = zn * n;
        // An active row whose multiplier went negative leaves the set.
        next.normal = zn >= 0.0;
    } else {
        // An inactive row that the motion violates (q - G v > 0) enters.
        next.normal = zn > 0.0;
    }
    if !g.normal {
        // No normal impulse, no friction (its bound mu lambda_n is 0); a row that enters
        // starts sticking.
        next.axis = [0, 0];
    } else if r.mu[k] > 0.0 && lim > 0.0 {
        for (i, t) in [t1, n.cross(t1)].into_iter().enumerate() {
            let z = (sp * anchor.dot(t) - t.dot(u)) / st;
            match g.axis[i] {
                0 => {
                    p += z * t;
                    next.axis[i] = if z > lim {
                        1
                    } else if z < -lim {
                        -1
                    } else {
                        0
                    };
                }
                s => {
                    let s = Real::from(s);
                    p += (s * lim) * t;
                    // A clamped axis whose sliding reversed (the sticking impulse it would
                    // need is inside the bound, or beyond the other one) sticks again.
                    next.axis[i] = if s * z >= lim { g.axis[i] } else { 0 };
                }
            }
        }
    }
    (p, next)
}

/// The model Hessian block `C` of contact `k` under regime `g`.
#[inline]
fn model_matrix(r: &ContactRows, k: usize, sn: Real, st: Real, lim: Real, t1: Vec3, g: Pivot) -> [Vec3; 3] {
    let n = r.n[k];
    let mut c = [Vec3::ZERO; 3];
    let outer = |c: &mut [Vec3; 3], a: Vec3, s: Real| {
        c[0] += a * (s * a.x);
        c[1] += a * (s * a.y);
        c[2] += a * (s * a.z);
    };
    if g.normal {
        outer(&mut c, n, 1.0 / sn);
    }
    if g.normal && r.mu[k] > 0.0 && lim > 0.0 {
        for (i, t) in [t1, n.cross(t1)].into_iter().enumerate() {
            if g.axis[i] == 0 {
                outer(&mut c, t, 1.0 / st);
            }
        }
    }
    c
}

/// The proximal passes stop when no impulse moved by more than this share of the largest.
const PROX_TOL: Real = 1e-9;
/// Refinement solves per pivoting round (the first is the model's Newton step).
const REFINE: u32 = 6;

/// The quadratic model's gradient `M⁻¹ grad f_g(v)` of the regimes `s.piv` at `s.v`, into
/// `s.grad`.
fn model_grad(r: &ContactRows, bv: &[Vec3], isl: &[u32], f: &PrimalFactor, s: &mut PrimalScratch) {
    s.grad.clear();
    s.grad
        .extend(s.v.iter().zip(&s.vstar).map(|(v, vs)| *v - *vs));
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let u = rel(f, r, &s.v, bv, c, k);
        let (p, _) = model_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], s.piv[c], s.anchor[c], s.sp[c]);
        if f.lb[c] != NONE {
            s.grad[f.lb[c] as usize] -= r.wb[k] * p;
        }
        if f.la[c] != NONE {
            s.grad[f.la[c] as usize] += r.wa[k] * p;
        }
    }
}

/// One island's normal and box-friction impulses by block principal pivoting on the regimes
/// (Júdice–Pires with Murty's rule as the safeguard), `passes` Picard passes on the bounds.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_pivoting(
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
    s.v.clear();
    s.v.extend(f.bodies.iter().map(|&g| bodies.v[g as usize]));
    s.vstar.clone_from(&s.v);
    s.entry.clone_from(&s.v);
    s.lim.clear();
    s.t1.clear();
    s.sn.clear();
    s.st.clear();
    s.piv.clear();
    s.anchor.clear();
    s.sp.clear();
    let prox: Real = std::env::var("PROBE_PROX").map_or(0.0, |v| v.parse().unwrap());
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
        let sp = prox * wsum;
        s.sp.push(sp);
        s.anchor.push(p);
        s.sn.push(r.sigma[k].max(floor * wsum) + sp);
        s.st.push(floor * wsum + sp);
        s.lim.push(r.mu[k] * r.lambda_n[k].max(0.0));
        let lt = r.lambda_t[k];
        s.t1.push(if lt.length() > 0.0 {
            lt.normalize()
        } else {
            r.n[k].any_orthonormal_pair().0
        });
        // Start: the warm start's active rows, every friction axis sticking.
        let u = rel(f, r, &s.v, bodies.v, c, k);
        let zn = (r.q[k] - r.n[k].dot(u)) / s.sn[c];
        // Friction along t1 (the warm start's direction) at its bound: sliding.
        let slide = lt.length() >= (1.0 - 1e-6) * s.lim[c] && s.lim[c] > 0.0;
        s.piv.push(Pivot {
            normal: r.lambda_n[k] > 0.0 || zn > 0.0,
            axis: [i8::from(slide), 0],
        });
    }
    s.beta.clear();
    s.beta.resize(m, 1.0);
    s.last.clear();
    s.last.resize(m, 0.0);
    let mut fixed = passes <= 1;
    for pass in 0..passes {
        if pass > 0 {
            // Proximal point: the anchor moves to the last pass's impulses, the Coulomb
            // bounds to mu times their normal part.
            let mut change: Real = 0.0;
            let mut top: Real = 0.0;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (p, _) = model_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], s.piv[c], s.anchor[c], s.sp[c]);
                change = change.max((p - s.anchor[c]).abs().max_element());
                top = top.max(p.abs().max_element());
                let lim = r.mu[k] * p.dot(r.n[k]).max(0.0);
                change = change.max((lim - s.lim[c]).abs());
                if s.lim[c] <= 0.0 && lim > 0.0 {
                    s.piv[c].axis = [0, 0];
                }
                s.lim[c] = lim;
                s.anchor[c] = p;
            }
            if std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500 {
                eprintln!("prox pass {pass} change {change:.3e} top {top:.3e} rounds so far {}", out.rounds);
            }
            if change <= PROX_TOL * top {
                fixed = true;
                break;
            }
        }
        let mut done = false;
        let mut best = usize::MAX;
        let mut budget = block_budget();
        for _ in 0..max_rounds {
            out.rounds += 1;
            // Model gradient (as M⁻¹ grad) at v, H for the regimes, the model's minimum.
            model_grad(r, bodies.v, isl, f, s);
            f.h.val.fill(0.0);
            for l in 0..nl {
                let d = 1.0 / w[f.bodies[l] as usize];
                let p = f.nb_start[l];
                let pos = f.nb[p..f.nb_start[l + 1]]
                    .binary_search(&(l as u32))
                    .unwrap_or(0);
                for col in 0..3 {
                    let at = f.h.col_start[3 * l + col] + 3 * pos + col;
                    f.h.val[at] += d;
                }
            }
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let cm = model_matrix(r, k, s.sn[c], s.st[c], s.lim[c], s.t1[c], s.piv[c]);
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
            // The model's minimum, with iterative refinement: `1/Sigma` (~1e8 times the mass)
            // makes H's condition ~1e8, and the regime tests read `(q - G v) / Sigma`.
            let mut res = Real::INFINITY;
            for it in 0..REFINE {
                if it > 0 {
                    model_grad(r, bodies.v, isl, f, s);
                }
                let g = s
                    .grad
                    .iter()
                    .map(|g| g.abs().max_element())
                    .fold(0.0, Real::max);
                if std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500 {
                    eprintln!("  refine {it} |M^-1 g| {g:.3e}");
                }
                if !(g < 0.5 * res) {
                    break;
                }
                res = g;
                s.x.clear();
                for l in 0..nl {
                    let mass = 1.0 / w[f.bodies[l] as usize];
                    let g = s.grad[l];
                    s.x.extend([-mass * g.x, -mass * g.y, -mass * g.z]);
                }
                f.ldl.solve(&mut s.x);
                for l in 0..nl {
                    s.v[l] += Vec3::new(s.x[3 * l], s.x[3 * l + 1], s.x[3 * l + 2]);
                }
            }
            // New regimes by the pivoting rule; count the changes.
            let mut mis = 0usize;
            let mut last = NONE;
            let mut cat = [0usize; 5];
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (_, next) = model_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], s.piv[c], s.anchor[c], s.sp[c]);
                if next != s.piv[c] {
                    mis += 1;
                    last = c as u32;
                    let g = s.piv[c];
                    if next.normal != g.normal {
                        cat[usize::from(g.normal)] += 1;
                    }
                    for i in 0..2 {
                        if next.axis[i] != g.axis[i] {
                            if g.axis[i] == 0 {
                                cat[2] += 1;
                            } else if next.axis[i] == 0 {
                                cat[3] += 1;
                            } else {
                                cat[4] += 1;
                            }
                        }
                    }
                }
            }
            if std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500 {
                eprintln!("bpp pass {pass} mis {mis} best {best} budget {budget} enter/leave/stick->clamp/clamp->stick {cat:?}");
            }
            if mis == 0 {
                done = true;
                break;
            }
            let all = if mis < best {
                best = mis;
                budget = block_budget();
                true
            } else if budget > 0 {
                budget -= 1;
                true
            } else {
                false
            };
            if all {
                out.full_steps += 1;
            }
            let hold = std::env::var("PROBE_HOLD").is_ok() && cat[2] > 0;
            for (c, &k) in isl.iter().enumerate() {
                if !all && c as u32 != last {
                    continue;
                }
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (_, mut next) = model_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], s.piv[c], s.anchor[c], s.sp[c]);
                if hold && all {
                    for i in 0..2 {
                        if s.piv[c].axis[i] != 0 && next.axis[i] == 0 && next.normal {
                            next.axis[i] = s.piv[c].axis[i];
                        }
                    }
                }
                s.piv[c] = next;
            }
        }
        out.converged &= done;
    }
    out.fixed_point = fixed;
    if !out.converged {
        for l in 0..nl {
            bodies.v[f.bodies[l] as usize] = s.entry[l];
        }
        return out;
    }
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let u = rel(f, r, &s.v, bodies.v, c, k);
        let (p, _) = model_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], s.piv[c], s.anchor[c], s.sp[c]);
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

/// Row `i` (0 normal, 1 and 2 the box axes) of contact `k` in the frame `(n, t1, n × t1)`.
#[inline]
fn axis(n: Vec3, t1: Vec3, i: usize) -> Vec3 {
    match i {
        0 => n,
        1 => t1,
        _ => n.cross(t1),
    }
}

/// Bounds of row `i` of a contact with friction bound `lim`.
#[inline]
fn bounds(i: usize, lim: Real) -> (Real, Real) {
    if i == 0 { (0.0, Real::INFINITY) } else { (-lim, lim) }
}

/// `v = v* + M⁻¹ Gᵀ lambda` for the local bodies (`s.v`), from `s.lam`.
fn velocities(r: &ContactRows, isl: &[u32], f: &PrimalFactor, s: &mut PrimalScratch) {
    s.v.clone_from(&s.vstar);
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let l = s.lam[c];
        let p = l[0] * r.n[k] + l[1] * s.t1[c] + l[2] * r.n[k].cross(s.t1[c]);
        if f.lb[c] != NONE {
            s.v[f.lb[c] as usize] += r.wb[k] * p;
        }
        if f.la[c] != NONE {
            s.v[f.la[c] as usize] -= r.wa[k] * p;
        }
    }
}

/// One island's normal and box-friction impulses by **projected Newton on the dual**
/// (Bertsekas 1982, as `direct.rs` for the normals alone), the Newton step solved in body
/// space: per round the binding rows (at a bound and pushed into it) are fixed at their
/// bounds, the free rows are SPOOK's rows `G v + Sigma lambda = q` and the free set's
/// optimum is the minimum of the body-space quadratic `H = M + sum_F g gᵀ / Sigma`; then
/// a projected Armijo search on the dual objective `q(lambda) = ½ λᵀ (G M⁻¹ Gᵀ + Sigma) λ
/// - bᵀ λ`, which changes any number of bounds per round. `passes` Picard passes on the
/// Coulomb bounds.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_projected(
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
    let debug = std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500;
    s.v.clear();
    s.v.extend(f.bodies.iter().map(|&g| bodies.v[g as usize]));
    s.vstar.clone_from(&s.v);
    s.entry.clone_from(&s.v);
    s.lim.clear();
    s.t1.clear();
    s.sn.clear();
    s.st.clear();
    s.lam.clear();
    let mut scale: Real = 0.0;
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let n = r.n[k];
        let lt = r.lambda_t[k];
        let p = r.lambda_n[k] * n + lt;
        let (a, b) = (f.la[c], f.lb[c]);
        if b != NONE {
            s.vstar[b as usize] -= r.wb[k] * p;
        }
        if a != NONE {
            s.vstar[a as usize] += r.wa[k] * p;
        }
        let wsum = r.wa[k] + r.wb[k];
        s.sn.push(r.sigma[k].max(floor * wsum));
        s.st.push(std::env::var("PROBE_TFLOOR").map_or(floor, |v| v.parse().unwrap()) * wsum);
        let ln = r.lambda_n[k].max(0.0);
        let lim = if r.mu[k] > 0.0 { r.mu[k] * ln } else { 0.0 };
        s.lim.push(lim);
        let t1 = if lt.length() > 0.0 {
            lt.normalize()
        } else {
            n.any_orthonormal_pair().0
        };
        s.t1.push(t1);
        let t2 = n.cross(t1);
        s.lam.push([
            ln,
            lt.dot(t1).clamp(-lim, lim),
            lt.dot(t2).clamp(-lim, lim),
        ]);
        scale = scale.max(r.q[k].abs());
    }
    for v in &s.vstar {
        scale = scale.max(v.length());
    }
    let tol = TOL * scale + 1e-300;
    s.free.clear();
    s.free.resize(m, [true; 3]);
    s.beta.clear();
    s.beta.resize(m, 1.0);
    s.last.clear();
    s.last.resize(m, 0.0);
    let mut fixed = passes <= 1;
    for pass in 0..passes {
        if pass > 0 {
            let mut change: Real = 0.0;
            let mut top: Real = 0.0;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let target = if r.mu[k] > 0.0 { r.mu[k] * s.lam[c][0] } else { 0.0 };
                let step = target - s.lim[c];
                if step * s.last[c] < 0.0 {
                    s.beta[c] *= 0.5;
                }
                s.last[c] = step;
                let lim = s.lim[c] + s.beta[c] * step;
                change = change.max(step.abs());
                top = top.max(lim);
                s.lim[c] = lim;
                for i in 1..3 {
                    s.lam[c][i] = s.lam[c][i].clamp(-lim, lim);
                }
            }
            if debug {
                eprintln!("pn pass {pass}: bound change {change:.3e} of {top:.3e}, rounds so far {}", out.rounds);
            }
            if change <= FIXED_POINT_TOL * top {
                fixed = true;
                break;
            }
        }
        let mut done = false;
        let mut face_done = false;
        let mut prev_free_same = false;
        for _ in 0..max_rounds {
            velocities(r, isl, f, s);
            // Gradient of the dual per row, the epsilon-active set, the KKT residual.
            s.g.clear();
            let mut wmax: Real = 0.0;
            let mut lmax: Real = 0.0;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let n = r.n[k];
                let wsum = r.wa[k] + r.wb[k];
                let mut g = [0.0; 3];
                for (i, gi) in g.iter_mut().enumerate() {
                    let e = axis(n, s.t1[c], i);
                    let (sig, q) = if i == 0 { (s.sn[c], r.q[k]) } else { (s.st[c], 0.0) };
                    *gi = e.dot(u) + sig * s.lam[c][i] - q;
                    let (lo, hi) = bounds(i, s.lim[c]);
                    let l = s.lam[c][i];
                    let pg = l - (l - *gi / (wsum + sig)).clamp(lo, hi);
                    wmax = wmax.max(pg.abs());
                    lmax = lmax.max(l.abs());
                }
                s.g.push(g);
            }
            let eps = wmax.min(1e-3 * lmax);
            let mut kkt: Real = 0.0;
            let mut same = true;
            for c in 0..m {
                for i in 0..3 {
                    let (lo, hi) = bounds(i, s.lim[c]);
                    let (l, g) = (s.lam[c][i], s.g[c][i]);
                    let bind = lo == hi || (l <= lo + eps && g > 0.0) || (l >= hi - eps && g < 0.0);
                    same &= s.free[c][i] == !bind;
                    s.free[c][i] = !bind;
                    if !bind || (l != lo && l != hi) {
                        kkt = kkt.max(g.abs());
                    }
                }
            }
            if debug {
                let nf: usize = s.free.iter().map(|x| x.iter().filter(|&&b| b).count()).sum();
                eprintln!("  pn round: kkt {kkt:.3e} tol {tol:.1e} eps {eps:.2e} free {nf} same {same}");
            }
            if kkt <= tol || (face_done && same) {
                done = true;
                break;
            }
            let _ = prev_free_same;
            prev_free_same = same;
            out.rounds += 1;
            // The free set's optimum: H for the free rows, the binding rows at their bounds.
            f.h.val.fill(0.0);
            for l in 0..nl {
                let d = 1.0 / w[f.bodies[l] as usize];
                let p = f.nb_start[l];
                let pos = f.nb[p..f.nb_start[l + 1]]
                    .binary_search(&(l as u32))
                    .unwrap_or(0);
                for col in 0..3 {
                    let at = f.h.col_start[3 * l + col] + 3 * pos + col;
                    f.h.val[at] += d;
                }
            }
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let mut cm = [Vec3::ZERO; 3];
                for i in 0..3 {
                    if s.free[c][i] {
                        let e = axis(r.n[k], s.t1[c], i);
                        let sig = if i == 0 { s.sn[c] } else { s.st[c] };
                        cm[0] += e * (e.x / sig);
                        cm[1] += e * (e.y / sig);
                        cm[2] += e * (e.z / sig);
                    }
                }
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
            // Model impulses: free rows (q - e·u) / Sigma, binding rows at their bound.
            let model = |s: &PrimalScratch, c: usize, k: usize, u: Vec3| -> [Real; 3] {
                let mut z = [0.0; 3];
                for (i, zi) in z.iter_mut().enumerate() {
                    let e = axis(r.n[k], s.t1[c], i);
                    let (lo, hi) = bounds(i, s.lim[c]);
                    *zi = if s.free[c][i] {
                        let (sig, q) = if i == 0 { (s.sn[c], r.q[k]) } else { (s.st[c], 0.0) };
                        (q - e.dot(u)) / sig
                    } else if s.lam[c][i] - lo <= hi - s.lam[c][i] {
                        lo
                    } else {
                        hi
                    };
                }
                z
            };
            let mut res = Real::INFINITY;
            for _ in 0..REFINE {
                s.grad.clear();
                s.grad
                    .extend(s.v.iter().zip(&s.vstar).map(|(v, vs)| *v - *vs));
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let u = rel(f, r, &s.v, bodies.v, c, k);
                    let z = model(s, c, k, u);
                    let p = z[0] * r.n[k] + z[1] * s.t1[c] + z[2] * r.n[k].cross(s.t1[c]);
                    if f.lb[c] != NONE {
                        s.grad[f.lb[c] as usize] -= r.wb[k] * p;
                    }
                    if f.la[c] != NONE {
                        s.grad[f.la[c] as usize] += r.wa[k] * p;
                    }
                }
                let gm = s
                    .grad
                    .iter()
                    .map(|g| g.abs().max_element())
                    .fold(0.0, Real::max);
                if !(gm < 0.5 * res) {
                    break;
                }
                res = gm;
                s.x.clear();
                for l in 0..nl {
                    let mass = 1.0 / w[f.bodies[l] as usize];
                    let g = s.grad[l];
                    s.x.extend([-mass * g.x, -mass * g.y, -mass * g.z]);
                }
                f.ldl.solve(&mut s.x);
                for l in 0..nl {
                    s.v[l] += Vec3::new(s.x[3 * l], s.x[3 * l + 1], s.x[3 * l + 2]);
                }
            }
            // Direction d = z - lambda.
            s.dl.clear();
            let mut z_feasible = true;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let z = model(s, c, k, u);
                let mut d = [0.0; 3];
                for i in 0..3 {
                    d[i] = z[i] - s.lam[c][i];
                    let (lo, hi) = bounds(i, s.lim[c]);
                    z_feasible &= z[i] >= lo && z[i] <= hi;
                }
                s.dl.push(d);
            }
            // Projected Armijo search: lambda(alpha) = P(lambda + alpha d), first alpha =
            // 1, 1/2, ... with dq <= ARMIJO g·step, dq = g·step + ½ stepᵀ D step exactly.
            // Largest step along the ray that keeps the free rows feasible.
            let mut ray: Real = 1.0;
            for c in 0..m {
                for i in 0..3 {
                    let (lo, hi) = bounds(i, s.lim[c]);
                    let (l, d) = (s.lam[c][i], s.dl[c][i]);
                    if s.free[c][i] {
                        if d < 0.0 && l + d < lo {
                            ray = ray.min((l - lo) / -d);
                        } else if d > 0.0 && l + d > hi {
                            ray = ray.min((hi - l) / d);
                        }
                    }
                }
            }
            let mut alpha: Real = 1.0;
            let mut accepted = false;
            for t in 0..LINE_STEPS {
                let on_ray = t == 1 && ray > 0.0 && ray < 1.0;
                if t == 1 {
                    alpha = if on_ray { ray } else { 0.5 };
                } else if t == 2 {
                    alpha = 0.5;
                }
                let mut gs = 0.0;
                let mut sds = 0.0;
                s.grad.clear();
                s.grad.resize(nl, Vec3::ZERO);
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let mut st3 = [0.0; 3];
                    for i in 0..3 {
                        let (lo, hi) = bounds(i, s.lim[c]);
                        let l = s.lam[c][i];
                        st3[i] = (l + alpha * s.dl[c][i]).clamp(lo, hi) - l;
                        gs += s.g[c][i] * st3[i];
                        let sig = if i == 0 { s.sn[c] } else { s.st[c] };
                        sds += sig * st3[i] * st3[i];
                    }
                    let p = st3[0] * r.n[k] + st3[1] * s.t1[c] + st3[2] * r.n[k].cross(s.t1[c]);
                    // Net impulse per body (in grad, as a scratch).
                    if f.lb[c] != NONE {
                        s.grad[f.lb[c] as usize] += p;
                    }
                    if f.la[c] != NONE {
                        s.grad[f.la[c] as usize] -= p;
                    }
                }
                for l in 0..nl {
                    sds += w[f.bodies[l] as usize] * s.grad[l].length_squared();
                }
                if gs < 0.0 && gs + 0.5 * sds <= 1e-4 * gs {
                    accepted = true;
                    face_done = t == 0 && z_feasible;
                    for c in 0..m {
                        for i in 0..3 {
                            let (lo, hi) = bounds(i, s.lim[c]);
                            s.lam[c][i] = (s.lam[c][i] + alpha * s.dl[c][i]).clamp(lo, hi);
                        }
                    }
                    if debug {
                        eprintln!("    alpha {alpha:.3e} (trial {t}) dq {:.3e} z feasible {z_feasible}", gs + 0.5 * sds);
                    }
                    break;
                }
                if t >= 2 {
                    alpha *= 0.5;
                }
            }
            if !accepted {
                if debug {
                    eprintln!("    no descent: z feasible {z_feasible}");
                }
                done = z_feasible;
                break;
            }
        }
        out.converged &= done;
    }
    out.fixed_point = fixed;
    if !out.converged {
        for l in 0..nl {
            bodies.v[f.bodies[l] as usize] = s.entry[l];
        }
        return out;
    }
    velocities(r, isl, f, s);
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let l = s.lam[c];
        r.lambda_n[k] = l[0];
        r.lambda_t[k] = l[1] * s.t1[c] + l[2] * r.n[k].cross(s.t1[c]);
    }
    for l in 0..nl {
        bodies.v[f.bodies[l] as usize] = s.v[l];
    }
    out
}

/// CHKS smoothing of `max(z, 0)`: value and derivative.
#[inline]
fn smooth_pos(z: Real, k: Real) -> (Real, Real) {
    let s = (z * z + 4.0 * k * k).sqrt();
    if s == 0.0 {
        return (0.0, 0.5);
    }
    (0.5 * (z + s), 0.5 * (1.0 + z / s))
}

/// CHKS smoothing of `clamp(z, -l, l)`: value and derivative.
#[inline]
fn smooth_clamp(z: Real, l: Real, k: Real) -> (Real, Real) {
    let a = ((z + l) * (z + l) + 4.0 * k * k).sqrt();
    let b = ((z - l) * (z - l) + 4.0 * k * k).sqrt();
    let da = if a > 0.0 { (z + l) / a } else { 0.0 };
    let db = if b > 0.0 { (z - l) / b } else { 0.0 };
    (0.5 * (a - b), 0.5 * (da - db))
}

/// Smoothed impulse of contact `c` at `u` (box friction in `(n, t1, n × t1)`), and the
/// per-row slopes `dlambda/dz` (normal, t1, t2).
#[inline]
#[allow(clippy::too_many_arguments)]
fn smooth_impulse(r: &ContactRows, k: usize, u: Vec3, lim: Real, sn: Real, st: Real, t1: Vec3, kap: Real) -> (Vec3, [Real; 3]) {
    let n = r.n[k];
    let (ln, dn) = smooth_pos((r.q[k] - n.dot(u)) / sn, kap);
    let mut p = ln * n;
    let mut slope = [dn, 0.0, 0.0];
    if r.mu[k] > 0.0 && lim > 0.0 {
        for i in 1..3 {
            let t = axis(n, t1, i);
            let (l, d) = smooth_clamp(-t.dot(u) / st, lim, kap);
            p += l * t;
            slope[i] = d;
        }
    }
    (p, slope)
}

/// One island's normal and box-friction impulses by a **smoothing Newton method**: the
/// kinks of `max(z, 0)` and `clamp(z, -L, L)` smoothed (Chen–Harker–Kanzow–Smale) with a
/// width `kappa` that shrinks by 10 per level, each level solved by Newton's method with an
/// exact line search on the (now smooth, convex) body-space objective, warm-started from the
/// previous level; `passes` Picard passes on the Coulomb bounds.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_smoothed(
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
    let floor = floor.max(MIN_FLOOR);
    let debug = std::env::var("PROBE_DEBUG").is_ok() && isl.len() > 500;
    s.v.clear();
    s.v.extend(f.bodies.iter().map(|&g| bodies.v[g as usize]));
    s.vstar.clone_from(&s.v);
    s.entry.clone_from(&s.v);
    s.lim.clear();
    s.t1.clear();
    s.sn.clear();
    s.st.clear();
    let mut scale: Real = 0.0;
    let mut lam_scale: Real = 0.0;
    let mut wmax: Real = 0.0;
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let n = r.n[k];
        let lt = r.lambda_t[k];
        let p = r.lambda_n[k] * n + lt;
        let (a, b) = (f.la[c], f.lb[c]);
        if b != NONE {
            s.vstar[b as usize] -= r.wb[k] * p;
        }
        if a != NONE {
            s.vstar[a as usize] += r.wa[k] * p;
        }
        let wsum = r.wa[k] + r.wb[k];
        wmax = wmax.max(wsum);
        s.sn.push(r.sigma[k].max(floor * wsum));
        s.st.push(floor * wsum);
        let ln = r.lambda_n[k].max(0.0);
        s.lim.push(if r.mu[k] > 0.0 { r.mu[k] * ln } else { 0.0 });
        s.t1.push(if lt.length() > 0.0 {
            lt.normalize()
        } else {
            n.any_orthonormal_pair().0
        });
        scale = scale.max(r.q[k].abs());
        lam_scale = lam_scale.max(ln);
    }
    for (l, v) in s.vstar.iter().enumerate() {
        scale = scale.max(v.length());
        lam_scale = lam_scale.max(v.length() / w[f.bodies[l] as usize]);
    }
    let tol = TOL * scale + 1e-300;
    let k_start: Real = std::env::var("PROBE_K0").map_or(1e-2, |v| v.parse().unwrap());
    let k_end: Real = std::env::var("PROBE_KEND").map_or(1e-10, |v| v.parse().unwrap());
    s.beta.clear();
    s.beta.resize(isl.len(), 1.0);
    s.last.clear();
    s.last.resize(isl.len(), 0.0);
    let mut fixed = passes <= 1;
    for pass in 0..passes {
        if pass > 0 {
            let mut change: Real = 0.0;
            let mut top: Real = 0.0;
            for (c, &k) in isl.iter().enumerate() {
                let k = k as usize;
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let (p, _) = smooth_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], k_end * lam_scale);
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
            if debug {
                eprintln!("sm pass {pass}: bound change {change:.3e} of {top:.3e}, rounds so far {}", out.rounds);
            }
            if change <= FIXED_POINT_TOL * top {
                fixed = true;
                break;
            }
        }
        let mut kap_rel = if pass == 0 { k_start } else { k_start.min(std::env::var("PROBE_K1").map_or(1e-4, |v| v.parse().unwrap())) };
        let mut done = false;
        let mut rounds_left = max_rounds;
        loop {
            let kap = kap_rel * lam_scale;
            let last_level = kap_rel <= k_end * 1.0001;
            let level_tol = if last_level { tol } else { (kap * wmax).max(tol) };
            let mut level_done = false;
            let mut prev = Real::INFINITY;
            while rounds_left > 0 {
                s.grad.clear();
                s.grad
                    .extend(s.v.iter().zip(&s.vstar).map(|(v, vs)| *v - *vs));
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let u = rel(f, r, &s.v, bodies.v, c, k);
                    let (p, _) = smooth_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], kap);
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
                let stalled = gmax > 0.5 * prev && gmax <= ROUNDING_FLOOR * level_tol;
                prev = gmax;
                if gmax <= level_tol || stalled {
                    level_done = true;
                    break;
                }
                rounds_left -= 1;
                out.rounds += 1;
                f.h.val.fill(0.0);
                for l in 0..nl {
                    let d = 1.0 / w[f.bodies[l] as usize];
                    let p = f.nb_start[l];
                    let pos = f.nb[p..f.nb_start[l + 1]]
                        .binary_search(&(l as u32))
                        .unwrap_or(0);
                    for col in 0..3 {
                        let at = f.h.col_start[3 * l + col] + 3 * pos + col;
                        f.h.val[at] += d;
                    }
                }
                for (c, &k) in isl.iter().enumerate() {
                    let k = k as usize;
                    let u = rel(f, r, &s.v, bodies.v, c, k);
                    let (_, sl) = smooth_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], kap);
                    let mut cm = [Vec3::ZERO; 3];
                    for i in 0..3 {
                        if sl[i] > 0.0 {
                            let e = axis(r.n[k], s.t1[c], i);
                            let sig = if i == 0 { s.sn[c] } else { s.st[c] };
                            let a = sl[i] / sig;
                            cm[0] += e * (a * e.x);
                            cm[1] += e * (a * e.y);
                            cm[2] += e * (a * e.z);
                        }
                    }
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
                s.x.clear();
                for l in 0..nl {
                    let mass = 1.0 / w[f.bodies[l] as usize];
                    let g = s.grad[l];
                    s.x.extend([-mass * g.x, -mass * g.y, -mass * g.z]);
                }
                f.ldl.solve(&mut s.x);
                s.d.clear();
                s.d.extend((0..nl).map(|l| Vec3::new(s.x[3 * l], s.x[3 * l + 1], s.x[3 * l + 2])));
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
                        let da = if a == NONE { Vec3::ZERO } else { s.d[a as usize] };
                        let db = if b == NONE { Vec3::ZERO } else { s.d[b as usize] };
                        let du = db - da;
                        let u = rel(f, r, &s.v, bodies.v, c, k) + alpha * du;
                        let (p, sl) = smooth_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], kap);
                        g1 -= du.dot(p);
                        for i in 0..3 {
                            let e = axis(r.n[k], s.t1[c], i);
                            let sig = if i == 0 { s.sn[c] } else { s.st[c] };
                            let x = e.dot(du);
                            g2 += sl[i] * x * x / sig;
                        }
                    }
                    (g1, g2)
                };
                let (d0, _) = dphi(s, 0.0);
                if d0 >= 0.0 {
                    level_done = true;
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
                if debug {
                    eprintln!("  sm kappa {kap_rel:.0e} gmax {gmax:.3e} (tol {level_tol:.2e}) alpha {alpha:.3e}");
                }
                for l in 0..nl {
                    s.v[l] += alpha * s.d[l];
                }
            }
            if !level_done {
                break;
            }
            if last_level {
                done = true;
                break;
            }
            kap_rel = (kap_rel * 0.1).max(k_end);
        }
        out.converged &= done;
    }
    out.fixed_point = fixed;
    if !out.converged {
        for l in 0..nl {
            bodies.v[f.bodies[l] as usize] = s.entry[l];
        }
        return out;
    }
    let kap = k_end * lam_scale;
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let u = rel(f, r, &s.v, bodies.v, c, k);
        let (p, _) = smooth_impulse(r, k, u, s.lim[c], s.sn[c], s.st[c], s.t1[c], kap);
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
