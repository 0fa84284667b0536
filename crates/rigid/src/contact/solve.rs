//! The contact solve of one substep: the contacts become `vsim-spook-solver` contact rows,
//! the solver's [`ContactSolver`](vsim_spook_solver::ContactSolver) solves them, the impulses
//! are kept for the next warm start, the spheres are integrated.

use vsim_math::{PhaseClock, Quat, Real, Vec3};
use vsim_spook_solver::{
    ContactBodies, ContactRow, ContactRows, ContactSettings, SpookParams, contact_rhs,
};

use crate::{RigidError, RigidSpheres};

/// Whether a touching e = 0 impact gets its target `G v = 0` (always, but for the mutant
/// `inelastic_target_off`).
#[inline]
pub(super) fn inelastic_target() -> bool {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("inelastic_target_off") {
        return false;
    }
    true
}

impl RigidSpheres {
    /// Solve phase of a substep of length `h` (after [`narrow_phase`](Self::narrow_phase)).
    ///
    /// 1. External impulse: `v* = v + h g` (`M^-1 p`, docs/physics.md#schur-complement).
    /// 2. Impacts in time order ([`impacts`](Self::impacts), module `impacts`): each contact
    ///    whose free motion meets faster than `restitution_threshold` within the substep gets
    ///    Newton's `e u` at its time of impact (simultaneous impacts together, never an energy
    ///    gain), the positions corrected for the impulses' times, the touched contacts
    ///    refreshed.
    /// 3. Rows (SPOOK, docs/physics.md#spook-parameters, #contact-rows): the normal row
    ///    of a touching or penetrating contact (`gap <= 0`) is `G v + Sigma lambda = q` with
    ///    `q = -a gap + b G v0` ([`SpookParams`] with `d = relaxation`,
    ///    `eps = compliance`), `lambda_n >= 0`; a speculative row (`gap > 0`) has
    ///    `q = -gap / h` (the gap may close within the step, not more). The friction block
    ///    of a contact is the tangential relative velocity `u_t = 0` with the impulse in the
    ///    disc `|lambda_t| <= mu lambda_n`. An impact step 2 left (its group budget spent)
    ///    keeps the restitution target `G v = -e G v0` of the start of the step.
    /// 4. [`ContactSolver::solve`](vsim_spook_solver::ContactSolver::solve): warm start,
    ///    per island projected Gauss–Seidel or the exact normal solve with friction sweeps
    ///    around it ([`RigidConfig::solver`](crate::RigidConfig::solver)), restitution sweeps.
    /// 5. Integration: `x += h v` (and the orientation, for display, when rotating).
    ///
    /// `p` is SPOOK's parameters for `h` ([`step`](Self::step) refuses a substep without
    /// them); `clock` adds steps 1–4 to the solve time and step 5 to the integration time.
    pub(crate) fn solve_phase(&mut self, h: Real, p: &SpookParams, clock: &mut PhaseClock) {
        let n = self.len();
        let cfg = self.config;
        let g = cfg.gravity;
        for v in &mut self.b.v[..n] {
            *v += h * g;
        }
        self.impacts(h);
        self.fill_rows(h, p);
        let s = &mut self.s;
        let mut bodies = ContactBodies {
            v: &mut self.b.v,
            inv_mass: &self.b.w,
            omega: &mut self.b.omega,
            inv_inertia: &self.b.inv_inertia,
        };
        let settings = ContactSettings {
            method: cfg.method(),
            iterations: cfg.iterations,
            warm_start: cfg.warm_start,
            restitution_iterations: cfg.restitution_iterations,
            ..ContactSettings::default()
        };
        let st = s.solver.solve(&mut s.rows, &mut bodies, &settings);
        for (k, c) in s.contacts.iter_mut().enumerate() {
            c.lambda_n = s.rows.lambda_n[k];
            c.lambda_t = s.rows.lambda_t[k];
        }
        let out = &mut s.stats;
        out.iterations += st.sweeps;
        out.analyses += st.analyses;
        out.residual = st.residual;
        out.direct_rows = st.direct_rows;
        out.solve = st;
        self.s.stats.phases.solve += clock.lap();
        for i in 0..n {
            self.b.x[i] += h * self.b.v[i];
        }
        if cfg.rotation {
            for i in 0..n {
                let w = self.b.omega[i];
                let q = self.b.orientation[i];
                let dq = Quat::from_xyzw(w.x, w.y, w.z, 0.0) * q;
                self.b.orientation[i] = (q + dq * (0.5 * h)).normalize();
            }
        }
        self.s.stats.phases.integrate += clock.lap();
    }

    /// Fills the solver rows from the contacts of the substep, after the impacts
    /// ([`impacts`](Self::impacts)); `self.b.v` holds the velocities the bodies would move
    /// with unconstrained.
    ///
    /// The impacts are resolved already: a contact that had one separates (or, `e = 0`,
    /// touches with `G v = 0`), and its row (gap from the corrected positions) only keeps the
    /// solve from closing it again. What still approaches faster than
    /// `restitution_threshold` is an impact the budget of groups left over, or a row the solve
    /// makes active (a sphere pushed by a resting contact into another):
    /// - touching or penetrating (`gap <= 0`): `q = max(-a gap, -e G v0)`, the larger of
    ///   Newton's separation speed and the stabilisation's own `-a gap` (no `b G v0` of the
    ///   approach; their sum would add energy to an elastic impact);
    /// - speculative (`gap > 0`), `e > 0`: the plain speculative `q = -gap / h` and the
    ///   restitution sweeps' target `-e G v0` (applied at the start of the step, up to one
    ///   step early).
    ///
    /// A pair whose normal rate closes the gap within the step but whose free motion passes
    /// by gets `q = min(-gap / h, G v0)`: the row only keeps the solve from closing faster
    /// than the free motion.
    fn fill_rows(&mut self, h: Real, p: &SpookParams) {
        let thr = self.config.restitution_threshold;
        let n = self.len();
        let b = &self.b;
        let s = &mut self.s;
        s.rows.clear();
        for c in &s.contacts {
            let e = super::impacts::restitution(c.e);
            let mut row = ContactRow {
                a: c.a,
                b: c.b,
                n: c.n,
                ra: c.ra,
                rb: c.rb,
                // Speculative: `G v >= -spec / h` keeps the gap at the end of the substep.
                q: if c.gap > 0.0 {
                    -c.spec / h
                } else {
                    contact_rhs(p, h, c.gap, c.vn0)
                },
                sigma: p.sigma,
                mu: c.mu,
                bounce: None,
                lambda_n: c.lambda_n,
                lambda_t: c.lambda_t,
            };
            if c.gap <= 0.0 {
                // A touching impact gets its Newton target, e = 0 included: without it SPOOK's
                // row of a contact that closed to gap 0 keeps `b G v0` of the approach,
                // penetrates, and the `-a gap` term then pushes the spheres apart (2/27 m/s
                // head-on).
                if c.vn0 < -thr && (e > 0.0 || inelastic_target()) {
                    row.q = Real::max(-p.a * c.gap, -e * c.vn0);
                    row.bounce = Some(row.q);
                }
            } else {
                if c.vn0 < 0.0 && passes_by(c, &b.x, &b.v, &b.r, n, h) {
                    row.q = row.q.min(c.vn0);
                }
                if e > 0.0 && c.vn0 < -thr {
                    row.bounce = Some(-e * c.vn0);
                }
            }
            s.rows.push(&row);
        }
    }

    /// The contact problem of a step of length `h` from the current state, as the solver
    /// receives it: the rows (after the broad and narrow phases of a [`step`](Self::step), with
    /// the warm-start impulses, after the substep's impacts), the velocities
    /// `v + h g` (with the impacts' changes) and the inverse masses (the static anchor last). For
    /// benchmarks of the solver alone; allocates, and advances the contact cache like the first
    /// substep of a step of length `h` taken in one substep (`substeps` is not read).
    ///
    /// # Errors
    /// [`RigidError::InvalidStep`] if `h` is not finite and `> 0` (SPOOK has no parameters for
    /// it), before the state is touched, as [`step`](Self::step) does.
    pub fn contact_problem(
        &mut self,
        h: Real,
    ) -> Result<(ContactRows, Vec<Vec3>, Vec<Real>), RigidError> {
        let Ok(p) = SpookParams::substep(h, 1, self.config.compliance, self.config.relaxation)
        else {
            return Err(RigidError::InvalidStep { h });
        };
        self.broad_phase(h);
        self.narrow_phase(h);
        let n = self.len();
        let g = self.config.gravity;
        let v0 = self.b.v.clone();
        let (x0, w0) = (self.b.x.clone(), self.b.omega.clone());
        for x in &mut self.b.v[..n] {
            *x += h * g;
        }
        self.impacts(h);
        self.fill_rows(h, &p);
        let v = std::mem::replace(&mut self.b.v, v0);
        self.b.x = x0;
        self.b.omega = w0;
        Ok((self.s.rows.clone(), v, self.b.w.clone()))
    }
}

/// Whether a speculative pair (`gap > 0`) that approaches at the normal rate `G v0 < 0` does
/// not touch again within `h` under its free motion `x + t v` (`x` corrected for the substep's
/// impacts): it passes by (the gap closes slower as the spheres pass), or it overlaps at
/// `t = 0` of the corrected motion although it is apart now (it separated already). No root
/// of `|d + w t|^2 = R^2`, `R = r_a + r_b`, in `(0, h]` (`t = C / (-B + sqrt(B^2 - A C))` with
/// `A = w·w`, `B = d·w`, `C = (|d| - R)(|d| + R)`, no cancellation for a small gap). Walls
/// never pass by (their motion towards the wall is linear).
fn passes_by(
    c: &super::contacts::Contact,
    x: &[Vec3],
    v: &[Vec3],
    r: &[Real],
    n: usize,
    h: Real,
) -> bool {
    let (a, b) = (c.a as usize, c.b as usize);
    if a >= n {
        return false;
    }
    let d = x[b] - x[a];
    let w = v[b] - v[a];
    let big_r = r[a] + r[b];
    let dist = super::narrow::length(d);
    let gap = dist - big_r;
    if gap <= 0.0 {
        return true;
    }
    let (qa, qb) = (w.dot(w), d.dot(w));
    if qb >= 0.0 {
        return true;
    }
    let qc = gap * (dist + big_r);
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return true;
    }
    let t = qc / (-qb + disc.sqrt());
    !(t > 0.0 && t <= h)
}
