//! Störmer–Verlet in its velocity form (kick–drift–kick), with the damping forces treated to
//! second order.
//!
//! Undamped (`c = 0`, no spring damping) one step is velocity Verlet,
//!
//! `v_{n+1/2} = v_n + h/2 M^-1 f(x_n)`, `x_{n+1} = x_n + h v_{n+1/2}`,
//! `v_{n+1} = v_{n+1/2} + h/2 M^-1 f(x_{n+1})`:
//!
//! second order, symplectic and time-reversible, so the energy error stays bounded (a nearby
//! modified energy is conserved) instead of drifting. The force at the end of a step is the
//! next step's first ("first same as last"), so a step costs one force pass, like symplectic
//! Euler, plus two particle passes. The stored force is recomputed when the state was changed
//! between steps (a contact, [`crate::SpringSystem::set_velocity`], a new stiffness or
//! integrator).
//!
//! Damping forces depend on the velocity, which velocity Verlet leaves out of its second kick.
//! Here:
//!
//! - the per-particle damping `-c v` is integrated by the trapezoidal rule, exactly solved per
//!   particle: `v_{n+1/2} = v_n + h/2 M^-1 (f_s(n) - c v_n)` and
//!   `v_{n+1} = (v_{n+1/2} + h/2 M^-1 f_s(n+1)) / (1 + h c/(2m))`, with `f_s` every other force;
//! - the axial spring damping `-d ((v_p - v_q) . n) n` in `f_s(n+1)` is evaluated at the
//!   predicted velocity `v* = v_n + h a_n = 2 v_{n+1/2} - v_n`, which is `v_{n+1} + O(h^2)`.
//!
//! Both errors are `O(h^3)` per step, so the method stays **second order with damping** (the
//! observed order is checked on the damped report cloth by `cargo xtask verify --only
//! cloth/accuracy`); with damping it is no longer symplectic (nothing dissipative is), and
//! per-particle damping alone multiplies a mode's energy by exactly
//! `(1 - h r/2)/(1 + h r/2) = e^{-r h} + O(h^3)` per step, `r = c/m`.
//!
//! Stability: with per-particle damping the step matrix of a mode `x'' = -w^2 x - r x'` has
//! trace `(1 - h^2 w^2/2)(1 + D)` and determinant `D = (1 - h r/2)/(1 + h r/2)`; the Jury
//! conditions give `h w < 2` whatever `r` (with `h r < 2`), the undamped Verlet limit
//! ([`crate::stability::verlet_max_omega`]).

use crate::SpringSystem;
use vsim_math::{Real, Vec3};

/// Verlet's state between steps: the stored force and the half-step velocities.
#[derive(Clone, Debug, Default)]
pub(crate) struct VerletState {
    /// `v_{n+1/2}` of the step under way (one per particle; empty until first used).
    pub(crate) half: Vec<Vec3>,
    /// Whether `sys.force` holds the force at the current state without the per-particle
    /// damping (`f_s` above), and `strain` the largest strain there.
    pub(crate) valid: bool,
    pub(crate) strain: Real,
}

impl VerletState {
    pub(crate) fn new(particles: usize) -> Self {
        Self {
            half: vec![Vec3::ZERO; particles],
            valid: false,
            strain: 0.0,
        }
    }

    pub(crate) fn is_sized(&self, particles: usize) -> bool {
        self.half.len() == particles
    }

    /// Forget the stored force (the state was changed between steps).
    pub(crate) fn invalidate(&mut self) {
        self.valid = false;
    }
}

/// `sys.force` at the current state with the per-particle damping `-c v` taken out again.
fn forces_without_particle_damping(sys: &mut SpringSystem) -> Real {
    let strain = sys.forces();
    let c = sys.config.damping;
    if c != 0.0 {
        for (f, v) in sys.force.iter_mut().zip(&sys.vel) {
            *f += c * *v;
        }
    }
    strain
}

/// One velocity Verlet step. Returns the largest strain at the start of the step.
pub(crate) fn step(sys: &mut SpringSystem, h: Real) -> Real {
    if !sys.verlet.valid {
        sys.verlet.strain = forces_without_particle_damping(sys);
    }
    let strain = sys.verlet.strain;
    let c = sys.config.damping;
    let hh = 0.5 * h;
    // Kick and drift; leave the predicted velocity 2 v_{n+1/2} - v_n in `vel` for the spring
    // damping of the force pass.
    for i in 0..sys.pos.len() {
        let w = sys.inv_mass[i];
        if w > 0.0 {
            let v = sys.vel[i];
            let vh = v + hh * ((sys.force[i] - c * v) * w);
            sys.verlet.half[i] = vh;
            sys.pos[i] += h * vh;
            sys.vel[i] = vh + (vh - v);
        }
    }
    sys.verlet.strain = forces_without_particle_damping(sys);
    for i in 0..sys.pos.len() {
        let w = sys.inv_mass[i];
        if w > 0.0 {
            let vh = sys.verlet.half[i];
            // Mutant `verlet_first_order_velocity`: the new velocity from the old force only,
            // `v_{n+1} = v_n + h a_n` (the predictor left in `vel`): first order.
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("verlet_first_order_velocity") {
                continue;
            }
            sys.vel[i] = (vh + hh * (sys.force[i] * w)) / (1.0 + hh * c * w);
        }
    }
    sys.verlet.valid = true;
    strain
}
