//! Explicit (forward) Euler, the report's integrator.
//!
//! `x_{n+1} = x_n + h v_n`, `v_{n+1} = v_n + h M^-1 f(x_n, v_n)`.
//!
//! - Order 1 (global error `O(h)`).
//! - Cost: one force pass over the springs and one pass over the particles.
//! - Stability: for a mode of frequency `w` with per-particle damping `c` (rate `c/m`) the
//!   amplification per step is `|1 + h lambda|` with `lambda = -c/(2m) +- i sqrt(w^2 - c^2/(4m^2))`,
//!   so `|1 + h lambda|^2 = 1 - h c/m + h^2 w^2`: stable only while `h w^2 < c/m`; undamped
//!   (`c = 0`) every oscillating mode grows by `sqrt(1 + h^2 w^2)` per step, at any `h`.

use crate::SpringSystem;
use vsim_math::Real;

/// One explicit Euler step; `sys.force` must hold `f(x_n, v_n)`.
pub(crate) fn step(sys: &mut SpringSystem, h: Real) {
    for i in 0..sys.pos.len() {
        let w = sys.inv_mass[i];
        if w > 0.0 {
            let a = sys.force[i] * w;
            sys.pos[i] += h * sys.vel[i];
            sys.vel[i] += h * a;
        }
    }
}
