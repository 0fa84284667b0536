//! The one interface the world steps, shows, saves and tunes its systems through.
//!
//! A [`World`](super::World) holds its systems as `Box<dyn System>` in one list, in **the one
//! order**: particles, rigid, cloth, ropes, springs. That order is the stepping order, the body
//! numbering of the frame view ([`World::for_each_body`](super::World::for_each_body)), the order
//! of [`World::systems`](super::World::systems), of the parameters, of the energy sums and of the
//! state hash. Adding a system is one type implementing [`System`] (a file in `world/`) and one
//! line in `World::new` that puts it in its place.
//!
//! Systems that act on each other (a rope end on a rigid sphere) reach the other system through
//! [`Others`]: every system but the one stepping, found by type. A system is called
//! [`System::begin_step`] (all systems, in order, before any steps) and then
//! [`System::step`] (in order): a coupling records what it needs of the other system's start
//! state in the first and acts in the second, after the system it depends on has stepped.

use super::{MeshView, Param, PolylineView, StepReport};
use crate::error::RunError;
use crate::snapshot::{Snapshot, StateHasher};
use std::any::Any;
use vsim_math::{PhaseTimes, Real, Vec3};

/// Why a step stopped: the subsystem that failed and the reason (the world adds step and time).
#[derive(Clone, Debug)]
pub(crate) struct Failure {
    /// The subsystem named in [`RunError::Diverged`] (`particles`, `rigid`, `cloth`, `rope`,
    /// `springs`).
    pub subsystem: &'static str,
    /// What went wrong.
    pub reason: String,
}

impl Failure {
    pub(crate) fn new(subsystem: &'static str, reason: impl Into<String>) -> Self {
        Self {
            subsystem,
            reason: reason.into(),
        }
    }
}

/// One system of a world (see the [module docs](self)). `Send + Sync`, so a [`World`] can be
/// moved to another thread and shared read-only (the Python package steps it with the GIL
/// released).
///
/// [`World`]: crate::World
pub(crate) trait System: Any + Send + Sync {
    /// Its name in [`World::systems`](super::World::systems) (`particles`, `rigid`, `cloth`,
    /// `rope`, `springs`).
    fn name(&self) -> &'static str;

    /// Called for every system, in order, before any system steps: a coupled system records
    /// the start state of the system it couples to. Default: nothing.
    ///
    /// # Errors
    /// A [`Failure`] stops the step.
    fn begin_step(&mut self, _others: &Others<'_>) -> Result<(), Failure> {
        Ok(())
    }

    /// Advances the system by the world's time step `dt` (substeps inside are its own) and adds
    /// what it measured to `report`.
    ///
    /// # Errors
    /// A [`Failure`] stops the step.
    fn step(
        &mut self,
        dt: Real,
        others: &mut Others<'_>,
        report: &mut StepReport,
    ) -> Result<(), Failure>;

    /// After every system has stepped: `Err` when the kinetic plus gravitational energy is not
    /// finite (see `World::step`). Default: nothing to check (the system checks in its step).
    ///
    /// # Errors
    /// A [`Failure`] naming the energies.
    fn check_energy(&self, _gravity: Vec3) -> Result<(), Failure> {
        Ok(())
    }

    /// Its bodies in the frame view.
    fn body_count(&self) -> usize;

    /// Calls `f(first + i, position, velocity, radius)` for each body `i`.
    fn for_each_body(&self, first: usize, f: &mut dyn FnMut(usize, Vec3, Vec3, Real));

    /// Calls `f(first + i, mass, pinned)` for each body `i`.
    fn for_each_body_mass(&self, first: usize, f: &mut dyn FnMut(usize, Real, bool));

    /// Calls `f` for each triangle mesh, its first vertex body `first`. Default: none.
    fn for_each_mesh(&self, _first: usize, _f: &mut dyn FnMut(MeshView<'_>)) {}

    /// Calls `f` for each polyline, the first starting at body `first`. Default: none.
    fn for_each_polyline(&self, _first: usize, _f: &mut dyn FnMut(PolylineView<'_>)) {}

    /// Kinetic energy, J.
    fn kinetic_energy(&self) -> Real;

    /// Potential energy (gravity, zero at the origin, plus elastic), J.
    fn potential_energy(&self) -> Real;

    /// Appends its live parameters. Default: none.
    fn params(&self, _out: &mut Vec<Param>) {}

    /// Sets its live parameter `name` to `value` (already range-checked and rounded by the
    /// world); `None` when `name` is not its own.
    fn set_param(&mut self, _name: &str, _value: Real) -> Option<Result<(), RunError>> {
        None
    }

    /// Sets body `i`'s (`i < body_count()`) velocity to `pull(position)`.
    ///
    /// # Errors
    /// The system's refusal (a pinned body), as text.
    fn drag(&mut self, i: usize, pull: &dyn Fn(Vec3) -> Vec3) -> Result<(), String>;

    /// Writes its state (and its live settings in `s.world`) into `s`.
    fn save(&self, s: &mut Snapshot);

    /// Sets its state (and its live settings) from `s`, whose presence of this system the world
    /// has checked.
    ///
    /// # Errors
    /// [`RunError::Snapshot`] when the system refuses the state.
    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError>;

    /// Feeds every body's position and velocity (and rotation) to `h`.
    fn hash(&self, h: &mut StateHasher);

    /// Switches the timing of its step's phases on or off (see [`World::set_timings`]).
    /// Default: a system without phase timings ignores it.
    ///
    /// [`World::set_timings`]: super::World::set_timings
    fn set_timings(&mut self, _on: bool) {}

    /// Its phases' times in the last step, when it times them (zero while timings are off).
    fn phase_times(&self) -> Option<PhaseTimes> {
        None
    }
}

/// Every system of the world but the one being called, found by type.
pub(crate) struct Others<'a> {
    pub(crate) before: &'a mut [Box<dyn System>],
    pub(crate) after: &'a mut [Box<dyn System>],
}

impl Others<'_> {
    /// The other system of type `T`, when the world holds one.
    pub(crate) fn get<T: System>(&self) -> Option<&T> {
        self.before
            .iter()
            .chain(self.after.iter())
            .find_map(|s| (&**s as &dyn Any).downcast_ref::<T>())
    }

    /// The other system of type `T`, mutably.
    pub(crate) fn get_mut<T: System>(&mut self) -> Option<&mut T> {
        self.before
            .iter_mut()
            .chain(self.after.iter_mut())
            .find_map(|s| (&mut **s as &mut dyn Any).downcast_mut::<T>())
    }
}

/// The one finiteness check of `sum m (v.v / 2 - g.x)` over a system's bodies (see
/// `World::step`): one plain pass, no square root, no compensated sum; a pinned particle with
/// an infinite mass neither moves nor counts.
pub(crate) fn energy_finite(m: &[Real], x: &[Vec3], v: &[Vec3], g: Vec3) -> bool {
    let mut e = 0.0;
    for ((m, x), v) in m.iter().zip(x).zip(v) {
        if m.is_finite() {
            e += m * (0.5 * v.length_squared() - g.dot(*x));
        }
    }
    e.is_finite()
}

/// The failure of a non-finite energy, naming both energies.
pub(crate) fn energy_failure(kinetic: Real, potential: Real) -> String {
    format!("energy is not finite (kinetic {kinetic} J, potential {potential} J)")
}

/// A system's refusal of a saved state.
pub(crate) fn refused(name: &str, e: &dyn std::fmt::Display) -> RunError {
    RunError::Snapshot(format!("{name}: {e}"))
}

/// A world is `Send` and `Sync` (checked at compile time).
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<crate::World>();
};
