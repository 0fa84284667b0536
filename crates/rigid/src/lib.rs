#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod config;
mod desc;
mod error;
mod spheres;
mod statics;

pub mod contact;
pub mod particles;

pub use contact::{ContactMethod, Relaxation, RigidConfig, RigidSpheres, RigidState};
pub use desc::SphereDesc;
pub use error::RigidError;
pub use particles::{ParticleConfig, ParticleState, ParticleSystem};
pub use statics::StaticShape;
pub use vsim_octree::OctreeConfig;
