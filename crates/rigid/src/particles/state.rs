//! The particle system's state between steps, to save and restore (a resumed run is
//! bit-identical to one never stopped).

use vsim_math::{Real, Sphere, Vec3};

use crate::{ParticleSystem, RigidError};

/// Everything of a [`ParticleSystem`] that the next step reads and that can change after it
/// was built: positions, velocities, the clock, the resting pass's warm-start impulses and the
/// broad phase's cache (the spheres it was last built over: a reused cache orders its pairs
/// otherwise than a rebuild, and the order reaches the results). Masses, radii, materials and
/// the static shapes are not in it: it is restored into a system built from the same
/// description.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ParticleState {
    /// Sphere centres, m.
    pub positions: Vec<Vec3>,
    /// Velocities, m/s.
    pub velocities: Vec<Vec3>,
    /// Simulated time, s.
    pub time: Real,
    /// Steps taken.
    pub steps: u64,
    /// The resting pass's warm start: contact key, normal and friction impulse per unit time
    /// (N, N), sorted by key.
    pub warm: Vec<([u32; 3], Real, Vec3)>,
    /// The swept spheres the broad phase was last built over, while it may reuse them.
    pub broad_phase: Option<Vec<Sphere>>,
}

impl ParticleSystem {
    /// The state to save (see [`ParticleState`]).
    #[must_use]
    pub fn state(&self) -> ParticleState {
        ParticleState {
            positions: self.b.x.clone(),
            velocities: self.b.v.clone(),
            time: self.time,
            steps: self.steps,
            warm: self.s.warm.clone(),
            broad_phase: self.tree.anchors().map(<[Sphere]>::to_vec),
        }
    }

    /// Restores a state saved by [`ParticleSystem::state`] into a system built from the same
    /// description; the next step is then bit-identical to the saved system's next step.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`] when a length differs from this system's (another
    /// scene), a value is not finite, or the warm-start keys are not sorted.
    pub fn set_state(&mut self, s: &ParticleState) -> Result<(), RigidError> {
        let bad = |reason| {
            Err(RigidError::InvalidConfig {
                field: "saved state",
                reason,
            })
        };
        let n = self.b.x.len();
        if s.positions.len() != n
            || s.velocities.len() != n
            || s.broad_phase.as_ref().is_some_and(|b| b.len() != n)
        {
            return bad("sphere count differs from this system's");
        }
        let finite = |v: &[Vec3]| v.iter().all(|x| vsim_math::is_finite_vec(*x));
        let warm = s
            .warm
            .iter()
            .all(|(_, l, t)| l.is_finite() && vsim_math::is_finite_vec(*t));
        let spheres = s.broad_phase.as_ref().is_none_or(|b| {
            b.iter()
                .all(|p| vsim_math::is_finite_vec(p.centre) && p.radius.is_finite())
        });
        if !(finite(&s.positions) && finite(&s.velocities) && warm && spheres && s.time.is_finite())
        {
            return bad("a value is not finite");
        }
        if !s.warm.windows(2).all(|w| w[0].0 <= w[1].0) {
            return bad("warm-start keys are not sorted");
        }
        self.b.x.copy_from_slice(&s.positions);
        self.b.v.copy_from_slice(&s.velocities);
        self.time = s.time;
        self.steps = s.steps;
        self.s.warm.clear();
        self.s.warm.extend_from_slice(&s.warm);
        self.tree.restore(s.broad_phase.as_deref());
        Ok(())
    }
}
