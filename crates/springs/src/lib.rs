#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
// Comparisons are written `!(x <= limit)` on purpose: a NaN must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod cloth;
mod collide;
mod error;
mod explicit;
mod implicit;
mod obstacle_index;
#[cfg(feature = "parallel")]
mod parallel;
pub mod stability;
mod state;
mod symplectic;
mod system;
mod verlet;

pub use cloth::{ClothBuilder, PinSet, REPORT_H, report_cuboid};
pub use collide::{Cuboid, Obstacle, max_penetration};
pub use error::SpringError;
pub use obstacle_index::DEFAULT_OBSTACLE_OCTREE_THRESHOLD;
pub use state::SpringState;
pub use system::{
    CgConfig, DivergenceLimits, Integrator, Particle, Spring, SpringSystem, StepStats, SystemConfig,
};
