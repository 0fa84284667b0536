//! Symplectic (semi-implicit) Euler.
//!
//! `v_{n+1} = v_n + h M^-1 f(x_n, v_n)`, `x_{n+1} = x_n + h v_{n+1}`.
//!
//! - Order 1 (global error `O(h)`); symplectic, so without damping the energy error stays
//!   bounded (a nearby "shadow" energy is conserved) instead of drifting.
//! - Cost: the same as explicit Euler, one force pass and one particle pass.
//! - Stability: per mode the step matrix has trace `2 - h c/m - h^2 w^2` and determinant
//!   `1 - h c/m`; the Jury conditions give `h w < 2 sqrt(1 - h c/(2m))`, i.e. `h w_max < 2`
//!   undamped. Below the limit the undamped mode rotates by `theta`, `cos theta = 1 - h^2 w^2/2`.

use crate::SpringSystem;
use vsim_math::Real;

/// One symplectic Euler step; `sys.force` must hold `f(x_n, v_n)`.
pub(crate) fn step(sys: &mut SpringSystem, h: Real) {
    for i in 0..sys.pos.len() {
        let w = sys.inv_mass[i];
        if w > 0.0 {
            // Mutant `symplectic_position_first`: the position moved with the old velocity
            // (explicit Euler under symplectic Euler's name).
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("symplectic_position_first") {
                sys.pos[i] += h * sys.vel[i];
                sys.vel[i] += h * (sys.force[i] * w);
                continue;
            }
            sys.vel[i] += h * (sys.force[i] * w);
            // Mutant `euler_position_half_step`: the position moved by `h/2 v` (an inconsistent
            // method: order 0).
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("euler_position_half_step") {
                sys.pos[i] += (0.5 * h) * sys.vel[i];
                continue;
            }
            sys.pos[i] += h * sys.vel[i];
        }
    }
}
