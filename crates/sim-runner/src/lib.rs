//! # vsim-sim-runner
//!
//! Composes the vsim physics crates into runnable scenes: reads a scene file (TOML, see
//! `docs/scenes.md`), builds a [`World`] holding only the systems the scene names, steps it,
//! writes outputs, and maps failures to exit codes (`2` invalid input, `3` diverged). The `vsim`
//! binary is a thin command line over [`run`] and [`Scene::load`].
//!
//! ```
//! use vsim_sim_runner::{RunOptions, Scene, run};
//! let text = br#"
//! [world]
//! dt = 0.01
//! steps = 100
//! gravity = [0.0, -9.81, 0.0]
//!
//! [[obstacles.planes]]
//! normal = [0.0, 1.0, 0.0]
//!
//! [[particles.spheres]]
//! position = [0.0, 1.0, 0.0]
//! mass = 1.0
//! radius = 0.1
//! restitution = 0.5
//! "#;
//! let scene = Scene::from_bytes("ball.toml".as_ref(), text).unwrap();
//! let summary = run(&scene, &RunOptions::default()).unwrap();
//! assert_eq!(summary.steps, 100);
//! ```
#![forbid(unsafe_code)]

pub mod error;
pub mod output;
mod run;
pub mod scene;
mod world;

pub use error::{EXIT_DIVERGED, EXIT_INVALID, EXIT_IO, EXIT_OK, RunError, SceneError};
pub use run::{RunOptions, Summary, run};
pub use scene::Scene;
pub use world::{StepReport, World};
