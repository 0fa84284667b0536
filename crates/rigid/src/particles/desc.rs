use vsim_math::{Real, Vec3};

/// Description of one spherical particle, as given to [`ParticleSystem::new`](crate::ParticleSystem::new).
///
/// Particles do not rotate: the state is position and velocity only.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SphereDesc {
    /// Centre at `t = 0` \[m\].
    pub position: Vec3,
    /// Velocity at `t = 0` \[m/s\].
    pub velocity: Vec3,
    /// Mass \[kg\], finite and `> 0`.
    pub mass: Real,
    /// Radius \[m\], finite and `> 0`.
    pub radius: Real,
    /// Coefficient of restitution `e` in `[0, 1]` (eq. 1.1: `u'_n = -e u_n`).
    pub restitution: Real,
    /// Coulomb friction coefficient `mu >= 0` (tangential impulse `|J_t| <= mu J_n`).
    pub friction: Real,
}

impl SphereDesc {
    /// A sphere at rest at `position` with the given mass and radius, `e = 0.5`, `mu = 0.3`.
    #[must_use]
    pub fn new(position: Vec3, radius: Real, mass: Real) -> Self {
        Self {
            position,
            velocity: Vec3::ZERO,
            mass,
            radius,
            restitution: 0.5,
            friction: 0.3,
        }
    }
}
