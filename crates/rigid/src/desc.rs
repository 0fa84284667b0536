use vsim_math::{Real, Vec3};

use crate::RigidError;

/// Description of one sphere, as given to [`ParticleSystem::new`](crate::ParticleSystem::new)
/// and [`RigidSpheres::new`](crate::RigidSpheres::new).
///
/// A sphere starts without spin: the rigid spheres' angular velocity (when they rotate) is 0
/// at `t = 0`; particles do not rotate at all.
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
    /// Coefficient of restitution `e` in `[0, 1]` (`u'_n = -e u_n`, docs/physics.md#impulse-law).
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

impl SphereDesc {
    /// Checks the description of sphere `index`: finite position and velocity, finite
    /// `mass > 0` and `radius > 0`, `restitution` in `[0, 1]`, finite `friction >= 0`.
    ///
    /// # Errors
    /// [`RigidError::InvalidSphere`] naming the index, the field and what is wrong.
    pub(crate) fn check(&self, index: usize) -> Result<(), RigidError> {
        let s = self;
        let bad = |field, reason| {
            Err(RigidError::InvalidSphere {
                index,
                field,
                reason,
            })
        };
        if !vsim_math::is_finite_vec(s.position) {
            return bad("position", "must be finite");
        }
        if !vsim_math::is_finite_vec(s.velocity) {
            return bad("velocity", "must be finite");
        }
        if !(s.mass.is_finite() && s.mass > 0.0) {
            return bad("mass", "must be finite and > 0");
        }
        if !(s.radius.is_finite() && s.radius > 0.0) {
            return bad("radius", "must be finite and > 0");
        }
        if !(0.0..=1.0).contains(&s.restitution) {
            return bad("restitution", "must be in [0, 1]");
        }
        if !(s.friction.is_finite() && s.friction >= 0.0) {
            return bad("friction", "must be finite and >= 0");
        }
        Ok(())
    }
}
