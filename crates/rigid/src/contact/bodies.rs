use vsim_math::{Quat, Real, Vec3};

/// Structure-of-arrays state of the spheres, plus one static anchor at index `n` (inverse mass
/// and inverse inertia 0, velocity 0) that every sphere–wall row uses as its first body, so the
/// solver's loops need no branch for statics.
///
/// The angular arrays (`omega`, `inv_inertia`, `orientation`) are empty unless the system
/// rotates.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bodies {
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub m: Vec<Real>,
    /// Inverse mass `1/m` (0 for the anchor).
    pub w: Vec<Real>,
    pub r: Vec<Real>,
    pub e: Vec<Real>,
    pub mu: Vec<Real>,
    /// Angular velocity (rotation only).
    pub omega: Vec<Vec3>,
    /// Inverse inertia `1 / (2/5 m r^2)` (rotation only; 0 for the anchor).
    pub inv_inertia: Vec<Real>,
    /// Orientation, integrated for display only (rotation only).
    pub orientation: Vec<Quat>,
}

impl Bodies {
    /// Number of spheres (without the anchor).
    #[inline]
    pub fn len(&self) -> usize {
        self.x.len() - 1
    }
}
