//! The checks both systems' configurations share ([`ParticleConfig::validate`] and
//! [`RigidConfig::validate`] call them in their field order).
//!
//! [`ParticleConfig::validate`]: crate::ParticleConfig::validate
//! [`RigidConfig::validate`]: crate::RigidConfig::validate

use vsim_math::{Real, Vec3};
use vsim_octree::OctreeConfig;

use crate::RigidError;

/// [`RigidError::InvalidConfig`] naming `field` and `reason`.
pub(crate) fn bad(field: &'static str, reason: &'static str) -> Result<(), RigidError> {
    Err(RigidError::InvalidConfig { field, reason })
}

/// The fields every sphere system has: finite `gravity`, a valid `octree`.
///
/// # Errors
/// [`RigidError::InvalidConfig`] naming the first bad field.
pub(crate) fn check_world(gravity: Vec3, octree: &OctreeConfig) -> Result<(), RigidError> {
    if !vsim_math::is_finite_vec(gravity) {
        return bad("gravity", "must be finite");
    }
    if octree.validate().is_err() {
        return bad("octree", "split_threshold must be >= 1 and max_depth <= 32");
    }
    Ok(())
}

/// `value` finite and `>= 0`.
///
/// # Errors
/// [`RigidError::InvalidConfig`] naming `field`.
pub(crate) fn non_negative(field: &'static str, value: Real) -> Result<(), RigidError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        bad(field, "must be finite and >= 0")
    }
}

/// `value` finite and `> 0`.
///
/// # Errors
/// [`RigidError::InvalidConfig`] naming `field`.
pub(crate) fn positive(field: &'static str, value: Real) -> Result<(), RigidError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        bad(field, "must be finite and > 0")
    }
}
