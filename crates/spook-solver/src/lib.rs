#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod dense;
mod error;
mod gauss_seidel;
mod graph;
mod params;
pub mod rope;
mod row;
mod solver;
mod tree;

pub use dense::{DenseLdl, schur_matrix};
pub use error::SpookError;
pub use gauss_seidel::{GsSettings, SweepOrder, projected_residual, residual};
pub use graph::GraphShape;
pub use params::SpookParams;

pub use row::{Block, Bodies, Row};
pub use solver::{SolveStats, Solver, SolverKind, StopReason};
pub use rope::{Rope, RopeDesc, RopeMethod, StepStats};
