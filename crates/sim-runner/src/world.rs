//! The world: the systems a scene names and nothing else, stepped together on one clock.

mod collide;
mod ropes;
mod spheres;
mod springs;
pub(crate) mod system;

use crate::error::RunError;
use crate::scene::{BoxKind, Scene};
pub(crate) use ropes::particle_joint_change;
use ropes::{RopeOnSphere, Ropes};
use spheres::{Particles, Rigid};
use springs::{Kind, Springs};
use system::{Failure, Others, System};
use vsim_math::{PhaseTimes, Real, Vec3};
use vsim_rigid::{ParticleConfig, ParticleSystem, RigidSpheres, StaticShape};
use vsim_spook_solver::{ContactMethod, Rope};
use vsim_springs::{Cuboid, Obstacle, SpringSystem, SystemConfig};

/// What one step measured, summed over the world's systems.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Contacts resolved in the step.
    pub contacts: usize,
    /// Impacts found inside the step by their time of impact.
    pub impacts: usize,
    /// Broad-phase candidate pairs.
    pub candidate_pairs: usize,
    /// Largest penetration depth at the end of the step, m.
    pub max_penetration: Real,
    /// Largest penetration relative to the smaller radius of the pair.
    pub max_penetration_ratio: Real,
    /// Largest relative constraint violation `|g| / l` of the ropes after the step.
    pub max_rel_violation: Real,
    /// Gauss–Seidel sweeps of the ropes' solves in the step.
    pub iterations: u32,
    /// What the rigid spheres' contact solver did in the step's last substep (islands, which
    /// were solved directly), when the scene has `[rigid]`.
    pub rigid_solve: Option<vsim_spook_solver::ContactStats>,
    /// Symbolic analyses of the rigid spheres' directly solved islands in the step (all
    /// substeps): each a contact pattern new to its cached factor, the one work of a step that
    /// may allocate (the factor's fill depends on the pattern).
    pub analyses: usize,
    /// The step's phase times summed over the systems that time them (zero unless
    /// [`World::set_timings`] is on; per system: [`World::for_each_phase_times`]).
    pub phases: vsim_math::PhaseTimes,
}

/// A triangle mesh of the frame view (a cloth): vertex positions and triangles.
#[derive(Clone, Copy, Debug)]
pub struct MeshView<'a> {
    /// The subsystem it belongs to (`cloth`).
    pub subsystem: &'static str,
    /// Id of its first vertex in [`World::for_each_body`]'s numbering (vertex `i` is body
    /// `first_body + i`).
    pub first_body: usize,
    /// Vertex positions, m.
    pub positions: &'a [Vec3],
    /// Triangles as vertex indices, counter-clockwise seen from the front.
    pub triangles: &'a [[u32; 3]],
}

/// A polyline of the frame view (a rope): its particle positions in order.
#[derive(Clone, Copy, Debug)]
pub struct PolylineView<'a> {
    /// The subsystem it belongs to (`rope`).
    pub subsystem: &'static str,
    /// Id of its first particle in [`World::for_each_body`]'s numbering.
    pub first_body: usize,
    /// Particle positions along the line, m.
    pub positions: &'a [Vec3],
}

/// A parameter of a running world that can be changed between steps (the viewer's sliders).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param {
    /// Name, `system.quantity` (`dt`, `cloth.stiffness_factor`, `rope.iterations`).
    pub name: &'static str,
    /// Current value.
    pub value: Real,
    /// Smallest allowed value.
    pub min: Real,
    /// Largest allowed value.
    pub max: Real,
    /// Whether a slider should move on a logarithmic scale.
    pub log: bool,
    /// Whether only whole numbers are meaningful (the value is rounded when set).
    pub integer: bool,
    /// For a choice, the name of each value `0, 1, …` (then `integer`, `min = 0`,
    /// `max = choices.len() - 1`); empty for a number.
    pub choices: &'static [&'static str],
}

/// The running simulation of one scene.
pub struct World {
    pub(crate) obstacles: crate::scene::obstacles::Obstacles,
    pub(crate) dt: Real,
    pub(crate) step: u64,
    pub(crate) time: Real,
    /// Time and step at the last change of `dt`, so `time = time_base + (step - step_base) dt`
    /// is exact to one rounding instead of accumulating.
    pub(crate) time_base: Real,
    pub(crate) step_base: u64,
    /// The systems the scene names, in the one order (see [`system`]): particles, rigid,
    /// cloth, ropes, springs.
    pub(crate) systems: Vec<Box<dyn System>>,
    /// The scene's own time step, the centre of the `dt` parameter's range.
    pub(crate) dt0: Real,
    /// Gravity, m/s² (for the energy check).
    pub(crate) gravity: Vec3,
    /// The scene's [`Scene::fingerprint`] (a snapshot names the scene it belongs to by it).
    pub(crate) fingerprint: u64,
    /// Cloth and rope particles colliding with the rigid spheres (`[[collide]]`); `None`:
    /// nothing collides across systems and the step is the uncoupled one.
    pub(crate) collide: Option<crate::couple::SphereContacts>,
}

impl World {
    /// Builds the systems `scene` names.
    ///
    /// # Errors
    /// [`RunError::Scene`] if a system rejects the scene's data (the runner's own validation
    /// normally catches it first).
    pub fn new(scene: &Scene) -> Result<Self, RunError> {
        // The one order: each system is pushed in its place.
        let mut systems: Vec<Box<dyn System>> = Vec::with_capacity(5);
        if let Some(p) = &scene.particles {
            let statics = static_shapes(scene);
            let config = ParticleConfig {
                gravity: scene.gravity,
                octree: p.octree,
                ..ParticleConfig::default()
            };
            let sys = ParticleSystem::new(config, &p.spheres, &statics)
                .map_err(|e| rejected(scene, "particles", &e))?;
            systems.push(Box::new(Particles(sys, PhaseTimes::default())));
        }
        if let Some(r) = &scene.rigid {
            let config = vsim_rigid::RigidConfig {
                gravity: scene.gravity,
                ..r.config
            };
            let sys = RigidSpheres::new(config, &r.spheres, &static_shapes(scene))
                .map_err(|e| rejected(scene, "rigid", &e))?;
            let min_radius = r
                .spheres
                .iter()
                .map(|s| s.radius)
                .fold(Real::INFINITY, Real::min);
            systems.push(Box::new(Rigid {
                sys,
                min_radius,
                phases: vsim_math::PhaseTimes::default(),
            }));
        }
        if let Some(c) = &scene.cloth {
            let mut b = c.builder.clone();
            b.config.gravity = scene.gravity;
            b.obstacles.extend(cloth_obstacles(scene, c.friction));
            let sys = b.build().map_err(|e| rejected(scene, "cloth", &e))?;
            systems.push(Box::new(Springs::new(Kind::Cloth, sys)));
        }
        if !scene.ropes.is_empty() {
            let mut ropes = Vec::with_capacity(scene.ropes.len());
            let mut descs = Vec::with_capacity(scene.ropes.len());
            for (i, desc) in scene.ropes.iter().enumerate() {
                let mut d = desc.clone();
                d.gravity = scene.gravity;
                ropes.push(
                    d.build()
                        .map_err(|e| rejected(scene, &format!("ropes[{i}]"), &e))?,
                );
                descs.push(d);
            }
            let mut couplings = Vec::with_capacity(scene.couple.len());
            for (i, c) in scene.couple.iter().enumerate() {
                let field = format!("couple[{i}]");
                let body = systems.iter().find_map(|s| {
                    ropes::sphere_body(&**s as &dyn std::any::Any, c.spheres, c.sphere)
                });
                let (Some(body), Some(rope)) = (body, ropes.get_mut(c.rope)) else {
                    return Err(rejected(scene, &field, &"no such rope or sphere"));
                };
                let body = body.map_err(|e| rejected(scene, &field, &e))?;
                rope.attach(c.end, c.point, None, &body)
                    .map_err(|e| rejected(scene, &field, &e))?;
                couplings.push(RopeOnSphere {
                    rope: c.rope,
                    end: c.end,
                    spheres: c.spheres,
                    sphere: c.sphere,
                    body,
                });
            }
            systems.push(Box::new(Ropes {
                ropes,
                descs,
                iterations: scene.ropes[0].gauss_seidel.max_iterations,
                couplings,
                timings: false,
                phases: PhaseTimes::default(),
            }));
        } else if !scene.couple.is_empty() {
            return Err(rejected(
                scene,
                "couple[0]",
                &"no such rope or rigid sphere",
            ));
        }
        if let Some(s) = &scene.springs {
            let config = SystemConfig {
                gravity: scene.gravity,
                ..s.config
            };
            let mut sys = SpringSystem::new(&s.particles, &s.springs, config)
                .map_err(|e| rejected(scene, "springs", &e))?;
            sys.add_obstacles(&cloth_obstacles(scene, 0.5))
                .map_err(|e| rejected(scene, "obstacles", &e))?;
            systems.push(Box::new(Springs::new(Kind::Springs, sys)));
        }
        let collide = (!scene.collide.is_empty()).then(|| {
            crate::couple::SphereContacts::new(scene.collide.clone(), !scene.couple.is_empty())
        });
        let mut world = Self {
            collide,
            systems,
            dt0: scene.dt,
            gravity: scene.gravity,
            fingerprint: scene.fingerprint,
            obstacles: scene.obstacles.clone(),
            dt: scene.dt,
            step: 0,
            time: 0.0,
            time_base: 0.0,
            step_base: 0,
        };
        world
            .prepare_collide()
            .map_err(|e| rejected(scene, "collide", &e))?;
        Ok(world)
    }

    /// Advances every system by one time step: each system's `begin_step` in the one order,
    /// then each system's step in that order, then the energy check. With `[[collide]]` the
    /// particle–sphere contacts reorder the steps (`world/collide.rs`,
    /// docs/physics.md#particle-sphere-contact).
    ///
    /// # Errors
    /// [`RunError::Diverged`] naming the step, the subsystem and the quantity; the world's state
    /// is then not to be trusted, but every frame written before is.
    pub fn step(&mut self) -> Result<StepReport, RunError> {
        let mut report = StepReport::default();
        let (step, time) = (self.step + 1, self.time);
        let diverged = |f: Failure| RunError::Diverged {
            step,
            time,
            subsystem: f.subsystem,
            reason: f.reason,
        };
        for i in 0..self.systems.len() {
            let (before, rest) = self.systems.split_at_mut(i);
            let (this, after) = rest.split_first_mut().expect("i < len");
            this.begin_step(&Others { before, after })
                .map_err(diverged)?;
        }
        if self.collide.is_some() {
            self.step_colliding(&mut report).map_err(diverged)?;
        } else {
            for i in 0..self.systems.len() {
                self.step_system(i, &mut report).map_err(diverged)?;
            }
        }
        self.check_energy().map_err(diverged)?;
        self.step += 1;
        self.time = self.time_base + (self.step - self.step_base) as Real * self.dt;
        Ok(report)
    }

    /// Steps system `i` (the others reachable through [`Others`]).
    fn step_system(&mut self, i: usize, report: &mut StepReport) -> Result<(), Failure> {
        let (before, rest) = self.systems.split_at_mut(i);
        let (this, after) = rest.split_first_mut().expect("i < len");
        this.step(self.dt, &mut Others { before, after }, report)
    }

    /// A finite state can still hold an energy that overflows (`m g y` with masses, gravity
    /// and heights of 1e300): every system's kinetic and gravitational energy must be finite
    /// after a step, else the step diverged. The check is one plain pass per system
    /// (`sum m (v.v / 2 - g.x)`, no square root, no compensated sum: only finiteness is asked);
    /// the reported figures are the systems' own energies. The rigid system checks its energy
    /// inside its step; a spring whose own energy overflows is stopped by the springs crate's
    /// strain limit.
    fn check_energy(&self) -> Result<(), Failure> {
        self.systems
            .iter()
            .try_for_each(|s| s.check_energy(self.gravity))
    }

    /// Steps taken so far.
    #[must_use]
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time, s.
    #[must_use]
    pub fn time(&self) -> Real {
        self.time
    }

    /// Time step, s.
    #[must_use]
    pub fn dt(&self) -> Real {
        self.dt
    }

    /// Number of bodies over all systems (the ids `0..body_count()` of the frame view).
    #[must_use]
    pub fn body_count(&self) -> usize {
        self.systems.iter().map(|s| s.body_count()).sum()
    }

    /// Calls `f(id, position, velocity, radius)` for every body, in id order: the one frame view
    /// that every output (CSV, frame streams, renderers) reads. Ids run over the systems in the
    /// one order: particle spheres, rigid spheres, cloth, ropes, springs.
    pub fn for_each_body(&self, mut f: impl FnMut(usize, Vec3, Vec3, Real)) {
        let mut first = 0;
        for s in &self.systems {
            s.for_each_body(first, &mut f);
            first += s.body_count();
        }
    }

    /// Calls `f(id, mass, pinned)` for every body, in [`World::for_each_body`]'s order (for
    /// drawing pins and heavy particles). Masses in kg; a pinned body keeps its given mass.
    pub fn for_each_body_mass(&self, mut f: impl FnMut(usize, Real, bool)) {
        let mut first = 0;
        for s in &self.systems {
            s.for_each_body_mass(first, &mut f);
            first += s.body_count();
        }
    }

    /// Calls `f` for every triangle mesh (cloth) of the frame view.
    pub fn for_each_mesh(&self, mut f: impl FnMut(MeshView<'_>)) {
        let mut first = 0;
        for s in &self.systems {
            s.for_each_mesh(first, &mut f);
            first += s.body_count();
        }
    }

    /// Calls `f` for every polyline (rope) of the frame view.
    pub fn for_each_polyline(&self, mut f: impl FnMut(PolylineView<'_>)) {
        let mut first = 0;
        for s in &self.systems {
            s.for_each_polyline(first, &mut f);
            first += s.body_count();
        }
    }

    /// The scene's static geometry (planes, boxes, spheres), for drawing.
    #[must_use]
    pub fn obstacles(&self) -> &crate::scene::obstacles::Obstacles {
        &self.obstacles
    }

    /// Changes the time step from the next step on (live tuning).
    ///
    /// # Errors
    /// [`RunError::Usage`] when `dt` is not finite and positive.
    pub fn set_dt(&mut self, dt: Real) -> Result<(), RunError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(RunError::Usage(format!(
                "dt must be finite and > 0 (got {dt})"
            )));
        }
        self.time_base = self.time;
        self.step_base = self.step;
        self.dt = dt;
        Ok(())
    }

    /// The parameters that can be changed while the world runs, with their ranges and values,
    /// `dt` first and then each system's in the one order: `rigid.iterations` (sweeps, an
    /// integer) and `rigid.solver` (a choice: auto, pgs, pgs+direct_chains, direct) with rigid
    /// spheres; `cloth.stiffness_factor` and `cloth.integrator` (a choice: 0 explicit,
    /// 1 symplectic, 2 implicit Euler, …) with a cloth; `rope.iterations` (the Gauss–Seidel
    /// cap, an integer) with ropes.
    #[must_use]
    pub fn params(&self) -> Vec<Param> {
        let mut v = vec![Param {
            name: "dt",
            value: self.dt,
            min: self.dt0 / 20.0,
            max: self.dt0 * 4.0,
            log: true,
            integer: false,
            choices: &[],
        }];
        for s in &self.systems {
            s.params(&mut v);
        }
        v
    }

    /// Sets the parameter `name` (one of [`World::params`]) from the next step on.
    ///
    /// # Errors
    /// [`RunError::Usage`] for an unknown name or a value outside the parameter's range.
    pub fn set_param(&mut self, name: &str, value: Real) -> Result<(), RunError> {
        let Some(p) = self.params().into_iter().find(|p| p.name == name) else {
            return Err(RunError::Usage(format!(
                "no parameter `{name}` in this scene"
            )));
        };
        if !(value.is_finite() && value >= p.min && value <= p.max) {
            return Err(RunError::Usage(format!(
                "{name} = {value} is outside [{}, {}]",
                p.min, p.max
            )));
        }
        let value = if p.integer { value.round() } else { value };
        if name == "dt" {
            return self.set_dt(value);
        }
        self.systems
            .iter_mut()
            .find_map(|s| s.set_param(name, value))
            .unwrap_or_else(|| Err(RunError::Usage(format!("parameter `{name}` cannot be set"))))
    }

    /// Pulls body `id` (in [`World::for_each_body`]'s numbering: particle spheres, rigid
    /// spheres, cloth, ropes, springs) toward `target` (the viewer's mouse drag): its velocity
    /// is set to cover the distance in 0.1 s, at most 20 m/s, and the next step integrates from
    /// there as from any other state (a cloth's springs and a rope's links pull the rest
    /// along). Pinned particles cannot be dragged.
    ///
    /// # Errors
    /// [`RunError::Usage`] when `id` is no body, is pinned, or `target` is not finite.
    pub fn drag(&mut self, id: usize, target: Vec3) -> Result<(), RunError> {
        if !vsim_math::is_finite_vec(target) {
            return Err(RunError::Usage("drag target must be finite".into()));
        }
        let pull = |x: Vec3| {
            let v = (target - x) / 0.1;
            if v.length() > 20.0 {
                v.normalize() * 20.0
            } else {
                v
            }
        };
        let mut k = id;
        for s in &mut self.systems {
            let n = s.body_count();
            if k < n {
                return s
                    .drag(k, &pull)
                    .map_err(|e| RunError::Usage(format!("body {id} cannot be dragged: {e}")));
            }
            k -= n;
        }
        Err(RunError::Usage(format!(
            "body {id} cannot be dragged: it does not exist (there are {})",
            self.body_count()
        )))
    }

    /// Kinetic energy over all systems, J.
    #[must_use]
    pub fn kinetic_energy(&self) -> Real {
        self.systems.iter().fold(0.0, |e, s| e + s.kinetic_energy())
    }

    /// Potential energy over all systems (gravity, zero at the origin, plus spring energy), J.
    #[must_use]
    pub fn potential_energy(&self) -> Real {
        self.systems
            .iter()
            .fold(0.0, |e, s| e + s.potential_energy())
    }

    /// Switches the timing of every system's step phases on or off (`std::time::Instant`
    /// around broad phase, narrow phase, solve and integration, as each system's `StepStats`
    /// documents which phases it has). Off by default: a step then reads no clock. The physics does not change: a
    /// run with timings on gives the same bits.
    pub fn set_timings(&mut self, on: bool) {
        for s in &mut self.systems {
            s.set_timings(on);
        }
    }

    /// Calls `f(system, times)` for every system that times its phases, in the one order,
    /// with the times of its last step (see [`World::set_timings`]; the viewer shows them).
    pub fn for_each_phase_times(&self, mut f: impl FnMut(&'static str, vsim_math::PhaseTimes)) {
        for s in &self.systems {
            if let Some(t) = s.phase_times() {
                f(s.name(), t);
            }
        }
    }

    /// The names of the systems this world holds, in the one order (stepping order, body
    /// numbering): `particles`, `rigid`, `cloth`, `rope`, `springs`.
    #[must_use]
    pub fn systems(&self) -> Vec<&'static str> {
        self.systems.iter().map(|s| s.name()).collect()
    }

    /// The system of type `T`, when the world holds one.
    fn get<T: System>(&self) -> Option<&T> {
        self.systems
            .iter()
            .find_map(|s| (&**s as &dyn std::any::Any).downcast_ref::<T>())
    }

    /// The system of type `T`, mutably.
    fn get_mut<T: System>(&mut self) -> Option<&mut T> {
        self.systems
            .iter_mut()
            .find_map(|s| (&mut **s as &mut dyn std::any::Any).downcast_mut::<T>())
    }

    /// The spring system `name` (`cloth` or `springs`) with its world settings.
    fn spring_slot(&self, name: &str) -> Option<&Springs> {
        self.systems.iter().find_map(|s| {
            (&**s as &dyn std::any::Any)
                .downcast_ref::<Springs>()
                .filter(|sp| sp.name() == name)
        })
    }

    /// The particle system, when the scene has one.
    #[must_use]
    pub fn particles(&self) -> Option<&ParticleSystem> {
        self.get::<Particles>().map(|p| &p.0)
    }

    /// The scene's ropes.
    #[must_use]
    pub fn ropes(&self) -> &[Rope] {
        self.get::<Ropes>().map_or(&[], |r| &r.ropes)
    }

    /// The rigid-sphere system, when the scene has one.
    #[must_use]
    pub fn rigid(&self) -> Option<&RigidSpheres> {
        self.get::<Rigid>().map(|r| &r.sys)
    }

    /// The spring system `name` (`cloth` or `springs`), when the scene has it.
    #[must_use]
    pub fn spring_system(&self, name: &str) -> Option<&SpringSystem> {
        self.spring_slot(name).map(|s| &s.sys)
    }

    /// The integrator and substeps per world step of the spring system `name` (`cloth` or
    /// `springs`), when the scene has it.
    #[must_use]
    pub fn spring_method(&self, name: &str) -> Option<(vsim_springs::Integrator, u32)> {
        self.spring_slot(name)
            .map(|s| (s.sys.config().integrator, s.substeps))
    }

    /// Sets the integrator of the spring system `name` and the substeps it takes inside each
    /// world step (`dt / substeps` each; a plan's choice). Not during a step; switching to
    /// the implicit integrator allocates its buffers once.
    ///
    /// # Errors
    /// [`RunError::Usage`] when the world has no system `name` or `substeps` is 0.
    pub fn set_spring_method(
        &mut self,
        name: &str,
        integrator: vsim_springs::Integrator,
        substeps: u32,
    ) -> Result<(), RunError> {
        if substeps == 0 {
            return Err(RunError::Usage(format!(
                "{name}: substeps must be at least 1"
            )));
        }
        let slot = self.systems.iter_mut().find_map(|s| {
            (&mut **s as &mut dyn std::any::Any)
                .downcast_mut::<Springs>()
                .filter(|sp| sp.name() == name)
        });
        let Some(slot) = slot else {
            return Err(RunError::Usage(format!(
                "the world has no spring system `{name}`"
            )));
        };
        slot.sys.set_integrator(integrator);
        slot.substeps = substeps;
        Ok(())
    }

    /// Sets the rigid spheres' contact solver, substeps per world step and Gauss–Seidel sweeps
    /// per substep (a plan's choice; `Pgs` keeps the scene's `direct_chains`). Not during a
    /// step.
    ///
    /// # Errors
    /// [`RunError::Usage`] when the world has no rigid spheres or the system refuses the
    /// settings (0 substeps or sweeps).
    pub fn set_rigid_method(
        &mut self,
        method: ContactMethod,
        substeps: u32,
        sweeps: u32,
    ) -> Result<(), RunError> {
        let Some(Rigid { sys: rb, .. }) = self.get_mut::<Rigid>() else {
            return Err(RunError::Usage("the world has no rigid spheres".into()));
        };
        let mut c = *rb.config();
        c.solver = method;
        c.substeps = substeps;
        c.iterations = sweeps;
        rb.set_config(c).map_err(|e| RunError::Usage(e.to_string()))
    }

    /// The description rope `i` was built from (the scene's, with the world's gravity).
    #[must_use]
    pub fn rope_desc(&self, i: usize) -> Option<&vsim_spook_solver::RopeDesc> {
        self.get::<Ropes>().and_then(|r| r.descs.get(i))
    }

    /// Sets rope `i`'s linear solver, SPOOK substeps per world step and Gauss–Seidel sweep
    /// cap (a plan's choice): the rope is rebuilt from its description at its current
    /// state (positions, velocities, rest lengths, warm-start multipliers, a BDF2 history)
    /// with the substep rule off, and a `[[couple]]` joint to a sphere is kept at its rest
    /// length; a snapshot saves the method and a restore rebuilds it. Not during a step;
    /// allocates the rebuilt rope's buffers once.
    ///
    /// # Errors
    /// [`RunError::Usage`] when there is no rope `i` or it refuses the settings.
    pub fn set_rope_method(
        &mut self,
        i: usize,
        solver: vsim_spook_solver::SolverKind,
        substeps: u32,
        sweeps: u32,
    ) -> Result<(), RunError> {
        let ropes = self
            .get_mut::<Ropes>()
            .ok_or_else(|| RunError::Usage(format!("the world has no rope {i}")))?;
        ropes
            .rebuild(i, solver, substeps, sweeps, 0)
            .map_err(RunError::Usage)
    }

    /// The cloth system, when the scene has one.
    #[must_use]
    pub fn cloth(&self) -> Option<&SpringSystem> {
        self.spring_system("cloth")
    }
}

/// Broad-phase candidate pairs allowed in one step per sphere, plus [`PAIRS_FLOOR`].
pub const PAIRS_PER_SPHERE: usize = 256;

/// Candidate pairs allowed in one step whatever the count of spheres.
pub const PAIRS_FLOOR: usize = 1 << 16;

/// A step whose candidate pairs exceed `PAIRS_PER_SPHERE n + PAIRS_FLOOR` is stopped: the
/// spheres overlap far more than at load, or sweep far past their size in one step (the
/// particle system's exact free flight sweeps `|v| h + |g| h^2 / 2`), and the pairs would grow
/// as n². Non-overlapping spheres whose reach is bounded by their size stay far below it.
fn check_pairs(pairs: usize, n: usize) -> Result<(), String> {
    let budget = PAIRS_PER_SPHERE
        .saturating_mul(n)
        .saturating_add(PAIRS_FLOOR);
    if pairs > budget {
        Err(format!(
            "{pairs} broad-phase candidate pairs exceed the budget of {budget} ({PAIRS_PER_SPHERE} per sphere): the spheres move far past their size in one step or overlap heavily; reduce dt"
        ))
    } else {
        Ok(())
    }
}

/// The scene's planes and boxes as static shapes of the sphere systems.
fn static_shapes(scene: &Scene) -> Vec<StaticShape> {
    let o = &scene.obstacles;
    let planes = o
        .planes
        .iter()
        .map(|&(normal, offset)| StaticShape::Plane { normal, offset });
    let boxes = o.boxes.iter().map(|&(aabb, kind)| match kind {
        BoxKind::Walls => StaticShape::BoxInside(aabb),
        BoxKind::Solid => StaticShape::BoxOutside(aabb),
    });
    planes.chain(boxes).collect()
}

/// The scene's obstacles as mass–spring obstacles: planes, solid boxes (the report's cuboid) and
/// spheres; `walls` boxes are for the particle system only.
fn cloth_obstacles(scene: &Scene, friction: Real) -> Vec<Obstacle> {
    let o = &scene.obstacles;
    let planes = o.planes.iter().map(|&(normal, offset)| Obstacle::Plane {
        normal,
        offset,
        friction,
    });
    let boxes = o
        .boxes
        .iter()
        .filter(|(_, kind)| *kind == BoxKind::Solid)
        .map(|(aabb, _)| {
            Obstacle::Cuboid(Cuboid::new(aabb.centre(), aabb.half_extents(), friction))
        });
    let spheres = o
        .spheres
        .iter()
        .map(|&sphere| Obstacle::Sphere { sphere, friction });
    planes.chain(boxes).chain(spheres).collect()
}

/// A system's refusal of validated data, located at the header of the scene section it came
/// from (validation catches every refusal known; this is the fallback that still names the
/// section rather than `1:1`).
fn rejected(scene: &Scene, field: &str, e: &dyn std::fmt::Display) -> RunError {
    RunError::Scene(crate::error::SceneError::Invalid {
        path: scene.path.clone(),
        line: scene.section_line(field),
        col: 1,
        field: field.into(),
        message: format!("{e} (found while building the world)"),
    })
}
