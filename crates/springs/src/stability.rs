//! Linear stability of the integrators: the largest eigenfrequency of the springs, and the
//! step-size limits and growth rates it predicts.
//!
//! Near a configuration the undamped motion is `M x'' = -K x` with `K` the spring stiffness
//! matrix. At rest (every `l = l0`) only the axial part is left,
//! `K = sum_s k_s (e_a - e_b)(e_a - e_b)^T ⊗ n_s n_s^T`, and the modes have frequencies
//! `w` with `w^2` the eigenvalues of `M^-1 K`. With the per-particle damping `-c v` and equal
//! masses every mode obeys `x'' = -w^2 x - (c/m) x'`, so the largest `w` decides stability.

use crate::SpringSystem;
use vsim_math::{Real, SplitMix64, Vec3};

/// The axial stiffness product `y = K x` at the current positions (pinned rows and columns
/// removed).
fn axial_k_apply(sys: &SpringSystem, x: &[Vec3], y: &mut [Vec3]) {
    y.fill(Vec3::ZERO);
    for (s, &[a, b]) in sys.ends.iter().enumerate() {
        let (a, b) = (a as usize, b as usize);
        let d = sys.pos[a] - sys.pos[b];
        let l = d.length();
        if !(l > 0.0) {
            continue;
        }
        let n = d / l;
        let f = sys.stiff[s] * n.dot(x[a] - x[b]) * n;
        y[a] += f;
        y[b] -= f;
    }
    for (i, yi) in y.iter_mut().enumerate() {
        if sys.inv_mass[i] == 0.0 {
            *yi = Vec3::ZERO;
        }
    }
}

/// Estimate of the largest eigenfrequency `w_max = sqrt(lambda_max(M^-1 K))` of the axial
/// spring stiffness at the current positions (the rest configuration for a freshly built
/// system), by `iterations` steps of power iteration `u <- M^-1 K u` from a seeded random
/// start, with the Rayleigh quotient `u^T K u / u^T M u` as the estimate. Pinned particles are
/// fixed (Dirichlet). The Rayleigh quotient never exceeds `lambda_max`, so this is a lower
/// estimate that converges from below; with a small gap between the top eigenvalues (large
/// grids) it converges slowly, and [`gershgorin_omega_max`] bounds it from above.
///
/// Allocates its work vectors (an analysis function, not for the step loop). Returns 0 when
/// there is nothing free to move.
#[must_use]
pub fn power_iteration_omega_max(sys: &SpringSystem, iterations: u32, seed: u64) -> Real {
    let n = sys.pos.len();
    let mut rng = SplitMix64::new(seed);
    let mut u: Vec<Vec3> = (0..n)
        .map(|i| {
            if sys.inv_mass[i] > 0.0 {
                rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
            } else {
                Vec3::ZERO
            }
        })
        .collect();
    let mut ku = vec![Vec3::ZERO; n];
    let mut lambda = 0.0;
    for _ in 0..iterations.max(1) {
        axial_k_apply(sys, &u, &mut ku);
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..n {
            num += u[i].dot(ku[i]);
            den += sys.mass[i] * u[i].length_squared();
        }
        if !(den > 0.0) {
            return 0.0;
        }
        lambda = num / den;
        // u <- M^-1 K u, normalised in the M-norm.
        let mut norm = 0.0;
        for i in 0..n {
            u[i] = ku[i] * sys.inv_mass[i];
            norm += sys.mass[i] * u[i].length_squared();
        }
        if !(norm > 0.0) {
            break;
        }
        let s = 1.0 / norm.sqrt();
        for ui in &mut u {
            *ui *= s;
        }
    }
    lambda.max(0.0).sqrt()
}

/// Gershgorin-type upper bound `w_max <= sqrt(max_i 2 sum_{s at i} k_s / m_i)` over the free
/// particles `i` (springs to pinned particles count).
///
/// Proof: the Rayleigh quotient of the axial `K` is
/// `sum_s k_s (n_s . (u_a - u_b))^2 / sum_i m_i |u_i|^2`, and
/// `(n . (u_a - u_b))^2 <= 2 |u_a|^2 + 2 |u_b|^2`, so the numerator is at most
/// `sum_i 2 |u_i|^2 sum_{s at i} k_s`. Valid for the axial (rest-configuration) stiffness at
/// any positions.
#[must_use]
pub fn gershgorin_omega_max(sys: &SpringSystem) -> Real {
    let mut ksum = vec![0.0; sys.pos.len()];
    for (s, &[a, b]) in sys.ends.iter().enumerate() {
        ksum[a as usize] += sys.stiff[s];
        ksum[b as usize] += sys.stiff[s];
    }
    let mut worst: Real = 0.0;
    for (i, k) in ksum.iter().enumerate() {
        if sys.inv_mass[i] > 0.0 {
            worst = worst.max(2.0 * k * sys.inv_mass[i]);
        }
    }
    worst.sqrt()
}

/// Explicit Euler's amplification factor per step of a mode `x'' = -w^2 x - r x'`
/// (`r = c/m`): `|1 + h lambda| = sqrt(1 - h r + h^2 w^2)` (for `w > r/2`).
///
/// Derivation: `lambda = -r/2 +- i sqrt(w^2 - r^2/4)`, so
/// `|1 + h lambda|^2 = (1 - h r/2)^2 + h^2 (w^2 - r^2/4) = 1 - h r + h^2 w^2`.
/// Undamped it is `sqrt(1 + h^2 w^2) > 1` at every `h`; the energy grows by `1 + h^2 w^2`.
#[must_use]
pub fn explicit_euler_amplification(h: Real, omega: Real, damping_rate: Real) -> Real {
    (1.0 - h * damping_rate + h * h * omega * omega)
        .max(0.0)
        .sqrt()
}

/// Explicit Euler's amplitude growth rate per unit time,
/// `sigma = ln(1 - h r + h^2 w^2) / (2 h)` (`r = c/m`); negative when damped enough.
#[must_use]
pub fn explicit_euler_growth_rate(h: Real, omega: Real, damping_rate: Real) -> Real {
    (1.0 - h * damping_rate + h * h * omega * omega).ln() / (2.0 * h)
}

/// Explicit Euler is stable while `h w^2 < r` (`r = c/m`): the largest stable `w`,
/// `sqrt(r / h)` (0 undamped).
#[must_use]
pub fn explicit_euler_max_omega(h: Real, damping_rate: Real) -> Real {
    (damping_rate / h).max(0.0).sqrt()
}

/// Predicted time until a mode of explicit Euler grows by `blowup_factor`:
/// `ln(blowup_factor) / sigma` (`None` when the mode does not grow).
#[must_use]
pub fn explicit_euler_time_to_grow(
    h: Real,
    omega: Real,
    damping_rate: Real,
    blowup_factor: Real,
) -> Option<Real> {
    let s = explicit_euler_growth_rate(h, omega, damping_rate);
    (s > 0.0).then(|| blowup_factor.ln() / s)
}

/// Symplectic Euler is stable while `h w < 2 sqrt(1 - h r/2)` (`r = c/m`): the largest stable
/// `w`.
///
/// Derivation: per mode the step `v' = v + h(-w^2 x - r v)`, `x' = x + h v'` has the matrix
/// `[[1 - h^2 w^2, h(1 - h r)], [-h w^2, 1 - h r]]`, trace `T = 2 - h r - h^2 w^2`, determinant
/// `D = 1 - h r`. Both eigenvalues lie inside the unit circle iff `D < 1` and `|T| < 1 + D`,
/// i.e. `h^2 w^2 < 4 - 2 h r`.
#[must_use]
pub fn symplectic_euler_max_omega(h: Real, damping_rate: Real) -> Real {
    2.0 * (1.0 - 0.5 * h * damping_rate).max(0.0).sqrt() / h
}

/// The factor by which every stiffness may be multiplied before a system with largest
/// frequency `omega` reaches the frequency limit `omega_limit` (`w^2` scales with `k`):
/// `(omega_limit / omega)^2`.
#[must_use]
pub fn stiffness_factor_limit(omega: Real, omega_limit: Real) -> Real {
    (omega_limit / omega).powi(2)
}

/// Velocity Verlet (with the per-particle damping by the trapezoidal rule, see
/// [`crate::Integrator::Verlet`]) is stable while `h w < 2`, whatever the damping rate
/// `r = c/m` as long as `h r < 2`: the largest stable `w`, `2 / h` (0 when `h r >= 2`).
///
/// Derivation: per mode, `v' = ((1 - h r/2) v - h w^2 x/2 - h w^2 x'/2) / (1 + h r/2)` and
/// `x' = x + h ((1 - h r/2) v - h w^2 x/2)`; the step matrix has determinant
/// `D = (1 - h r/2)/(1 + h r/2)` and trace `T = (1 - h^2 w^2/2)(1 + D)`. For `0 <= D < 1`
/// both eigenvalues lie inside the unit circle iff `|T| < 1 + D`, i.e. `|1 - h^2 w^2/2| < 1`,
/// i.e. `0 < h w < 2`.
#[must_use]
pub fn verlet_max_omega(h: Real, damping_rate: Real) -> Real {
    if h * damping_rate < 2.0 { 2.0 / h } else { 0.0 }
}

/// Implicit Euler's energy factor per step of an undamped linear mode `w`:
/// `|1/(1 - i h w)|^2 = 1/(1 + h^2 w^2) = 1 - (h w)^2 + O((h w)^4)`.
#[must_use]
pub fn implicit_euler_energy_factor(h: Real, omega: Real) -> Real {
    1.0 / (1.0 + (h * omega).powi(2))
}

/// BDF2's energy factor per step of an undamped linear mode `w`: `|xi|^2` of the principal
/// root `xi = (2 + sqrt(1 + 2 z)) / (3 - 2 z)`, `z = i h w`, of its characteristic equation
/// `(3/2 - z) xi^2 - 2 xi + 1/2 = 0`; `1 - (h w)^4 / 2 + O((h w)^6)`, always at least
/// implicit Euler's [`implicit_euler_energy_factor`] and below 1 (A-stable, damped).
#[must_use]
pub fn bdf2_energy_factor(h: Real, omega: Real) -> Real {
    let t = h * omega;
    // sqrt(1 + 2 i t), principal branch: (a, b) with a^2 - b^2 = 1, 2 a b = 2 t.
    let m = (1.0 + 4.0 * t * t).sqrt();
    let a = (0.5 * (m + 1.0)).sqrt();
    let b = t / a;
    // |2 + a + i b|^2 / |3 - 2 i t|^2
    ((2.0 + a).powi(2) + b * b) / (9.0 + 4.0 * t * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed forms against their series: BDF2 loses `(h w)^4/2` per step, implicit Euler
    /// `(h w)^2`, and BDF2 always keeps more energy.
    #[test]
    fn energy_factors_match_their_series_and_order() {
        for t in [1e-2, 3e-2, 0.1] {
            let b = 1.0 - bdf2_energy_factor(t, 1.0);
            assert!(
                (b / (0.5 * t.powi(4)) - 1.0).abs() < 10.0 * t * t,
                "{t}: {b}"
            );
            let e = 1.0 - implicit_euler_energy_factor(t, 1.0);
            assert!((e / (t * t) - 1.0).abs() < 2.0 * t * t, "{t}: {e}");
        }
        for t in [1e-2, 0.1, 0.5, 1.0, 2.0, 10.0, 100.0] {
            let (b, e) = (
                bdf2_energy_factor(t, 1.0),
                implicit_euler_energy_factor(t, 1.0),
            );
            assert!(b < 1.0 && b >= e, "{t}: {b} vs {e}");
        }
        assert_eq!(verlet_max_omega(0.5, 0.0), 4.0);
        assert_eq!(verlet_max_omega(1.0, 2.0), 0.0);
    }
}
