//! A rope whose end particles are joined to rigid bodies by one more SPOOK distance row each (a
//! ball on a rope, a chain between two balls), solved together with the rope's links in one
//! solve (docs/physics.md#coupling): the SPOOK velocity step's one linear solve over the links
//! and both joints, or the implicit steps' one Newton solve over the particles' and the bodies'
//! positions with every row.

use super::Rope;
use super::implicit::{KktLayout, newton_iterate};
use crate::{Block, Bodies, Row, Solver, SpookError, SpookParams, StepStats, StopReason};
use vsim_math::PhaseTimes;
use vsim_math::{Mat3, Quat, Real, Vec3, is_finite_vec};

/// Which end of a rope a joint holds: its first particle (index 0) or its last.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum RopeEnd {
    /// Particle 0.
    First,
    /// Particle `n - 1`.
    Last,
}

/// The rigid body a rope's end is attached to, as one step of the rope sees it: its state at
/// the start of the step, and the velocities its own system gave it for the step (gravity and
/// contacts included, before the rope's pull). [`Rope::step_attached`] replaces `velocity` and
/// `angular_velocity` by the velocities after the joint solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttachedBody {
    /// Centre at the start of the step, m.
    pub position: Vec3,
    /// Centre after its own system's step (where `velocity` took it, contacts included), m:
    /// the implicit steps' predicted position of the body (the SPOOK velocity step does not
    /// read it).
    pub position_stepped: Vec3,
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

/// One joint: a rope end on a point of a body.
#[derive(Clone, Copy, Debug)]
pub(super) struct Joint {
    end: RopeEnd,
    /// The attachment point in the body's frame, relative to its centre, m.
    point: Vec3,
    /// Rest length of the joining link, m.
    rest: Real,
    /// The joining row (its multiplier warm-starts the next solve).
    pub(super) row: Row,
    /// The implicit steps' position multiplier of the joining link (warm start).
    pub(super) mu: Real,
}

/// The implicit steps' extended chain: `[first body] particles [last body]`, one more link per
/// joint, in the rope's KKT layout (a chain still, so the same banded factorisation).
#[derive(Clone, Debug)]
struct Extended {
    x: Vec<Vec3>,
    xt: Vec<Vec3>,
    x_old: Vec<Vec3>,
    mass: Vec<Real>,
    rest: Vec<Real>,
    kkt: KktLayout,
}

/// The attachment's joints, rows, buffers and solver (allocated when a joint is added).
#[derive(Clone, Debug)]
pub(super) struct Attachment {
    /// At most one per end, the first end's first.
    pub(super) joints: Vec<Joint>,
    /// The links, then the joining rows in `joints`' order, over the particles and the bodies
    /// (body `n + j` for joint `j`).
    rows: Vec<Row>,
    inv_mass: Vec<Real>,
    inv_inertia: Vec<Mat3>,
    v: Vec<Vec3>,
    w: Vec<Vec3>,
    solver: Solver,
    /// The implicit steps' chain with the bodies (built only for an implicit rope).
    ext: Option<Extended>,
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
    /// As [`Rope::attach`].
    pub fn attach_end(&mut self, point: Vec3, body: &AttachedBody) -> Result<(), SpookError> {
        self.attach(RopeEnd::Last, point, None, body)
    }

    /// [`Rope::attach_end`] with the joint's rest length `rest` given (`None`: the current
    /// distance): what a rope rebuilt with another method from an attached one's state
    /// ([`Rope::attachment`]) is joined by again.
    ///
    /// # Errors
    /// As [`Rope::attach`].
    pub fn attach_end_with(
        &mut self,
        point: Vec3,
        rest: Option<Real>,
        body: &AttachedBody,
    ) -> Result<(), SpookError> {
        self.attach(RopeEnd::Last, point, rest, body)
    }

    /// Joins the particle at `end` to the point `point` (body frame, relative to the centre)
    /// of `body` by a distance row of rest length `rest` (`None`: their distance now). Both
    /// ends may be joined (to two bodies, or two points of one body); the rope is then stepped
    /// with [`Rope::step_coupled`], its bodies in [`RopeEnd`] order.
    ///
    /// The rope's method is either the plain SPOOK velocity step (one substep, no projection,
    /// implicit or geometric-stiffness terms: the links and the joints in one linear solve)
    /// or one of the Newton implicit steps (`implicit_newton`, `implicit_bdf2`,
    /// `implicit_midpoint`, one substep): the bodies' centres then join the Newton solve as
    /// two more points of the chain (see [`Rope::step_coupled`]), which needs the joint at
    /// the body's centre (`point = 0`: a centre has no lever, so the body's rotation stays its
    /// own system's business).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when that end is already attached, the method is neither
    /// of the above, an implicit method is given an off-centre point, the end particle is
    /// pinned, the body's inverse mass is not positive and finite, the point is not finite or
    /// coincides with the particle, or `rest` is not finite and `> 0`.
    pub fn attach(
        &mut self,
        end: RopeEnd,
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
        if self
            .attach
            .as_ref()
            .is_some_and(|a| a.joints.iter().any(|j| j.end == end))
        {
            return bad(format!("the rope's {end:?} end is already attached").to_lowercase());
        }
        let implicit = m.implicit_newton + m.implicit_bdf2 + m.implicit_midpoint > 0;
        if m.substeps != 1
            || m.projection_iterations != 0
            || m.implicit_iterations != 0
            || (implicit && m.geometric_stiffness != 0.0)
        {
            return bad(
                "an attached rope takes the SPOOK velocity step or a Newton implicit step (implicit_newton, implicit_bdf2, implicit_midpoint) with substeps 1 and no projection".into(),
            );
        }
        if implicit && point != Vec3::ZERO {
            return bad(format!(
                "an implicit rope step joins a body at its centre (point [0, 0, 0]), not at {point}: an off-centre point needs the SPOOK velocity step"
            ));
        }
        let n = self.x.len();
        let p = match end {
            RopeEnd::First => 0,
            RopeEnd::Last => n - 1,
        };
        if self.inv_mass[p] == 0.0 {
            return bad(format!(
                "the rope's {} particle is pinned",
                if end == RopeEnd::First {
                    "first"
                } else {
                    "last"
                }
            ));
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
        let rest = rest
            .unwrap_or_else(|| (self.x[p] - (body.position + body.orientation * point)).length());
        if !(rest.is_finite() && rest > 0.0) {
            return bad(format!(
                "the joint's rest length is {rest} m (the point must not coincide with the rope's end particle)"
            ));
        }
        let mut joints = self
            .attach
            .as_ref()
            .map_or_else(Vec::new, |a| a.joints.clone());
        joints.push(Joint {
            end,
            point,
            rest,
            row: Row::new(Block::linear(p as u32, Vec3::X), None),
            mu: 0.0,
        });
        joints.sort_by_key(|j| j.end);
        let mut rows = self.rows.clone();
        let nb = joints.len();
        for (j, joint) in joints.iter_mut().enumerate() {
            let p = if joint.end == RopeEnd::First {
                0
            } else {
                n - 1
            };
            joint.row.a = Block::linear(p as u32, Vec3::X);
            joint.row.b = Some(Block {
                body: (n + j) as u32,
                linear: -Vec3::X,
                angular: Vec3::ZERO,
            });
            rows.push(joint.row);
        }
        let mut inv_mass = self.inv_mass.clone();
        let mut dynamic = vec![false; n + nb];
        for d in &mut dynamic[n..] {
            *d = true;
            // Every body's inverse mass is set at each step; any positive value builds.
            inv_mass.push(body.inv_mass);
        }
        let solver = Solver::with_dynamic_mask(
            &rows,
            &inv_mass,
            &dynamic,
            self.solver.kind(),
            self.solver.gs_settings(),
        )?;
        let ext = implicit.then(|| {
            let first = usize::from(joints[0].end == RopeEnd::First);
            let ne = n + nb;
            let mut mass = vec![0.0; ne];
            let mut flag = vec![0.0; ne];
            let mut rest_ext = Vec::with_capacity(ne - 1);
            mass[first..first + n].copy_from_slice(&self.mass);
            flag[first..first + n].copy_from_slice(&self.inv_mass);
            for joint in &joints {
                let e = if joint.end == RopeEnd::First {
                    0
                } else {
                    ne - 1
                };
                flag[e] = 1.0;
            }
            if first == 1 {
                rest_ext.push(joints[0].rest);
            }
            rest_ext.extend_from_slice(&self.rest);
            if let Some(last) = joints.iter().find(|j| j.end == RopeEnd::Last) {
                rest_ext.push(last.rest);
            }
            Extended {
                x: vec![Vec3::ZERO; ne],
                xt: vec![Vec3::ZERO; ne],
                x_old: vec![Vec3::ZERO; ne],
                mass,
                rest: rest_ext,
                kkt: KktLayout::new(&flag),
            }
        });
        self.attach = Some(Box::new(Attachment {
            joints,
            rows,
            inv_mass,
            inv_inertia: vec![Mat3::ZERO; n + nb],
            v: vec![Vec3::ZERO; n + nb],
            w: vec![Vec3::ZERO; n + nb],
            solver,
            ext,
        }));
        Ok(())
    }

    /// Whether an end of the rope is attached to a body ([`Rope::attach`]).
    #[must_use]
    pub fn is_attached(&self) -> bool {
        self.attach.is_some()
    }

    /// The attached ends, in the order [`Rope::step_coupled`] takes their bodies.
    #[must_use]
    pub fn attached_ends(&self) -> Vec<RopeEnd> {
        self.attach
            .as_ref()
            .map_or_else(Vec::new, |a| a.joints.iter().map(|j| j.end).collect())
    }

    /// One step `h` of a rope whose last particle (only) is attached: [`Rope::step_coupled`]
    /// with that one body.
    ///
    /// # Errors
    /// As [`Rope::step_coupled`].
    pub fn step_attached(
        &mut self,
        h: Real,
        body: &mut AttachedBody,
    ) -> Result<StepStats, SpookError> {
        self.step_coupled(h, std::slice::from_mut(body))
    }

    /// One step `h` of an attached rope together with its bodies (`bodies` in the order of
    /// [`Rope::attached_ends`]: the first end's body first), every row in one solve.
    ///
    /// The SPOOK velocity step: the links and the joining rows in one linear solve over the
    /// particles' free velocities (drag, gravity) and the bodies' `velocity` /
    /// `angular_velocity` as given (their system's gravity and contacts already in them),
    /// then `x += h v` for the particles.
    ///
    /// A Newton implicit step (docs/physics.md#coupling): the body's centre is one more point
    /// of the chain with the backward-Euler update its own system applies, `x_b = x~_b + h
    /// dv_b` from its stepped position `x~_b` (`position_stepped`), so in the rope's position
    /// unknowns (`mu = h^2 c f`, `c` the scheme's factor: 1 backward Euler, 4/9 BDF2, 1/2
    /// midpoint) its row is `c M (x_b - x~_b) - G_b^T mu = 0` and every link, the joining ones
    /// included, is held at the step's end positions to the Newton tolerance.
    ///
    /// The bodies' constrained velocities are written back into `bodies`; moving a body by
    /// them is its own system's business (`x_b += h dv_b`).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] for a rope that is not attached, a body count that is not
    /// the rope's joint count, `h` not finite and positive or a body velocity that is not
    /// finite; otherwise as [`Rope::step`].
    pub fn step_coupled(
        &mut self,
        h: Real,
        bodies: &mut [AttachedBody],
    ) -> Result<StepStats, SpookError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SpookError::InvalidInput {
                field: "time step h",
                reason: format!("{h} (must be finite and > 0)"),
            });
        }
        if !bodies
            .iter()
            .all(|b| is_finite_vec(b.velocity) && is_finite_vec(b.angular_velocity))
        {
            return Err(SpookError::InvalidInput {
                field: "attached body",
                reason: "velocity not finite".into(),
            });
        }
        let Some(att) = self.attach.as_deref() else {
            return Err(SpookError::InvalidInput {
                field: "rope attachment",
                reason: "the rope is not attached (use Rope::step)".into(),
            });
        };
        if att.joints.len() != bodies.len() {
            return Err(SpookError::InvalidInput {
                field: "attached body",
                reason: format!(
                    "{} bodies for a rope with {} joints",
                    bodies.len(),
                    att.joints.len()
                ),
            });
        }
        if att.ext.is_some() {
            return self.step_coupled_implicit(h, bodies);
        }
        let att = self.attach.as_deref_mut().expect("checked above");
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
        // The joining rows at the start of the step.
        for (j, (joint, body)) in att.joints.iter_mut().zip(bodies.iter()).enumerate() {
            let pi = if joint.end == RopeEnd::First {
                0
            } else {
                n - 1
            };
            let r = body.orientation * joint.point;
            let d = self.x[pi] - (body.position + r);
            let len = d.length();
            let u = d / len;
            joint.row.a = Block::linear(pi as u32, u);
            let angular = -r.cross(u);
            // Mutant `attach_lever_sign`: the joining row's angular block with the wrong sign.
            #[cfg(feature = "mutation")]
            let angular = if vsim_math::mutation::is("attach_lever_sign") {
                -angular
            } else {
                angular
            };
            joint.row.b = Some(Block {
                body: (n + j) as u32,
                linear: -u,
                angular,
            });
            let vp0 = body.velocity_start + body.angular_velocity_start.cross(r);
            joint
                .row
                .set_spook(&p, len - joint.rest, u.dot(self.v[pi] - vp0));
            if gs > 0.0 {
                // The joining link's geometric stiffness on the particle only (the body's
                // inertia is its own system's).
                self.w_eff[pi] += gs * 2.0 * joint.row.lambda.abs() / (h * len);
            }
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
        for (j, (joint, body)) in att.joints.iter().zip(bodies.iter()).enumerate() {
            att.rows[n - 1 + j] = joint.row;
            att.inv_mass[n + j] = body.inv_mass;
            att.v[n + j] = body.velocity;
            att.w[n + j] = body.angular_velocity;
            att.inv_inertia[n + j] = Mat3::from_diagonal(Vec3::splat(body.inv_inertia));
        }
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
        for (j, joint) in att.joints.iter_mut().enumerate() {
            joint.row.lambda = att.rows[n - 1 + j].lambda;
        }
        for i in 0..n {
            self.v[i] = att.v[i];
            self.x[i] += self.v[i] * h;
        }
        for (j, body) in bodies.iter_mut().enumerate() {
            body.velocity = att.v[n + j];
            body.angular_velocity = att.w[n + j];
        }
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

    /// The Newton implicit step of a rope with bodies at its ends ([`Rope::step_coupled`]).
    fn step_coupled_implicit(
        &mut self,
        h: Real,
        bodies: &mut [AttachedBody],
    ) -> Result<StepStats, SpookError> {
        let mut clock = vsim_math::PhaseClock::start(self.timings);
        let scheme = self.implicit_scheme();
        let (scheme, gfac) = self.predict(h, scheme);
        let n = self.x.len();
        let mut att = self.attach.take().expect("attached");
        let result = (|| {
            let ext = att.ext.as_mut().expect("implicit attachment");
            let first = usize::from(att.joints[0].end == RopeEnd::First);
            let ne = ext.x.len();
            ext.x[first..first + n].copy_from_slice(&self.x);
            ext.xt[first..first + n].copy_from_slice(&self.dx);
            ext.x_old[first..first + n].copy_from_slice(&self.x_old);
            let mut mu_at = 0;
            if first == 1 {
                ext.kkt.mu[0] = att.joints[0].mu;
                mu_at = 1;
            }
            ext.kkt.mu[mu_at..mu_at + n - 1].copy_from_slice(&self.kkt.mu);
            for (joint, body) in att.joints.iter().zip(bodies.iter()) {
                let e = if joint.end == RopeEnd::First {
                    0
                } else {
                    ne - 1
                };
                ext.x[e] = body.position_stepped;
                ext.xt[e] = body.position_stepped;
                ext.x_old[e] = body.position;
                // c M (x_b - x~_b) = G^T mu: the body's own backward-Euler update in the
                // rope's position multipliers.
                ext.mass[e] = gfac / body.inv_mass;
                if joint.end == RopeEnd::Last {
                    ext.kkt.mu[ne - 2] = joint.mu;
                }
            }
            let params = self.newton_params(h, scheme, gfac);
            let taken = newton_iterate(
                &params,
                &mut ext.x,
                &ext.xt,
                &ext.x_old,
                &ext.mass,
                &ext.rest,
                &mut ext.kkt,
            )?;
            self.x.copy_from_slice(&ext.x[first..first + n]);
            self.kkt
                .mu
                .copy_from_slice(&ext.kkt.mu[mu_at..mu_at + n - 1]);
            for (joint, body) in att.joints.iter_mut().zip(bodies.iter_mut()) {
                let (e, m) = if joint.end == RopeEnd::First {
                    (0, 0)
                } else {
                    (ne - 1, ne - 2)
                };
                joint.mu = ext.kkt.mu[m];
                joint.row.lambda = joint.mu / (h * gfac);
                body.velocity += (ext.x[e] - body.position_stepped) / h;
            }
            Ok(taken)
        })();
        self.attach = Some(att);
        let taken = result?;
        self.finish_implicit(h, scheme, gfac);
        self.finish_step(StepStats {
            iterations: 0,
            residual: Real::NAN,
            stop: StopReason::Converged,
            newton_iterations: taken,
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

    /// The joint's point in the body's frame and its rest length, m, when the last end is
    /// attached.
    #[must_use]
    pub fn attachment(&self) -> Option<(Vec3, Real)> {
        self.attachment_at(RopeEnd::Last)
    }

    /// The joint at `end`: its point in the body's frame and its rest length, m.
    #[must_use]
    pub fn attachment_at(&self, end: RopeEnd) -> Option<(Vec3, Real)> {
        self.joint(end).map(|j| (j.point, j.rest))
    }

    fn joint(&self, end: RopeEnd) -> Option<&Joint> {
        self.attach
            .as_ref()
            .and_then(|a| a.joints.iter().find(|j| j.end == end))
    }

    /// The last end's joining row multiplier (an impulse, N s), when attached.
    #[must_use]
    pub fn attachment_lambda(&self) -> Option<Real> {
        self.joint(RopeEnd::Last).map(|j| j.row.lambda)
    }

    /// The joint at `end`: its velocity row's multiplier and the implicit steps' position
    /// multiplier (the warm starts a saved state keeps).
    pub(super) fn joint_multipliers(&self, end: RopeEnd) -> Option<[Real; 2]> {
        self.joint(end).map(|j| [j.row.lambda, j.mu])
    }

    /// Sets the joint at `end`'s multipliers (a saved state's); nothing when not attached.
    pub(super) fn set_joint_multipliers(&mut self, end: RopeEnd, l: [Real; 2]) {
        if let Some(a) = self.attach.as_deref_mut()
            && let Some(j) = a.joints.iter_mut().find(|j| j.end == end)
        {
            j.row.lambda = l[0];
            j.mu = l[1];
        }
    }
}
