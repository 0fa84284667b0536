use crate::{Aabb, Real, Vec3};

/// A sphere: centre and radius.
///
/// Overlap tests are closed (touching spheres overlap), the same predicate everywhere in vsim so
/// that a broad phase and its brute-force oracle agree to the bit.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct Sphere {
    /// Centre.
    pub centre: Vec3,
    /// Radius, `>= 0`.
    pub radius: Real,
}

impl Sphere {
    /// The sphere with the given centre and radius.
    #[inline]
    #[must_use]
    pub const fn new(centre: Vec3, radius: Real) -> Self {
        Self { centre, radius }
    }

    /// Bounding box.
    #[inline]
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        let r = Vec3::splat(self.radius);
        Aabb::new(self.centre - r, self.centre + r)
    }

    /// `true` when `|c_a - c_b|^2 <= (r_a + r_b)^2`.
    #[inline]
    #[must_use]
    pub fn overlaps(&self, other: &Self) -> bool {
        let r = self.radius + other.radius;
        self.centre.distance_squared(other.centre) <= r * r
    }

    /// `true` when the sphere and the closed box share a point.
    #[inline]
    #[must_use]
    pub fn overlaps_aabb(&self, aabb: &Aabb) -> bool {
        aabb.distance_squared(self.centre) <= self.radius * self.radius
    }
}
