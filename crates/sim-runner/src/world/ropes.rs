//! The ropes in the world (`[[ropes]]`), one system for all of them, and their coupling to the
//! rigid or particle-system spheres (`[[couple]]`: a rope's last particle on a sphere).
//!
//! The coupling, in the step's order: before any system steps ([`System::begin_step`]) each
//! coupled rope records its sphere's state as the joint's start state; the sphere systems step
//! (gravity and contacts); then the rope solves its links and the joint row with the sphere's
//! new velocity ([`Rope::step_attached`]) and the sphere takes the joint's velocity change
//! as if it had been in its own step (`v += dv`, `x += h dv`:
//! [`RigidSpheres::apply_joint_change`]; a particle-system sphere, which does not rotate,
//! through its setters) before the next rope steps.

use super::spheres::{Particles, Rigid};
use super::system::{Failure, Others, System, energy_failure, energy_finite, refused};
use super::{Param, PolylineView, StepReport};
use crate::error::RunError;
use crate::scene::SphereSet;
use crate::snapshot::{Snapshot, StateHasher};
use std::any::Any;
use vsim_math::{Real, Vec3};
use vsim_rigid::{ParticleSystem, RigidError, RigidSpheres};
use vsim_spook_solver::{AttachedBody, Rope, RopeDesc, SpookError};

/// A rope end attached to a rigid sphere, and the sphere's state at the start of the step in
/// progress (written before the rigid step, read by the rope's joint solve).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RopeOnSphere {
    pub(crate) rope: usize,
    pub(crate) spheres: SphereSet,
    pub(crate) sphere: usize,
    pub(crate) body: AttachedBody,
}

/// Sphere `i` of `rb` as a rope's attached body, its current state as the start state.
pub(crate) fn attached_body(rb: &RigidSpheres, i: usize) -> Result<AttachedBody, RigidError> {
    let omega = rb
        .angular_velocities()
        .get(i)
        .copied()
        .unwrap_or(Vec3::ZERO);
    Ok(AttachedBody {
        position: rb.positions()[i],
        orientation: rb
            .orientations()
            .get(i)
            .copied()
            .unwrap_or(vsim_math::Quat::IDENTITY),
        velocity_start: rb.velocities()[i],
        angular_velocity_start: omega,
        velocity: rb.velocities()[i],
        angular_velocity: omega,
        inv_mass: 1.0 / rb.masses()[i],
        inv_inertia: rb.inverse_inertia(i)?,
    })
}

/// Sphere `i` of the particle system as a rope's attached body (no rotation: zero inverse
/// inertia, so the joint only translates it).
pub(crate) fn particle_body(p: &ParticleSystem, i: usize) -> Result<AttachedBody, RigidError> {
    if i >= p.len() {
        return Err(RigidError::IndexOutOfRange {
            index: i,
            len: p.len(),
        });
    }
    Ok(AttachedBody {
        position: p.positions()[i],
        orientation: vsim_math::Quat::IDENTITY,
        velocity_start: p.velocities()[i],
        angular_velocity_start: Vec3::ZERO,
        velocity: p.velocities()[i],
        angular_velocity: Vec3::ZERO,
        inv_mass: 1.0 / p.masses()[i],
        inv_inertia: 0.0,
    })
}

/// Sphere `i` of `set` as a rope's attached body, if `system` is that sphere system.
pub(crate) fn sphere_body(
    system: &dyn Any,
    set: SphereSet,
    i: usize,
) -> Option<Result<AttachedBody, RigidError>> {
    match set {
        SphereSet::Rigid => system
            .downcast_ref::<Rigid>()
            .map(|r| attached_body(&r.sys, i)),
        SphereSet::Particles => system
            .downcast_ref::<Particles>()
            .map(|p| particle_body(&p.0, i)),
    }
}

/// Applies a joint's velocity change `dv` after the particle system's step of length `h`:
/// `v += dv`, `x += h dv`.
pub(crate) fn particle_joint_change(
    p: &mut ParticleSystem,
    i: usize,
    dv: Vec3,
    h: Real,
) -> Result<(), RigidError> {
    let (x, v) = (p.positions()[i], p.velocities()[i]);
    p.set_velocity(i, v + dv)?;
    p.set_position(i, x + h * dv)
}

/// Every rope of the scene.
pub(crate) struct Ropes {
    pub(crate) ropes: Vec<Rope>,
    /// Each rope's description as built (the scene's, with the world's gravity): what a
    /// re-planned rope is rebuilt from at its current state.
    pub(crate) descs: Vec<RopeDesc>,
    /// The ropes' Gauss–Seidel iteration cap (the first rope's, set on all).
    pub(crate) iterations: u32,
    /// Ropes whose last particle hangs on a rigid sphere; empty: nothing is coupled.
    pub(crate) couplings: Vec<RopeOnSphere>,
}

/// The subsystem name of a sphere system, for failures.
fn set_name(set: SphereSet) -> &'static str {
    match set {
        SphereSet::Rigid => "rigid",
        SphereSet::Particles => "particles",
    }
}

/// One step of rope `r` hanging on `c`'s sphere, whose system has stepped: the joint solve
/// with the sphere's new velocity, then the joint's change applied to the sphere. Without the
/// sphere's system (never, once built) the rope steps alone.
fn step_coupled(
    r: &mut Rope,
    c: &mut RopeOnSphere,
    dt: Real,
    others: &mut Others<'_>,
) -> Result<Result<vsim_spook_solver::StepStats, SpookError>, Failure> {
    let set = c.spheres;
    let fail = |e: RigidError| Failure::new(set_name(set), e.to_string());
    match c.spheres {
        SphereSet::Rigid => {
            let Some(Rigid { sys: rb, .. }) = others.get_mut::<Rigid>() else {
                return Ok(r.step(dt));
            };
            // The sphere's step is done: its velocities now hold gravity and contacts.
            c.body.velocity = rb.velocities()[c.sphere];
            c.body.angular_velocity = rb
                .angular_velocities()
                .get(c.sphere)
                .copied()
                .unwrap_or(Vec3::ZERO);
            let (v, w) = (c.body.velocity, c.body.angular_velocity);
            let s = r.step_attached(dt, &mut c.body);
            if s.is_ok() {
                rb.apply_joint_change(
                    c.sphere,
                    c.body.velocity - v,
                    c.body.angular_velocity - w,
                    dt,
                )
                .map_err(fail)?;
            }
            Ok(s)
        }
        SphereSet::Particles => {
            let Some(Particles(p)) = others.get_mut::<Particles>() else {
                return Ok(r.step(dt));
            };
            c.body.velocity = p.velocities()[c.sphere];
            c.body.angular_velocity = Vec3::ZERO;
            let v = c.body.velocity;
            let s = r.step_attached(dt, &mut c.body);
            if s.is_ok() {
                particle_joint_change(p, c.sphere, c.body.velocity - v, dt).map_err(fail)?;
            }
            Ok(s)
        }
    }
}

impl System for Ropes {
    fn name(&self) -> &'static str {
        "rope"
    }

    fn begin_step(&mut self, others: &Others<'_>) -> Result<(), Failure> {
        let rigid = others.get::<Rigid>();
        let particles = others.get::<Particles>();
        for c in &mut self.couplings {
            let body = match (c.spheres, rigid, particles) {
                (SphereSet::Rigid, Some(r), _) => attached_body(&r.sys, c.sphere),
                (SphereSet::Particles, _, Some(p)) => particle_body(&p.0, c.sphere),
                _ => continue,
            };
            c.body = body.map_err(|e| Failure::new(set_name(c.spheres), e.to_string()))?;
        }
        Ok(())
    }

    fn step(
        &mut self,
        dt: Real,
        others: &mut Others<'_>,
        report: &mut StepReport,
    ) -> Result<(), Failure> {
        for (i, r) in self.ropes.iter_mut().enumerate() {
            let coupled = self.couplings.iter_mut().find(|c| c.rope == i);
            let s = match coupled {
                Some(c) => step_coupled(r, c, dt, others)?,
                None => r.step(dt),
            };
            let s = s.map_err(|e| match e {
                SpookError::Diverged(d) => {
                    Failure::new("rope", format!("rope {i}: {}", d.what("particle")))
                }
                other => Failure::new("rope", format!("rope {i}: {other}")),
            })?;
            report.max_rel_violation = report.max_rel_violation.max(s.max_rel_violation);
            report.iterations += s.iterations;
        }
        Ok(())
    }

    fn check_energy(&self, g: Vec3) -> Result<(), Failure> {
        for (i, r) in self.ropes.iter().enumerate() {
            if !energy_finite(r.masses(), r.positions(), r.velocities(), g) {
                return Err(Failure::new(
                    "rope",
                    format!(
                        "rope {i}: {}",
                        energy_failure(r.kinetic_energy(), r.potential_energy())
                    ),
                ));
            }
        }
        Ok(())
    }

    fn body_count(&self) -> usize {
        self.ropes.iter().map(|r| r.positions().len()).sum()
    }

    fn for_each_body(&self, first: usize, f: &mut dyn FnMut(usize, Vec3, Vec3, Real)) {
        let mut offset = first;
        for r in &self.ropes {
            for (i, (x, v)) in r.positions().iter().zip(r.velocities()).enumerate() {
                f(offset + i, *x, *v, 0.0);
            }
            offset += r.positions().len();
        }
    }

    fn for_each_body_mass(&self, first: usize, f: &mut dyn FnMut(usize, Real, bool)) {
        let mut id = first;
        for r in &self.ropes {
            for (&m, &w) in r.masses().iter().zip(r.inverse_masses()) {
                f(id, m, w == 0.0);
                id += 1;
            }
        }
    }

    fn for_each_polyline(&self, first: usize, f: &mut dyn FnMut(PolylineView<'_>)) {
        let mut first = first;
        for r in &self.ropes {
            let first_body = first;
            first += r.positions().len();
            f(PolylineView {
                subsystem: "rope",
                first_body,
                positions: r.positions(),
            });
        }
    }

    fn kinetic_energy(&self) -> Real {
        self.ropes.iter().map(Rope::kinetic_energy).sum::<Real>()
    }

    fn potential_energy(&self) -> Real {
        self.ropes.iter().map(Rope::potential_energy).sum::<Real>()
    }

    fn params(&self, v: &mut Vec<Param>) {
        v.push(Param {
            name: "rope.iterations",
            value: Real::from(self.iterations),
            min: 1.0,
            max: 1000.0,
            log: true,
            integer: true,
            choices: &[],
        });
    }

    fn set_param(&mut self, name: &str, value: Real) -> Option<Result<(), RunError>> {
        if name != "rope.iterations" {
            return None;
        }
        for r in &mut self.ropes {
            let mut gs = r.solver_mut().gs_settings();
            gs.max_iterations = value as u32;
            r.solver_mut().set_gs_settings(gs);
        }
        self.iterations = value as u32;
        Some(Ok(()))
    }

    fn drag(&mut self, i: usize, pull: &dyn Fn(Vec3) -> Vec3) -> Result<(), String> {
        let mut k = i;
        for r in &mut self.ropes {
            if k < r.positions().len() {
                let v = pull(r.positions()[k]);
                return r.set_velocity(k, v).map_err(|e| e.to_string());
            }
            k -= r.positions().len();
        }
        Err(format!("no rope body {i}"))
    }

    fn save(&self, s: &mut Snapshot) {
        s.ropes = self.ropes.iter().map(Rope::state).collect();
        s.world.rope_iterations = self.iterations;
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        for (i, (r, st)) in self.ropes.iter_mut().zip(&s.ropes).enumerate() {
            r.set_state(st)
                .map_err(|e| refused(&format!("ropes[{i}]"), &e))?;
        }
        self.iterations = s.world.rope_iterations;
        Ok(())
    }

    fn hash(&self, h: &mut StateHasher) {
        for r in &self.ropes {
            h.vecs(r.positions());
            h.vecs(r.velocities());
        }
    }
}
