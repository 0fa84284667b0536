//! The one divergence report of every system crate.

use std::fmt;

use crate::Real;

/// Where and how a simulation diverged, the same in every system crate: the `Diverged`
/// variant of `vsim-springs`' `SpringError`, `vsim-spook-solver`'s `SpookError` and
/// `vsim-rigid`'s `RigidError` carries one, with one step numbering.
///
/// ```
/// use vsim_math::Divergence;
/// let d = Divergence::non_finite(3, "velocity", Some(7), f64::INFINITY);
/// assert_eq!(d.to_string(), "diverged at step 3: velocity of body 7 = inf (not finite)");
/// let e = Divergence::past_limit(5, "strain", None, 12.0, "above DivergenceLimits::max_strain");
/// assert_eq!(e.to_string(), "diverged at step 5: strain = 12 (above DivergenceLimits::max_strain)");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    /// The number of the step that diverged, counted from 1: the system's `step_count()`
    /// after that step.
    pub step: u64,
    /// What diverged: `position`, `velocity`, `angular velocity`, `energy`, `strain`, ...
    pub quantity: &'static str,
    /// The body (particle, sphere) the value belongs to, the lowest index first; `None` for
    /// a quantity of the whole system (an energy, the largest strain).
    pub body: Option<usize>,
    /// The offending value: a non-finite vector's length (`inf` or `NaN`), or the value past
    /// its limit.
    pub value: Real,
    /// Why it counts as divergence: `not finite`, or the limit it passed.
    pub reason: &'static str,
}

impl Divergence {
    /// A value that is not finite (`reason = "not finite"`).
    #[must_use]
    pub fn non_finite(step: u64, quantity: &'static str, body: Option<usize>, value: Real) -> Self {
        Self {
            step,
            quantity,
            body,
            value,
            reason: "not finite",
        }
    }

    /// A value past the limit `reason` names.
    #[must_use]
    pub fn past_limit(
        step: u64,
        quantity: &'static str,
        body: Option<usize>,
        value: Real,
        reason: &'static str,
    ) -> Self {
        Self {
            step,
            quantity,
            body,
            value,
            reason,
        }
    }

    /// What diverged without the step: `velocity of body 7 = inf (not finite)`, with
    /// `noun` for "body" (say `sphere` or `particle`).
    #[must_use]
    pub fn what(&self, noun: &str) -> String {
        match self.body {
            Some(b) => format!(
                "{} of {noun} {b} = {} ({})",
                self.quantity, self.value, self.reason
            ),
            None => format!("{} = {} ({})", self.quantity, self.value, self.reason),
        }
    }
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "diverged at step {}: {}", self.step, self.what("body"))
    }
}
