//! Per-phase step timings: measured only when asked, so a default step reads no clock.

use std::time::{Duration, Instant};

/// Wall-clock time of each phase of one step of a system (all substeps summed), filled only
/// when the system's timings are switched on (`set_timings(true)`); zero otherwise. Timings
/// never feed the physics: a step with timings on gives the same bits as one with them off.
///
/// A system names in its docs what each phase covers; a phase it does not have stays zero.
///
/// ```
/// use vsim_math::{PhaseClock, PhaseTimes};
/// let mut t = PhaseTimes::default();
/// let mut clock = PhaseClock::start(false);
/// t.solve += clock.lap();
/// assert_eq!(t, PhaseTimes::default()); // off: no clock read, every phase zero
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PhaseTimes {
    /// Broad phase (candidate pairs).
    pub broad: Duration,
    /// Narrow phase (exact gaps, contacts).
    pub narrow: Duration,
    /// Solve (forces or constraint impulses).
    pub solve: Duration,
    /// Integration (positions and orientations from the new velocities).
    pub integrate: Duration,
}

impl PhaseTimes {
    /// The sum of the phases.
    #[must_use]
    pub fn total(&self) -> Duration {
        self.broad + self.narrow + self.solve + self.integrate
    }
}

impl std::ops::AddAssign for PhaseTimes {
    /// Adds each phase (substeps of one step, or systems of one world step).
    fn add_assign(&mut self, t: Self) {
        self.broad += t.broad;
        self.narrow += t.narrow;
        self.solve += t.solve;
        self.integrate += t.integrate;
    }
}

/// A lap clock that reads [`Instant::now`] only when on.
#[derive(Clone, Copy, Debug)]
pub struct PhaseClock(Option<Instant>);

impl PhaseClock {
    /// A clock started now when `on`, else one that never reads the time.
    #[must_use]
    pub fn start(on: bool) -> Self {
        Self(on.then(Instant::now))
    }

    /// Time since the start or the last lap (zero when off), and restarts.
    pub fn lap(&mut self) -> Duration {
        match &mut self.0 {
            Some(t) => {
                let now = Instant::now();
                let d = now - *t;
                *t = now;
                d
            }
            None => Duration::ZERO,
        }
    }
}
