//! One time step and its divergence checks.

use vsim_math::Real;

use crate::{RigidError, RigidSpheres, RigidStats};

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
    pub fn step(&mut self, h: Real) -> Result<RigidStats, RigidError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RigidError::InvalidStep { h });
        }
        self.s.stats = RigidStats::default();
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
        let n = self.len();
        let diverged = |quantity, body, value| RigidError::Diverged {
            step: self.steps,
            quantity,
            body,
            value,
        };
        for i in 0..n {
            if !vsim_math::is_finite_vec(self.b.x[i]) {
                return Err(diverged("position", i, self.b.x[i].length()));
            }
            if !vsim_math::is_finite_vec(self.b.v[i]) {
                return Err(diverged("velocity", i, self.b.v[i].length()));
            }
        }
        for i in 0..n.min(self.b.omega.len()) {
            if !vsim_math::is_finite_vec(self.b.omega[i]) {
                return Err(diverged("angular velocity", i, self.b.omega[i].length()));
            }
        }
        let growth =
            (self.kinetic_energy() + self.potential_energy() - self.energy_ref) / self.energy_scale;
        // NaN growth (non-finite energy) is divergence too.
        if growth.is_nan() || growth > self.config.max_energy_growth {
            return Err(diverged("energy", 0, growth));
        }
        Ok(())
    }
}
