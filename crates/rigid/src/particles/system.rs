use std::collections::BinaryHeap;

use vsim_math::{Real, Sphere, Vec3};
use vsim_octree::CoherentPairs;
use vsim_spook_solver::{ContactRows, ContactSolver};

use super::events::Event;
use super::rest::Contact;
use crate::spheres::{Spheres, check_counts};
use crate::statics::{self, Wall};
use crate::{ParticleConfig, RigidError, SphereDesc, StaticShape};

/// A particle system: non-rotating spheres, static planes and boxes, constant gravity,
/// Newton–Coulomb impulses found by their time of impact (see the [module docs](crate::particles)).
///
/// State is the crate's sphere state (structure-of-arrays: positions, velocities, masses,
/// inverse masses, radii, material; no rotation) and every scratch buffer is allocated at build
/// time and reused by [`step`](Self::step).
///
/// ```
/// use vsim_rigid::{ParticleConfig, ParticleSystem, SphereDesc, StaticShape};
/// use vsim_math::Vec3;
/// let ball = SphereDesc { restitution: 0.5, ..SphereDesc::new(Vec3::new(0.0, 1.0, 0.0), 0.1, 1.0) };
/// let floor = StaticShape::Plane { normal: Vec3::Y, offset: 0.0 };
/// let mut sys = ParticleSystem::new(ParticleConfig::default(), &[ball], &[floor])?;
/// for _ in 0..120 {
///     sys.step(1.0 / 60.0)?;
/// }
/// assert!(sys.positions()[0].y >= 0.1 - 1e-9);
/// # Ok::<(), vsim_rigid::RigidError>(())
/// ```
#[derive(Clone, Debug)]
pub struct ParticleSystem {
    pub(crate) config: ParticleConfig,
    pub(crate) shapes: Vec<StaticShape>,
    pub(crate) walls: Vec<Wall>,
    pub(crate) b: Spheres,
    pub(crate) time: Real,
    pub(crate) steps: u64,
    /// Broad phase over the swept spheres, reused while they stay within its margin.
    pub(crate) tree: CoherentPairs,
    pub(crate) s: Scratch,
    /// Whether a step times its phases ([`ParticleSystem::set_timings`]).
    pub(crate) timings: bool,
}

/// Per-step working buffers, allocated once.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    /// Broad-phase spheres: each body's swept sphere over the step.
    pub swept: Vec<Sphere>,
    /// Candidate pairs `i < j`.
    pub pairs: Vec<[u32; 2]>,
    /// Candidate adjacency (CSR): neighbours of `i` are `adj[offsets[i]..offsets[i + 1]]`.
    pub offsets: Vec<u32>,
    pub adj: Vec<u32>,
    /// Local time of each body's stored state within the step.
    pub tb: Vec<Real>,
    /// Impulse counters (event stamps) and per-step impulse counts.
    pub stamp: Vec<u32>,
    pub count: Vec<u32>,
    /// Bodies whose path left their swept sphere, and the sphere holding their current path.
    pub escaped: Vec<bool>,
    pub escaped_list: Vec<u32>,
    pub esc_sphere: Vec<Sphere>,
    pub heap: BinaryHeap<Event>,
    pub cand: Vec<u32>,
    pub query: Vec<u32>,
    pub contacts: Vec<Contact>,
    /// The resting pass's solver rows (active contacts), solver, and solver bodies: the
    /// velocities and inverse masses of the spheres followed by one static body per wall row.
    pub rows: ContactRows,
    pub solver: ContactSolver,
    pub vbuf: Vec<Vec3>,
    pub wbuf: Vec<Real>,
    /// Warm-start cache: contact key, normal and friction impulse per unit time, sorted.
    pub warm: Vec<([u32; 3], Real, Vec3)>,
}

impl Scratch {
    fn with_capacity(n: usize, walls: usize) -> Self {
        Self {
            swept: vec![Sphere::new(Vec3::ZERO, 0.0); n],
            pairs: Vec::with_capacity(8 * n),
            offsets: vec![0; n + 1],
            adj: Vec::with_capacity(16 * n),
            tb: vec![0.0; n],
            stamp: vec![0; n],
            count: vec![0; n],
            escaped: vec![false; n],
            escaped_list: Vec::with_capacity(n),
            esc_sphere: vec![Sphere::new(Vec3::ZERO, 0.0); n],
            heap: BinaryHeap::with_capacity(16 * n + 64),
            cand: Vec::with_capacity(64),
            query: Vec::with_capacity(64),
            contacts: Vec::with_capacity(8 * n + walls * n.min(1024)),
            rows: ContactRows::with_capacity(8 * n + walls * n.min(1024)),
            solver: ContactSolver::new(),
            vbuf: Vec::with_capacity(n + walls * n.min(1024)),
            wbuf: Vec::with_capacity(n + walls * n.min(1024)),
            warm: Vec::with_capacity(8 * n + walls * n.min(1024)),
        }
    }
}

impl ParticleSystem {
    /// Whether each step times its phases into [`StepStats::phases`](super::StepStats::phases)
    /// (`broad`: the swept spheres and the octree's pairs; `narrow`: the time-ordered impact
    /// events, impulses included; `integrate`: the exact free flight to the end of the step;
    /// `solve`: the resting pass; `std::time::Instant`). Off by default: a step then reads no
    /// clock. Timings never change the physics: the same bits either way.
    pub fn set_timings(&mut self, on: bool) {
        self.timings = on;
    }

    /// Builds a system from sphere descriptions and static shapes.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`], [`RigidError::InvalidSphere`] (index and field:
    /// non-finite position or velocity, mass or radius not `> 0`, restitution outside `[0, 1]`,
    /// friction `< 0`) or [`RigidError::InvalidStatic`] (plane normal zero or non-finite,
    /// box with `min >= max` on an axis).
    pub fn new(
        config: ParticleConfig,
        spheres: &[SphereDesc],
        statics: &[StaticShape],
    ) -> Result<Self, RigidError> {
        config.validate()?;
        check_counts(spheres.len(), statics.len())?;
        let b = Spheres::new(spheres, false, false)?;
        let (shapes, walls) = statics::build(statics)?;
        let n = spheres.len();
        Ok(Self {
            config,
            shapes,
            b,
            time: 0.0,
            steps: 0,
            timings: false,
            tree: CoherentPairs::new(
                config.octree,
                config.broad_phase_margin
                    * spheres
                        .iter()
                        .map(|s| s.radius)
                        .fold(Real::INFINITY, Real::min),
            ),
            s: Scratch::with_capacity(n, walls.len()),
            walls,
        })
    }

    crate::spheres::sphere_accessors!();

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &ParticleConfig {
        &self.config
    }

    /// Sets the velocity of sphere `i` (interactive dragging).
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`] or [`RigidError::NonFinite`].
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), RigidError> {
        self.b.check_set(i, v, "velocity")?;
        self.b.v[i] = v;
        Ok(())
    }

    /// Moves sphere `i` to `x` (interactive dragging). An overlap this creates is resolved by
    /// the resting pass of the next step.
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`] or [`RigidError::NonFinite`].
    pub fn set_position(&mut self, i: usize, x: Vec3) -> Result<(), RigidError> {
        self.b.check_set(i, x, "position")?;
        self.b.x[i] = x;
        Ok(())
    }

    /// The resting pass's accumulated contact impulses of the last step, per unit time: for
    /// every active contact with `J_n > 0`, `(J_n / h, J_t / h, mu)` with the contact's friction
    /// coefficient (`sqrt(mu_a mu_b)` for a pair, the sphere's own for a wall). Coulomb's law
    /// requires `|J_t| <= mu J_n` on each.
    pub fn resting_impulses(&self) -> impl Iterator<Item = (Real, Vec3, Real)> + '_ {
        self.s.warm.iter().map(|&([a, b, wall], jn, jt)| {
            let mu = if wall == u32::MAX {
                super::impulse::pair_friction(self.b.mu[a as usize], self.b.mu[b as usize])
            } else {
                self.b.mu[a as usize]
            };
            (jn, jt, mu)
        })
    }
}
