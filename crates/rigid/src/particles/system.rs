use std::collections::BinaryHeap;

use vsim_math::{CompensatedSum, Real, Sphere, Vec3};
use vsim_octree::CoherentPairs;
use vsim_spook_solver::{ContactRows, ContactSolver};

use super::events::Event;
use super::rest::Contact;
use super::statics::Wall;
use crate::{ParticleConfig, ParticleError, SphereDesc, StaticShape};

/// A particle system: non-rotating spheres, static planes and boxes, constant gravity,
/// Newton–Coulomb impulses found by their time of impact (see the [module docs](crate::particles)).
///
/// State is kept as structure-of-arrays (positions, velocities, inverse masses, radii, material)
/// and every scratch buffer is allocated at build time and reused by [`step`](Self::step).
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
/// # Ok::<(), vsim_rigid::ParticleError>(())
/// ```
#[derive(Clone, Debug)]
pub struct ParticleSystem {
    pub(crate) config: ParticleConfig,
    pub(crate) shapes: Vec<StaticShape>,
    pub(crate) walls: Vec<Wall>,
    pub(crate) x: Vec<Vec3>,
    pub(crate) v: Vec<Vec3>,
    pub(crate) m: Vec<Real>,
    pub(crate) w: Vec<Real>,
    pub(crate) r: Vec<Real>,
    pub(crate) e: Vec<Real>,
    pub(crate) mu: Vec<Real>,
    pub(crate) time: Real,
    pub(crate) steps: u64,
    /// Broad phase over the swept spheres, reused while they stay within its margin.
    pub(crate) tree: CoherentPairs,
    pub(crate) s: Scratch,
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

fn check_sphere(i: usize, s: &SphereDesc) -> Result<(), ParticleError> {
    s.check()
        .map_err(|(field, reason)| ParticleError::InvalidSphere {
            index: i,
            field,
            reason,
        })
}

impl ParticleSystem {
    /// Builds a system from sphere descriptions and static shapes.
    ///
    /// # Errors
    /// [`ParticleError::InvalidConfig`], [`ParticleError::InvalidSphere`] (index and field:
    /// non-finite position or velocity, mass or radius not `> 0`, restitution outside `[0, 1]`,
    /// friction `< 0`) or [`ParticleError::InvalidStatic`] (plane normal zero or non-finite,
    /// box with `min >= max` on an axis).
    pub fn new(
        config: ParticleConfig,
        spheres: &[SphereDesc],
        statics: &[StaticShape],
    ) -> Result<Self, ParticleError> {
        config.validate()?;
        if u32::try_from(spheres.len()).is_err() || u32::try_from(statics.len() * 6).is_err() {
            return Err(ParticleError::InvalidConfig {
                field: "spheres",
                reason: "too many bodies (at most 2^32 - 1)",
            });
        }
        for (i, s) in spheres.iter().enumerate() {
            check_sphere(i, s)?;
        }
        let mut shapes = Vec::with_capacity(statics.len());
        let mut walls = Vec::with_capacity(statics.len() * 6);
        for (i, s) in statics.iter().enumerate() {
            let s = s.validated(i)?;
            s.push_walls(&mut walls);
            shapes.push(s);
        }
        let n = spheres.len();
        Ok(Self {
            config,
            shapes,
            x: spheres.iter().map(|s| s.position).collect(),
            v: spheres.iter().map(|s| s.velocity).collect(),
            m: spheres.iter().map(|s| s.mass).collect(),
            w: spheres.iter().map(|s| 1.0 / s.mass).collect(),
            r: spheres.iter().map(|s| s.radius).collect(),
            e: spheres.iter().map(|s| s.restitution).collect(),
            mu: spheres.iter().map(|s| s.friction).collect(),
            time: 0.0,
            steps: 0,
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

    /// Number of spheres.
    #[must_use]
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// `true` when the system has no spheres.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &ParticleConfig {
        &self.config
    }

    /// The static shapes (plane normals normalised).
    #[must_use]
    pub fn statics(&self) -> &[StaticShape] {
        &self.shapes
    }

    /// Sphere centres \[m\].
    #[must_use]
    pub fn positions(&self) -> &[Vec3] {
        &self.x
    }

    /// Sphere velocities \[m/s\].
    #[must_use]
    pub fn velocities(&self) -> &[Vec3] {
        &self.v
    }

    /// Sphere radii \[m\].
    #[must_use]
    pub fn radii(&self) -> &[Real] {
        &self.r
    }

    /// Sphere masses \[kg\].
    #[must_use]
    pub fn masses(&self) -> &[Real] {
        &self.m
    }

    /// Simulated time \[s\]: the sum of the steps taken.
    #[must_use]
    pub fn time(&self) -> Real {
        self.time
    }

    /// Number of steps taken.
    #[must_use]
    pub fn step_count(&self) -> u64 {
        self.steps
    }

    /// Kinetic energy `sum m |v|^2 / 2` \[J\] (compensated sum).
    #[must_use]
    pub fn kinetic_energy(&self) -> Real {
        let mut s = CompensatedSum::new();
        for (v, m) in self.v.iter().zip(&self.m) {
            s.add(0.5 * m * v.length_squared());
        }
        s.value()
    }

    /// Gravitational potential energy `-sum m g·x` \[J\] (zero at the origin; compensated sum).
    #[must_use]
    pub fn potential_energy(&self) -> Real {
        let g = self.config.gravity;
        let mut s = CompensatedSum::new();
        for (x, m) in self.x.iter().zip(&self.m) {
            s.add(-m * g.dot(*x));
        }
        s.value()
    }

    /// Linear momentum `sum m v` \[kg m/s\] (compensated sums per component).
    #[must_use]
    pub fn momentum(&self) -> Vec3 {
        let mut s = [CompensatedSum::new(); 3];
        for (v, m) in self.v.iter().zip(&self.m) {
            for (k, sk) in s.iter_mut().enumerate() {
                sk.add(m * v[k]);
            }
        }
        Vec3::new(s[0].value(), s[1].value(), s[2].value())
    }

    fn check_index(&self, i: usize) -> Result<(), ParticleError> {
        if i < self.len() {
            Ok(())
        } else {
            Err(ParticleError::IndexOutOfRange {
                index: i,
                len: self.len(),
            })
        }
    }

    /// Sets the velocity of sphere `i` (interactive dragging).
    ///
    /// # Errors
    /// [`ParticleError::IndexOutOfRange`] or [`ParticleError::NonFinite`].
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), ParticleError> {
        self.check_index(i)?;
        if !vsim_math::is_finite_vec(v) {
            return Err(ParticleError::NonFinite {
                index: i,
                field: "velocity",
            });
        }
        self.v[i] = v;
        Ok(())
    }

    /// Moves sphere `i` to `x` (interactive dragging). An overlap this creates is resolved by
    /// the resting pass of the next step.
    ///
    /// # Errors
    /// [`ParticleError::IndexOutOfRange`] or [`ParticleError::NonFinite`].
    pub fn set_position(&mut self, i: usize, x: Vec3) -> Result<(), ParticleError> {
        self.check_index(i)?;
        if !vsim_math::is_finite_vec(x) {
            return Err(ParticleError::NonFinite {
                index: i,
                field: "position",
            });
        }
        self.x[i] = x;
        Ok(())
    }

    /// The resting pass's accumulated contact impulses of the last step, per unit time: for
    /// every active contact with `J_n > 0`, `(J_n / h, J_t / h, mu)` with the contact's friction
    /// coefficient (`sqrt(mu_a mu_b)` for a pair, the sphere's own for a wall). Coulomb's law
    /// requires `|J_t| <= mu J_n` on each.
    pub fn resting_impulses(&self) -> impl Iterator<Item = (Real, Vec3, Real)> + '_ {
        self.s.warm.iter().map(|&([a, b, wall], jn, jt)| {
            let mu = if wall == u32::MAX {
                super::impulse::pair_friction(self.mu[a as usize], self.mu[b as usize])
            } else {
                self.mu[a as usize]
            };
            (jn, jt, mu)
        })
    }
}
