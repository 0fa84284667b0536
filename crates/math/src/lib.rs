#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod aabb;
mod divergence;
#[cfg(feature = "mutation")]
pub mod mutation;
mod phase;
mod rng;
mod sphere;

pub use aabb::Aabb;
pub use divergence::Divergence;
pub use phase::{PhaseClock, PhaseTimes};
pub use rng::SplitMix64;
pub use sphere::Sphere;

/// The scalar type of every vsim computation.
pub type Real = f64;

/// The 3-vector of every vsim computation (glam's `DVec3`).
pub type Vec3 = glam::DVec3;

/// 3×3 matrix over [`Real`] (glam's `DMat3`), for inertia tensors and spring Jacobians.
pub type Mat3 = glam::DMat3;

/// Unit quaternion over [`Real`] (glam's `DQuat`), for rigid-body orientation.
pub type Quat = glam::DQuat;

/// Re-export of glam, so users of the vsim crates name one version of it.
pub use glam;

/// `true` when every component of `v` is finite (neither NaN nor infinite).
#[inline]
#[must_use]
pub fn is_finite_vec(v: Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

/// Relative difference `|a - b| / max(|a|, |b|, tiny)`; 0 when both are 0.
///
/// The measure verification scenarios use to compare a measured value with a reference.
#[inline]
#[must_use]
pub fn rel_diff(a: Real, b: Real) -> Real {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale.max(Real::MIN_POSITIVE)
    }
}

/// Kahan–Babuška (Neumaier) compensated sum, for conserved-quantity checks where the naive sum's
/// rounding would hide the quantity being measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CompensatedSum {
    sum: Real,
    comp: Real,
}

impl CompensatedSum {
    /// An empty sum.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            sum: 0.0,
            comp: 0.0,
        }
    }

    /// Adds `x` to the sum.
    #[inline]
    pub fn add(&mut self, x: Real) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.comp += (self.sum - t) + x;
        } else {
            self.comp += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// The compensated value of the sum.
    #[inline]
    #[must_use]
    pub fn value(&self) -> Real {
        self.sum + self.comp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rel_diff_is_symmetric_and_zero_at_equality() {
        assert_eq!(rel_diff(0.0, 0.0), 0.0);
        assert_eq!(rel_diff(2.0, 2.0), 0.0);
        assert!((rel_diff(1.0, 1.1) - 0.1 / 1.1).abs() < 1e-15);
        assert_eq!(rel_diff(1.0, 1.1), rel_diff(1.1, 1.0));
    }

    #[test]
    fn compensated_sum_recovers_what_naive_sum_loses() {
        // 1 + 1e-16 * 10^4 = 1 + 1e-12 exactly in real arithmetic; the naive f64 sum stays at 1.
        let mut s = CompensatedSum::new();
        let mut naive = 1.0;
        s.add(1.0);
        for _ in 0..10_000 {
            s.add(1e-16);
            naive += 1e-16;
        }
        assert_eq!(naive, 1.0);
        assert!((s.value() - (1.0 + 1e-12)).abs() < 1e-24 + 1e-16 * 1e-3);
    }
}
