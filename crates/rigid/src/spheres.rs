//! The sphere state both steppers work on, and what is computed from it alone (energies,
//! momentum, setter checks, divergence).

use vsim_math::{CompensatedSum, Divergence, Quat, Real, Vec3};

use crate::{RigidError, SphereDesc};

/// Largest number of spheres, and of statics' walls, a system takes: ids of spheres and walls
/// (and of the rigid spheres' anchor after them) stay below `2^31` in the solver's `u32` body
/// indices.
const MAX_BODIES: usize = (u32::MAX / 2) as usize;

/// Structure-of-arrays state of `n` spheres, optionally followed by one static anchor at index
/// `n` (inverse mass and inverse inertia 0, velocity 0, infinite mass) that the rigid spheres'
/// sphere–wall rows use as their first body, so the solver's loops need no branch for statics.
///
/// The angular arrays (`omega`, `inv_inertia`, `orientation`) are empty unless the spheres
/// rotate (the rigid spheres with `rotation`; particles never rotate). Every quantity below
/// sums over the `n` spheres only.
#[derive(Clone, Debug, Default)]
pub(crate) struct Spheres {
    /// Number of spheres (without the anchor).
    n: usize,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub m: Vec<Real>,
    /// Inverse mass `1/m` (0 for the anchor).
    pub w: Vec<Real>,
    pub r: Vec<Real>,
    pub e: Vec<Real>,
    pub mu: Vec<Real>,
    /// Angular velocity (rotation only; the anchor's too).
    pub omega: Vec<Vec3>,
    /// Inverse inertia `1 / (2/5 m r^2)` of a solid sphere (rotation only; 0 for the anchor).
    pub inv_inertia: Vec<Real>,
    /// Orientation, integrated for display only (rotation only; spheres only).
    pub orientation: Vec<Quat>,
}

/// Checks the counts of a system's input: at most [`MAX_BODIES`] spheres and walls.
///
/// # Errors
/// [`RigidError::InvalidConfig`] with field `spheres`.
pub(crate) fn check_counts(spheres: usize, statics: usize) -> Result<(), RigidError> {
    if spheres >= MAX_BODIES || statics.saturating_mul(6) >= MAX_BODIES {
        return Err(RigidError::InvalidConfig {
            field: "spheres",
            reason: "too many bodies (at most 2^31 - 2)",
        });
    }
    Ok(())
}

impl Spheres {
    /// The state of `descs` (each checked, [`SphereDesc::check`]) at rest in rotation, with the
    /// static anchor appended when `anchor` and the angular arrays allocated when `rotation`.
    ///
    /// # Errors
    /// [`RigidError::InvalidSphere`] naming the first bad sphere and field.
    pub fn new(descs: &[SphereDesc], anchor: bool, rotation: bool) -> Result<Self, RigidError> {
        for (i, s) in descs.iter().enumerate() {
            s.check(i)?;
        }
        let n = descs.len();
        let mut b = Self {
            n,
            x: descs.iter().map(|s| s.position).collect(),
            v: descs.iter().map(|s| s.velocity).collect(),
            m: descs.iter().map(|s| s.mass).collect(),
            w: descs.iter().map(|s| 1.0 / s.mass).collect(),
            r: descs.iter().map(|s| s.radius).collect(),
            e: descs.iter().map(|s| s.restitution).collect(),
            mu: descs.iter().map(|s| s.friction).collect(),
            ..Self::default()
        };
        if anchor {
            b.x.push(Vec3::ZERO);
            b.v.push(Vec3::ZERO);
            b.m.push(Real::INFINITY);
            b.w.push(0.0);
            b.r.push(0.0);
            b.e.push(0.0);
            b.mu.push(0.0);
        }
        if rotation {
            // A solid sphere's moment of inertia, `I = 2/5 m r^2`.
            let shape: Real = 0.4;
            // Mutant `sphere_inertia_shell`: a hollow shell's `2/3 m r^2` instead.
            #[cfg(feature = "mutation")]
            let shape: Real = if vsim_math::mutation::is("sphere_inertia_shell") {
                2.0 / 3.0
            } else {
                shape
            };
            b.omega = vec![Vec3::ZERO; b.x.len()];
            b.inv_inertia = descs
                .iter()
                .map(|s| 1.0 / (shape * s.mass * s.radius * s.radius))
                .chain(anchor.then_some(0.0))
                .collect();
            b.orientation = vec![Quat::IDENTITY; n];
        }
        Ok(b)
    }

    /// Number of spheres (without the anchor).
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }

    /// Kinetic energy `sum m |v|^2 / 2 + sum I |w|^2 / 2` \[J\] (compensated sum; the
    /// rotational part only when rotating).
    pub fn kinetic_energy(&self) -> Real {
        let n = self.n;
        let mut s = CompensatedSum::new();
        for i in 0..n {
            s.add(0.5 * self.m[i] * self.v[i].length_squared());
        }
        for i in 0..n.min(self.omega.len()) {
            s.add(0.5 / self.inv_inertia[i] * self.omega[i].length_squared());
        }
        s.value()
    }

    /// Gravitational potential energy `-sum m g·x` \[J\] (zero at the origin; compensated sum).
    pub fn potential_energy(&self, g: Vec3) -> Real {
        let mut s = CompensatedSum::new();
        for i in 0..self.n {
            s.add(-self.m[i] * g.dot(self.x[i]));
        }
        s.value()
    }

    /// Linear momentum `sum m v` \[kg m/s\] (compensated sums per component).
    pub fn momentum(&self) -> Vec3 {
        let mut s = [CompensatedSum::new(); 3];
        for i in 0..self.n {
            for (k, sk) in s.iter_mut().enumerate() {
                sk.add(self.m[i] * self.v[i][k]);
            }
        }
        Vec3::new(s[0].value(), s[1].value(), s[2].value())
    }

    /// Checks a setter's arguments: `i` a sphere, `value` finite.
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`] or [`RigidError::NonFinite`] naming `field`.
    pub fn check_set(&self, i: usize, value: Vec3, field: &'static str) -> Result<(), RigidError> {
        if i >= self.n {
            return Err(RigidError::IndexOutOfRange {
                index: i,
                len: self.n,
            });
        }
        if !vsim_math::is_finite_vec(value) {
            return Err(RigidError::NonFinite { index: i, field });
        }
        Ok(())
    }

    /// The divergence check of a step: the first sphere (lowest index) whose position or
    /// velocity (in that order) is not finite, then the first whose angular velocity is not.
    ///
    /// # Errors
    /// [`RigidError::Diverged`] with `step` (the step count after the step), the quantity,
    /// the body and the vector's length.
    pub fn check_finite(&self, step: u64) -> Result<(), RigidError> {
        let diverged = |quantity, body, value| {
            RigidError::Diverged(Divergence::non_finite(step, quantity, Some(body), value))
        };
        let n = self.n;
        for i in 0..n {
            if !vsim_math::is_finite_vec(self.x[i]) {
                return Err(diverged("position", i, self.x[i].length()));
            }
            if !vsim_math::is_finite_vec(self.v[i]) {
                return Err(diverged("velocity", i, self.v[i].length()));
            }
        }
        for i in 0..n.min(self.omega.len()) {
            if !vsim_math::is_finite_vec(self.omega[i]) {
                return Err(diverged("angular velocity", i, self.omega[i].length()));
            }
        }
        Ok(())
    }
}

/// The read accessors both systems share, written once and expanded inside
/// `impl ParticleSystem` and `impl RigidSpheres` over their fields `b` (the [`Spheres`]),
/// `shapes` (the normalised statics), `time`, `steps` and `config.gravity`.
macro_rules! sphere_accessors {
    () => {
        /// Number of spheres.
        #[must_use]
        pub fn len(&self) -> usize {
            self.b.len()
        }

        /// `true` when the system has no spheres.
        #[must_use]
        pub fn is_empty(&self) -> bool {
            self.b.len() == 0
        }

        /// The static shapes (plane normals normalised).
        #[must_use]
        pub fn statics(&self) -> &[$crate::StaticShape] {
            &self.shapes
        }

        /// Sphere centres \[m\].
        #[must_use]
        pub fn positions(&self) -> &[vsim_math::Vec3] {
            &self.b.x[..self.b.len()]
        }

        /// Sphere velocities \[m/s\].
        #[must_use]
        pub fn velocities(&self) -> &[vsim_math::Vec3] {
            &self.b.v[..self.b.len()]
        }

        /// Sphere radii \[m\].
        #[must_use]
        pub fn radii(&self) -> &[vsim_math::Real] {
            &self.b.r[..self.b.len()]
        }

        /// Sphere masses \[kg\].
        #[must_use]
        pub fn masses(&self) -> &[vsim_math::Real] {
            &self.b.m[..self.b.len()]
        }

        /// Simulated time \[s\]: the sum of the steps taken.
        #[must_use]
        pub fn time(&self) -> vsim_math::Real {
            self.time
        }

        /// Number of steps taken.
        #[must_use]
        pub fn step_count(&self) -> u64 {
            self.steps
        }

        /// Kinetic energy `sum m |v|^2 / 2`, plus `sum I |w|^2 / 2` when the spheres rotate
        /// \[J\] (compensated sum).
        #[must_use]
        pub fn kinetic_energy(&self) -> vsim_math::Real {
            self.b.kinetic_energy()
        }

        /// Gravitational potential energy `-sum m g·x` \[J\] (zero at the origin; compensated
        /// sum).
        #[must_use]
        pub fn potential_energy(&self) -> vsim_math::Real {
            self.b.potential_energy(self.config.gravity)
        }

        /// Linear momentum `sum m v` \[kg m/s\] (compensated sums per component).
        #[must_use]
        pub fn momentum(&self) -> vsim_math::Vec3 {
            self.b.momentum()
        }
    };
}
pub(crate) use sphere_accessors;
