#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod couple;
pub mod error;
pub mod output;
pub mod plan;
pub mod record;
mod run;
pub mod scene;
pub mod snapshot;
mod world;

pub use error::{
    EXIT_DIVERGED, EXIT_INVALID, EXIT_IO, EXIT_MISMATCH, EXIT_OK, RunError, SceneError,
};
pub use run::{RigidSolverSummary, RunOptions, Summary, plan_scene, run, run_observed};
pub use scene::Scene;
pub use snapshot::{SNAPSHOT_VERSION, Snapshot};
pub use world::{MeshView, Param, PolylineView, StepReport, World};
