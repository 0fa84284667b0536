//! Exact normal impulses of one island: the Schur complement of its normal rows in sparse
//! `L D Lᵀ`, complementarity by an active set.
//!
//! For the island's normal rows (local numbering `j`),
//!
//! ```text
//! D_jj = w_a + w_b + Sigma_j,      D_jl = sum_{s shared} w_s (J_j,s · J_l,s),   J_j,b = n_j, J_j,a = -n_j
//! b_j  = q_j - G_j v               (v without the island's normal impulses)
//! ```
//!
//! and the contact conditions are the linear complementarity problem
//! `0 <= lambda ⟂ D lambda - b >= 0`, the optimality conditions of the bound-constrained
//! convex quadratic program `min q(λ) = ½ λᵀ D λ - bᵀ λ, λ >= 0` (`D` is positive definite
//! with the compliance floor). It is solved by **projected Newton** (D. P. Bertsekas,
//! *Projected Newton methods for optimization problems with simple constraints*, SIAM J.
//! Control Optim. 20(2), 1982), which changes any number of bounds per round, where the primal
//! active-set method (Nocedal & Wright §16.5) changes one at a time and needed up to 169
//! factorisations in one step of a 2 400-row pile island:
//!
//! 1. start from the feasible `λ` of the last step (or of the previous call);
//! 2. gradient `g = D λ - b`; the **binding** rows `λ_j = 0, g_j >= 0` are fixed, the others
//!    form the free set `F`; if `|g_j| <= tol` on `F`, `λ` solves the LCP (KKT) — stop;
//! 3. factor `D` with the binding rows replaced by the identity (same pattern, so the
//!    symbolic analysis stands; no factorisation when `F` is the set factored last) and solve
//!    for the free set's optimum `z`; direction `d = z - λ` on `F`, 0 elsewhere;
//! 4. projected search `λ(α) = max(λ + α d, 0)`, `α = 1, ½, ¼, …` until the Armijo condition
//!    `q(λ(α)) - q(λ) <= 1e-4 gᵀ s` holds, `s = λ(α) - λ`, with the change of `q` computed
//!    exactly as `gᵀ s + ½ sᵀ D s` (no cancellation near the optimum); go to 2.
//!
//! `q` decreases strictly every round, so the method cannot cycle; on the face of the
//! solution step 3 lands on it (`α = 1`), so a warm start from last step's multipliers with
//! an unchanged contact pattern converges in one round with the cached factor.
//!
//! An island that has not settled after `max_rounds` rounds keeps its feasible `λ` and is
//! handed to projected Gauss–Seidel, which converges from there.

use vsim_math::{Real, Vec3};

use super::pgs::apply_normal;
use super::rows::{ContactBodies, ContactRows};
use super::sparse::{SparseLdl, SymCsc};

/// The cached analysis of one island pattern.
#[derive(Clone, Debug, Default)]
pub(crate) struct IslandFactor {
    /// `(a, b)` of each row, in island order: the pattern the analysis is valid for.
    key: Vec<[u32; 2]>,
    a: SymCsc,
    ldl: SparseLdl,
    /// Active set of the last factorisation, valid while `factored` (values unchanged since).
    factored_active: Vec<bool>,
    factored: bool,
    /// This pattern needed the compliance floor (an exact solve stalled or met a dependent
    /// row); kept until the pattern changes.
    pub floored: bool,
    /// `key` and `floored` were restored from a saved solver ([`super::SolverMemory`]) without
    /// the analysis: the next solve analyses the pattern but keeps `floored`.
    pub restored: bool,
}

impl IslandFactor {
    /// The row pattern `(a, b)` the cached analysis is for.
    pub fn pattern(&self) -> &[[u32; 2]] {
        &self.key
    }

    /// Whether the cached pattern is the rows `isl` (the same body pairs in the same order).
    pub fn matches(&self, r: &ContactRows, isl: &[u32]) -> bool {
        self.key.len() == isl.len()
            && isl
                .iter()
                .zip(&self.key)
                .all(|(&k, key)| *key == [r.a[k as usize], r.b[k as usize]])
    }

    /// A factor that remembers `pattern` as floored; analysed at its next solve.
    pub fn restored(pattern: &[[u32; 2]]) -> Self {
        Self {
            key: pattern.to_vec(),
            floored: true,
            restored: true,
            ..Self::default()
        }
    }

    /// The counted `(F, nnz(L))` of the cached analysis (multiply–adds of one factorisation,
    /// entries of `L`) if it is the analysis of the rows `isl`, else `None`.
    pub fn counted(&self, r: &ContactRows, isl: &[u32]) -> Option<(usize, usize)> {
        (!self.restored && self.ldl.order() == isl.len() && self.matches(r, isl))
            .then(|| (self.ldl.factor_flops(), self.ldl.factor_nnz()))
    }

    /// Forgets the cached pattern, keeping the buffers; with `Some(pattern)`, remembers it as
    /// floored, to be analysed at the next solve (as [`IslandFactor::restored`]).
    pub fn reset(&mut self, floored: Option<&[[u32; 2]]>) {
        self.key.clear();
        if let Some(p) = floored {
            self.key.extend_from_slice(p);
        }
        self.floored = floored.is_some();
        self.restored = floored.is_some();
        self.factored = false;
    }

    /// Reserves the buffers for chain islands of up to `rows` rows (`D` tridiagonal: at most
    /// three entries a column, `rows - 1` in `L`).
    pub fn reserve_chain(&mut self, rows: usize) {
        self.key.reserve(rows);
        self.a.col_start.reserve(rows + 1);
        self.a.row_idx.reserve(3 * rows);
        self.a.val.reserve(3 * rows);
        self.factored_active.reserve(rows);
        self.ldl.reserve(rows, rows, 2);
    }

    /// Nonzeros of `L`.
    pub fn factor_nnz(&self) -> usize {
        self.ldl.factor_nnz()
    }

    /// The analysed matrix.
    pub fn matrix(&self) -> &SymCsc {
        &self.a
    }
}

/// Working buffers shared by every island's solve.
#[derive(Clone, Debug, Default)]
pub(crate) struct DirectScratch {
    local: Vec<u32>,
    body_start: Vec<usize>,
    body_rows: Vec<u32>,
    cursor: Vec<usize>,
    mark: Vec<u32>,
    bodies: Vec<u32>,
    b: Vec<Real>,
    x: Vec<Real>,
    y: Vec<Real>,
    active: Vec<bool>,
    lam: Vec<Real>,
    g: Vec<Real>,
    d: Vec<Real>,
    ds: Vec<Real>,
    dinv: Vec<Real>,
    held: Vec<bool>,
}

impl DirectScratch {
    /// Reserves the buffers for `bodies` bodies and direct islands of up to `rows` rows.
    pub fn reserve(&mut self, bodies: usize, rows: usize) {
        self.local.reserve(bodies);
        let nl = bodies.min(2 * rows);
        self.body_start.reserve(nl + 1);
        self.body_rows.reserve(2 * rows);
        self.cursor.reserve(nl);
        self.bodies.reserve(nl);
        self.mark.reserve(rows);
        for v in [
            &mut self.b,
            &mut self.x,
            &mut self.y,
            &mut self.lam,
            &mut self.g,
            &mut self.d,
            &mut self.ds,
            &mut self.dinv,
        ] {
            v.reserve(rows);
        }
        self.active.reserve(rows);
        self.held.reserve(rows);
    }
}

/// How one normal solve runs: with `refill`, the pattern is checked (re-analysed if changed)
/// and `D` refilled with the compliance `floor`; at most `max_rounds` active-set rounds.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Attempt {
    pub refill: bool,
    pub floor: Real,
    pub max_rounds: u32,
}

/// What one island's direct solve did.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DirectOutcome {
    pub analysed: bool,
    pub factorisations: u32,
    /// Newton rounds (each one solve with the factor of its free set).
    pub rounds: u32,
    pub converged: bool,
    pub dependent: usize,
}

const NONE: u32 = u32::MAX;
/// Sufficient-decrease constant of the projected search.
const ARMIJO: Real = 1e-4;
/// Largest epsilon of the epsilon-active set, relative to the largest multiplier.
const EPS_ACTIVE: Real = 1e-3;
/// Halvings of the projected search before a round gives up.
const LINE_SEARCH_STEPS: u32 = 40;

#[inline]
fn jac(r: &ContactRows, k: usize, body: u32) -> Vec3 {
    if body == r.b[k] { r.n[k] } else { -r.n[k] }
}

impl IslandFactor {
    /// Rebuilds the pattern of `D` and the symbolic analysis if the island's rows differ from
    /// the cached ones; returns whether it did.
    fn ensure_pattern(
        &mut self,
        r: &ContactRows,
        w: &[Real],
        isl: &[u32],
        s: &mut DirectScratch,
    ) -> bool {
        let same = self.matches(r, isl);
        if same && !self.restored {
            return false;
        }
        if !same {
            self.floored = false;
        }
        self.restored = false;
        self.key.clear();
        self.key
            .extend(isl.iter().map(|&k| [r.a[k as usize], r.b[k as usize]]));
        let m = isl.len();
        // Local dynamic bodies and their rows (CSR).
        let nb = w.len();
        s.local.clear();
        s.local.resize(nb, NONE);
        s.bodies.clear();
        for &k in isl {
            for body in [r.a[k as usize], r.b[k as usize]] {
                if w[body as usize] > 0.0 && s.local[body as usize] == NONE {
                    s.local[body as usize] = s.bodies.len() as u32;
                    s.bodies.push(body);
                }
            }
        }
        let nl = s.bodies.len();
        s.body_start.clear();
        s.body_start.resize(nl + 1, 0);
        for &k in isl {
            for body in [r.a[k as usize], r.b[k as usize]] {
                if w[body as usize] > 0.0 {
                    s.body_start[s.local[body as usize] as usize + 1] += 1;
                }
            }
        }
        for i in 0..nl {
            s.body_start[i + 1] += s.body_start[i];
        }
        s.body_rows.clear();
        s.body_rows.resize(s.body_start[nl], 0);
        s.cursor.clear();
        s.cursor.extend_from_slice(&s.body_start[..nl]);
        for (j, &k) in isl.iter().enumerate() {
            for body in [r.a[k as usize], r.b[k as usize]] {
                if w[body as usize] > 0.0 {
                    let l = s.local[body as usize] as usize;
                    s.body_rows[s.cursor[l]] = j as u32;
                    s.cursor[l] += 1;
                }
            }
        }
        // Pattern of D: rows sharing a dynamic body, and the diagonal.
        let a = &mut self.a;
        a.n = m;
        a.col_start.clear();
        a.col_start.push(0);
        a.row_idx.clear();
        s.mark.clear();
        s.mark.resize(m, NONE);
        for (j, &k) in isl.iter().enumerate() {
            let c0 = a.row_idx.len();
            a.row_idx.push(j as u32);
            s.mark[j] = j as u32;
            for body in [r.a[k as usize], r.b[k as usize]] {
                if w[body as usize] > 0.0 {
                    let l = s.local[body as usize] as usize;
                    for &i in &s.body_rows[s.body_start[l]..s.body_start[l + 1]] {
                        if s.mark[i as usize] != j as u32 {
                            s.mark[i as usize] = j as u32;
                            a.row_idx.push(i);
                        }
                    }
                }
            }
            a.row_idx[c0..].sort_unstable();
            a.col_start.push(a.row_idx.len());
        }
        a.val.clear();
        a.val.resize(a.row_idx.len(), 0.0);
        self.ldl.analyse(a);
        true
    }

    /// Fills the values of `D` from the rows' normals and inverse masses.
    fn fill(&mut self, r: &ContactRows, w: &[Real], isl: &[u32], floor: Real) {
        let a = &mut self.a;
        for j in 0..a.n {
            let kj = isl[j] as usize;
            for p in a.col_start[j]..a.col_start[j + 1] {
                let i = a.row_idx[p] as usize;
                let ki = isl[i] as usize;
                a.val[p] = if i == j {
                    let wsum = r.wa[kj] + r.wb[kj];
                    wsum + r.sigma[kj].max(floor * wsum)
                } else {
                    let mut s = 0.0;
                    for body in [r.a[kj], r.b[kj]] {
                        if w[body as usize] > 0.0 && (body == r.a[ki] || body == r.b[ki]) {
                            s += w[body as usize] * jac(r, kj, body).dot(jac(r, ki, body));
                        }
                    }
                    s
                };
            }
        }
        self.factored = false;
    }

    fn factor_for(&mut self, active: &[bool]) -> usize {
        if self.is_factored_for(active) {
            return self.ldl.dependent;
        }
        let dep = self.ldl.factor(&self.a, active);
        self.factored_active.clear();
        self.factored_active.extend_from_slice(active);
        self.factored = true;
        dep
    }

    fn is_factored_for(&self, active: &[bool]) -> bool {
        self.factored && self.factored_active == active
    }
}

/// Solves the normal rows `isl` of one island exactly (module docs). With `refill`, the
/// pattern is checked (re-analysed if changed) and the values of `D` are recomputed; without
/// it the factor of the previous call on the same island is reused (only the right-hand side
/// changed, e.g. after friction sweeps).
pub(crate) fn solve_normals(
    r: &mut ContactRows,
    bodies: &mut ContactBodies<'_>,
    isl: &[u32],
    f: &mut IslandFactor,
    s: &mut DirectScratch,
    how: Attempt,
) -> DirectOutcome {
    let Attempt {
        refill,
        floor,
        max_rounds,
    } = how;
    let mut out = DirectOutcome::default();
    if refill {
        out.analysed = f.ensure_pattern(r, bodies.inv_mass, isl, s);
        f.fill(r, bodies.inv_mass, isl, floor);
    }
    let m = isl.len();
    // Remove the island's normal impulses: v becomes M⁻¹ p plus friction and other rows.
    s.b.clear();
    s.b.resize(m, 0.0);
    for &k in isl {
        let k = k as usize;
        apply_normal(r, bodies.v, k, -r.lambda_n[k]);
    }
    let mut scale: Real = 0.0;
    for (j, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let (a, b) = (r.a[k] as usize, r.b[k] as usize);
        s.b[j] = r.q[k] - r.n[k].dot(bodies.v[b] - bodies.v[a]);
        scale = scale.max(s.b[j].abs());
    }
    // Feasible start: the given impulses (last step's, or the previous call's).
    s.lam.clear();
    s.active.clear();
    for &k in isl {
        let l = r.lambda_n[k as usize].max(0.0);
        s.lam.push(if l.is_finite() { l } else { 0.0 });
        s.active.push(l > 0.0);
    }
    let tol = 1e-10 * scale + 1e-300;
    for v in [
        &mut s.x,
        &mut s.y,
        &mut s.g,
        &mut s.d,
        &mut s.ds,
        &mut s.dinv,
    ] {
        v.clear();
        v.resize(m, 0.0);
    }
    s.held.clear();
    s.held.resize(m, false);
    for j in 0..m {
        let d = f.a.diag(j);
        s.dinv[j] = if d > 0.0 { 1.0 / d } else { 0.0 };
    }
    // Projected Newton (module docs): per round, the gradient, the KKT test, the free set,
    // one factorisation (skipped when the free set is the factored one), the Newton step on
    // the free set, a projected Armijo search.
    f.a.mul(&s.lam, &mut s.y);
    let mut face_done = false;
    for _ in 0..max_rounds {
        for j in 0..m {
            s.g[j] = s.y[j] - s.b[j];
        }
        // Binding rows leave the free set: at (or, Bertsekas's epsilon-active set, within
        // `eps` of) the bound and pushed into it. `eps` shrinks with the projected-gradient
        // residual, so near the solution only rows at 0 bind.
        let mut kkt: Real = 0.0;
        let mut lam_max: Real = 0.0;
        let mut w: Real = 0.0;
        for j in 0..m {
            lam_max = lam_max.max(s.lam[j]);
            w = w.max(s.lam[j] - (s.lam[j] - s.g[j] * s.dinv[j]).max(0.0));
        }
        let eps = w.min(EPS_ACTIVE * lam_max);
        for j in 0..m {
            let bind = (s.lam[j] <= eps && s.g[j] >= 0.0) || s.held[j];
            s.active[j] = !bind;
            if bind {
                if s.lam[j] > 0.0 {
                    kkt = kkt.max(s.g[j]);
                }
            } else {
                kkt = kkt.max(s.g[j].abs());
            }
        }
        // Converged: the KKT test, or (the rounding floor of an ill-conditioned `D`, where
        // the residual stalls above `tol`) the last round took the full Newton step to a
        // nonnegative optimum of this same free set.
        if kkt <= tol || (face_done && f.is_factored_for(&s.active)) {
            out.converged = true;
            break;
        }
        out.rounds += 1;
        let fresh = !f.is_factored_for(&s.active);
        out.dependent = f.factor_for(&s.active);
        out.factorisations += u32::from(fresh);
        for j in 0..m {
            s.x[j] = if s.active[j] { s.b[j] } else { 0.0 };
        }
        f.ldl.solve(&mut s.x);
        // Newton direction on the free set (z - lambda), nothing on the binding rows.
        // (Binding rows go to 0 at alpha = 1, where the free set's optimum assumes them.)
        let mut z_feasible = true;
        for j in 0..m {
            s.d[j] = s.x[j] - s.lam[j];
            z_feasible &= !s.active[j] || s.x[j] >= 0.0;
        }
        // Projected search: lambda(alpha) = max(lambda + alpha d, 0); accept the first
        // alpha = 1, 1/2, ... with q(lambda(alpha)) - q(lambda) <= ARMIJO g·s, the change of
        // q computed exactly as g·s + s·D s / 2 (no cancellation near the optimum).
        // Largest step along the ray that stays feasible (the free rows that decrease stop
        // at 0; the binding rows reach 0 at alpha = 1 exactly).
        let mut ray: Real = 1.0;
        for j in 0..m {
            if s.active[j] && s.d[j] < 0.0 {
                ray = ray.min(s.lam[j] / -s.d[j]);
            }
        }
        // Degenerate ray (a free row at 0 that the Newton step drives negative): those rows
        // are held at 0 and the round is solved again without them, before any projected
        // step is tried (the primal active-set drop, all blockers at once); held rows are
        // released by the next step taken.
        if ray <= 0.0 {
            let mut held = false;
            for j in 0..m {
                if s.active[j] && s.lam[j] <= 0.0 && s.d[j] < 0.0 {
                    s.held[j] = true;
                    held = true;
                }
            }
            if held {
                continue;
            }
        }
        // Trial steps, first accepted wins: the full projected step (any number of bounds at
        // once); the feasible part of the ray (the primal active-set step, when projection
        // bends the arc away from descent, as it does on badly conditioned islands);
        // then the projected arc halved.
        let mut alpha: Real = 1.0;
        let mut accepted = false;
        for t in 0..LINE_SEARCH_STEPS {
            let on_ray = t == 1;
            if on_ray {
                if ray <= 0.0 {
                    alpha = 0.5;
                    continue;
                }
                alpha = ray;
            } else if t == 2 {
                alpha = 0.5;
            }
            for j in 0..m {
                s.x[j] = if on_ray {
                    (alpha * s.d[j]).max(-s.lam[j])
                } else {
                    (s.lam[j] + alpha * s.d[j]).max(0.0) - s.lam[j]
                };
            }
            f.a.mul(&s.x, &mut s.ds);
            let (mut gs, mut sds) = (0.0, 0.0);
            for j in 0..m {
                gs += s.g[j] * s.x[j];
                sds += s.x[j] * s.ds[j];
            }
            if gs < 0.0 && gs + 0.5 * sds <= ARMIJO * gs {
                accepted = true;
                face_done = t == 0 && z_feasible;
                break;
            }
            if t >= 2 {
                alpha *= 0.5;
            }
        }
        if !accepted {
            // No descent left along the Newton arc: the rounding floor of this factor, the
            // solution if the free set's optimum is nonnegative.
            out.converged = z_feasible;
            break;
        }
        s.held.fill(false);
        for j in 0..m {
            s.lam[j] += s.x[j];
            if s.lam[j] < 0.0 {
                s.lam[j] = 0.0;
            }
            s.y[j] += s.ds[j];
        }
        // Refresh D lambda now and then against drift of the incremental update.
        if out.rounds % 8 == 0 {
            f.a.mul(&s.lam, &mut s.y);
        }
    }
    for (j, &k) in isl.iter().enumerate() {
        let k = k as usize;
        let lam = if s.lam[j].is_finite() { s.lam[j] } else { 0.0 };
        r.lambda_n[k] = lam;
        apply_normal(r, bodies.v, k, lam);
    }
    out
}
