//! One time step and its divergence checks.

use vsim_math::{Divergence, Real};

use super::StepStats;
use crate::{RigidError, RigidSpheres};

impl RigidSpheres {
    /// Advances the system by `h` seconds: [`broad_phase`](Self::broad_phase)`(h)`, then
    /// `substeps` times [`narrow_phase`](Self::narrow_phase) and
    /// [`solve_phase`](Self::solve_phase) with `h / substeps`.
    ///
    /// # Errors
    /// [`RigidError::InvalidStep`] if `h` is not finite and `> 0` (the state is untouched);
    /// [`RigidError::Diverged`] naming the step, the quantity and the first body if a position,
    /// velocity or angular velocity became non-finite, or (quantity `energy`) if
    /// `KE + PE` exceeds the reference energy by more than
    /// [`max_energy_growth`](crate::RigidConfig::max_energy_growth) times the energy scale.
    /// After an error the state is not usable.
    pub fn step(&mut self, h: Real) -> Result<StepStats, RigidError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RigidError::InvalidStep { h });
        }
        self.s.stats = StepStats::default();
        self.broad_phase(h);
        let k = self.config.substeps;
        let hs = h / Real::from(k);
        for _ in 0..k {
            self.narrow_phase(hs);
            self.solve_phase(hs);
        }
        self.steps += 1;
        self.time += h;
        self.check_divergence()?;
        Ok(self.s.stats)
    }

    fn check_divergence(&self) -> Result<(), RigidError> {
        self.b.check_finite(self.steps)?;
        let growth =
            (self.kinetic_energy() + self.potential_energy() - self.energy_ref) / self.energy_scale;
        // NaN growth (non-finite energy) is divergence too.
        if growth.is_nan() || growth > self.config.max_energy_growth {
            return Err(RigidError::Diverged(Divergence::past_limit(
                self.steps,
                "energy",
                None,
                growth,
                "growth above RigidConfig::max_energy_growth",
            )));
        }
        Ok(())
    }
}
