//! The crate's error type.

use vsim_math::{Divergence, Real};

/// What went wrong when building or stepping a [`crate::SpringSystem`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SpringError {
    /// A particle description is unusable (mass not positive and finite, non-finite state).
    #[error("particle {index}: {reason}")]
    InvalidParticle {
        /// Index of the particle.
        index: usize,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A spring description is unusable (index out of range, both ends equal, rest length or
    /// stiffness negative or non-finite).
    #[error("spring {index}: {reason}")]
    InvalidSpring {
        /// Index of the spring.
        index: usize,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A configuration value is unusable.
    #[error("invalid {field}: {reason}")]
    InvalidConfig {
        /// The offending field, e.g. `"damping"` or `"grid size"`.
        field: &'static str,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// The time step is not positive and finite.
    #[error("time step h = {h} must be positive and finite")]
    InvalidStep {
        /// The rejected step.
        h: Real,
    },
    /// The simulation diverged: a state value became non-finite (quantity `position` or
    /// `velocity` of the first particle with one, the value the vector's length)
    /// or a monitored quantity of the whole system passed its limit (`strain`,
    /// `kinetic energy`; see [`crate::DivergenceLimits`]). The step is counted from 1.
    #[error("{0}")]
    Diverged(Divergence),
}
