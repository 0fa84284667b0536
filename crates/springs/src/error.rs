//! The crate's error type.

use vsim_math::Real;

/// What went wrong when building or stepping a [`crate::SpringSystem`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SpringError {
    /// A particle description is unusable (mass not positive and finite, non-finite state).
    #[error("particle {index}: {reason}")]
    BadParticle {
        /// Index of the particle.
        index: usize,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A spring description is unusable (index out of range, both ends equal, rest length or
    /// stiffness negative or non-finite).
    #[error("spring {index}: {reason}")]
    BadSpring {
        /// Index of the spring.
        index: usize,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A configuration value is unusable.
    #[error("invalid {field}: {reason}")]
    BadConfig {
        /// The offending field, e.g. `"damping"` or `"grid size"`.
        field: &'static str,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// The time step is not positive and finite.
    #[error("time step h = {h} must be positive and finite")]
    BadTimeStep {
        /// The rejected step.
        h: Real,
    },
    /// The simulation diverged: a state value became non-finite or a monitored quantity passed
    /// its limit (see [`crate::DivergenceLimits`]).
    #[error("diverged at step {step}: {quantity} = {value} ({reason})")]
    Diverged {
        /// Index of the step (0-based count of steps taken before this one) that detected it.
        step: u64,
        /// The quantity that diverged: `"position"`, `"velocity"`, `"strain"`,
        /// `"kinetic energy"`.
        quantity: &'static str,
        /// Its value (the first non-finite component, or the value past the limit).
        value: Real,
        /// Why it counts as divergence.
        reason: &'static str,
    },
}
