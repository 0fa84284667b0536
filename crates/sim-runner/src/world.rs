//! The world: the systems a scene names and nothing else, stepped together on one clock.

use crate::error::RunError;
use crate::scene::{BoxKind, Scene};
use vsim_math::{Real, Vec3};
use vsim_rigid::{ParticleConfig, ParticleSystem, RigidError, RigidSpheres, StaticShape};
use vsim_spook_solver::{ContactMethod, Rope, SpookError};
use vsim_springs::{Cuboid, Integrator, Obstacle, SpringError, SpringSystem, SystemConfig};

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

/// The cloth integrators by name, in [`Integrator::ALL`]'s order (the `cloth.integrator` values).
const INTEGRATOR_CHOICES: [&str; Integrator::ALL.len()] = {
    let mut names = [""; Integrator::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Integrator::ALL[i].name();
        i += 1;
    }
    names
};

/// The rigid contact methods (the `rigid.solver` values), as the scene's `[rigid] solver` and
/// `direct_chains` name them: per island by the auto rule, projected Gauss–Seidel everywhere,
/// the same with chain islands solved exactly, every island exactly.
const RIGID_SOLVER_CHOICES: [&str; 4] = ["auto", "pgs", "pgs+direct_chains", "direct"];
/// The [`ContactMethod`] of each of [`RIGID_SOLVER_CHOICES`].
const RIGID_METHODS: [ContactMethod; 4] = [
    ContactMethod::Auto,
    ContactMethod::Pgs,
    ContactMethod::PgsDirectChains,
    ContactMethod::Direct,
];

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
    pub(crate) particles: Option<ParticleSystem>,
    pub(crate) rigid: Option<RigidSpheres>,
    /// Smallest radius of the rigid spheres (penetration is reported relative to it).
    pub(crate) rigid_min_radius: Real,
    pub(crate) cloth: Option<SpringSystem>,
    pub(crate) ropes: Vec<Rope>,
    pub(crate) springs: Option<SpringSystem>,
    /// Each rope's description as built (the scene's, with the world's gravity): what a
    /// re-planned rope is rebuilt from at its current state.
    pub(crate) rope_descs: Vec<vsim_spook_solver::RopeDesc>,
    /// The scene's own time step, the centre of the `dt` parameter's range.
    pub(crate) dt0: Real,
    /// Gravity, m/s² (for the energy check).
    pub(crate) gravity: Vec3,
    /// The cloth's stiffness relative to the scene's.
    pub(crate) cloth_factor: Real,
    /// The ropes' Gauss–Seidel iteration cap (the first rope's, set on all).
    pub(crate) rope_iterations: u32,
    /// Substeps of the cloth inside one world step (1 unless a plan says otherwise).
    pub(crate) cloth_substeps: u32,
    /// Substeps of the general spring system inside one world step.
    pub(crate) springs_substeps: u32,
    /// The scene's [`Scene::fingerprint`] (a snapshot names the scene it belongs to by it).
    pub(crate) fingerprint: u64,
    /// Ropes whose last particle hangs on a rigid sphere (`[[couple]]`); empty: nothing is
    /// coupled and the step is the uncoupled one.
    pub(crate) couplings: Vec<RopeOnSphere>,
    /// Cloth and rope particles colliding with the rigid spheres (`[[collide]]`); `None`:
    /// nothing collides across systems and the step is the uncoupled one.
    pub(crate) collide: Option<crate::couple::SphereContacts>,
}

/// A rope end attached to a rigid sphere, and the sphere's state at the start of the step in
/// progress (written before the rigid step, read by the rope's joint solve).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RopeOnSphere {
    pub(crate) rope: usize,
    pub(crate) sphere: usize,
    pub(crate) body: vsim_spook_solver::AttachedBody,
}

/// Sphere `i` of `rb` as a rope's attached body, its current state as the start state.
fn attached_body(
    rb: &RigidSpheres,
    i: usize,
) -> Result<vsim_spook_solver::AttachedBody, RigidError> {
    let omega = rb
        .angular_velocities()
        .get(i)
        .copied()
        .unwrap_or(Vec3::ZERO);
    Ok(vsim_spook_solver::AttachedBody {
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

impl World {
    /// Builds the systems `scene` names.
    ///
    /// # Errors
    /// [`RunError::Scene`] if a system rejects the scene's data (the runner's own validation
    /// normally catches it first).
    pub fn new(scene: &Scene) -> Result<Self, RunError> {
        let particles = match &scene.particles {
            Some(p) => {
                let statics = static_shapes(scene);
                let config = ParticleConfig {
                    gravity: scene.gravity,
                    octree: p.octree,
                    ..ParticleConfig::default()
                };
                let sys = ParticleSystem::new(config, &p.spheres, &statics)
                    .map_err(|e| rejected(scene, "particles", &e))?;
                Some(sys)
            }
            None => None,
        };
        let rigid = match &scene.rigid {
            Some(r) => {
                let config = vsim_rigid::RigidConfig {
                    gravity: scene.gravity,
                    ..r.config
                };
                Some(
                    RigidSpheres::new(config, &r.spheres, &static_shapes(scene))
                        .map_err(|e| rejected(scene, "rigid", &e))?,
                )
            }
            None => None,
        };
        let rigid_min_radius = scene.rigid.as_ref().map_or(1.0, |r| {
            r.spheres
                .iter()
                .map(|s| s.radius)
                .fold(Real::INFINITY, Real::min)
        });
        let cloth = match &scene.cloth {
            Some(c) => {
                let mut b = c.builder.clone();
                b.config.gravity = scene.gravity;
                b.obstacles.extend(cloth_obstacles(scene, c.friction));
                Some(b.build().map_err(|e| rejected(scene, "cloth", &e))?)
            }
            None => None,
        };
        let springs = match &scene.springs {
            Some(s) => {
                let config = SystemConfig {
                    gravity: scene.gravity,
                    ..s.config
                };
                let mut sys = SpringSystem::new(&s.particles, &s.springs, config)
                    .map_err(|e| rejected(scene, "springs", &e))?;
                sys.add_obstacles(&cloth_obstacles(scene, 0.5))
                    .map_err(|e| rejected(scene, "obstacles", &e))?;
                Some(sys)
            }
            None => None,
        };
        let mut ropes = Vec::with_capacity(scene.ropes.len());
        let mut rope_descs = Vec::with_capacity(scene.ropes.len());
        for (i, desc) in scene.ropes.iter().enumerate() {
            let mut d = desc.clone();
            d.gravity = scene.gravity;
            ropes.push(
                d.build()
                    .map_err(|e| rejected(scene, &format!("ropes[{i}]"), &e))?,
            );
            rope_descs.push(d);
        }
        let mut couplings = Vec::with_capacity(scene.couple.len());
        for (i, c) in scene.couple.iter().enumerate() {
            let field = format!("couple[{i}]");
            let (Some(rb), Some(rope)) = (rigid.as_ref(), ropes.get_mut(c.rope)) else {
                return Err(rejected(scene, &field, &"no such rope or rigid sphere"));
            };
            let body = attached_body(rb, c.rigid).map_err(|e| rejected(scene, &field, &e))?;
            rope.attach_end(c.point, &body)
                .map_err(|e| rejected(scene, &field, &e))?;
            couplings.push(RopeOnSphere {
                rope: c.rope,
                sphere: c.rigid,
                body,
            });
        }
        let collide = (!scene.collide.is_empty() && rigid.is_some()).then(|| {
            let attached: Vec<usize> = scene.couple.iter().map(|c| c.rope).collect();
            crate::couple::SphereContacts::new(scene.collide.clone(), &attached)
        });
        Ok(Self {
            couplings,
            collide,
            rigid,
            rigid_min_radius,
            cloth,
            ropes,
            rope_descs,
            springs,
            dt0: scene.dt,
            gravity: scene.gravity,
            cloth_factor: 1.0,
            rope_iterations: scene
                .ropes
                .first()
                .map_or(0, |r| r.gauss_seidel.max_iterations),
            cloth_substeps: 1,
            springs_substeps: 1,
            fingerprint: scene.fingerprint,
            obstacles: scene.obstacles.clone(),
            dt: scene.dt,
            step: 0,
            time: 0.0,
            time_base: 0.0,
            step_base: 0,
            particles,
        })
    }

    /// Advances every system by one time step.
    ///
    /// Order: particles, rigid spheres, cloth, springs, ropes. With `[[collide]]` the
    /// particle–sphere contacts are solved between the systems whose particles collide and
    /// the rigid step (docs/physics.md#particle-sphere-contact): particles, cloth, springs, the
    /// ropes not attached to a sphere, the contacts, the rigid spheres, the attached ropes.
    ///
    /// # Errors
    /// [`RunError::Diverged`] naming the step, the subsystem and the quantity; the world's state
    /// is then not to be trusted, but every frame written before is.
    pub fn step(&mut self) -> Result<StepReport, RunError> {
        let mut report = StepReport::default();
        let (step, time) = (self.step + 1, self.time);
        let diverged = |subsystem, reason| diverged(step, time, subsystem, reason);
        if let Some(c) = &mut self.collide {
            c.begin(self.cloth.as_ref(), &self.ropes);
        }
        if let Some(p) = &mut self.particles {
            let s = p.step(self.dt).map_err(|e| match e {
                RigidError::Diverged(d) => diverged("particles", d.what("sphere")),
                other => diverged("particles", other.to_string()),
            })?;
            check_pairs(s.candidate_pairs, p.len()).map_err(|r| diverged("particles", r))?;
            report.contacts += s.contacts;
            report.impacts += s.impacts;
            report.candidate_pairs += s.candidate_pairs;
            report.max_penetration = report.max_penetration.max(s.max_penetration);
            report.max_penetration_ratio =
                report.max_penetration_ratio.max(s.max_penetration_ratio);
        }
        let collide = self.collide.is_some();
        if !collide {
            self.step_rigid(&mut report, step, time)?;
        }
        if let Some(c) = &mut self.cloth {
            let h = self.dt / Real::from(self.cloth_substeps);
            let mut contacts = 0;
            for _ in 0..self.cloth_substeps {
                let s = c.step(h).map_err(|e| match e {
                    SpringError::Diverged(d) => diverged("cloth", d.what("particle")),
                    other => diverged("cloth", other.to_string()),
                })?;
                contacts = s.contacts as usize;
            }
            report.contacts += contacts;
        }
        if let Some(sp) = &mut self.springs {
            let h = self.dt / Real::from(self.springs_substeps);
            let mut contacts = 0;
            for _ in 0..self.springs_substeps {
                let s = sp.step(h).map_err(|e| match e {
                    SpringError::Diverged(d) => diverged("springs", d.what("particle")),
                    other => diverged("springs", other.to_string()),
                })?;
                contacts = s.contacts as usize;
            }
            report.contacts += contacts;
        }
        if collide {
            self.step_ropes(&mut report, step, time, Some(false))?;
            if let (Some(c), Some(rb)) = (&mut self.collide, &mut self.rigid) {
                c.solve(self.dt, rb, self.cloth.as_mut(), &mut self.ropes)
                    .map_err(|(subsystem, reason)| diverged(subsystem, reason))?;
                report.contacts += c.contacts;
            }
            self.step_rigid(&mut report, step, time)?;
            self.step_ropes(&mut report, step, time, Some(true))?;
            if let (Some(c), Some(rb)) = (&mut self.collide, &mut self.rigid) {
                c.settle(self.dt, rb, self.cloth.as_mut(), &mut self.ropes)
                    .map_err(|(subsystem, reason)| diverged(subsystem, reason))?;
            }
        } else {
            self.step_ropes(&mut report, step, time, None)?;
        }
        self.check_energy()
            .map_err(|(subsystem, reason)| diverged(subsystem, reason))?;
        self.step += 1;
        self.time = self.time_base + (self.step - self.step_base) as Real * self.dt;
        Ok(report)
    }

    /// The rigid spheres' step (the attached ropes' spheres' start state kept first).
    fn step_rigid(
        &mut self,
        report: &mut StepReport,
        step: u64,
        time: Real,
    ) -> Result<(), RunError> {
        let diverged = |subsystem, reason| diverged(step, time, subsystem, reason);
        if let Some(r) = &self.rigid {
            for c in &mut self.couplings {
                c.body =
                    attached_body(r, c.sphere).map_err(|e| diverged("rigid", e.to_string()))?;
            }
        }
        if let Some(r) = &mut self.rigid {
            let s = r.step(self.dt).map_err(|e| match e {
                RigidError::Diverged(d) => diverged("rigid", d.what("sphere")),
                other => diverged("rigid", other.to_string()),
            })?;
            check_pairs(s.candidate_pairs, r.len()).map_err(|r| diverged("rigid", r))?;
            report.contacts += s.contacts;
            report.candidate_pairs += s.candidate_pairs;
            report.iterations += s.iterations;
            report.rigid_solve = Some(s.solve);
            report.max_penetration = report.max_penetration.max(s.max_penetration);
            report.max_penetration_ratio = report
                .max_penetration_ratio
                .max(s.max_penetration / self.rigid_min_radius);
        }
        Ok(())
    }

    /// The ropes' steps: every rope (`attached = None`), or only those attached to a sphere
    /// (`Some(true)`) or not (`Some(false)`).
    fn step_ropes(
        &mut self,
        report: &mut StepReport,
        step: u64,
        time: Real,
        attached: Option<bool>,
    ) -> Result<(), RunError> {
        let diverged = |subsystem, reason| diverged(step, time, subsystem, reason);
        for (i, r) in self.ropes.iter_mut().enumerate() {
            let coupled = self.couplings.iter_mut().find(|c| c.rope == i);
            if attached.is_some_and(|a| a != coupled.is_some()) {
                continue;
            }
            let s = match (coupled, &mut self.rigid) {
                (Some(c), Some(rb)) => {
                    // The sphere's step is done: its velocities now hold gravity and contacts.
                    c.body.velocity = rb.velocities()[c.sphere];
                    c.body.angular_velocity = rb
                        .angular_velocities()
                        .get(c.sphere)
                        .copied()
                        .unwrap_or(Vec3::ZERO);
                    let (v, w) = (c.body.velocity, c.body.angular_velocity);
                    let s = r.step_attached(self.dt, &mut c.body);
                    if s.is_ok() {
                        rb.apply_joint_change(
                            c.sphere,
                            c.body.velocity - v,
                            c.body.angular_velocity - w,
                            self.dt,
                        )
                        .map_err(|e| diverged("rigid", e.to_string()))?;
                    }
                    s
                }
                _ => r.step(self.dt),
            };
            let s = s.map_err(|e| match e {
                SpookError::Diverged(d) => {
                    diverged("rope", format!("rope {i}: {}", d.what("particle")))
                }
                other => diverged("rope", format!("rope {i}: {other}")),
            })?;
            report.max_rel_violation = report.max_rel_violation.max(s.max_rel_violation);
            report.iterations += s.iterations;
        }
        Ok(())
    }

    /// A finite state can still hold an energy that overflows (`m g y` with masses, gravity
    /// and heights of 1e300): every system's kinetic and gravitational energy must be finite
    /// after a step, else the step diverged. The check is one plain pass per system
    /// (`sum m (v.v / 2 - g.x)`, no square root, no compensated sum: only finiteness is asked);
    /// the reported figures are the systems' own energies. The rigid system checks its energy
    /// inside its step; a spring whose own energy overflows is stopped by the springs crate's
    /// strain limit.
    fn check_energy(&self) -> Result<(), (&'static str, String)> {
        fn finite(m: &[Real], x: &[Vec3], v: &[Vec3], g: Vec3) -> bool {
            let mut e = 0.0;
            for ((m, x), v) in m.iter().zip(x).zip(v) {
                // A pinned particle may carry an infinite mass; it neither moves nor counts.
                if m.is_finite() {
                    e += m * (0.5 * v.length_squared() - g.dot(*x));
                }
            }
            e.is_finite()
        }
        let fail = |subsystem: &'static str, kinetic: Real, potential: Real| {
            Err((
                subsystem,
                format!("energy is not finite (kinetic {kinetic} J, potential {potential} J)"),
            ))
        };
        let g = self.gravity;
        if let Some(p) = &self.particles
            && !finite(p.masses(), p.positions(), p.velocities(), g)
        {
            return fail("particles", p.kinetic_energy(), p.potential_energy());
        }
        for (name, sys) in [("cloth", &self.cloth), ("springs", &self.springs)] {
            if let Some(c) = sys
                && !finite(c.masses(), c.positions(), c.velocities(), g)
            {
                return fail(name, c.kinetic_energy(), c.potential_energy());
            }
        }
        for (i, r) in self.ropes.iter().enumerate() {
            if !finite(r.masses(), r.positions(), r.velocities(), g) {
                return fail("rope", r.kinetic_energy(), r.potential_energy())
                    .map_err(|(s, reason)| (s, format!("rope {i}: {reason}")));
            }
        }
        Ok(())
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
        self.particles.as_ref().map_or(0, ParticleSystem::len)
            + self.rigid.as_ref().map_or(0, RigidSpheres::len)
            + self.cloth.as_ref().map_or(0, |c| c.positions().len())
            + self
                .ropes
                .iter()
                .map(|r| r.positions().len())
                .sum::<usize>()
            + self.springs.as_ref().map_or(0, |s| s.positions().len())
    }

    /// Calls `f(id, position, velocity, radius)` for every body, in id order: the one frame view
    /// that every output (CSV, frame streams, renderers) reads.
    pub fn for_each_body(&self, mut f: impl FnMut(usize, Vec3, Vec3, Real)) {
        if let Some(p) = &self.particles {
            let (x, v, r) = (p.positions(), p.velocities(), p.radii());
            for i in 0..p.len() {
                f(i, x[i], v[i], r[i]);
            }
        }
        let mut offset = self.particles.as_ref().map_or(0, ParticleSystem::len);
        if let Some(rb) = &self.rigid {
            let (x, v, r) = (rb.positions(), rb.velocities(), rb.radii());
            for i in 0..rb.len() {
                f(offset + i, x[i], v[i], r[i]);
            }
            offset += rb.len();
        }
        if let Some(c) = &self.cloth {
            for (i, (x, v)) in c.positions().iter().zip(c.velocities()).enumerate() {
                f(offset + i, *x, *v, 0.0);
            }
            offset += c.positions().len();
        }
        for r in &self.ropes {
            for (i, (x, v)) in r.positions().iter().zip(r.velocities()).enumerate() {
                f(offset + i, *x, *v, 0.0);
            }
            offset += r.positions().len();
        }
        if let Some(sp) = &self.springs {
            for (i, (x, v)) in sp.positions().iter().zip(sp.velocities()).enumerate() {
                f(offset + i, *x, *v, 0.0);
            }
        }
    }

    /// Id of the first body after the particle and rigid spheres (the cloth's first vertex).
    fn spheres_len(&self) -> usize {
        self.particles.as_ref().map_or(0, ParticleSystem::len)
            + self.rigid.as_ref().map_or(0, RigidSpheres::len)
    }

    /// Calls `f(id, mass, pinned)` for every body, in [`World::for_each_body`]'s order (for
    /// drawing pins and heavy particles). Masses in kg; a pinned body keeps its given mass.
    pub fn for_each_body_mass(&self, mut f: impl FnMut(usize, Real, bool)) {
        let mut id = 0;
        if let Some(p) = &self.particles {
            for &m in p.masses() {
                f(id, m, false);
                id += 1;
            }
        }
        if let Some(rb) = &self.rigid {
            for &m in rb.masses() {
                f(id, m, false);
                id += 1;
            }
        }
        if let Some(c) = &self.cloth {
            for (i, &m) in c.masses().iter().enumerate() {
                f(id, m, c.is_pinned(i) == Some(true));
                id += 1;
            }
        }
        for r in &self.ropes {
            for (&m, &w) in r.masses().iter().zip(r.inverse_masses()) {
                f(id, m, w == 0.0);
                id += 1;
            }
        }
        if let Some(sp) = &self.springs {
            for (i, &m) in sp.masses().iter().enumerate() {
                f(id, m, sp.is_pinned(i) == Some(true));
                id += 1;
            }
        }
    }

    /// Calls `f` for every triangle mesh (cloth) of the frame view.
    pub fn for_each_mesh(&self, mut f: impl FnMut(MeshView<'_>)) {
        if let Some(c) = &self.cloth {
            f(MeshView {
                subsystem: "cloth",
                first_body: self.spheres_len(),
                positions: c.positions(),
                triangles: c.triangles(),
            });
        }
    }

    /// Calls `f` for every polyline (rope) of the frame view.
    pub fn for_each_polyline(&self, mut f: impl FnMut(PolylineView<'_>)) {
        let mut first = self.spheres_len() + self.cloth.as_ref().map_or(0, |c| c.positions().len());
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

    /// The parameters that can be changed while the world runs, with their ranges and values:
    /// `dt` always; `cloth.stiffness_factor` and `cloth.integrator` (a choice: 0 explicit,
    /// 1 symplectic, 2 implicit Euler) with a cloth; `rope.iterations` (the Gauss–Seidel cap, an
    /// integer) with ropes; `rigid.iterations` (sweeps, an integer) and `rigid.solver` (a choice:
    /// auto, pgs, pgs+direct_chains, direct) with rigid spheres.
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
        if let Some(c) = &self.cloth {
            v.push(Param {
                name: "cloth.stiffness_factor",
                value: self.cloth_factor,
                min: 0.01,
                max: 5000.0,
                log: true,
                integer: false,
                choices: &[],
            });
            let current = Integrator::ALL
                .iter()
                .position(|&i| i == c.config().integrator)
                .unwrap_or(0);
            v.push(Param {
                name: "cloth.integrator",
                value: current as Real,
                min: 0.0,
                max: (Integrator::ALL.len() - 1) as Real,
                log: false,
                integer: true,
                choices: &INTEGRATOR_CHOICES,
            });
        }
        if !self.ropes.is_empty() {
            v.push(Param {
                name: "rope.iterations",
                value: Real::from(self.rope_iterations),
                min: 1.0,
                max: 1000.0,
                log: true,
                integer: true,
                choices: &[],
            });
        }
        if let Some(rb) = &self.rigid {
            let c = rb.config();
            v.push(Param {
                name: "rigid.iterations",
                value: Real::from(c.iterations),
                min: 1.0,
                max: 1e5,
                log: true,
                integer: true,
                choices: &[],
            });
            v.push(Param {
                name: "rigid.solver",
                value: RIGID_METHODS
                    .iter()
                    .position(|&m| m == c.method())
                    .unwrap_or(0) as Real,
                min: 0.0,
                max: (RIGID_METHODS.len() - 1) as Real,
                log: false,
                integer: true,
                choices: &RIGID_SOLVER_CHOICES,
            });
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
        match name {
            "dt" => self.set_dt(value),
            "cloth.stiffness_factor" => {
                let c = self.cloth.as_mut().expect("listed only with a cloth");
                c.scale_stiffness(value / self.cloth_factor)
                    .map_err(|e| RunError::Usage(e.to_string()))?;
                self.cloth_factor = value;
                Ok(())
            }
            "cloth.integrator" => {
                let c = self.cloth.as_mut().expect("listed only with a cloth");
                c.set_integrator(Integrator::ALL[value as usize]);
                Ok(())
            }
            "rope.iterations" => {
                for r in &mut self.ropes {
                    let mut gs = r.solver_mut().gs_settings();
                    gs.max_iterations = value as u32;
                    r.solver_mut().set_gs_settings(gs);
                }
                self.rope_iterations = value as u32;
                Ok(())
            }
            "rigid.iterations" | "rigid.solver" => {
                let rb = self.rigid.as_mut().expect("listed only with rigid spheres");
                let mut c = *rb.config();
                if name == "rigid.iterations" {
                    c.iterations = value as u32;
                } else {
                    // `PgsDirectChains` is spelt `Pgs` + `direct_chains`, as in a scene.
                    let m = RIGID_METHODS[value as usize];
                    c.direct_chains = m == ContactMethod::PgsDirectChains;
                    c.solver = if c.direct_chains {
                        ContactMethod::Pgs
                    } else {
                        m
                    };
                }
                rb.set_config(c).map_err(|e| RunError::Usage(e.to_string()))
            }
            _ => Err(RunError::Usage(format!("parameter `{name}` cannot be set"))),
        }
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
        let refused = |e: &dyn std::fmt::Display| {
            RunError::Usage(format!("body {id} cannot be dragged: {e}"))
        };
        let mut k = id;
        if let Some(p) = self.particles.as_mut() {
            if k < p.len() {
                let v = pull(p.positions()[k]);
                return p.set_velocity(k, v).map_err(|e| refused(&e));
            }
            k -= p.len();
        }
        if let Some(rb) = self.rigid.as_mut() {
            if k < rb.len() {
                let v = pull(rb.positions()[k]);
                return rb.set_velocity(k, v).map_err(|e| refused(&e));
            }
            k -= rb.len();
        }
        if let Some(c) = self.cloth.as_mut() {
            if k < c.positions().len() {
                let v = pull(c.positions()[k]);
                return c.set_velocity(k, v).map_err(|e| refused(&e));
            }
            k -= c.positions().len();
        }
        for r in &mut self.ropes {
            if k < r.positions().len() {
                let v = pull(r.positions()[k]);
                return r.set_velocity(k, v).map_err(|e| refused(&e));
            }
            k -= r.positions().len();
        }
        if let Some(sp) = self.springs.as_mut()
            && k < sp.positions().len()
        {
            let v = pull(sp.positions()[k]);
            return sp.set_velocity(k, v).map_err(|e| refused(&e));
        }
        Err(RunError::Usage(format!(
            "body {id} cannot be dragged: it does not exist (there are {})",
            self.body_count()
        )))
    }

    /// Kinetic energy over all systems, J.
    #[must_use]
    pub fn kinetic_energy(&self) -> Real {
        self.particles
            .as_ref()
            .map_or(0.0, ParticleSystem::kinetic_energy)
            + self
                .cloth
                .as_ref()
                .map_or(0.0, SpringSystem::kinetic_energy)
            + self.ropes.iter().map(Rope::kinetic_energy).sum::<Real>()
            + self
                .rigid
                .as_ref()
                .map_or(0.0, RigidSpheres::kinetic_energy)
            + self
                .springs
                .as_ref()
                .map_or(0.0, SpringSystem::kinetic_energy)
    }

    /// Potential energy over all systems (gravity, zero at the origin, plus spring energy), J.
    #[must_use]
    pub fn potential_energy(&self) -> Real {
        self.particles
            .as_ref()
            .map_or(0.0, ParticleSystem::potential_energy)
            + self
                .cloth
                .as_ref()
                .map_or(0.0, SpringSystem::potential_energy)
            + self.ropes.iter().map(Rope::potential_energy).sum::<Real>()
            + self
                .rigid
                .as_ref()
                .map_or(0.0, RigidSpheres::potential_energy)
            + self
                .springs
                .as_ref()
                .map_or(0.0, SpringSystem::potential_energy)
    }

    /// The particle system, when the scene has one.
    #[must_use]
    pub fn particles(&self) -> Option<&ParticleSystem> {
        self.particles.as_ref()
    }

    /// The names of the systems this world holds, in stepping order.
    #[must_use]
    pub fn systems(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.particles.is_some() {
            v.push("particles");
        }
        if self.rigid.is_some() {
            v.push("rigid");
        }
        if self.cloth.is_some() {
            v.push("cloth");
        }
        if !self.ropes.is_empty() {
            v.push("rope");
        }
        if self.springs.is_some() {
            v.push("springs");
        }
        v
    }

    /// The scene's ropes.
    #[must_use]
    pub fn ropes(&self) -> &[Rope] {
        &self.ropes
    }

    /// The rigid-sphere system, when the scene has one.
    #[must_use]
    pub fn rigid(&self) -> Option<&RigidSpheres> {
        self.rigid.as_ref()
    }

    /// The spring system `name` (`cloth` or `springs`), when the scene has it.
    #[must_use]
    pub fn spring_system(&self, name: &str) -> Option<&SpringSystem> {
        match name {
            "cloth" => self.cloth.as_ref(),
            "springs" => self.springs.as_ref(),
            _ => None,
        }
    }

    /// The integrator and substeps per world step of the spring system `name` (`cloth` or
    /// `springs`), when the scene has it.
    #[must_use]
    pub fn spring_method(&self, name: &str) -> Option<(vsim_springs::Integrator, u32)> {
        let s = match name {
            "cloth" => self.cloth_substeps,
            "springs" => self.springs_substeps,
            _ => return None,
        };
        self.spring_system(name)
            .map(|sys| (sys.config().integrator, s))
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
        let (sys, slot) = match name {
            "cloth" => (self.cloth.as_mut(), &mut self.cloth_substeps),
            "springs" => (self.springs.as_mut(), &mut self.springs_substeps),
            _ => (None, &mut self.cloth_substeps),
        };
        let Some(sys) = sys else {
            return Err(RunError::Usage(format!(
                "the world has no spring system `{name}`"
            )));
        };
        sys.set_integrator(integrator);
        *slot = substeps;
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
        let Some(rb) = self.rigid.as_mut() else {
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
        self.rope_descs.get(i)
    }

    /// Sets rope `i`'s linear solver, SPOOK substeps per world step and Gauss–Seidel sweep
    /// cap (a plan's choice): the rope is rebuilt from its description at its current
    /// positions, velocities and rest lengths (the warm-start multipliers and a BDF2 history
    /// start afresh). Not during a step; allocates the rebuilt rope's buffers once.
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
        let (Some(rope), Some(desc)) = (self.ropes.get(i), self.rope_descs.get(i)) else {
            return Err(RunError::Usage(format!("the world has no rope {i}")));
        };
        let d = crate::plan::ropes::desc_at(rope, desc, solver, substeps, sweeps);
        let built = d
            .build()
            .map_err(|e| RunError::Usage(format!("rope {i}: {e}")))?;
        self.ropes[i] = built;
        self.rope_descs[i].solver = solver;
        self.rope_descs[i].method.substeps = substeps;
        self.rope_descs[i].method.max_auto_substeps = 0;
        self.rope_descs[i].gauss_seidel.max_iterations = sweeps;
        Ok(())
    }

    /// The cloth system, when the scene has one.
    #[must_use]
    pub fn cloth(&self) -> Option<&SpringSystem> {
        self.cloth.as_ref()
    }
}

/// The error of a step that diverged.
fn diverged(step: u64, time: Real, subsystem: &'static str, reason: String) -> RunError {
    RunError::Diverged {
        step,
        time,
        subsystem,
        reason,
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
