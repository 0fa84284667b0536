#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod contact;
pub mod particles;

pub use contact::{
    ContactMethod, PenetrationStats, RigidConfig, RigidError, RigidSpheres, RigidState, RigidStats,
};
pub use particles::*;
