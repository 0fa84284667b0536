//! What another system's joint needs of a sphere: its inverse inertia, and the velocity change
//! the joint's solve gave it applied as if it had been in the sphere's own solve
//! (docs/physics.md#coupling).

use vsim_math::{Quat, Real, Vec3, is_finite_vec};

use crate::{RigidError, RigidSpheres};

impl RigidSpheres {
    /// Inverse moment of inertia of sphere `i` about its centre, `1 / (2/5 m r^2)`, 1/(kg m²);
    /// 0 when the system does not rotate.
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`].
    pub fn inverse_inertia(&self, i: usize) -> Result<Real, RigidError> {
        if i >= self.len() {
            return Err(RigidError::IndexOutOfRange {
                index: i,
                len: self.len(),
            });
        }
        Ok(if self.config.rotation {
            self.b.inv_inertia[i]
        } else {
            0.0
        })
    }

    /// Applies a velocity change `dv`, `dw` that a joint solved after this system's step gave
    /// sphere `i` for the step of length `h` just taken: `v += dv`, `x += h dv`, `w += dw` and
    /// the orientation turned by `h dw` (as the step's own symplectic update would have moved
    /// it with the changed velocities); with `h = 0` only the velocities change (an impulse
    /// given before the step, which then integrates it with the sphere's contacts). The joint's
    /// work on the sphere (its kinetic and
    /// gravitational energy change) is added to the reference of the energy-growth check, which
    /// so keeps watching only what this system's own step does.
    ///
    /// # Errors
    /// [`RigidError::IndexOutOfRange`], or [`RigidError::NonFinite`] for a non-finite change
    /// or `h`.
    pub fn apply_joint_change(
        &mut self,
        i: usize,
        dv: Vec3,
        dw: Vec3,
        h: Real,
    ) -> Result<(), RigidError> {
        if i >= self.len() {
            return Err(RigidError::IndexOutOfRange {
                index: i,
                len: self.len(),
            });
        }
        if !(is_finite_vec(dv) && is_finite_vec(dw) && h.is_finite()) {
            return Err(RigidError::NonFinite {
                index: i,
                field: "joint velocity change",
            });
        }
        let energy = |s: &Self| {
            let b = &s.b;
            let spin = if s.config.rotation && b.inv_inertia[i] > 0.0 {
                0.5 * b.omega[i].length_squared() / b.inv_inertia[i]
            } else {
                0.0
            };
            b.m[i] * (0.5 * b.v[i].length_squared() - s.config.gravity.dot(b.x[i])) + spin
        };
        let before = energy(self);
        self.b.v[i] += dv;
        self.b.x[i] += h * dv;
        if self.config.rotation {
            self.b.omega[i] += dw;
            // h = 0: a change before the step (its own update moves the sphere).
            if h != 0.0 {
                let q = self.b.orientation[i];
                let dq = Quat::from_xyzw(dw.x, dw.y, dw.z, 0.0) * q;
                self.b.orientation[i] = (q + dq * (0.5 * h)).normalize();
            }
        }
        self.energy_ref += energy(self) - before;
        Ok(())
    }
}
