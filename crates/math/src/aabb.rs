use crate::{Real, Vec3};

/// Axis-aligned bounding box, closed on both sides: a point `p` is inside when
/// `min <= p <= max` component-wise.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box with corners `min` and `max` (not reordered).
    #[inline]
    #[must_use]
    pub const fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The box that holds nothing: `min = +inf`, `max = -inf`; the identity of [`Aabb::union`].
    pub const EMPTY: Self = Self {
        min: Vec3::splat(Real::INFINITY),
        max: Vec3::splat(Real::NEG_INFINITY),
    };

    /// The smallest box holding both `self` and `other`.
    #[inline]
    #[must_use]
    pub fn union(&self, other: &Self) -> Self {
        Self::new(self.min.min(other.min), self.max.max(other.max))
    }

    /// The smallest box holding `self` and the point `p`.
    #[inline]
    #[must_use]
    pub fn grow(&self, p: Vec3) -> Self {
        Self::new(self.min.min(p), self.max.max(p))
    }

    /// `true` when the closed boxes share at least one point.
    #[inline]
    #[must_use]
    pub fn overlaps(&self, other: &Self) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    /// `true` when `p` lies in the closed box.
    #[inline]
    #[must_use]
    pub fn contains_point(&self, p: Vec3) -> bool {
        self.min.cmple(p).all() && p.cmple(self.max).all()
    }

    /// `true` when `other` lies entirely inside `self`.
    #[inline]
    #[must_use]
    pub fn contains(&self, other: &Self) -> bool {
        self.min.cmple(other.min).all() && other.max.cmple(self.max).all()
    }

    /// Centre point.
    #[inline]
    #[must_use]
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Half the extent along each axis.
    #[inline]
    #[must_use]
    pub fn half_extents(&self) -> Vec3 {
        (self.max - self.min) * 0.5
    }

    /// The point of the closed box nearest to `p` (`p` itself when inside).
    #[inline]
    #[must_use]
    pub fn closest_point(&self, p: Vec3) -> Vec3 {
        p.clamp(self.min, self.max)
    }

    /// Squared Euclidean distance from `p` to the box (0 inside).
    #[inline]
    #[must_use]
    pub fn distance_squared(&self, p: Vec3) -> Real {
        self.closest_point(p).distance_squared(p)
    }

    /// `true` when `min <= max` on every axis and all corners are finite.
    #[inline]
    #[must_use]
    pub fn is_valid(&self) -> bool {
        crate::is_finite_vec(self.min)
            && crate::is_finite_vec(self.max)
            && self.min.cmple(self.max).all()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_is_closed() {
        let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let touching = Aabb::new(Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        let apart = Aabb::new(Vec3::new(1.0 + 1e-12, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        assert!(a.overlaps(&touching));
        assert!(!a.overlaps(&apart));
        assert!(a.union(&apart).contains(&apart));
        assert!(Aabb::EMPTY.union(&a) == a);
    }

    #[test]
    fn closest_point_distance() {
        let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
        assert_eq!(a.distance_squared(Vec3::new(0.5, 0.5, 0.5)), 0.0);
        assert_eq!(a.distance_squared(Vec3::new(3.0, 0.5, 0.5)), 4.0);
        assert_eq!(a.distance_squared(Vec3::new(2.0, 2.0, 0.5)), 2.0);
    }
}
