//! Time-ordered impact events.

use std::cmp::Ordering;

use vsim_math::Real;

/// `b` value marking a sphere–static event (the static index is in `wall`).
pub(crate) const STATIC: u32 = u32::MAX;

/// An impact predicted at time `t` within the step, between bodies `a < b`, or between body
/// `a` and wall `wall` when `b == STATIC`. The stamps are the bodies' impulse counters when it
/// was computed: a mismatch when popped means a trajectory changed and the event is stale.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Event {
    pub t: Real,
    pub a: u32,
    pub b: u32,
    pub wall: u32,
    pub stamp_a: u32,
    pub stamp_b: u32,
}

impl Event {
    fn key(&self) -> (Real, u32, u32, u32) {
        (self.t, self.a, self.b, self.wall)
    }
}

impl PartialEq for Event {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Event {}

impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Event {
    /// Reversed, so that `BinaryHeap` pops the earliest event first; ties broken by body and
    /// wall indices, so the order (and the result) is deterministic.
    fn cmp(&self, other: &Self) -> Ordering {
        let (ta, a1, b1, w1) = self.key();
        let (tb, a2, b2, w2) = other.key();
        tb.total_cmp(&ta)
            .then(a2.cmp(&a1))
            .then(b2.cmp(&b1))
            .then(w2.cmp(&w1))
    }
}
