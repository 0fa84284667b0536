//! The mass–spring system: descriptions, configuration, state, energies and the step.

use crate::SpringError;
use crate::collide::Obstacle;
use crate::implicit::ImplicitBuffers;
use crate::obstacle_index::{DEFAULT_OBSTACLE_OCTREE_THRESHOLD, ObstacleIndex};
use crate::verlet::VerletState;
use vsim_math::{CompensatedSum, Divergence, Real, Vec3, is_finite_vec};

/// One particle as given to [`SpringSystem::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Particle {
    /// Initial position.
    pub position: Vec3,
    /// Initial velocity (ignored, set to zero, for a pinned particle).
    pub velocity: Vec3,
    /// Mass, positive and finite (the report uses 0.5).
    pub mass: Real,
    /// A pinned particle never moves: it has infinite effective mass (inverse mass 0) and is
    /// filtered out of the implicit solve (Baraff–Witkin's constraint filter).
    pub pinned: bool,
}

impl Particle {
    /// A free particle at rest.
    #[must_use]
    pub const fn new(position: Vec3, mass: Real) -> Self {
        Self {
            position,
            velocity: Vec3::ZERO,
            mass,
            pinned: false,
        }
    }

    /// A pinned particle.
    #[must_use]
    pub const fn pinned(position: Vec3, mass: Real) -> Self {
        Self {
            position,
            velocity: Vec3::ZERO,
            mass,
            pinned: true,
        }
    }
}

/// One spring between particles `a` and `b` (docs/physics.md#springs-energy: report eq. 2.1–2.7,
/// corrected).
///
/// With `p`, `q` the positions of `a`, `b`, `l = |p - q|` and rest length `l0`
/// (the distance at build time for the cloth builders):
///
/// - energy (report eq. 2.3 with its missing square): `E = 1/2 k (|p - q| - l0)^2`;
/// - gradient (report eq. 2.4 with its missing `k`): `grad_p E = k (1 - l0/l) (p - q)`,
///   `grad_q E = -grad_p E`;
/// - force on `p` (report eq. 2.7, correct): `F = -grad_p E = k (l0 - l) (p - q)/l`;
/// - optional axial damping `F_d = -d ((v_p - v_q) . n) n`, `n = (p - q)/l`, on `p`, and the
///   opposite on `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Spring {
    /// First particle index.
    pub a: u32,
    /// Second particle index.
    pub b: u32,
    /// Rest length `l0 >= 0`.
    pub rest_length: Real,
    /// Stiffness `k >= 0` (the report uses 0.5).
    pub stiffness: Real,
    /// Axial damping coefficient `d >= 0` (0 in the report).
    pub damping: Real,
}

/// Time integrator of a [`SpringSystem`], chosen per system.
///
/// This enum is the one list of methods: [`Integrator::ALL`], [`Integrator::name`] (the scene
/// and viewer names) and [`Integrator::order`] are built from it, so a new method is one entry
/// here plus its step function. For a mode `x'' = -w^2 x - r x'` (`r = c/m`; undamped when
/// `c = 0`) their linear stability is (derivations in the functions of [`crate::stability`]):
///
/// | integrator | order | force evaluations | stable while |
/// |---|---|---|---|
/// | explicit Euler | 1 | 1 | `h w^2 < r` (never when `c = 0`: amplification `sqrt(1 + h^2 w^2)`) |
/// | symplectic Euler | 1 | 1 | `h w < 2 sqrt(1 - h r/2)` |
/// | velocity Verlet | 2 | 1 (the last one reused) | `h w < 2` (any `r` with `h r < 2`) |
/// | implicit Euler | 1 | 1 + Jacobian + CG iterations | always (for `K` positive semidefinite) |
/// | BDF2 | 2 | 1 + Jacobian + CG iterations | always (A-stable; for `K` positive semidefinite) |
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Integrator {
    /// Forward Euler as in the report: `x += h v; v += h a(x, v)` (both from the old state).
    /// Order 1, one force pass per step; amplifies every undamped mode by `sqrt(1 + h^2 w^2)`
    /// per step, so with damping `c` it is stable only while `h w^2 < c/m`.
    ExplicitEuler,
    /// Semi-implicit (symplectic) Euler: `v += h a(x, v); x += h v` (new velocity).
    /// Order 1, one force pass per step; energy stays bounded (undamped) while `h w_max < 2`.
    #[default]
    SymplecticEuler,
    /// Störmer–Verlet in its velocity form (kick–drift–kick), the damping forces treated to
    /// second order (see the `verlet` module): order 2, one force pass per step (the force at
    /// the end of a step is the next step's first), symplectic and time-reversible undamped,
    /// stable while `h w_max < 2`.
    Verlet,
    /// Linearised backward Euler (Baraff–Witkin 1998): solve
    /// `(M - h D - h^2 K) dv = h (f + h K v)` by preconditioned conjugate gradients,
    /// `v += dv; x += h v`. Order 1, unconditionally stable for springs (with the
    /// compressed-spring clamp), numerically damped. Cost: one force + Jacobian pass and one
    /// spring pass per CG iteration.
    ImplicitEuler,
    /// Two-step backward differentiation (BDF2), linearised like implicit Euler and solved by
    /// the same conjugate gradients on `(M - b h D - b^2 h^2 K) dv = ..`, `b = 2/3`, started
    /// (and restarted after a change of step or state) by one implicit Euler step. Order 2,
    /// A-stable, numerically damped far less than implicit Euler: an undamped mode's energy
    /// falls by `O((h w)^4)` per step instead of `O((h w)^2)` (see the `implicit` module).
    Bdf2,
}

impl Integrator {
    /// All integrators, in a fixed order (for sweeps, the scene names and the viewer's
    /// select): first order first, then second order.
    pub const ALL: [Self; 5] = [
        Self::ExplicitEuler,
        Self::SymplecticEuler,
        Self::ImplicitEuler,
        Self::Verlet,
        Self::Bdf2,
    ];

    /// The name used in scenes and the viewer: `explicit_euler`, `symplectic_euler`,
    /// `implicit_euler`, `verlet`, `bdf2`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::ExplicitEuler => "explicit_euler",
            Self::SymplecticEuler => "symplectic_euler",
            Self::ImplicitEuler => "implicit_euler",
            Self::Verlet => "verlet",
            Self::Bdf2 => "bdf2",
        }
    }

    /// The integrator called `name` (see [`Integrator::name`]), if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.name() == name)
    }

    /// The order of accuracy: the global error is `O(h^order)` on a smooth motion.
    #[must_use]
    pub const fn order(self) -> u32 {
        match self {
            Self::ExplicitEuler | Self::SymplecticEuler | Self::ImplicitEuler => 1,
            Self::Verlet | Self::Bdf2 => 2,
        }
    }

    /// Whether each step solves a linear system (conjugate gradients on the Baraff–Witkin
    /// matrix): unconditionally stable, more work per step.
    #[must_use]
    pub const fn is_implicit(self) -> bool {
        matches!(self, Self::ImplicitEuler | Self::Bdf2)
    }
}

/// Conjugate-gradient settings of the implicit integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CgConfig {
    /// Stop when `|r| <= tolerance * |b|` (2-norms over the free particles).
    pub tolerance: Real,
    /// Upper bound on iterations per step.
    pub max_iterations: u32,
}

impl Default for CgConfig {
    /// `tolerance = 1e-10`, `max_iterations = 500`.
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 500,
        }
    }
}

/// When a step counts as diverged (besides any non-finite position or velocity, which always
/// does).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DivergenceLimits {
    /// Largest allowed spring strain `|l - l0| / l0` (default 100). Not 10: the report's own
    /// cloth (k = 0.5) hung by two corners settles at a strain of 6.7 near the corners and
    /// overshoots to 10.9 on the way (Provot's super-elastic effect), without diverging.
    pub max_strain: Real,
    /// Largest allowed kinetic energy (default `+inf`, not checked).
    pub max_kinetic_energy: Real,
}

impl Default for DivergenceLimits {
    fn default() -> Self {
        Self {
            max_strain: 100.0,
            max_kinetic_energy: Real::INFINITY,
        }
    }
}

/// Global settings of a [`SpringSystem`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SystemConfig {
    /// Gravitational acceleration (the report: `(0, -0.00981, 0)`).
    pub gravity: Vec3,
    /// Per-particle damping coefficient `c >= 0`: each free particle feels `-c v`. The report's
    /// "damping -0.0125" is read as this force with `c = 0.0125`.
    pub damping: Real,
    /// The time integrator.
    pub integrator: Integrator,
    /// Conjugate-gradient settings (implicit integrator only).
    pub cg: CgConfig,
    /// Divergence detection.
    pub limits: DivergenceLimits,
    /// Collisions go through an octree over the obstacles' bounding spheres when the system
    /// holds more than this many bounded obstacles (cuboids and spheres; planes are always
    /// tested), and through the plain loop (every obstacle against every particle) otherwise.
    /// Both give bit-identical results; the octree costs one query per particle (plus one per
    /// contact) instead of one test per obstacle. Default
    /// [`DEFAULT_OBSTACLE_OCTREE_THRESHOLD`] (8); `usize::MAX` never uses the octree, 0
    /// always does.
    #[cfg_attr(feature = "serde", serde(default = "default_octree_threshold"))]
    pub obstacle_octree_threshold: usize,
}

#[cfg(feature = "serde")]
fn default_octree_threshold() -> usize {
    DEFAULT_OBSTACLE_OCTREE_THRESHOLD
}

impl SystemConfig {
    /// The report's values: gravity `(0, -0.00981, 0)`, damping `c = 0.0125`, explicit Euler.
    #[must_use]
    pub fn report() -> Self {
        Self {
            gravity: Vec3::new(0.0, -0.00981, 0.0),
            damping: 0.0125,
            integrator: Integrator::ExplicitEuler,
            cg: CgConfig::default(),
            limits: DivergenceLimits::default(),
            obstacle_octree_threshold: DEFAULT_OBSTACLE_OCTREE_THRESHOLD,
        }
    }
}

impl Default for SystemConfig {
    /// The report's gravity and damping with symplectic Euler.
    fn default() -> Self {
        Self {
            integrator: Integrator::SymplecticEuler,
            ..Self::report()
        }
    }
}

/// What one [`SpringSystem::step`] measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// The number of this step, counted from 1 (the step count after it).
    pub step: u64,
    /// Largest spring strain `|l - l0| / l0` at the start of the step (springs with `l0 = 0`
    /// are skipped).
    pub max_strain: Real,
    /// Conjugate-gradient iterations used (0 for the explicit integrators).
    pub cg_iterations: u32,
    /// Final relative CG residual `|r| / |b|` (0 for the explicit integrators).
    pub cg_relative_residual: Real,
    /// Particle–obstacle contacts resolved in this step.
    pub contacts: u32,
    /// The largest depth \[m\] a particle had inside an obstacle after the integration, before
    /// the collision pass moved it out (0 without contacts): how far the step let it in.
    pub max_contact_depth: Real,
    /// Each phase's time in this step (zero unless [`SpringSystem::set_timings`] is on):
    /// `solve` the integrator's step (forces, the implicit methods' conjugate gradients and
    /// the integration, which the integrators fuse), `narrow` the obstacle pass (its index
    /// query included); `broad` and `integrate` stay zero.
    pub phases: vsim_math::PhaseTimes,
}

/// A mass–spring system: particles, springs, gravity, per-particle damping, static obstacles.
///
/// State is stored as arrays (positions, velocities, inverse masses; spring ends, rest lengths,
/// stiffnesses); every buffer a step needs is allocated when the system is built, so
/// [`SpringSystem::step`] never allocates, and the same input gives bit-identical output.
#[derive(Clone, Debug)]
pub struct SpringSystem {
    pub(crate) pos: Vec<Vec3>,
    pub(crate) vel: Vec<Vec3>,
    pub(crate) mass: Vec<Real>,
    pub(crate) inv_mass: Vec<Real>,
    pub(crate) force: Vec<Vec3>,
    pub(crate) ends: Vec<[u32; 2]>,
    pub(crate) rest: Vec<Real>,
    /// `1 / rest` (0 where the rest length is 0), so the hot loop multiplies instead of divides.
    pub(crate) inv_rest: Vec<Real>,
    pub(crate) stiff: Vec<Real>,
    pub(crate) sdamp: Vec<Real>,
    pub(crate) config: SystemConfig,
    pub(crate) obstacles: Vec<Obstacle>,
    pub(crate) obstacle_index: ObstacleIndex,
    pub(crate) triangles: Vec<[u32; 3]>,
    pub(crate) implicit: ImplicitBuffers,
    pub(crate) verlet: VerletState,
    /// Threads: the parallel pass's buffers, when [`SpringSystem::set_parallel`] turned it on.
    #[cfg(feature = "parallel")]
    pub(crate) par: Option<crate::parallel::ParallelBuffers>,
    pub(crate) steps: u64,
    /// Whether a step times its phases ([`SpringSystem::set_timings`]).
    pub(crate) timings: bool,
}

impl SpringSystem {
    /// Builds a system from particle and spring descriptions.
    ///
    /// # Errors
    /// [`SpringError::InvalidParticle`] for a mass that is not positive and finite or a non-finite
    /// position or velocity; [`SpringError::InvalidSpring`] for an end out of range, equal ends, or
    /// a rest length, stiffness or damping that is negative or non-finite;
    /// [`SpringError::InvalidConfig`] for non-finite gravity, negative or non-finite damping, or
    /// unusable CG or divergence settings.
    pub fn new(
        particles: &[Particle],
        springs: &[Spring],
        config: SystemConfig,
    ) -> Result<Self, SpringError> {
        validate_config(&config)?;
        let n = particles.len();
        if u32::try_from(n).is_err() {
            return Err(SpringError::InvalidConfig {
                field: "particle count",
                reason: "more than u32::MAX particles",
            });
        }
        let mut pos = Vec::with_capacity(n);
        let mut vel = Vec::with_capacity(n);
        let mut mass = Vec::with_capacity(n);
        let mut inv_mass = Vec::with_capacity(n);
        for (index, p) in particles.iter().enumerate() {
            if !(p.mass.is_finite() && p.mass > 0.0) {
                return Err(SpringError::InvalidParticle {
                    index,
                    reason: "mass must be positive and finite",
                });
            }
            if !is_finite_vec(p.position) || !is_finite_vec(p.velocity) {
                return Err(SpringError::InvalidParticle {
                    index,
                    reason: "position and velocity must be finite",
                });
            }
            pos.push(p.position);
            vel.push(if p.pinned { Vec3::ZERO } else { p.velocity });
            mass.push(p.mass);
            inv_mass.push(if p.pinned { 0.0 } else { 1.0 / p.mass });
        }
        let m = springs.len();
        let mut ends = Vec::with_capacity(m);
        let mut rest = Vec::with_capacity(m);
        let mut stiff = Vec::with_capacity(m);
        let mut sdamp = Vec::with_capacity(m);
        for (index, s) in springs.iter().enumerate() {
            let bad = |reason| Err(SpringError::InvalidSpring { index, reason });
            if s.a as usize >= n || s.b as usize >= n {
                return bad("particle index out of range");
            }
            if s.a == s.b {
                return bad("both ends are the same particle");
            }
            if !(s.rest_length.is_finite() && s.rest_length >= 0.0) {
                return bad("rest length must be finite and >= 0");
            }
            if !(s.stiffness.is_finite() && s.stiffness >= 0.0) {
                return bad("stiffness must be finite and >= 0");
            }
            if !(s.damping.is_finite() && s.damping >= 0.0) {
                return bad("damping must be finite and >= 0");
            }
            ends.push([s.a, s.b]);
            rest.push(s.rest_length);
            stiff.push(s.stiffness);
            sdamp.push(s.damping);
        }
        let implicit = if config.integrator.is_implicit() {
            ImplicitBuffers::new(n, m, config.integrator == Integrator::Bdf2)
        } else {
            ImplicitBuffers::default()
        };
        let verlet = if config.integrator == Integrator::Verlet {
            VerletState::new(n)
        } else {
            VerletState::default()
        };
        Ok(Self {
            pos,
            vel,
            mass,
            inv_mass,
            force: vec![Vec3::ZERO; n],
            ends,
            inv_rest: rest
                .iter()
                .map(|&l| if l > 0.0 { 1.0 / l } else { 0.0 })
                .collect(),
            rest,
            stiff,
            sdamp,
            config,
            obstacles: Vec::new(),
            obstacle_index: ObstacleIndex::default(),
            triangles: Vec::new(),
            implicit,
            verlet,
            #[cfg(feature = "parallel")]
            par: None,
            steps: 0,
            timings: false,
        })
    }

    /// Runs the force pass and the explicit integrators on rayon's current thread pool (the
    /// global one, or the one a caller `install`s), or back on the calling thread.
    ///
    /// The results are bit-identical to the serial loop at every thread count (see the
    /// `parallel` module's documentation; tested at 1, 2, 4 and 8 threads). Turning it on
    /// allocates the per-range spring lists once (4 bytes per spring, a little more for the
    /// springs across ranges); steps allocate nothing. The implicit integrator and the
    /// obstacle pass stay serial. Off by default: measure before turning it on (see the crate
    /// README).
    #[cfg(feature = "parallel")]
    pub fn set_parallel(&mut self, on: bool) {
        self.par = on.then(|| crate::parallel::ParallelBuffers::new(self.pos.len(), &self.ends));
    }

    /// `true` when [`SpringSystem::set_parallel`] turned threads on.
    #[cfg(feature = "parallel")]
    #[must_use]
    pub fn is_parallel(&self) -> bool {
        self.par.is_some()
    }

    /// The force pass ([`SpringSystem::accumulate_forces`]), on threads when turned on.
    pub(crate) fn forces(&mut self) -> Real {
        #[cfg(feature = "parallel")]
        if self.par.is_some() {
            return crate::parallel::accumulate_forces(self);
        }
        self.accumulate_forces()
    }

    /// The state was changed between steps: integrators that carry information from one step
    /// to the next (Verlet's stored force, BDF2's history) start afresh.
    fn state_changed(&mut self) {
        self.verlet.invalidate();
        self.implicit.invalidate_history();
    }

    /// The force pass and the update of an explicit integrator, on threads when turned on.
    fn explicit_step(&mut self, h: Real, symplectic: bool) -> Real {
        #[cfg(feature = "parallel")]
        if self.par.is_some() {
            let strain = crate::parallel::accumulate_forces(self);
            if symplectic {
                crate::parallel::symplectic(self, h);
            } else {
                crate::parallel::explicit(self, h);
            }
            return strain;
        }
        let strain = self.accumulate_forces();
        if symplectic {
            crate::symplectic::step(self, h);
        } else {
            crate::explicit::step(self, h);
        }
        strain
    }

    /// Advances the system by one step of length `h` with its integrator, then resolves
    /// obstacle contacts (see [`crate::Obstacle`]) and checks for divergence.
    ///
    /// # Errors
    /// [`SpringError::InvalidStep`] when `h` is not positive and finite (the state is left
    /// untouched); [`SpringError::Diverged`] when, after the step, a position or velocity is
    /// non-finite, or the strain at the start of the step or the kinetic energy after it passes
    /// its [`DivergenceLimits`]. The step has still been taken; the error names its number (counted from 1).
    pub fn step(&mut self, h: Real) -> Result<StepStats, SpringError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SpringError::InvalidStep { h });
        }
        let mut stats = StepStats {
            step: self.steps + 1,
            ..StepStats::default()
        };
        let mut clock = vsim_math::PhaseClock::start(self.timings);
        match self.config.integrator {
            Integrator::ExplicitEuler => stats.max_strain = self.explicit_step(h, false),
            Integrator::SymplecticEuler => stats.max_strain = self.explicit_step(h, true),
            Integrator::Verlet => stats.max_strain = crate::verlet::step(self, h),
            Integrator::ImplicitEuler | Integrator::Bdf2 => {
                let (strain, iters, res) = if self.config.integrator == Integrator::Bdf2 {
                    crate::implicit::step_bdf2(self, h)
                } else {
                    crate::implicit::step(self, h)
                };
                stats.max_strain = strain;
                stats.cg_iterations = iters;
                stats.cg_relative_residual = res;
            }
        }
        stats.phases.solve = clock.lap();
        (stats.contacts, stats.max_contact_depth) = crate::collide::resolve_all(self);
        stats.phases.narrow = clock.lap();
        if stats.contacts > 0 {
            // The collision pass moved particles: a non-smooth change that Verlet's stored
            // force and BDF2's history do not know of.
            self.state_changed();
        }
        self.steps += 1;
        self.check_divergence(&stats)?;
        Ok(stats)
    }

    /// Whether each step times its phases into [`StepStats::phases`] (`std::time::Instant`).
    /// Off by default: a step then reads no clock. Timings never change the physics: the same
    /// bits either way.
    pub fn set_timings(&mut self, on: bool) {
        self.timings = on;
    }

    fn check_divergence(&self, stats: &StepStats) -> Result<(), SpringError> {
        let step = stats.step;
        let diverged = |d| Err(SpringError::Diverged(d));
        for (i, (p, v)) in self.pos.iter().zip(&self.vel).enumerate() {
            if !is_finite_vec(*p) {
                return diverged(Divergence::non_finite(
                    step,
                    "position",
                    Some(i),
                    p.length(),
                ));
            }
            if !is_finite_vec(*v) {
                return diverged(Divergence::non_finite(
                    step,
                    "velocity",
                    Some(i),
                    v.length(),
                ));
            }
        }
        let limits = &self.config.limits;
        if !(stats.max_strain <= limits.max_strain) {
            return diverged(Divergence::past_limit(
                step,
                "strain",
                None,
                stats.max_strain,
                "largest spring strain above DivergenceLimits::max_strain",
            ));
        }
        if limits.max_kinetic_energy.is_finite() {
            let ke = self.kinetic_energy();
            if !(ke <= limits.max_kinetic_energy) {
                return diverged(Divergence::past_limit(
                    step,
                    "kinetic energy",
                    None,
                    ke,
                    "kinetic energy above DivergenceLimits::max_kinetic_energy",
                ));
            }
        }
        Ok(())
    }

    /// Adds a static obstacle that every free particle collides with (and rebuilds the
    /// obstacle octree when the system holds more than
    /// [`SystemConfig::obstacle_octree_threshold`] bounded obstacles; to add many, use
    /// [`SpringSystem::add_obstacles`], which builds it once).
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when the obstacle is degenerate (see
    /// [`Obstacle::validate`]) or the system would hold more than `u32::MAX` obstacles.
    pub fn add_obstacle(&mut self, obstacle: Obstacle) -> Result<(), SpringError> {
        self.add_obstacles(&[obstacle])
    }

    /// Adds static obstacles, then builds the obstacle octree once if the system holds more
    /// than [`SystemConfig::obstacle_octree_threshold`] bounded obstacles. All or nothing: on
    /// an error no obstacle is added.
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when an obstacle is degenerate (see [`Obstacle::validate`])
    /// or the system would hold more than `u32::MAX` obstacles.
    pub fn add_obstacles(&mut self, obstacles: &[Obstacle]) -> Result<(), SpringError> {
        for o in obstacles {
            o.validate()?;
        }
        if u32::try_from(self.obstacles.len() + obstacles.len()).is_err() {
            return Err(SpringError::InvalidConfig {
                field: "obstacle count",
                reason: "more than u32::MAX obstacles",
            });
        }
        self.obstacles.extend_from_slice(obstacles);
        self.obstacle_index
            .rebuild(&self.obstacles, self.config.obstacle_octree_threshold);
        Ok(())
    }

    /// Sets [`SystemConfig::obstacle_octree_threshold`] and rebuilds (or drops) the obstacle
    /// octree accordingly (allocates; not during a step). Results do not depend on it.
    pub fn set_obstacle_octree_threshold(&mut self, threshold: usize) {
        self.config.obstacle_octree_threshold = threshold;
        self.obstacle_index.rebuild(&self.obstacles, threshold);
    }

    /// `true` when contacts go through the obstacle octree (more than
    /// [`SystemConfig::obstacle_octree_threshold`] bounded obstacles), `false` for the plain
    /// loop.
    #[must_use]
    pub fn uses_obstacle_octree(&self) -> bool {
        self.obstacle_index.active
    }

    /// The static obstacles.
    #[must_use]
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Changes the integrator (allocating the implicit solver's buffers if needed; not
    /// during a step).
    pub fn set_integrator(&mut self, integrator: Integrator) {
        let (n, bdf2) = (self.pos.len(), integrator == Integrator::Bdf2);
        if integrator.is_implicit() && !self.implicit.is_sized(n, bdf2) {
            self.implicit = ImplicitBuffers::new(n, self.ends.len(), bdf2);
        }
        if integrator == Integrator::Verlet && !self.verlet.is_sized(n) {
            self.verlet = VerletState::new(n);
        }
        self.config.integrator = integrator;
        self.state_changed();
    }

    /// Replaces the divergence limits.
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when a limit is NaN or not positive.
    pub fn set_limits(&mut self, limits: DivergenceLimits) -> Result<(), SpringError> {
        let mut c = self.config;
        c.limits = limits;
        validate_config(&c)?;
        self.config = c;
        Ok(())
    }

    /// Sets the triangle list (for rendering; the physics does not use it).
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when an index is out of range.
    pub fn set_triangles(&mut self, triangles: Vec<[u32; 3]>) -> Result<(), SpringError> {
        let n = self.pos.len();
        if triangles.iter().flatten().any(|&i| i as usize >= n) {
            return Err(SpringError::InvalidConfig {
                field: "triangles",
                reason: "particle index out of range",
            });
        }
        self.triangles = triangles;
        Ok(())
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SystemConfig {
        &self.config
    }

    /// Number of steps taken.
    #[must_use]
    pub fn step_count(&self) -> u64 {
        self.steps
    }

    /// Particle positions.
    #[must_use]
    pub fn positions(&self) -> &[Vec3] {
        &self.pos
    }

    /// Particle velocities.
    #[must_use]
    pub fn velocities(&self) -> &[Vec3] {
        &self.vel
    }

    /// Particle masses (as given; pinned particles keep theirs but never move).
    #[must_use]
    pub fn masses(&self) -> &[Real] {
        &self.mass
    }

    /// Sets the velocity of free particle `i` between steps (interactive dragging); the next
    /// step integrates from it like from any other state.
    ///
    /// # Errors
    /// [`SpringError::InvalidParticle`] when `i` is out of range or pinned (a pinned particle never
    /// moves), or `v` is not finite.
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), SpringError> {
        let bad = |reason| Err(SpringError::InvalidParticle { index: i, reason });
        match self.inv_mass.get(i) {
            None => bad("index out of range"),
            Some(0.0) => bad("pinned particles cannot be moved"),
            Some(_) if !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()) => {
                bad("velocity must be finite")
            }
            Some(_) => {
                self.vel[i] = v;
                self.state_changed();
                Ok(())
            }
        }
    }

    /// Applies a velocity change `dv` that a contact solved after this system's step gave
    /// free particle `i` for the step of length `h` just taken: `v += dv`, `x += h dv` (as a
    /// symplectic update would have moved it with the changed velocity;
    /// docs/physics.md#particle-sphere-contact). A multi-step history (BDF2's, Verlet's stored
    /// force) restarts, as after any outside change of the state.
    ///
    /// # Errors
    /// [`SpringError::InvalidParticle`] when `i` is out of range or pinned, or `dv` or `h` is
    /// not finite.
    pub fn apply_velocity_change(
        &mut self,
        i: usize,
        dv: Vec3,
        h: Real,
    ) -> Result<(), SpringError> {
        let bad = |reason| Err(SpringError::InvalidParticle { index: i, reason });
        match self.inv_mass.get(i) {
            None => bad("index out of range"),
            Some(0.0) => bad("pinned particles cannot be moved"),
            Some(_) if !(dv.is_finite() && h.is_finite()) => bad("velocity change must be finite"),
            Some(_) => {
                self.vel[i] += dv;
                self.pos[i] += h * dv;
                self.state_changed();
                Ok(())
            }
        }
    }

    /// Whether particle `i` is pinned (`None` when out of range).
    #[must_use]
    pub fn is_pinned(&self, i: usize) -> Option<bool> {
        self.inv_mass.get(i).map(|&w| w == 0.0)
    }

    /// Spring end indices `[a, b]` (for drawing).
    #[must_use]
    pub fn springs(&self) -> &[[u32; 2]] {
        &self.ends
    }

    /// Spring rest lengths `l0` (docs/physics.md#springs-energy).
    #[must_use]
    pub fn rest_lengths(&self) -> &[Real] {
        &self.rest
    }

    /// Spring stiffnesses `k`.
    #[must_use]
    pub fn stiffnesses(&self) -> &[Real] {
        &self.stiff
    }

    /// Multiplies every spring stiffness by `factor`; spring damping is left as it is.
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when `factor` is negative or non-finite.
    pub fn scale_stiffness(&mut self, factor: Real) -> Result<(), SpringError> {
        if !(factor.is_finite() && factor >= 0.0) {
            return Err(SpringError::InvalidConfig {
                field: "stiffness factor",
                reason: "must be finite and >= 0",
            });
        }
        for k in &mut self.stiff {
            *k *= factor;
        }
        self.state_changed();
        Ok(())
    }

    /// Triangle indices (two per grid cell for the cloth builders; empty otherwise).
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Kinetic energy `sum 1/2 m |v|^2` (compensated sum).
    #[must_use]
    pub fn kinetic_energy(&self) -> Real {
        let mut s = CompensatedSum::new();
        for (v, m) in self.vel.iter().zip(&self.mass) {
            s.add(0.5 * m * v.length_squared());
        }
        s.value()
    }

    /// Potential energy: springs `sum 1/2 k (l - l0)^2` (docs/physics.md#springs-energy) plus gravity
    /// `-sum m g . x` over the free particles (zero at the origin).
    #[must_use]
    pub fn potential_energy(&self) -> Real {
        self.spring_energy() + self.gravity_energy()
    }

    /// Spring part of [`SpringSystem::potential_energy`].
    #[must_use]
    pub fn spring_energy(&self) -> Real {
        let mut s = CompensatedSum::new();
        for (i, &[a, b]) in self.ends.iter().enumerate() {
            let l = (self.pos[a as usize] - self.pos[b as usize]).length();
            let e = l - self.rest[i];
            s.add(0.5 * self.stiff[i] * e * e);
        }
        s.value()
    }

    /// Gravity part of [`SpringSystem::potential_energy`].
    #[must_use]
    pub fn gravity_energy(&self) -> Real {
        let g = self.config.gravity;
        let mut s = CompensatedSum::new();
        for i in 0..self.pos.len() {
            if self.inv_mass[i] > 0.0 {
                s.add(-self.mass[i] * g.dot(self.pos[i]));
            }
        }
        s.value()
    }

    /// Total energy `kinetic + potential`.
    #[must_use]
    pub fn total_energy(&self) -> Real {
        self.kinetic_energy() + self.potential_energy()
    }

    /// Largest spring strain `|l - l0| / l0` of the current positions (springs with `l0 = 0`
    /// skipped; 0 without springs).
    #[must_use]
    pub fn max_strain(&self) -> Real {
        let mut worst: Real = 0.0;
        for (i, &[a, b]) in self.ends.iter().enumerate() {
            let l0 = self.rest[i];
            if l0 > 0.0 {
                let l = (self.pos[a as usize] - self.pos[b as usize]).length();
                let s = (l - l0).abs() / l0;
                if !(s <= worst) {
                    worst = s;
                }
            }
        }
        worst
    }

    /// Fills `self.force` with the total force at the current state and returns the largest
    /// strain: springs (docs/physics.md#springs-energy, with axial damping), gravity `m g` and damping `-c v` on free
    /// particles. Pinned particles get forces too; the integrators ignore them.
    pub(crate) fn accumulate_forces(&mut self) -> Real {
        let g = self.config.gravity;
        let c = self.config.damping;
        // Mutant `damping_sign`: the per-particle damping force `+c v` (it feeds energy in).
        #[cfg(feature = "mutation")]
        let c = if vsim_math::mutation::is("damping_sign") {
            -c
        } else {
            c
        };
        for i in 0..self.pos.len() {
            self.force[i] = self.mass[i] * g - c * self.vel[i];
        }
        let mut worst: Real = 0.0;
        for (s, &[a, b]) in self.ends.iter().enumerate() {
            let (a, b) = (a as usize, b as usize);
            let d = self.pos[a] - self.pos[b];
            let l = d.length();
            let l0 = self.rest[s];
            // Strain |l - l0| / l0 (0 for a zero rest length); `!(x <= y)` also promotes NaN and
            // a NaN once found stays, so a NaN strain is never hidden.
            let strain = (l - l0).abs() * self.inv_rest[s];
            if !(strain <= worst) && !worst.is_nan() {
                worst = strain;
            }
            if l > 0.0 {
                // One division per spring: n = d / l, f = k (l0 - l) n (docs/physics.md#springs-energy).
                let inv_l = 1.0 / l;
                let n = d * inv_l;
                let mut f = (self.stiff[s] * (l0 - l)) * n;
                // Mutant `spring_force_sign`: the spring pushes where it should pull.
                #[cfg(feature = "mutation")]
                if vsim_math::mutation::is("spring_force_sign") {
                    f = -f;
                }
                let kd = self.sdamp[s];
                if kd > 0.0 {
                    f -= kd * (self.vel[a] - self.vel[b]).dot(n) * n;
                }
                self.force[a] += f;
                self.force[b] -= f;
            }
        }
        worst
    }
}

fn validate_config(c: &SystemConfig) -> Result<(), SpringError> {
    let bad = |field, reason| Err(SpringError::InvalidConfig { field, reason });
    if !is_finite_vec(c.gravity) {
        return bad("gravity", "must be finite");
    }
    if !(c.damping.is_finite() && c.damping >= 0.0) {
        return bad("damping", "must be finite and >= 0");
    }
    if !(c.cg.tolerance.is_finite() && c.cg.tolerance > 0.0) {
        return bad("cg.tolerance", "must be positive and finite");
    }
    if c.cg.max_iterations == 0 {
        return bad("cg.max_iterations", "must be at least 1");
    }
    if !(c.limits.max_strain > 0.0) {
        return bad("limits.max_strain", "must be positive (may be +inf)");
    }
    if !(c.limits.max_kinetic_energy > 0.0) {
        return bad(
            "limits.max_kinetic_energy",
            "must be positive (may be +inf)",
        );
    }
    Ok(())
}
