//! Static-friction anchors: an active set on friction in the exact body-space solve of one
//! island (bodies without rotation).
//!
//! # The method
//!
//! Every contact `c` (normal `n`, relative velocity `u = v_b - v_a`, SPOOK right-hand side
//! `q`, compliances `Sigma_n = max(Sigma, floor (w_a + w_b))`, `Sigma_t = floor (w_a + w_b)`)
//! is in one of three sets:
//!
//! ```text
//! separated:  lambda_n = 0,                         lambda_t = 0
//! sticking:   lambda_n = (q - n·u) / Sigma_n,        lambda_t = -(I - n nᵀ) u / Sigma_t
//!             (the normal and both tangent rows are equality rows: an "anchor")
//! sliding:    lambda_n = (q - n·u) / Sigma_n,        lambda_t = f_c = mu lambda_n' t̂
//!             (a fixed impulse along t̂, bounded by the last solve's lambda_n')
//! ```
//!
//! With the sets fixed, the island's velocities solve one linear system in body space (3
//! unknowns a body, the factor and ordering of [`super::primal`]):
//!
//! ```text
//! (M + sum_c G_cᵀ C_c G_c) v = M v* + sum_c G_cᵀ (n q / Sigma_n + f_c),
//! C_c = n nᵀ / Sigma_n + [sticking] (I - n nᵀ) / Sigma_t
//! ```
//!
//! (`v*` the velocities without the island's impulses, `G_c v = v_b - v_a`). A statically
//! indeterminate pile (more sticking rows than body unknowns) is no obstacle: the compliances
//! share the load, and `M + ...` is positive definite. After each solve the sets are
//! re-classified, all at once:
//!
//! - a normal row with `lambda_n < 0` separates; a separated one with `q - n·u > 0` (it
//!   would penetrate) becomes active and sticking;
//! - a sticking contact with `|lambda_t| > mu lambda_n` slides along `t̂ = lambda_t/|lambda_t|`;
//! - a sliding contact whose tangential velocity does not oppose its friction
//!   (`u_t · t̂ >= 0`, friction would drive it) sticks again; the others take
//!   `t̂ = -u_t/|u_t|` and the bound `mu lambda_n` of this solve.
//!
//! The solve ends when no contact changed its set and no sliding impulse moved by more than
//! `1e-6` of its bound: the impulses then satisfy SPOOK's rows where they are equalities,
//! `lambda_n >= 0`, `|lambda_t| <= mu lambda_n` (up to that tolerance) and Coulomb's
//! maximal-dissipation direction on the sliding ones. The sets start as sticking wherever the
//! normal row is active (a resting pile mostly sticks; the previous step's sliding contacts
//! are re-found in the first round). An island whose sets still change after the round cap
//! (the set cycles) is restored to its entry state and reported unconverged; the caller then
//! uses the split solve (exact normals, Gauss–Seidel friction).
//!
//! `Sigma_t = floor (w_a + w_b)` is the only softening of a sticking contact: its creep is
//! `Sigma_t |lambda_t|` per unit time, ~1.7e-6 m/s under a 1000x sphere of the 1000-sphere
//! pile at the floor 1e-8 (0.07 % of its radius in 60 s).

use vsim_math::{Real, Vec3};

use super::primal::{NONE, PrimalFactor, PrimalScratch};
use super::rows::{ContactBodies, ContactRows};

/// Relative tolerance of the sliding impulses' fixed point.
const SLIDE_TOL: Real = 1e-6;
/// Relative margin of the Coulomb test of a sticking contact (rounding of `lambda_t`).
const CONE_TOL: Real = 1e-9;

const SEPARATED: u8 = 0;
const STICKING: u8 = 1;
const SLIDING: u8 = 2;

/// Working buffers of the anchor solve.
#[derive(Clone, Debug, Default)]
pub(crate) struct AnchorScratch {
    vstar: Vec<Vec3>,
    entry: Vec<Vec3>,
    v: Vec<Vec3>,
    x: Vec<Real>,
    sn: Vec<Real>,
    st: Vec<Real>,
    /// Per contact: `SEPARATED`, `STICKING` or `SLIDING`.
    set: Vec<u8>,
    /// Per contact: the sliding impulse `f_c` (on `b`).
    slide: Vec<Vec3>,
}

/// What one island's anchor solve did.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct AnchorOutcome {
    pub analysed: bool,
    pub factorisations: u32,
    pub rounds: u32,
    pub converged: bool,
    /// Contacts sticking and sliding at the end.
    pub sticking: usize,
    pub sliding: usize,
}

/// Relative velocity `v_b - v_a` of contact `c` (row `k`).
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

/// `C_c` (three columns) of a contact in set `set`.
#[inline]
fn contact_matrix(n: Vec3, set: u8, sn: Real, st: Real) -> [Vec3; 3] {
    let mut c = [Vec3::ZERO; 3];
    if set == SEPARATED {
        return c;
    }
    let mut s_nn = 1.0 / sn;
    if set == STICKING {
        // n nᵀ / sn + (I - n nᵀ) / st
        s_nn -= 1.0 / st;
        for (i, ci) in c.iter_mut().enumerate() {
            ci[i] = 1.0 / st;
        }
    }
    c[0] += n * (s_nn * n.x);
    c[1] += n * (s_nn * n.y);
    c[2] += n * (s_nn * n.z);
    c
}

/// `C_c x` for the columns `c`.
#[inline]
fn apply(c: &[Vec3; 3], x: Vec3) -> Vec3 {
    c[0] * x.x + c[1] * x.y + c[2] * x.z
}

/// One island's normal and friction impulses by static-friction anchors (module docs):
/// at most `max_rounds` solves. `floor` is the relative compliance floor.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve(
    r: &mut ContactRows,
    bodies: &mut ContactBodies<'_>,
    isl: &[u32],
    f: &mut PrimalFactor,
    ps: &mut PrimalScratch,
    s: &mut AnchorScratch,
    floor: Real,
    max_rounds: u32,
) -> AnchorOutcome {
    let w = bodies.inv_mass;
    let mut out = AnchorOutcome {
        analysed: f.ensure_pattern(r, w, isl, ps),
        ..AnchorOutcome::default()
    };
    let nl = f.bodies.len();
    let floor = floor.max(super::primal::MIN_FLOOR);
    s.v.clear();
    s.v.extend(f.bodies.iter().map(|&g| bodies.v[g as usize]));
    s.vstar.clone_from(&s.v);
    s.entry.clone_from(&s.v);
    s.sn.clear();
    s.st.clear();
    s.set.clear();
    s.slide.clear();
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
        s.slide.push(Vec3::ZERO);
    }
    // Initial sets: active where the warm start pushes or the entry velocity penetrates;
    // sticking where active and rough.
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let u = rel(f, r, &s.entry, bodies.v, c, k);
        let active = r.lambda_n[k] > 0.0 || r.q[k] - r.n[k].dot(u) > 0.0;
        s.set.push(if !active {
            SEPARATED
        } else if r.mu[k] > 0.0 {
            STICKING
        } else {
            SLIDING
        });
    }
    let mut converged = false;
    for _ in 0..max_rounds {
        out.rounds += 1;
        // Assemble H = M + sum G_cᵀ C_c G_c and the right-hand side M v* + sum G_cᵀ g_c.
        f.h.val.fill(0.0);
        s.x.clear();
        for l in 0..nl {
            let d = 1.0 / w[f.bodies[l] as usize];
            let pos = f.nb[f.nb_start[l]..f.nb_start[l + 1]]
                .binary_search(&(l as u32))
                .unwrap_or(0);
            for col in 0..3 {
                let at = f.h.col_start[3 * l + col] + 3 * pos + col;
                f.h.val[at] += d;
            }
            let p = d * s.vstar[l];
            s.x.extend([p.x, p.y, p.z]);
        }
        for (c, &k) in isl.iter().enumerate() {
            let set = s.set[c];
            if set == SEPARATED {
                continue;
            }
            let k = k as usize;
            let n = r.n[k];
            let cm = contact_matrix(n, set, s.sn[c], s.st[c]);
            let mut g = n * (r.q[k] / s.sn[c]);
            if set == SLIDING {
                g += s.slide[c];
            }
            let (a, b) = (f.la[c], f.lb[c]);
            // A static partner's velocity is known: its part of C u moves to the right.
            if a == NONE {
                g += apply(&cm, bodies.v[r.a[k] as usize]);
            }
            if b == NONE {
                g -= apply(&cm, bodies.v[r.b[k] as usize]);
            }
            if b != NONE {
                f.add_block(b, f.pbb[c], &cm, 1.0);
                let bi = 3 * b as usize;
                s.x[bi] += g.x;
                s.x[bi + 1] += g.y;
                s.x[bi + 2] += g.z;
            }
            if a != NONE {
                f.add_block(a, f.paa[c], &cm, 1.0);
                let ai = 3 * a as usize;
                s.x[ai] -= g.x;
                s.x[ai + 1] -= g.y;
                s.x[ai + 2] -= g.z;
            }
            if a != NONE && b != NONE {
                f.add_block(b, f.pab[c], &cm, -1.0);
                f.add_block(a, f.pba[c], &cm, -1.0);
            }
        }
        f.ldl.factor(&f.h, &f.all);
        out.factorisations += 1;
        f.ldl.solve(&mut s.x);
        for l in 0..nl {
            s.v[l] = Vec3::new(s.x[3 * l], s.x[3 * l + 1], s.x[3 * l + 2]);
        }
        // Re-classify.
        let mut changes = 0usize;
        let mut moved = false;
        for (c, &k) in isl.iter().enumerate() {
            let k = k as usize;
            let n = r.n[k];
            let u = rel(f, r, &s.v, bodies.v, c, k);
            let un = n.dot(u);
            let zn = (r.q[k] - un) / s.sn[c];
            let set = s.set[c];
            if set == SEPARATED {
                if zn > 0.0 {
                    s.set[c] = if r.mu[k] > 0.0 { STICKING } else { SLIDING };
                    s.slide[c] = Vec3::ZERO;
                    changes += 1;
                }
                continue;
            }
            if zn < 0.0 {
                s.set[c] = SEPARATED;
                s.slide[c] = Vec3::ZERO;
                changes += 1;
                continue;
            }
            if r.mu[k] <= 0.0 {
                continue;
            }
            let lim = r.mu[k] * zn;
            let ut = u - un * n;
            if set == STICKING {
                let lt = -ut / s.st[c];
                let len = lt.length();
                if len > lim * (1.0 + CONE_TOL) {
                    s.set[c] = SLIDING;
                    s.slide[c] = lt * (lim / len);
                    changes += 1;
                }
            } else {
                let old = s.slide[c];
                let len = ut.length();
                if len == 0.0 || ut.dot(old) > 0.0 {
                    s.set[c] = STICKING;
                    changes += 1;
                } else {
                    let new = ut * (-lim / len);
                    moved |= (new - old).length() > SLIDE_TOL * lim.max(old.length());
                    s.slide[c] = new;
                }
            }
        }
        if changes == 0 && !moved {
            converged = true;
            break;
        }
    }
    out.converged = converged;
    if !converged {
        for l in 0..nl {
            bodies.v[f.bodies[l] as usize] = s.entry[l];
        }
        return out;
    }
    // Impulses of the final sets at the final velocities; velocities rebuilt from them.
    for (c, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let n = r.n[k];
        let (mut ln, mut lt) = (0.0, Vec3::ZERO);
        match s.set[c] {
            STICKING => {
                let u = rel(f, r, &s.v, bodies.v, c, k);
                let un = n.dot(u);
                ln = ((r.q[k] - un) / s.sn[c]).max(0.0);
                lt = -(u - un * n) / s.st[c];
                out.sticking += 1;
            }
            SLIDING => {
                let u = rel(f, r, &s.v, bodies.v, c, k);
                ln = ((r.q[k] - n.dot(u)) / s.sn[c]).max(0.0);
                lt = s.slide[c];
                out.sliding += usize::from(r.mu[k] > 0.0);
            }
            _ => {}
        }
        r.lambda_n[k] = ln;
        r.lambda_t[k] = lt - n * n.dot(lt);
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
