//! A rope's state between steps, to save and restore (a resumed run is bit-identical to one
//! never stopped).

use super::Rope;
use crate::SpookError;
use vsim_math::{Real, Vec3};

/// Everything of a [`Rope`] that the next step reads and that can change after it was built:
/// positions, velocities, the multipliers every method warm-starts from (the velocity rows',
/// the projection's accumulated ones, the implicit Newton's `mu`), BDF2's previous state, the
/// step count and the Gauss–Seidel iteration cap. Masses, pins, rest lengths and the method
/// are not in it: it is restored into a rope built from the same description.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RopeState {
    /// Particle positions, m.
    pub positions: Vec<Vec3>,
    /// Particle velocities, m/s.
    pub velocities: Vec<Vec3>,
    /// Per link: the velocity row's multiplier, the projection row's, the accumulated
    /// projection multiplier and the implicit Newton's `mu`.
    pub multipliers: Vec<[Real; 4]>,
    /// BDF2 (position level): the previous positions and velocities, when the next substep
    /// may use them.
    pub previous: Option<(Vec<Vec3>, Vec<Vec3>)>,
    /// Steps taken.
    pub steps: u64,
    /// The Gauss–Seidel iteration cap in use.
    pub max_iterations: u32,
    /// The multiplier of the row joining the last particle to a body, when attached
    /// ([`Rope::attach_end`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub attachment: Option<Real>,
    /// Every joint's multipliers, in [`Rope::attached_ends`] order: the velocity row's and
    /// the implicit steps' position multiplier (empty in a state saved before joints at both
    /// ends: then `attachment` is the last end's).
    #[cfg_attr(feature = "serde", serde(default))]
    pub joints: Vec<[Real; 2]>,
    /// Substep length of the last velocity solve, s (0 before the first): with the
    /// multipliers it gives the tensions that the substep rule reads.
    #[cfg_attr(feature = "serde", serde(default))]
    pub last_substep: Real,
}

impl Rope {
    /// The state to save (see [`RopeState`]).
    #[must_use]
    pub fn state(&self) -> RopeState {
        RopeState {
            positions: self.x.clone(),
            velocities: self.v.clone(),
            multipliers: (0..self.rows.len())
                .map(|k| {
                    [
                        self.rows[k].lambda,
                        self.proj_rows[k].lambda,
                        self.lambda_acc[k],
                        self.kkt.mu[k],
                    ]
                })
                .collect(),
            previous: self
                .has_prev
                .then(|| (self.x_prev.clone(), self.v_prev.clone())),
            steps: self.steps,
            last_substep: self.last_hs,
            max_iterations: self.solver.gs_settings().max_iterations,
            attachment: self.attachment_lambda(),
            joints: self
                .attached_ends()
                .into_iter()
                .filter_map(|e| self.joint_multipliers(e))
                .collect(),
        }
    }

    /// Restores a state saved by [`Rope::state`] into a rope built from the same description;
    /// the next step is then bit-identical to the saved rope's next step.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when a length differs from this rope's (another scene), a value
    /// is not finite, the iteration cap is 0, or a pinned particle is not where this rope holds
    /// it.
    pub fn set_state(&mut self, s: &RopeState) -> Result<(), SpookError> {
        let bad = |detail: &str| {
            Err(SpookError::InvalidInput {
                field: "saved rope state",
                reason: detail.into(),
            })
        };
        let n = self.x.len();
        if s.positions.len() != n
            || s.velocities.len() != n
            || s.multipliers.len() != self.rows.len()
            || s.previous
                .as_ref()
                .is_some_and(|(x, v)| x.len() != n || v.len() != n)
        {
            return bad("particle count differs from this rope's");
        }
        let finite = |v: &[Vec3]| v.iter().all(|x| vsim_math::is_finite_vec(*x));
        if !(finite(&s.positions)
            && finite(&s.velocities)
            && s.multipliers.iter().flatten().all(|l| l.is_finite())
            && s.last_substep.is_finite()
            && s.previous
                .as_ref()
                .is_none_or(|(x, v)| finite(x) && finite(v)))
        {
            return bad("a position, velocity or multiplier is not finite");
        }
        if s.max_iterations == 0 {
            return bad("the iteration cap is 0");
        }
        let ends = self.attached_ends();
        let fits = if s.joints.is_empty() {
            // A state from before both-end joints: the last end's multiplier only.
            s.attachment.is_some() == self.is_attached()
                && ends.iter().all(|e| *e == super::RopeEnd::Last)
        } else {
            s.joints.len() == ends.len()
        };
        if !fits
            || s.attachment.is_some_and(|l| !l.is_finite())
            || s.joints.iter().flatten().any(|l| !l.is_finite())
        {
            return bad(
                "the attachment's multiplier does not fit this rope (attached or not, finite)",
            );
        }
        let pinned_moved = (0..n).any(|i| self.inv_mass[i] == 0.0 && self.x[i] != s.positions[i]);
        if pinned_moved {
            return bad("a pinned particle is not where this rope holds it");
        }
        self.x.copy_from_slice(&s.positions);
        self.v.copy_from_slice(&s.velocities);
        for (k, l) in s.multipliers.iter().enumerate() {
            self.rows[k].lambda = l[0];
            self.proj_rows[k].lambda = l[1];
            self.lambda_acc[k] = l[2];
            self.kkt.mu[k] = l[3];
        }
        self.has_prev = false;
        if let Some((x, v)) = &s.previous {
            self.x_prev.copy_from_slice(x);
            self.v_prev.copy_from_slice(v);
            self.has_prev = true;
        }
        if s.joints.is_empty() {
            if let Some(l) = s.attachment {
                self.set_joint_multipliers(super::RopeEnd::Last, [l, 0.0]);
            }
        } else {
            for (e, l) in ends.into_iter().zip(&s.joints) {
                self.set_joint_multipliers(e, *l);
            }
        }
        self.steps = s.steps;
        self.last_hs = s.last_substep;
        let mut gs = self.solver.gs_settings();
        gs.max_iterations = s.max_iterations;
        self.solver.set_gs_settings(gs);
        Ok(())
    }
}
