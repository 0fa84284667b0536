//! The rigid spheres' state between steps, to save and restore (a resumed run is
//! bit-identical to one never stopped).

use vsim_math::{Quat, Real, Vec3};

use super::contacts::Contact;
use crate::{RigidConfig, RigidError, RigidSpheres};
use vsim_spook_solver::SolverMemory;

/// Everything of a [`RigidSpheres`] that the next step reads and that can change after it was
/// built: positions, velocities, angular velocities and orientations (rotation only), the
/// clock, the solver settings ([`RigidSpheres::set_config`]), the last substep's contact
/// impulses the next one warm-starts from (by contact key, with that substep's length) and
/// the reference of the energy-growth check. Masses, radii, materials and the static shapes
/// are not in it: it is restored into a system built from the same description.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RigidState {
    /// Sphere centres, m.
    pub positions: Vec<Vec3>,
    /// Linear velocities, m/s.
    pub velocities: Vec<Vec3>,
    /// Angular velocities, rad/s (empty without rotation).
    pub angular_velocities: Vec<Vec3>,
    /// Orientations (empty without rotation).
    pub orientations: Vec<Quat>,
    /// Simulated time, s.
    pub time: Real,
    /// Steps taken.
    pub steps: u64,
    /// The solver settings in use.
    pub config: RigidConfig,
    /// The last substep's contacts: key (`low << 32 | high`, walls after the bodies), normal
    /// impulse and friction impulse, N s, sorted by key.
    pub warm: Vec<(u64, Real, Vec3)>,
    /// The length of the substep those impulses belong to, s (0 before the first step).
    pub warm_step: Real,
    /// The energy-growth check's reference `E_ref` and scale `S`, J.
    pub energy_reference: (Real, Real),
    /// What the contact solver carries to the next solve (direct islands on the compliance
    /// floor).
    pub solver: SolverMemory,
}

impl RigidSpheres {
    /// The state to save (see [`RigidState`]).
    #[must_use]
    pub fn state(&self) -> RigidState {
        let n = self.len();
        RigidState {
            positions: self.b.x[..n].to_vec(),
            velocities: self.b.v[..n].to_vec(),
            angular_velocities: self.b.omega.get(..n).unwrap_or_default().to_vec(),
            orientations: self.b.orientation.clone(),
            time: self.time,
            steps: self.steps,
            config: self.config,
            warm: self
                .s
                .contacts
                .iter()
                .map(|c| (c.key, c.lambda_n, c.lambda_t))
                .collect(),
            warm_step: self.s.prev_h,
            energy_reference: (self.energy_ref, self.energy_scale),
            solver: self.s.solver.memory(),
        }
    }

    /// Restores a state saved by [`RigidSpheres::state`] into a system built from the same
    /// description; the next step is then bit-identical to the saved system's next step.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`] when a length differs from this system's (another scene),
    /// a value is not finite, the contact keys are not sorted, or the configuration is invalid
    /// or changes `rotation`.
    pub fn set_state(&mut self, s: &RigidState) -> Result<(), RigidError> {
        let bad = |reason| {
            Err(RigidError::InvalidConfig {
                field: "saved state",
                reason,
            })
        };
        let n = self.len();
        let rot = if self.config.rotation { n } else { 0 };
        if s.positions.len() != n
            || s.velocities.len() != n
            || s.angular_velocities.len() != rot
            || s.orientations.len() != rot
        {
            return bad("sphere count or rotation differs from this system's");
        }
        let finite = |v: &[Vec3]| v.iter().all(|x| vsim_math::is_finite_vec(*x));
        let quats = s.orientations.iter().all(|q| q.is_finite());
        let warm = s
            .warm
            .iter()
            .all(|(_, l, t)| l.is_finite() && vsim_math::is_finite_vec(*t));
        let (e, scale) = s.energy_reference;
        if !(finite(&s.positions)
            && finite(&s.velocities)
            && finite(&s.angular_velocities)
            && quats
            && warm
            && s.time.is_finite()
            && s.warm_step.is_finite()
            && s.warm_step >= 0.0
            && e.is_finite()
            && scale.is_finite()
            && scale > 0.0)
        {
            return bad("a value is not finite");
        }
        if !s.warm.windows(2).all(|w| w[0].0 <= w[1].0) {
            return bad("contact keys are not sorted");
        }
        // An island holds at least one contact row: no more slots than contacts.
        let rows = 3 * (s.warm.len() + n) + 64;
        if s.solver
            .floored
            .iter()
            .any(|(slot, p)| *slot as usize > rows || p.len() > rows)
        {
            return bad("the solver's saved islands do not fit the contacts");
        }
        self.set_config(s.config)?;
        self.b.x[..n].copy_from_slice(&s.positions);
        self.b.v[..n].copy_from_slice(&s.velocities);
        if rot > 0 {
            self.b.omega[..n].copy_from_slice(&s.angular_velocities);
            self.b.orientation.copy_from_slice(&s.orientations);
        }
        self.time = s.time;
        self.steps = s.steps;
        self.s.contacts.clear();
        self.s
            .contacts
            .extend(s.warm.iter().map(|&(key, l, t)| Contact {
                key,
                lambda_n: l,
                lambda_t: t,
                ..Contact::default()
            }));
        self.s.prev_h = s.warm_step;
        self.s.solver.restore_memory(&s.solver);
        (self.energy_ref, self.energy_scale) = s.energy_reference;
        Ok(())
    }
}
