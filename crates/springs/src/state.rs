//! A spring system's state between steps, to save and restore (a resumed run is bit-identical
//! to one never stopped).

use crate::{Integrator, SpringError, SpringSystem};
use vsim_math::{Real, Vec3};

/// Everything of a [`SpringSystem`] that the next step reads and that can change after it was
/// built: positions, velocities, the spring stiffnesses (scaled by
/// [`SpringSystem::scale_stiffness`]), the integrator, the step count, velocity Verlet's stored
/// end-of-step force and BDF2's previous state. What never changes after the build (masses,
/// pins, rest lengths, damping, obstacles) is not in it: it is restored into a system built
/// from the same description.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SpringState {
    /// Particle positions, m.
    pub positions: Vec<Vec3>,
    /// Particle velocities, m/s.
    pub velocities: Vec<Vec3>,
    /// Spring stiffnesses, N/m.
    pub stiffness: Vec<Real>,
    /// The integrator in use.
    pub integrator: Integrator,
    /// Steps taken.
    pub steps: u64,
    /// Velocity Verlet: the force at the current state without the per-particle damping and
    /// the largest strain there, when stored (`None`: the next step computes it).
    pub verlet_force: Option<(Vec<Vec3>, Real)>,
    /// BDF2: the previous positions and velocities and the step length they were taken with,
    /// when the next step may use them (`None`: it restarts with implicit Euler).
    pub bdf2_history: Option<(Vec<Vec3>, Vec<Vec3>, Real)>,
}

impl SpringSystem {
    /// The state to save (see [`SpringState`]).
    #[must_use]
    pub fn state(&self) -> SpringState {
        let verlet = self.config.integrator == Integrator::Verlet && self.verlet.valid;
        let bdf2 = self.config.integrator == Integrator::Bdf2;
        SpringState {
            positions: self.pos.clone(),
            velocities: self.vel.clone(),
            stiffness: self.stiff.clone(),
            integrator: self.config.integrator,
            steps: self.steps,
            verlet_force: verlet.then(|| (self.force.clone(), self.verlet.strain)),
            bdf2_history: match self.implicit.history {
                Some(h) if bdf2 => Some((
                    self.implicit.prev_pos.clone(),
                    self.implicit.prev_vel.clone(),
                    h,
                )),
                _ => None,
            },
        }
    }

    /// Restores a state saved by [`SpringSystem::state`] from a system built from the same
    /// description; the next step is then bit-identical to the saved system's next step.
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] when a length differs from this system's (another scene),
    /// a value is not finite, a stiffness is negative, or a pinned particle moved.
    pub fn set_state(&mut self, s: &SpringState) -> Result<(), SpringError> {
        let bad = |reason| {
            Err(SpringError::InvalidConfig {
                field: "saved state",
                reason,
            })
        };
        let n = self.pos.len();
        let lens_ok = s.positions.len() == n
            && s.velocities.len() == n
            && s.stiffness.len() == self.stiff.len()
            && s.verlet_force.as_ref().is_none_or(|(f, _)| f.len() == n)
            && s.bdf2_history
                .as_ref()
                .is_none_or(|(x, v, _)| x.len() == n && v.len() == n);
        if !lens_ok {
            return bad("particle or spring count differs from this system's");
        }
        let finite = |v: &[Vec3]| v.iter().all(|x| vsim_math::is_finite_vec(*x));
        if !(finite(&s.positions)
            && finite(&s.velocities)
            && s.verlet_force
                .as_ref()
                .is_none_or(|(f, e)| finite(f) && e.is_finite())
            && s.bdf2_history
                .as_ref()
                .is_none_or(|(x, v, h)| finite(x) && finite(v) && *h > 0.0 && h.is_finite()))
        {
            return bad("a position, velocity or stored force is not finite");
        }
        if !s.stiffness.iter().all(|k| k.is_finite() && *k >= 0.0) {
            return bad("a stiffness is negative or not finite");
        }
        let pinned_moved = self
            .inv_mass
            .iter()
            .zip(self.pos.iter().zip(&s.positions))
            .any(|(&w, (a, b))| w == 0.0 && a != b);
        if pinned_moved {
            return bad("a pinned particle is not where this system holds it");
        }
        self.set_integrator(s.integrator);
        self.pos.copy_from_slice(&s.positions);
        self.vel.copy_from_slice(&s.velocities);
        self.stiff.copy_from_slice(&s.stiffness);
        self.steps = s.steps;
        self.verlet.valid = false;
        if let Some((f, strain)) = &s.verlet_force
            && s.integrator == Integrator::Verlet
        {
            self.force.copy_from_slice(f);
            self.verlet.strain = *strain;
            self.verlet.valid = true;
        }
        self.implicit.history = None;
        if let Some((x, v, h)) = &s.bdf2_history
            && s.integrator == Integrator::Bdf2
        {
            self.implicit.prev_pos.copy_from_slice(x);
            self.implicit.prev_vel.copy_from_slice(v);
            self.implicit.history = Some(*h);
        }
        Ok(())
    }
}
