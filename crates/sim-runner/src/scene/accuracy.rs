//! `[accuracy]` (and the per-system `[cloth.accuracy]`, `[springs.accuracy]`): what a scene
//! asks of its results, so that the planner ([`crate::plan`]) picks the cheapest method that
//! meets it. A field left out is not constrained; a scene with no accuracy anywhere runs its
//! configured methods exactly as written.

use super::validate::{Check, invalid, positive};
use serde::Deserialize;
use vsim_math::Real;

/// An accuracy section as written.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccuracySection {
    /// Largest distance, m, of any body from a converged solution of the same scene at any
    /// output step of the run.
    pub position: Option<Real>,
    /// As `position`, relative to the system's size (the diagonal of its bounding box at
    /// t = 0); give `position` or `position_relative`, not both.
    pub position_relative: Option<Real>,
    /// Largest penetration, as a fraction of the smallest radius.
    pub penetration: Option<Real>,
    /// Largest relative stretch `|l - l0| / l0` of a constraint link (ropes).
    pub stretch: Option<Real>,
    /// Largest relative drift of the total energy per second of simulated time.
    pub energy_drift: Option<Real>,
}

/// Where a position budget is measured from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PositionBudget {
    /// Metres.
    Absolute(Real),
    /// A fraction of the system's size.
    Relative(Real),
}

impl PositionBudget {
    /// The budget in metres for a system of size `size` (m).
    #[must_use]
    pub fn metres(self, size: Real) -> Real {
        match self {
            Self::Absolute(m) => m,
            Self::Relative(f) => f * size,
        }
    }
}

/// A validated accuracy: every field optional.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Accuracy {
    /// Position error budget.
    pub position: Option<PositionBudget>,
    /// Penetration budget (fraction of the smallest radius).
    pub penetration: Option<Real>,
    /// Link stretch budget.
    pub stretch: Option<Real>,
    /// Energy drift budget (relative, per second).
    pub energy_drift: Option<Real>,
}

impl Accuracy {
    /// `true` when no field is constrained.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Each field of `self` (a system's override), else the scene-wide one.
    #[must_use]
    pub fn or(self, global: Self) -> Self {
        Self {
            position: self.position.or(global.position),
            penetration: self.penetration.or(global.penetration),
            stretch: self.stretch.or(global.stretch),
            energy_drift: self.energy_drift.or(global.energy_drift),
        }
    }
}

impl AccuracySection {
    /// Validates the section found at `path` (`accuracy`, `cloth.accuracy`).
    pub(super) fn validate(self, path: &str) -> Check<Accuracy> {
        let field = |name: &str| format!("{path}.{name}");
        let opt = |name: &str, x: Option<Real>| -> Check<Option<Real>> {
            x.map(|x| positive(&field(name), x)).transpose()
        };
        let position = match (self.position, self.position_relative) {
            (Some(_), Some(_)) => {
                return invalid(
                    field("position_relative"),
                    "give `position` (m) or `position_relative`, not both",
                );
            }
            (Some(m), None) => Some(PositionBudget::Absolute(positive(&field("position"), m)?)),
            (None, Some(f)) => {
                let f = positive(&field("position_relative"), f)?;
                if f > 1.0 {
                    return invalid(
                        field("position_relative"),
                        format!("{f} is more than the system's size; it must be at most 1"),
                    );
                }
                Some(PositionBudget::Relative(f))
            }
            (None, None) => None,
        };
        Ok(Accuracy {
            position,
            penetration: opt("penetration", self.penetration)?,
            stretch: opt("stretch", self.stretch)?,
            energy_drift: opt("energy_drift", self.energy_drift)?,
        })
    }
}
