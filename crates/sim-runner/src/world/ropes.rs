//! The ropes in the world (`[[ropes]]`), one system for all of them, and their coupling to the
//! rigid or particle-system spheres (`[[couple]]`: a rope's first or last particle, or both,
//! on a sphere).
//!
//! The coupling, in the step's order: before any system steps ([`System::begin_step`]) each
//! coupled rope records its spheres' state as the joints' start state; the sphere systems step
//! (gravity and contacts); then the rope solves its links and every joint row with the
//! spheres' new velocities in one solve ([`Rope::step_coupled`]: the SPOOK velocity step's
//! linear solve, or the implicit steps' Newton solve with the spheres' centres in the chain)
//! and each sphere takes its joint's velocity change as if it had been in its own step
//! (`v += dv`, `x += h dv`: [`RigidSpheres::apply_joint_change`]; a particle-system sphere,
//! which does not rotate, through its setters) before the next rope steps.

use super::spheres::{Particles, Rigid};
use super::system::{Failure, Others, System, energy_failure, energy_finite, refused};
use super::{Param, PolylineView, StepReport};
use crate::error::RunError;
use crate::scene::SphereSet;
use crate::snapshot::{RopeMethodState, Snapshot, StateHasher};
use std::any::Any;
use vsim_math::{PhaseTimes, Real, Vec3};
use vsim_rigid::{ParticleSystem, RigidError, RigidSpheres};
use vsim_spook_solver::{AttachedBody, Rope, RopeDesc, RopeEnd, SpookError};

/// A rope end attached to a rigid sphere, and the sphere's state at the start of the step in
/// progress (written before the rigid step, read by the rope's joint solve).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RopeOnSphere {
    pub(crate) rope: usize,
    pub(crate) end: RopeEnd,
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
        position_stepped: rb.positions()[i],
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

impl Ropes {
    /// Rebuilds rope `i` at its current state with `solver`, `substeps`, the sweep cap
    /// `sweeps` and the substep rule's cap `max_auto_substeps` (its description follows): its
    /// multipliers (warm start), history and a `[[couple]]` joint are kept, the joint at its
    /// rest length.
    pub(crate) fn rebuild(
        &mut self,
        i: usize,
        solver: vsim_spook_solver::SolverKind,
        substeps: u32,
        sweeps: u32,
        max_auto_substeps: u32,
    ) -> Result<(), String> {
        let (Some(rope), Some(desc)) = (self.ropes.get(i), self.descs.get(i)) else {
            return Err(format!("the world has no rope {i}"));
        };
        let mut d = crate::plan::ropes::desc_at(rope, desc, solver, substeps, sweeps);
        d.method.max_auto_substeps = max_auto_substeps;
        let mut built = d.build().map_err(|e| format!("rope {i}: {e}"))?;
        for end in rope.attached_ends() {
            let (point, rest) = rope
                .attachment_at(end)
                .ok_or_else(|| format!("rope {i}: no joint at its {end:?} end"))?;
            let body = self
                .couplings
                .iter()
                .find(|c| c.rope == i && c.end == end)
                .map(|c| c.body)
                .ok_or_else(|| format!("rope {i}: attached without a coupling"))?;
            built
                .attach(end, point, Some(rest), &body)
                .map_err(|e| format!("rope {i}: {e}"))?;
        }
        let mut state = rope.state();
        state.max_iterations = sweeps;
        built
            .set_state(&state)
            .map_err(|e| format!("rope {i}: {e}"))?;
        self.ropes[i] = built;
        let desc = &mut self.descs[i];
        desc.solver = solver;
        desc.method.substeps = substeps;
        desc.method.max_auto_substeps = max_auto_substeps;
        desc.gauss_seidel.max_iterations = sweeps;
        Ok(())
    }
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
        position_stepped: p.positions()[i],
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
    /// Whether the ropes time their phases (set on every rope before its step, so a rope
    /// rebuilt by a plan or a method change keeps it).
    pub(crate) timings: bool,
    /// The phases' times of the last step, summed over the ropes (zero while timings are off).
    pub(crate) phases: PhaseTimes,
}

/// The subsystem name of a sphere system, for failures.
fn set_name(set: SphereSet) -> &'static str {
    match set {
        SphereSet::Rigid => "rigid",
        SphereSet::Particles => "particles",
    }
}

/// The sphere of coupling `c` after its system's step: its velocities (gravity and contacts
/// in them) and its stepped position, into `c.body`.
fn read_stepped(c: &mut RopeOnSphere, others: &Others<'_>) -> bool {
    match c.spheres {
        SphereSet::Rigid => {
            let Some(Rigid { sys: rb, .. }) = others.get::<Rigid>() else {
                return false;
            };
            c.body.velocity = rb.velocities()[c.sphere];
            c.body.position_stepped = rb.positions()[c.sphere];
            c.body.angular_velocity = rb
                .angular_velocities()
                .get(c.sphere)
                .copied()
                .unwrap_or(Vec3::ZERO);
        }
        SphereSet::Particles => {
            let Some(Particles(p, _)) = others.get::<Particles>() else {
                return false;
            };
            c.body.velocity = p.velocities()[c.sphere];
            c.body.position_stepped = p.positions()[c.sphere];
            c.body.angular_velocity = Vec3::ZERO;
        }
    }
    true
}

/// Applies the joint's change of `c`'s sphere (`body` after the rope's solve, against
/// `c.body` before it) to the sphere's system after its step of length `dt`.
fn apply_change(
    c: &RopeOnSphere,
    body: &AttachedBody,
    dt: Real,
    others: &mut Others<'_>,
) -> Result<(), Failure> {
    let set = c.spheres;
    let fail = |e: RigidError| Failure::new(set_name(set), e.to_string());
    let dv = body.velocity - c.body.velocity;
    match c.spheres {
        SphereSet::Rigid => {
            if let Some(Rigid { sys: rb, .. }) = others.get_mut::<Rigid>() {
                let dw = body.angular_velocity - c.body.angular_velocity;
                rb.apply_joint_change(c.sphere, dv, dw, dt).map_err(fail)?;
            }
        }
        SphereSet::Particles => {
            if let Some(Particles(p, _)) = others.get_mut::<Particles>() {
                particle_joint_change(p, c.sphere, dv, dt).map_err(fail)?;
            }
        }
    }
    Ok(())
}

/// The joint's relative stretch `| |x_p - (x_b + q point)| - l | / l` of `c` now (after the
/// change was applied): the joining link's figure beside the rope's own links.
fn joint_stretch(r: &Rope, c: &RopeOnSphere, others: &Others<'_>) -> Real {
    let Some((point, rest)) = r.attachment_at(c.end) else {
        return 0.0;
    };
    let (x, q) = match c.spheres {
        SphereSet::Rigid => match others.get::<Rigid>() {
            Some(Rigid { sys: rb, .. }) => (
                rb.positions()[c.sphere],
                rb.orientations()
                    .get(c.sphere)
                    .copied()
                    .unwrap_or(vsim_math::Quat::IDENTITY),
            ),
            None => return 0.0,
        },
        SphereSet::Particles => match others.get::<Particles>() {
            Some(Particles(p, _)) => (p.positions()[c.sphere], vsim_math::Quat::IDENTITY),
            None => return 0.0,
        },
    };
    let xp = match c.end {
        RopeEnd::First => r.positions()[0],
        RopeEnd::Last => r.positions()[r.positions().len() - 1],
    };
    (((xp - (x + q * point)).length() - rest) / rest).abs()
}

/// One step of rope `r` hanging on the spheres of `cs` (its couplings, first end first), whose
/// systems have stepped: one solve of the links and every joint with the spheres' new
/// velocities, then each joint's change applied to its sphere; the joints' stretch after the
/// step is folded into the rope's figure. Without a sphere's system (never, once built) the
/// rope steps alone.
fn step_coupled(
    r: &mut Rope,
    cs: &mut [&mut RopeOnSphere],
    dt: Real,
    others: &mut Others<'_>,
) -> Result<Result<vsim_spook_solver::StepStats, SpookError>, Failure> {
    let mut bodies = [cs[0].body; 2];
    for (k, c) in cs.iter_mut().enumerate() {
        if !read_stepped(c, others) {
            return Ok(r.step(dt));
        }
        bodies[k] = c.body;
    }
    let nb = cs.len();
    let mut s = r.step_coupled(dt, &mut bodies[..nb]);
    if let Ok(stats) = &mut s {
        for (c, body) in cs.iter().zip(&bodies) {
            apply_change(c, body, dt, others)?;
        }
        for c in cs.iter() {
            stats.max_rel_violation = stats.max_rel_violation.max(joint_stretch(r, c, others));
        }
    }
    Ok(s)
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
        self.phases = PhaseTimes::default();
        for (i, r) in self.ropes.iter_mut().enumerate() {
            r.set_timings(self.timings);
            let mut coupled: [Option<&mut RopeOnSphere>; 2] = [None, None];
            for c in self.couplings.iter_mut().filter(|c| c.rope == i) {
                let k = usize::from(c.end == RopeEnd::Last);
                coupled[k] = Some(c);
            }
            let s = match coupled {
                [None, None] => r.step(dt),
                [Some(a), Some(b)] => step_coupled(r, &mut [a, b], dt, others)?,
                [Some(a), None] | [None, Some(a)] => step_coupled(r, &mut [a], dt, others)?,
            };
            let s = s.map_err(|e| match e {
                SpookError::Diverged(d) => {
                    Failure::new("rope", format!("rope {i}: {}", d.what("particle")))
                }
                other => Failure::new("rope", format!("rope {i}: {other}")),
            })?;
            report.max_rel_violation = report.max_rel_violation.max(s.max_rel_violation);
            report.iterations += s.iterations;
            self.phases += s.phases;
        }
        report.phases += self.phases;
        Ok(())
    }

    fn set_timings(&mut self, on: bool) {
        self.timings = on;
    }

    fn phase_times(&self) -> Option<PhaseTimes> {
        Some(self.phases)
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
        s.rope_methods = self
            .ropes
            .iter()
            .map(|r| RopeMethodState {
                solver: r.solver_kind(),
                substeps: r.method().substeps,
                max_auto_substeps: r.method().max_auto_substeps,
            })
            .collect();
        s.world.rope_iterations = self.iterations;
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        for (i, m) in s.rope_methods.iter().enumerate() {
            let Some(r) = self.ropes.get(i) else {
                return Err(refused(&format!("rope_methods[{i}]"), &"no such rope"));
            };
            let now = (
                r.solver_kind(),
                r.method().substeps,
                r.method().max_auto_substeps,
            );
            if now != (m.solver, m.substeps, m.max_auto_substeps) {
                let sweeps = s.ropes.get(i).map_or(1, |st| st.max_iterations.max(1));
                self.rebuild(i, m.solver, m.substeps, sweeps, m.max_auto_substeps)
                    .map_err(|e| refused(&format!("rope_methods[{i}]"), &e))?;
            }
        }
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
