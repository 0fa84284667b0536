//! Rigid spheres with SPOOK contact constraints (docs/physics.md#contacts).
//!
//! # One step `h`
//!
//! 1. **Broad phase** ([`vsim_octree::Octree`]) once per step over the spheres inflated by the
//!    distance they can close within the step plus a speculative margin: candidate pairs.
//! 2. Per substep `h_s = h / substeps`:
//!    - **Narrow phase**: exact sphere–sphere and sphere–wall (plane, inside of a box, outside
//!      of a box) gaps; each pair closer than the margin becomes a contact, sorted by its key
//!      `(i, j)`; the previous substep's impulses of the same keys warm-start it.
//!    - **Solve**: each contact is a non-penetration row `g = |x_b - x_a| - r_a - r_b >= 0`
//!      with `lambda_n >= 0` and SPOOK stabilisation (docs/physics.md#spook-parameters with
//!      the contact Jacobian `G = [-n^T, n^T]` of docs/physics.md#contact-rows), plus a friction block of
//!      two tangent rows bounded by `mu lambda_n`. Before it, fast **impacts** are resolved
//!      in time order at their times of impact (Newton's law, impacts at one instant
//!      together, never an energy gain; positions corrected for the impulses' times; module
//!      `impacts`). The rows go to `vsim-spook-solver`'s
//!      [`ContactSolver`](vsim_spook_solver::ContactSolver), which solves each island by
//!      projected Gauss–Seidel on the Schur complement (docs/physics.md#gauss-seidel) or exactly (sparse
//!      `L D Lᵀ` of the normal rows with an active set, friction by Gauss–Seidel around them),
//!      as [`RigidConfig::solver`] says.
//!    - **Integration**: symplectic Euler, `x += h_s v`.
//! 3. **Divergence**: a non-finite state or an energy growth beyond the configured bound is an
//!    error naming the step and the quantity.
//!
//! Rotation (inertia `2/5 m r^2`) is optional: without it no angular array exists and the
//! friction rows act on the centres only.

mod config;
mod contacts;
mod couple;
mod impacts;
mod narrow;
mod solve;
mod state;
mod stats;
mod step;
mod system;

pub use config::RigidConfig;
pub use narrow::MAX_REACH;
pub use state::RigidState;
pub use stats::StepStats;
pub use system::RigidSpheres;
pub use vsim_spook_solver::{AutoRule, ContactMethod, ContactStats, IslandInfo, Relaxation};
