//! Particle system: non-rotating spheres under constant gravity, colliding with each other and
//! with static planes and boxes through Newton–Coulomb impulses (docs/physics.md#particles,
//! #impulse-law).
//!
//! # One step `h`
//!
//! 1. **Broad phase** ([`vsim_octree::Octree`]) once per step over every sphere inflated by its
//!    swept distance over the step (see [`toi`](self) `swept_sphere`): the candidate pairs.
//! 2. **Event loop** in time order within `[0, h]`. Free flight under gravity is integrated
//!    exactly, `x(t) = x + v t + g t^2/2`, `v(t) = v + g t`. For a sphere pair gravity cancels
//!    in the relative motion, so the time of impact solves `|d + w t| = r_a + r_b`, a quadratic;
//!    for a plane or box face the gap `n·x(t) - offset - r` is a quadratic in `t`; for box edges
//!    and corners (a quartic) conservative advancement plus Newton polishing is used. Events sit
//!    in a binary heap; each body carries a stamp that every impulse bumps, so events computed
//!    from an outdated trajectory are dropped when popped; after each impulse only the events of
//!    the bodies involved are recomputed. Each impulse is the Newton–Coulomb law of
//!    `impulse.rs`.
//! 3. **Resting-contact pass** at the end of the step for touching or penetrating pairs:
//!    projected Gauss–Seidel impulses (inelastic below the rest speed, Coulomb friction), then
//!    an inverse-mass-weighted position projection that keeps each pair's centre of mass fixed.
//!
//! Cost: one octree build and pair query per step (`O(n log n)`), one TOI per candidate pair
//! and per (sphere, static) pair, and `O(k log k)` for `k` events. Where it stops being exact is
//! listed in the crate README.

mod config;
mod events;
mod impulse;
mod rest;
mod state;
mod stats;
mod step;
mod system;
mod toi;

pub use config::ParticleConfig;
pub use impulse::{NewtonCoulomb, newton_coulomb, pair_friction, pair_restitution};
pub use state::ParticleState;
pub use stats::StepStats;
pub use system::ParticleSystem;
pub use toi::{free_flight, swept_sphere};
