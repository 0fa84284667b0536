//! One time step and its divergence checks.

use vsim_math::{Divergence, PhaseClock, Real};
use vsim_spook_solver::SpookParams;

use super::StepStats;
use crate::{RigidError, RigidSpheres};

impl RigidSpheres {
    /// Advances the system by `h` seconds: the broad phase over the step, then `substeps` times
    /// the narrow phase and the solve (rows, solver, integration) with `h / substeps`. With
    /// [`set_timings`](Self::set_timings) on, [`StepStats::phases`] holds each phase's time.
    ///
    /// # Errors
    /// [`RigidError::InvalidStep`] if `h` is not finite and `> 0`, or the substep
    /// `h / substeps` underflows to 0 so that SPOOK has no parameters for it (the state is
    /// untouched);
    /// [`RigidError::Diverged`] naming the step, the quantity and the first body if a position,
    /// velocity or angular velocity became non-finite, or (quantity `energy`) if
    /// `KE + PE` exceeds the reference energy by more than
    /// [`max_energy_growth`](crate::RigidConfig::max_energy_growth) times the energy scale.
    /// After an error the state is not usable.
    pub fn step(&mut self, h: Real) -> Result<StepStats, RigidError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RigidError::InvalidStep { h });
        }
        let k = self.config.substeps;
        let hs = h / Real::from(k);
        let cfg = &self.config;
        let Ok(p) = SpookParams::substep(h, k, cfg.compliance, cfg.relaxation) else {
            // The configuration is validated, so only the substep can be refused.
            return Err(RigidError::InvalidStep { h: hs });
        };
        self.s.stats = StepStats::default();
        let mut clock = PhaseClock::start(self.timings);
        self.broad_phase(h);
        self.s.stats.phases.broad += clock.lap();
        for _ in 0..k {
            self.narrow_phase(hs);
            self.s.stats.phases.narrow += clock.lap();
            self.solve_phase(hs, &p, &mut clock);
        }
        self.steps += 1;
        self.time += h;
        self.check_divergence()?;
        Ok(self.s.stats)
    }

    fn check_divergence(&self) -> Result<(), RigidError> {
        self.b.check_finite(self.steps)?;
        let growth = self.energy_growth();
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

#[cfg(test)]
mod tests {
    use crate::{RigidConfig, RigidError, RigidSpheres, SphereDesc};
    use vsim_math::{Real, Vec3};

    fn two_touching(config: RigidConfig) -> RigidSpheres {
        let sphere = |y: Real| SphereDesc {
            position: Vec3::new(0.0, y, 0.0),
            velocity: Vec3::ZERO,
            mass: 1.0,
            radius: 0.5,
            restitution: 0.0,
            friction: 0.0,
        };
        RigidSpheres::new(config, &[sphere(0.0), sphere(0.99)], &[]).unwrap()
    }

    #[test]
    fn a_substep_without_spook_parameters_is_an_error_not_a_silent_fallback() {
        // h = 5e-324 (the smallest subnormal) is finite and > 0, but h / 2 rounds to 0: SPOOK
        // has no parameters for a zero substep. The step used to run it with the
        // stabilisation off (a = b = Sigma = 0); now it refuses and leaves the state alone.
        let config = RigidConfig {
            substeps: 2,
            ..RigidConfig::default()
        };
        let mut sys = two_touching(config);
        let before = (sys.positions().to_vec(), sys.velocities().to_vec());
        let h = 5e-324;
        assert_eq!(h / 2.0, 0.0);
        let e = sys.step(h).unwrap_err();
        assert_eq!(e, RigidError::InvalidStep { h: 0.0 });
        assert!(e.to_string().contains("must be finite and > 0"), "{e}");
        assert_eq!(
            (sys.positions().to_vec(), sys.velocities().to_vec()),
            before
        );
        // One substep of the same h is a valid (if useless) step.
        let mut one = two_touching(RigidConfig::default());
        assert!(one.step(h).is_ok());
    }

    #[test]
    fn phase_timings_are_measured_only_when_asked_and_change_no_bit() {
        let mut off = two_touching(RigidConfig::default());
        let mut on = off.clone();
        on.set_timings(true);
        for _ in 0..20 {
            let a = off.step(1.0 / 60.0).unwrap();
            let b = on.step(1.0 / 60.0).unwrap();
            assert_eq!(a.phases, vsim_math::PhaseTimes::default());
            assert!(b.phases.total() > std::time::Duration::ZERO);
            assert_eq!(off.positions(), on.positions());
            assert_eq!(off.velocities(), on.velocities());
        }
    }
}
