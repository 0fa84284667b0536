//! The contact solve of one substep: the contacts become `vsim-spook-solver` contact rows,
//! the solver's [`ContactSolver`](vsim_spook_solver::ContactSolver) solves them, the impulses
//! are kept for the next warm start, the spheres are integrated.

use vsim_math::{PhaseClock, Quat, Real, Vec3};
use vsim_spook_solver::{
    ContactBodies, ContactRow, ContactRows, ContactSettings, SpookParams, contact_rhs,
};

use crate::RigidSpheres;

/// Whether a touching e = 0 impact gets its target `G v = 0` (always, but for the mutant
/// `inelastic_target_off`).
#[inline]
fn inelastic_target() -> bool {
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
    /// 2. Rows (SPOOK, docs/physics.md#spook-parameters, #contact-rows): the normal row
    ///    of a touching or penetrating contact (`gap <= 0`) is `G v + Sigma lambda = q` with
    ///    `q = -a gap + b G v0` ([`SpookParams`] with `d = relaxation`,
    ///    `eps = compliance`), `lambda_n >= 0`; a speculative row (`gap > 0`) has
    ///    `q = -gap / h` (the gap may close within the step, not more). The friction block
    ///    of a contact is the tangential relative velocity `u_t = 0` with the impulse in the
    ///    disc `|lambda_t| <= mu lambda_n`. Restitution is the target `G v = -e G v0` of the
    ///    contacts that approach faster than `restitution_threshold` (e = 0 included: a
    ///    perfectly inelastic impact ends with `G v = 0`, not SPOOK's `b G v0`).
    /// 3. [`ContactSolver::solve`](vsim_spook_solver::ContactSolver::solve): warm start,
    ///    per island projected Gauss–Seidel or the exact normal solve with friction sweeps
    ///    around it ([`RigidConfig::solver`](crate::RigidConfig::solver)), restitution sweeps.
    /// 4. Integration: `x += h v` (and the orientation, for display, when rotating).
    ///
    /// `p` is SPOOK's parameters for `h` ([`step`](Self::step) refuses a substep without
    /// them); `clock` adds steps 1–3 to the solve time and step 4 to the integration time.
    pub(crate) fn solve_phase(&mut self, h: Real, p: &SpookParams, clock: &mut PhaseClock) {
        let n = self.len();
        let cfg = self.config;
        let g = cfg.gravity;
        for v in &mut self.b.v[..n] {
            *v += h * g;
        }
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
        out.residual = st.residual;
        out.direct_rows = st.direct_rows;
        out.solve = st;
        out.phases.solve += clock.lap();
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

    /// Fills the solver rows from the contacts of the substep.
    fn fill_rows(&mut self, h: Real, p: &SpookParams) {
        let thr = self.config.restitution_threshold;
        let s = &mut self.s;
        s.rows.clear();
        for c in &s.contacts {
            let e = c.e;
            // Mutant `restitution_squared`: the bounce target with e^2 instead of e.
            #[cfg(feature = "mutation")]
            let e = if vsim_math::mutation::is("restitution_squared") {
                e * e
            } else {
                e
            };
            s.rows.push(&ContactRow {
                a: c.a,
                b: c.b,
                n: c.n,
                ra: c.ra,
                rb: c.rb,
                q: contact_rhs(p, h, c.gap, c.vn0),
                sigma: p.sigma,
                mu: c.mu,
                // A touching impact gets its Newton target, e = 0 included: without it SPOOK's
                // row of a contact that closed to gap 0 keeps `b G v0` of the approach,
                // penetrates, and the `-a gap` term then pushes the spheres apart (2/27 m/s
                // head-on). A speculative row (gap > 0) with e = 0 closes the gap first: a
                // target 0 there would stop the spheres apart.
                bounce: (c.vn0 < -thr && (e > 0.0 || (c.gap <= 0.0 && inelastic_target())))
                    .then(|| -e * c.vn0),
                lambda_n: c.lambda_n,
                lambda_t: c.lambda_t,
            });
        }
    }

    /// The contact problem of a step of length `h` from the current state, as the solver
    /// receives it: the rows (after [`broad_phase`](Self::broad_phase) and
    /// [`narrow_phase`](Self::narrow_phase), with the warm-start impulses), the velocities
    /// `v + h g` and the inverse masses (the static anchor last). For benchmarks of the
    /// solver alone; allocates, and advances the contact cache like a step's first substep.
    pub fn contact_problem(&mut self, h: Real) -> (ContactRows, Vec<Vec3>, Vec<Real>) {
        let p = SpookParams::new(h, self.config.compliance, self.config.relaxation).unwrap_or(
            SpookParams {
                a: 0.0,
                b: 0.0,
                sigma: 0.0,
            },
        );
        self.broad_phase(h);
        self.narrow_phase(h);
        self.fill_rows(h, &p);
        let n = self.len();
        let g = self.config.gravity;
        let mut v = self.b.v.clone();
        for x in &mut v[..n] {
            *x += h * g;
        }
        (self.s.rows.clone(), v, self.b.w.clone())
    }
}
