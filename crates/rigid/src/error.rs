use vsim_math::{Divergence, Real};

/// Errors of both sphere systems ([`ParticleSystem`](crate::ParticleSystem) and
/// [`RigidSpheres`](crate::RigidSpheres)): one enum, because they share the sphere
/// descriptions, the statics and the state they validate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RigidError {
    /// A [`SphereDesc`](crate::SphereDesc) field is out of range.
    #[error("sphere {index}: invalid {field}: {reason}")]
    InvalidSphere {
        /// Index of the sphere in the input slice.
        index: usize,
        /// Field name (`position`, `velocity`, `mass`, `radius`, `restitution`, `friction`).
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A [`StaticShape`](crate::StaticShape) is malformed.
    #[error("static shape {index}: invalid {field}: {reason}")]
    InvalidStatic {
        /// Index of the shape in the input slice.
        index: usize,
        /// Field name (`normal`, `offset`, `aabb`).
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A [`ParticleConfig`](crate::ParticleConfig) or [`RigidConfig`](crate::RigidConfig)
    /// field is out of range.
    #[error("config: invalid {field}: {reason}")]
    InvalidConfig {
        /// Field name.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The time step is not finite and positive.
    #[error("time step h = {h} must be finite and > 0")]
    InvalidStep {
        /// The rejected step.
        h: Real,
    },
    /// A body index is out of range.
    #[error("body index {index} out of range (the system has {len} bodies)")]
    IndexOutOfRange {
        /// The rejected index.
        index: usize,
        /// Number of bodies.
        len: usize,
    },
    /// A value given to a setter is not finite.
    #[error("body {index}: {field} must be finite")]
    NonFinite {
        /// Body index.
        index: usize,
        /// `position`, `velocity` or `angular velocity`.
        field: &'static str,
    },
    /// The state became non-finite in a step (quantity `position`, `velocity` or
    /// `angular velocity` of the first sphere, lowest index, with a non-finite value; the
    /// value is the vector's length), or (rigid spheres only) the energy grew past the
    /// configured bound (quantity `energy`, no body, the value the growth over the bound's
    /// reference in units of the energy scale).
    #[error("{0}")]
    Diverged(Divergence),
}
