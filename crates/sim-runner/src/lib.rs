#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod error;
pub mod output;
pub mod plan;
mod run;
pub mod scene;
mod world;

pub use error::{EXIT_DIVERGED, EXIT_INVALID, EXIT_IO, EXIT_OK, RunError, SceneError};
pub use run::{RigidSolverSummary, RunOptions, Summary, plan_scene, run, run_observed};
pub use scene::Scene;
pub use world::{MeshView, Param, PolylineView, StepReport, World};
