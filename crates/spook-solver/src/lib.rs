#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
// Index loops over parallel SoA arrays read closer to the math than zipped iterators.
#![allow(clippy::needless_range_loop)]

mod band;
mod chain;
pub mod contact;
mod dense;
mod error;
mod gauss_seidel;
mod graph;
mod params;
pub mod rope;
mod row;
mod solver;
mod tree;

pub use contact::{
    AutoChoice, AutoPrice, AutoRule, ContactBodies, ContactMethod, ContactRow, ContactRows,
    ContactSettings, ContactSolver, ContactStats, IslandInfo, SolverMemory, contact_rhs,
};
pub use dense::{DenseLdl, schur_matrix};
pub use error::SpookError;
pub use gauss_seidel::{GsSettings, SweepOrder, projected_residual, residual};
pub use graph::GraphShape;
pub use params::{Relaxation, SpookParams};

pub use rope::{AttachedBody, Rope, RopeDesc, RopeEnd, RopeMethod, RopeState, StepStats};
pub use row::{Block, Bodies, Row};
pub use solver::{SolveStats, Solver, SolverKind, StopReason};
