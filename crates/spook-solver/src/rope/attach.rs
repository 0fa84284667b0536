//! A rope whose last particle is joined to a rigid body by one more SPOOK distance row (a ball
//! on a rope), solved together with the rope's links in one solve (docs/physics.md#coupling).

use super::Rope;
use crate::{Block, Bodies, Row, Solver, SpookError, SpookParams, StepStats};
use vsim_math::PhaseTimes;
use vsim_math::{Mat3, Quat, Real, Vec3, is_finite_vec};

/// The rigid body a rope's end is attached to, as one step of the rope sees it: its state at
/// the start of the step, and the velocities its own system gave it for the step (gravity and
/// contacts included, before the rope's pull). [`Rope::step_attached`] replaces `velocity` and
/// `angular_velocity` by the velocities after the joint solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttachedBody {
    /// Centre at the start of the step, m.
    pub position: Vec3,
    /// Orientation at the start of the step (body to world).
    pub orientation: Quat,
    /// Velocity at the start of the step, m/s (the SPOOK row's `G v0`).
    pub velocity_start: Vec3,
    /// Angular velocity at the start of the step, rad/s.
    pub angular_velocity_start: Vec3,
    /// The step's unconstrained velocity on entry, the constrained one on return, m/s.
    pub velocity: Vec3,
    /// The same for the angular velocity, rad/s.
    pub angular_velocity: Vec3,
    /// `1 / M`, 1/kg (> 0).
    pub inv_mass: Real,
    /// Inverse moment of inertia about the centre (a sphere's `1 / (2/5 M R^2)`), 0 when the
    /// body does not rotate.
    pub inv_inertia: Real,
}

/// The attachment's own rows, buffers and solver (allocated once, by [`Rope::attach_end`]).
#[derive(Clone, Debug)]
pub(super) struct Attachment {
    /// The attachment point in the body's frame, relative to its centre, m.
    point: Vec3,
    /// Rest length of the joining link, m.
    rest: Real,
    /// The joining row (its multiplier warm-starts the next solve).
    pub(super) row: Row,
    /// The links and the joining row, over the particles and the body (index `n`).
    rows: Vec<Row>,
    inv_mass: Vec<Real>,
    inv_inertia: Vec<Mat3>,
    v: Vec<Vec3>,
    w: Vec<Vec3>,
    solver: Solver,
}

impl Rope {
    /// Joins the rope's last particle to the point `point` (body frame, relative to the
    /// centre) of the rigid body `body` by a distance row whose rest length is their distance
    /// now. From here on the rope is stepped with [`Rope::step_attached`].
    ///
    /// The row is `g = |x_n - (x_b + r)| - l`, `r = q point`, with Jacobian `u` on the
    /// particle and `[-u, -(r x u)]` on the body (`u` the unit vector from the point to the
    /// particle): the rope's chain plus one link, still a chain, solved by the same direct
    /// (or Gauss–Seidel) solve as the links.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when the rope is already attached, its method is not the plain
    /// SPOOK velocity step (one substep, no projection, no implicit or geometric-stiffness
    /// terms: those have no body in them yet), its last particle is pinned, the body's inverse
    /// mass is not positive and finite, or the point is not finite or coincides with the
    /// particle.
    pub fn attach_end(&mut self, point: Vec3, body: &AttachedBody) -> Result<(), SpookError> {
        self.attach_end_with(point, None, body)
    }

    /// [`Rope::attach_end`] with the joint's rest length `rest` given (`None`: the current
    /// distance): what a rope rebuilt with another method from an attached one's state
    /// ([`Rope::attachment`]) is joined by again.
    ///
    /// # Errors
    /// Those of [`Rope::attach_end`]; also a `rest` that is not finite and `> 0`.
    pub fn attach_end_with(
        &mut self,
        point: Vec3,
        rest: Option<Real>,
        body: &AttachedBody,
    ) -> Result<(), SpookError> {
        let bad = |detail: String| {
            Err(SpookError::InvalidInput {
                field: "rope attachment",
                reason: detail,
            })
        };
        let m = self.method;
        if self.attach.is_some() {
            return bad("the rope's end is already attached".into());
        }
        if m.substeps != 1
            || m.projection_iterations != 0
            || m.implicit_iterations != 0
            || m.implicit_newton != 0
            || m.implicit_bdf2 != 0
            || m.implicit_midpoint != 0
        {
            return bad(
                "an attached rope takes the SPOOK velocity step (substeps 1, no projection or implicit terms)".into(),
            );
        }
        let n = self.x.len();
        if self.inv_mass[n - 1] == 0.0 {
            return bad("the rope's last particle is pinned".into());
        }
        if !(body.inv_mass.is_finite()
            && body.inv_mass > 0.0
            && body.inv_inertia.is_finite()
            && body.inv_inertia >= 0.0)
        {
            return bad(format!(
                "body inverse mass {} and inertia {} must be finite, the mass > 0",
                body.inv_mass, body.inv_inertia
            ));
        }
        if !is_finite_vec(point) || !is_finite_vec(body.position) || !body.orientation.is_finite() {
            return bad("the point and the body's pose must be finite".into());
        }
        let rest = rest.unwrap_or_else(|| {
            (self.x[n - 1] - (body.position + body.orientation * point)).length()
        });
        if !(rest.is_finite() && rest > 0.0) {
            return bad(format!(
                "the joint's rest length is {rest} m (the point must not coincide with the rope's last particle)"
            ));
        }
        let row = Row::new(
            Block::linear(n as u32 - 1, Vec3::X),
            Some(Block {
                body: n as u32,
                linear: -Vec3::X,
                angular: Vec3::ZERO,
            }),
        );
        let mut rows = self.rows.clone();
        rows.push(row);
        let mut inv_mass = self.inv_mass.clone();
        inv_mass.push(body.inv_mass);
        let mut dynamic = vec![false; n + 1];
        dynamic[n] = true;
        let solver = Solver::with_dynamic_mask(
            &rows,
            &inv_mass,
            &dynamic,
            self.solver.kind(),
            self.solver.gs_settings(),
        )?;
        self.attach = Some(Box::new(Attachment {
            point,
            rest,
            row,
            rows,
            inv_mass,
            inv_inertia: vec![Mat3::ZERO; n + 1],
            v: vec![Vec3::ZERO; n + 1],
            w: vec![Vec3::ZERO; n + 1],
            solver,
        }));
        Ok(())
    }

    /// Whether the rope's end is attached to a body ([`Rope::attach_end`]).
    #[must_use]
    pub fn is_attached(&self) -> bool {
        self.attach.is_some()
    }

    /// One SPOOK velocity step `h` of an attached rope together with its body: the links and
    /// the joining row in one solve over the particles' free velocities (drag, gravity) and
    /// the body's `velocity` / `angular_velocity` as given (its system's gravity and contacts
    /// already in them), then `x += h v` for the particles. The body's constrained velocities
    /// are written back into `body`; moving the body by them is its own system's business
    /// (`x_b += h dv_b`).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] for a rope that is not attached, `h` not finite and positive or
    /// a body velocity that is not finite; otherwise as [`Rope::step`].
    pub fn step_attached(
        &mut self,
        h: Real,
        body: &mut AttachedBody,
    ) -> Result<StepStats, SpookError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SpookError::InvalidInput {
                field: "time step h",
                reason: format!("{h} (must be finite and > 0)"),
            });
        }
        if !(is_finite_vec(body.velocity) && is_finite_vec(body.angular_velocity)) {
            return Err(SpookError::InvalidInput {
                field: "attached body",
                reason: "velocity not finite".into(),
            });
        }
        let Some(att) = self.attach.as_deref_mut() else {
            return Err(SpookError::InvalidInput {
                field: "rope attachment",
                reason: "the rope is not attached (use Rope::step)".into(),
            });
        };
        let mut clock = vsim_math::PhaseClock::start(self.timings);
        let p = SpookParams::substep(h, 1, self.compliance, self.relaxation)?;
        let n = self.x.len();
        let gs = self.method.geometric_stiffness;
        self.w_eff.fill(0.0);
        for k in 0..n - 1 {
            let r = self.x[k] - self.x[k + 1];
            let len = r.length();
            let u = r / len;
            let row = &mut self.rows[k];
            row.a.linear = u;
            row.b = Some(Block::linear(k as u32 + 1, -u));
            let gv0 = u.dot(self.v[k] - self.v[k + 1]);
            row.set_spook(&p, len - self.rest[k], gv0);
            if gs > 0.0 {
                // As in the free rope's step: |lambda| / h is the link force, its geometric
                // stiffness |f| / len, added to both particles' effective mass.
                let kg = gs * 2.0 * row.lambda.abs() / (h * len);
                self.w_eff[k] += kg;
                self.w_eff[k + 1] += kg;
            }
        }
        // The joining row at the start of the step.
        let r = body.orientation * att.point;
        let d = self.x[n - 1] - (body.position + r);
        let len = d.length();
        let u = d / len;
        att.row.a = Block::linear(n as u32 - 1, u);
        let angular = -r.cross(u);
        // Mutant `attach_lever_sign`: the joining row's angular block with the wrong sign.
        #[cfg(feature = "mutation")]
        let angular = if vsim_math::mutation::is("attach_lever_sign") {
            -angular
        } else {
            angular
        };
        att.row.b = Some(Block {
            body: n as u32,
            linear: -u,
            angular,
        });
        let vp0 = body.velocity_start + body.angular_velocity_start.cross(r);
        att.row
            .set_spook(&p, len - att.rest, u.dot(self.v[n - 1] - vp0));
        if gs > 0.0 {
            // The joining link's geometric stiffness on the particle only (the body's inertia
            // is its own system's).
            self.w_eff[n - 1] += gs * 2.0 * att.row.lambda.abs() / (h * len);
        }
        let drag = 1.0 / (1.0 + h * self.damping);
        for i in 0..n {
            if self.inv_mass[i] == 0.0 {
                self.v[i] = Vec3::ZERO;
                att.inv_mass[i] = 0.0;
            } else {
                let free = self.v[i] * drag + self.gravity * h;
                if gs > 0.0 {
                    // M~ v* = M (v0 / (1 + h c) + h g), M~ = M + h^2 K_g (lumped).
                    let m = self.mass[i];
                    let w = 1.0 / (m + h * h * self.w_eff[i]);
                    self.v[i] = free * (m * w);
                    att.inv_mass[i] = w;
                } else {
                    self.v[i] = free;
                    att.inv_mass[i] = self.inv_mass[i];
                }
            }
            att.v[i] = self.v[i];
        }
        att.rows[..n - 1].copy_from_slice(&self.rows);
        att.rows[n - 1] = att.row;
        att.inv_mass[n] = body.inv_mass;
        att.v[n] = body.velocity;
        att.w[n] = body.angular_velocity;
        att.inv_inertia[n] = Mat3::from_diagonal(Vec3::splat(body.inv_inertia));
        let s = att.solver.solve(
            &mut att.rows,
            &mut Bodies {
                inv_mass: &att.inv_mass,
                inv_inertia: &att.inv_inertia,
                v: &mut att.v,
                w: &mut att.w,
            },
        )?;
        for k in 0..n - 1 {
            self.rows[k].lambda = att.rows[k].lambda;
        }
        att.row.lambda = att.rows[n - 1].lambda;
        for i in 0..n {
            self.v[i] = att.v[i];
            self.x[i] += self.v[i] * h;
        }
        body.velocity = att.v[n];
        body.angular_velocity = att.w[n];
        self.finish_step(StepStats {
            iterations: s.iterations,
            residual: s.residual,
            stop: s.stop,
            newton_iterations: 0,
            max_rel_violation: 0.0,
            kinetic_energy: 0.0,
            stabilisation_limited: 0,
            substeps: 1,
            phases: PhaseTimes {
                solve: clock.lap(),
                ..PhaseTimes::default()
            },
        })
    }

    /// The joint's point in the body's frame and its rest length, m, when attached.
    #[must_use]
    pub fn attachment(&self) -> Option<(Vec3, Real)> {
        self.attach.as_ref().map(|a| (a.point, a.rest))
    }

    /// The joining row's multiplier (an impulse, N s), when attached.
    #[must_use]
    pub fn attachment_lambda(&self) -> Option<Real> {
        self.attach.as_ref().map(|a| a.row.lambda)
    }

    /// Sets the joining row's multiplier (a saved state's); nothing when not attached.
    pub(super) fn set_attachment_lambda(&mut self, lambda: Real) {
        if let Some(a) = self.attach.as_deref_mut() {
            a.row.lambda = lambda;
        }
    }
}
