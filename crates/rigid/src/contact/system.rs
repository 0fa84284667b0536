use vsim_math::{CompensatedSum, Quat, Real, Sphere, Vec3};
use vsim_octree::{Octree, PairSort};
use vsim_spook_solver::{ContactRows, ContactSolver};

use super::StepStats;
use super::contacts::Contact;
use super::impacts::{Event, ImpactRow, Saved};
use crate::spheres::{Spheres, check_counts};
use crate::statics::{self, Wall};
use crate::{RigidConfig, RigidError, SphereDesc, StaticShape};

/// Rigid spheres with SPOOK contact constraints (docs/physics.md#contacts; see the [module docs](crate::contact)).
///
/// State is the crate's sphere state (structure-of-arrays, with a static anchor after the
/// spheres for the wall rows and the angular arrays when rotating); every buffer is allocated when the system is built (contact
/// lists with room for `8 n` pair and `n` wall contacts; they grow only if a scene exceeds
/// that) and reused by [`step`](Self::step).
///
/// ```
/// use vsim_math::Vec3;
/// use vsim_rigid::{RigidConfig, RigidSpheres, SphereDesc, StaticShape};
/// // Two spheres stacked on a floor stay put.
/// let s = [
///     SphereDesc::new(Vec3::new(0.0, 0.5, 0.0), 0.5, 1.0),
///     SphereDesc::new(Vec3::new(0.0, 1.5, 0.0), 0.5, 1.0),
/// ];
/// let floor = StaticShape::Plane { normal: Vec3::Y, offset: 0.0 };
/// let mut sys = RigidSpheres::new(RigidConfig::default(), &s, &[floor])?;
/// for _ in 0..120 {
///     sys.step(1.0 / 60.0)?;
/// }
/// assert!((sys.positions()[1].y - 1.5).abs() < 1e-6);
/// # Ok::<(), vsim_rigid::RigidError>(())
/// ```
#[derive(Clone, Debug)]
pub struct RigidSpheres {
    pub(crate) config: RigidConfig,
    pub(crate) shapes: Vec<StaticShape>,
    pub(crate) walls: Vec<Wall>,
    pub(crate) b: Spheres,
    pub(crate) time: Real,
    pub(crate) steps: u64,
    pub(crate) tree: Octree,
    pub(crate) s: Scratch,
    /// Energy reference `E_ref` and scale `S` of the growth check.
    pub(crate) energy_ref: Real,
    pub(crate) energy_scale: Real,
    /// Whether a step times its phases ([`StepStats::phases`](super::StepStats::phases)).
    pub(crate) timings: bool,
}

/// Per-step working buffers, allocated once.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    /// Broad-phase spheres (radius inflated by the step's margin).
    pub inflated: Vec<Sphere>,
    /// Candidate pairs `i < j`, sorted (by `i`, then `j`: contact key order).
    pub pairs: Vec<[u32; 2]>,
    pub pair_sort: PairSort,
    /// Contacts of this substep and of the previous one (sorted by key).
    pub contacts: Vec<Contact>,
    pub prev: Vec<Contact>,
    /// Substep length of `prev` (for scaling warm-start impulses).
    pub prev_h: Real,
    /// The contacts as solver rows, and the solver (islands, cached factorisations).
    pub rows: ContactRows,
    /// Impacts of the substep (module `impacts`): per contact its next impact and whether it
    /// had one; the group being solved and its bodies' velocities before it; per body (anchor
    /// included) the last group it was in, whether an impact moved it and the time of its
    /// last impact.
    pub events: Vec<Event>,
    pub hit: Vec<bool>,
    pub group: Vec<ImpactRow>,
    pub saved: Vec<Saved>,
    pub stamp: Vec<u32>,
    pub moved: Vec<bool>,
    pub t_last: Vec<Real>,
    /// Per body: the speed its contacts cover (impacts), and the spheres a sweep query found.
    pub speed: Vec<Real>,
    pub found: Vec<u32>,
    pub solver: ContactSolver,
    pub stats: StepStats,
    /// Step length of the broad phase in progress.
    pub h: Real,
}

impl RigidSpheres {
    /// Builds a system from sphere descriptions ([`SphereDesc`], as the particle system's; the
    /// initial angular velocity is 0) and static shapes.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`], [`RigidError::InvalidSphere`] (index and field) or
    /// [`RigidError::InvalidStatic`].
    pub fn new(
        config: RigidConfig,
        spheres: &[SphereDesc],
        statics: &[StaticShape],
    ) -> Result<Self, RigidError> {
        config.validate()?;
        check_counts(spheres.len(), statics.len())?;
        let b = Spheres::new(spheres, true, config.rotation)?;
        let (shapes, walls) = statics::build(statics)?;
        let n = spheres.len();
        let cap = 8 * n + 64;
        let s = Scratch {
            inflated: vec![Sphere::new(Vec3::ZERO, 0.0); n],
            pairs: Vec::with_capacity(cap),
            pair_sort: PairSort::with_capacity(cap, n),
            contacts: Vec::with_capacity(cap + n),
            prev: Vec::with_capacity(cap + n),
            prev_h: 0.0,
            rows: ContactRows::with_capacity(cap + n),
            events: Vec::with_capacity(cap + n),
            hit: Vec::with_capacity(cap + n),
            group: Vec::with_capacity(cap + n),
            saved: Vec::with_capacity(n + 1),
            stamp: Vec::with_capacity(n + 1),
            moved: Vec::with_capacity(n + 1),
            t_last: Vec::with_capacity(n + 1),
            speed: Vec::with_capacity(n + 1),
            found: Vec::with_capacity(n + 1),
            solver: ContactSolver::with_capacity(n + 1, cap + n),
            stats: StepStats::default(),
            h: 0.0,
        };
        let mut sys = Self {
            config,
            shapes,
            walls,
            b,
            time: 0.0,
            steps: 0,
            tree: Octree::new(config.octree),
            s,
            energy_ref: 0.0,
            energy_scale: 0.0,
            timings: false,
        };
        sys.reset_energy_reference();
        Ok(sys)
    }

    /// Sets the reference of the energy-growth check to the current state: `E_ref = KE + PE`
    /// and the scale `S = KE + sum m_i |g| (H + 2 r_i)`, `H` the spread of the centres along
    /// `g` (the potential energy the spheres could release), floored at `1e-300`.
    pub(crate) fn reset_energy_reference(&mut self) {
        let e = self.kinetic_energy() + self.potential_energy();
        let g = self.config.gravity;
        let gl = g.length();
        let n = self.len();
        let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
        if gl > 0.0 {
            let gh = g / gl;
            for x in &self.b.x[..n] {
                let y = -gh.dot(*x);
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        let spread = if hi > lo { hi - lo } else { 0.0 };
        let mut s = CompensatedSum::new();
        s.add(self.kinetic_energy());
        for i in 0..n {
            s.add(self.b.m[i] * gl * (spread + 2.0 * self.b.r[i]));
        }
        self.energy_ref = e;
        self.energy_scale = s.value().max(1e-300);
    }

    /// The energy gained since the reference, as a fraction of the energy scale:
    /// `(KE + PE - E_ref) / S` (see `reset_energy_reference`; what a step holds to
    /// [`max_energy_growth`](crate::RigidConfig::max_energy_growth)). Contacts without
    /// restitution above 1 only dissipate, so growth is the solver's error.
    #[must_use]
    pub fn energy_growth(&self) -> Real {
        (self.kinetic_energy() + self.potential_energy() - self.energy_ref) / self.energy_scale
    }

    crate::spheres::sphere_accessors!();

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &RigidConfig {
        &self.config
    }

    /// Changes the solver settings (iterations, substeps, toggles) between steps; the state
    /// and the contact cache are kept.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`]; `rotation` cannot be changed after build.
    pub fn set_config(&mut self, config: RigidConfig) -> Result<(), RigidError> {
        config.validate()?;
        if config.rotation != self.config.rotation {
            return Err(RigidError::InvalidConfig {
                field: "rotation",
                reason: "cannot change after the system is built",
            });
        }
        self.config = config;
        self.reset_energy_reference();
        Ok(())
    }

    /// Whether each step times its phases into [`StepStats::phases`](super::StepStats::phases)
    /// (broad, narrow, solve, integrate; `std::time::Instant`). Off by default: a step then
    /// reads no clock. Timings never change the physics: the same bits either way.
    pub fn set_timings(&mut self, on: bool) {
        self.timings = on;
    }

    /// Threads (feature `parallel`): the broad phase's pair loop
    /// ([`Octree::set_parallel`](vsim_octree::Octree::set_parallel)) and the contact kernel's
    /// sweeps ([`ContactSolver::set_parallel`]) on rayon's current thread pool (the global
    /// one, or the one a caller `install`s). The same bits at every thread count (tested at
    /// 1, 2, 4 and 8). Off by default.
    #[cfg(feature = "parallel")]
    pub fn set_parallel(&mut self, on: bool) {
        self.tree.set_parallel(on);
        self.s.solver.set_parallel(on);
    }

    /// Angular velocities \[rad/s\]; empty unless the system rotates.
    #[must_use]
    pub fn angular_velocities(&self) -> &[Vec3] {
        let n = self.len().min(self.b.omega.len());
        &self.b.omega[..n]
    }

    /// Orientations (integrated from the angular velocity, for display); empty unless the
    /// system rotates.
    #[must_use]
    pub fn orientations(&self) -> &[Quat] {
        &self.b.orientation
    }

    /// Statistics of the last step.
    #[must_use]
    pub fn stats(&self) -> StepStats {
        self.s.stats
    }

    /// The last substep's contacts as `(mu, lambda_n, |lambda_t|)`: the friction coefficient,
    /// the accumulated normal impulse and the magnitude of the friction impulse \[N s\].
    /// Coulomb's law bounds every one by the disc `|lambda_t| <= mu lambda_n`.
    pub fn contact_impulses(&self) -> impl Iterator<Item = (Real, Real, Real)> + '_ {
        self.s
            .contacts
            .iter()
            .map(|c| (c.mu, c.lambda_n, c.lambda_t.length()))
    }

    /// Sets the velocity of sphere `i` (interactive dragging; resets the energy reference).
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`] or [`RigidError::NonFinite`].
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), RigidError> {
        self.b.check_set(i, v, "velocity")?;
        self.b.v[i] = v;
        self.reset_energy_reference();
        Ok(())
    }

    /// Moves sphere `i` to `x` (interactive dragging; resets the energy reference). An overlap
    /// this creates is pushed apart by the SPOOK stabilisation over the next steps.
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`] or [`RigidError::NonFinite`].
    pub fn set_position(&mut self, i: usize, x: Vec3) -> Result<(), RigidError> {
        self.b.check_set(i, x, "position")?;
        self.b.x[i] = x;
        self.reset_energy_reference();
        Ok(())
    }
}
