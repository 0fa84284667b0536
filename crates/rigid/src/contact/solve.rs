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
        self.impact_positions();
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

    /// Fills the solver rows from the contacts of the substep; `self.b.v` holds the velocities
    /// `v* = v + h g` the bodies would move with unconstrained (solve_phase's step 1).
    ///
    /// A contact is an **impact** when it approaches faster than `restitution_threshold`. Its
    /// Newton target enters the row's right-hand side `q` (the main solve meets it; the
    /// restitution sweeps only polish the same target, stored in `bounce`):
    /// - touching or penetrating (`gap <= 0`): `q = max(-a gap, -e G v0)`, the larger of
    ///   Newton's separation speed and the stabilisation's own `-a gap` (no `b G v0` of the
    ///   approach; their sum would add energy to an elastic impact);
    /// - speculative (`gap > 0`), closing within the substep, and **isolated** (each of its
    ///   dynamic bodies in no other contact of the substep): the time of impact `t_c` of
    ///   the unconstrained motion (pairs: the smaller root of `|d + w t| = r_a + r_b`, `d` the
    ///   centre offset, `w = v*_b - v*_a`; walls: `gap / u`), the normal `n_c` and the approach
    ///   speed `u = -n_c·w` at that instant, levers `r_a`, `r_b` (the surfaces touch), and
    ///   `q = e u`. After the solve the row's impulse `J` is moved to `t_c`
    ///   ([`impact_positions`](Self::impact_positions)): the bodies move as if it acted then.
    ///   With `e = 0` the spheres end touching; with `e > 0` they leave the contact point at
    ///   `t_c` with Newton's `e u`;
    /// - any other speculative row that approaches (`G v0 < -threshold`, `e > 0`), a clustered
    ///   impact or a second hit within the step: the plain speculative `q = -gap / h` and the
    ///   restitution sweeps' target `-e G v0` (applied at the start of the step, up to one step
    ///   early). Measured on the elastic 1000-sphere gas: the time of impact on clustered
    ///   impacts too (a displacement no other row sees, and Newton targets beside speculative
    ///   rows in one solve) raised the kinetic energy by up to 2e-3 of it in one step.
    fn fill_rows(&mut self, h: Real, p: &SpookParams) {
        let thr = self.config.restitution_threshold;
        let n = self.len();
        let b = &self.b;
        let s = &mut self.s;
        s.rows.clear();
        s.toi.clear();
        s.active.clear();
        s.active.resize(n + 1, 0);
        for c in &s.contacts {
            s.active[c.a as usize] += 1;
            s.active[c.b as usize] += 1;
        }
        let active = &s.active;
        let isolated = |c: &super::contacts::Contact| {
            active[c.b as usize] == 1 && (c.a as usize >= n || active[c.a as usize] == 1)
        };
        for c in &s.contacts {
            let e = c.e;
            // Mutant `restitution_squared`: the bounce target with e^2 instead of e.
            #[cfg(feature = "mutation")]
            let e = if vsim_math::mutation::is("restitution_squared") {
                e * e
            } else {
                e
            };
            let mut row = ContactRow {
                a: c.a,
                b: c.b,
                n: c.n,
                ra: c.ra,
                rb: c.rb,
                q: contact_rhs(p, h, c.gap, c.vn0),
                sigma: p.sigma,
                mu: c.mu,
                bounce: None,
                lambda_n: c.lambda_n,
                lambda_t: c.lambda_t,
            };
            let mut toi = 0.0;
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
                match impact(c, &b.x, &b.v, &b.r, n, h) {
                    Impact::At { t, n: nc, u } if u > thr && isolated(c) => {
                        row.n = nc;
                        row.ra = if (c.a as usize) < n {
                            b.r[c.a as usize]
                        } else {
                            0.0
                        };
                        row.rb = b.r[c.b as usize];
                        row.q = e * u;
                        row.bounce = Some(row.q);
                        toi = t;
                    }
                    // The pair passes by within the step although its normal rate at the
                    // start closes the gap (the gap closes slower as the spheres pass): the
                    // row only keeps the solve from closing faster than the free motion.
                    Impact::Miss { vn } => row.q = row.q.min(vn),
                    _ => {}
                }
                // A row that the free motion does not close but that the solve makes active
                // (a second hit within the step: a sphere sent on by one impact into
                // another) has no time of impact; it keeps the restitution sweeps' target
                // `-e G v0`, applied at the start of the step (up to one step early).
                if toi == 0.0 && e > 0.0 && c.vn0 < -thr {
                    row.bounce = Some(-e * c.vn0);
                }
            }
            s.rows.push(&row);
            s.toi.push(toi);
        }
    }

    /// Moves the impulse of each impact row with a time of impact `t_c > 0` (see
    /// [`fill_rows`](Self::fill_rows)) to `t_c`: a body whose velocity the row changed by
    /// `Δv = w J` has moved with its old velocity until `t_c` and with the new one after, so its
    /// position after `x += h v` is corrected by `-t_c Δv`. This keeps the centre of mass, and
    /// (pairs) the angular momentum: at `t_c` the centres are `r_a + r_b` apart along `n_c`,
    /// so the impulse has no moment about the configuration it acts in.
    ///
    /// Moves the impulse of each impact row with a time of impact `t_c > 0` (see
    /// [`fill_rows`](Self::fill_rows)) to `t_c`: a body whose velocity the row changed by
    /// `Δv = w J` has moved with its old velocity until `t_c` and with the new one after, so its
    /// position after `x += h v` is corrected by `-t_c Δv`. This keeps the centre of mass, and
    /// (pairs) the angular momentum: at `t_c` the centres are `r_a + r_b` apart along `n_c`,
    /// so the impulse has no moment about the configuration it acts in.
    fn impact_positions(&mut self) {
        // Mutant `impact_time_off`: the impulse acts at the start of the step.
        #[cfg(feature = "mutation")]
        if vsim_math::mutation::is("impact_time_off") {
            return;
        }
        let n = self.len();
        let s = &self.s;
        for (k, &t) in s.toi.iter().enumerate() {
            if t <= 0.0 || s.rows.lambda_n[k] <= 0.0 {
                continue;
            }
            let (a, bi) = (s.rows.a[k] as usize, s.rows.b[k] as usize);
            let j = s.rows.n[k] * s.rows.lambda_n[k] + s.rows.lambda_t[k];
            self.b.x[bi] -= (t * self.b.w[bi]) * j;
            if a < n {
                self.b.x[a] += (t * self.b.w[a]) * j;
            }
        }
    }

    /// The contact problem of a step of length `h` from the current state, as the solver
    /// receives it: the rows (after the broad and narrow phases of a [`step`](Self::step), with
    /// the warm-start impulses), the velocities
    /// `v + h g` and the inverse masses (the static anchor last). For benchmarks of the
    /// solver alone; allocates, and advances the contact cache like the first substep of a
    /// step of length `h` taken in one substep (`substeps` is not read).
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
        for x in &mut self.b.v[..n] {
            *x += h * g;
        }
        self.fill_rows(h, &p);
        let v = std::mem::replace(&mut self.b.v, v0);
        Ok((self.s.rows.clone(), v, self.b.w.clone()))
    }
}

/// What the unconstrained motion of a speculative contact does within the substep.
enum Impact {
    /// It touches at `t` in `(0, h]` with normal `n`, approaching at `u > 0` along it.
    At { t: Real, n: Vec3, u: Real },
    /// A pair that approaches at the normal rate `vn < 0` but passes by (no touch within `h`).
    Miss { vn: Real },
    /// Neither (separating, or a wall it does not reach).
    None,
}

/// The time of impact `t in (0, h]` of the unconstrained motion `x + t v` of a speculative
/// contact (`gap > 0`), the normal at that instant and the approach speed `u = -n_c·w` along it
/// (`w = v_b - v_a`).
/// Pairs: the smaller root of `|d + w t|^2 = R^2`, `R = r_a + r_b`, written
/// `t = C / (-B + sqrt(B^2 - A C))` with `A = w·w`, `B = d·w`, `C = |d|^2 - R^2 = gap (|d| + R)`
/// (no cancellation for a small gap). Walls (body `a` the anchor): the normal is kept and
/// `t = gap / u`.
fn impact(
    c: &super::contacts::Contact,
    x: &[Vec3],
    v: &[Vec3],
    r: &[Real],
    n: usize,
    h: Real,
) -> Impact {
    let (a, b) = (c.a as usize, c.b as usize);
    if a >= n {
        let u = -c.n.dot(v[b]);
        let t = c.gap / u;
        return if u > 0.0 && t <= h {
            Impact::At { t, n: c.n, u }
        } else {
            Impact::None
        };
    }
    let d = x[b] - x[a];
    let w = v[b] - v[a];
    let big_r = r[a] + r[b];
    let (qa, qb) = (w.dot(w), d.dot(w));
    if qb >= 0.0 {
        return Impact::None;
    }
    let miss = Impact::Miss { vn: c.n.dot(w) };
    let qc = c.gap * (big_r + c.gap + big_r);
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return miss;
    }
    let t = qc / (-qb + disc.sqrt());
    if !(t > 0.0 && t <= h) {
        return miss;
    }
    let dc = d + w * t;
    let len = dc.length();
    if len <= 0.0 {
        return miss;
    }
    let nc = dc / len;
    let u = -nc.dot(w);
    if u > 0.0 {
        Impact::At { t, n: nc, u }
    } else {
        miss
    }
}
