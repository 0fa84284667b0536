use vsim_math::Real;

use crate::SpookError;

/// SPOOK parameters of one constraint row (Lacoursière 2007; docs/physics.md#spook-parameters).
///
/// With time step `h`, compliance `eps = 1/k` (0 = rigid) and relaxation `d = tau/h` in time
/// steps, let `gamma = 1/(1 + 4 d)`. The discretised constraint (report eq. 3.8, corrected;
/// docs/physics.md#spook-parameters)
///
/// ```text
/// Sigma lambda + G v = q,   q = -a g_k + b G v0,
/// a = 4 gamma / h,  b = gamma,  Sigma = 4 gamma eps / h^2
/// ```
///
/// couples the new velocity `v` to the violation `g_k` at the start of the step and the old
/// constraint velocity `G v0`. In the increment form of cannon.js and p2.js
/// (`Δλ` on the velocity change) the same scheme has `b' = 4d/(1+4d) = 1 - gamma`; [`Self::b`]
/// here multiplies `G v0` in the absolute form above. Typical `d` is 3 to 5 steps.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SpookParams {
    /// Violation gain `a = 4 gamma / h` [1/s].
    pub a: Real,
    /// Old-velocity factor `b = gamma`.
    pub b: Real,
    /// Regularisation `Sigma = 4 gamma eps / h^2` (the diagonal of the Schur complement's
    /// compliance term, docs/physics.md#spook-parameters).
    pub sigma: Real,
}

impl SpookParams {
    /// Parameters for time step `h > 0`, compliance `eps >= 0` and relaxation `d >= 0` steps
    /// (Box2D's soft-constraint helper, in SPOOK's form).
    ///
    /// ```
    /// use vsim_spook_solver::SpookParams;
    /// let p = SpookParams::new(0.02, 0.0, 4.0).unwrap();
    /// assert!((p.b - 1.0 / 17.0).abs() < 1e-15);
    /// assert!((p.a - 4.0 / (0.02 * 17.0)).abs() < 1e-12);
    /// assert_eq!(p.sigma, 0.0);
    /// ```
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when `h <= 0`, `eps < 0`, `d < 0` or any is non-finite.
    pub fn new(h: Real, eps: Real, d: Real) -> Result<Self, SpookError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SpookError::InvalidInput {
                field: "time step h",
                reason: format!("{h} (must be finite and > 0)"),
            });
        }
        if !(eps.is_finite() && eps >= 0.0) {
            return Err(SpookError::InvalidInput {
                field: "compliance eps",
                reason: format!("{eps} (must be finite and >= 0)"),
            });
        }
        if !(d.is_finite() && d >= 0.0) {
            return Err(SpookError::InvalidInput {
                field: "relaxation d",
                reason: format!("{d} (must be finite and >= 0)"),
            });
        }
        let gamma = 1.0 / (1.0 + 4.0 * d);
        Ok(Self {
            a: 4.0 * gamma / h,
            b: gamma,
            sigma: 4.0 * gamma * eps / (h * h),
        })
    }

    /// The parameters of one substep `h_s = h / substeps` of a step of length `h`, with
    /// compliance `eps` and the softness `relaxation` ([`Relaxation::substep_steps`]): the one
    /// conversion of a physical softness into per-substep coefficients. With
    /// [`Relaxation::Substeps`] it is `new(h / substeps, eps, d)` bit for bit.
    ///
    /// ```
    /// use vsim_spook_solver::{Relaxation, SpookParams};
    /// // tau = 0.1 s at h = 0.02 in 4 substeps: d = 0.1 / 0.005 = 20 substeps.
    /// let p = SpookParams::substep(0.02, 4, 0.0, Relaxation::Time(0.1)).unwrap();
    /// assert!((p.b - 1.0 / 81.0).abs() < 1e-15);
    /// // d = 2 substeps of 0.005 s: tau = 0.01 s, a quarter of what one substep would give.
    /// let q = SpookParams::substep(0.02, 4, 0.0, Relaxation::Substeps(2.0)).unwrap();
    /// assert_eq!(q, SpookParams::new(0.005, 0.0, 2.0).unwrap());
    /// ```
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when `substeps == 0`, the substep is not finite and `> 0`
    /// (it may underflow), `eps < 0` or the relaxation is negative or non-finite.
    pub fn substep(
        h: Real,
        substeps: u32,
        eps: Real,
        relaxation: Relaxation,
    ) -> Result<Self, SpookError> {
        if substeps == 0 {
            return Err(SpookError::InvalidInput {
                field: "substeps",
                reason: "0 (must be >= 1)".into(),
            });
        }
        relaxation.validate("relaxation")?;
        let hs = h / Real::from(substeps);
        Self::new(hs, eps, relaxation.substep_steps(h, substeps))
    }

    /// The right-hand side `q = -a g + b (G v0)` of one row (docs/physics.md#spook-parameters).
    #[inline]
    #[must_use]
    pub fn q(&self, g: Real, gv0: Real) -> Real {
        // Mutant `spook_velocity_sign`: the old-velocity term with the wrong sign.
        #[cfg(feature = "mutation")]
        if vsim_math::mutation::is("spook_velocity_sign") {
            return -self.a * g - self.b * gv0;
        }
        -self.a * g + self.b * gv0
    }
}

/// How soft a SPOOK constraint's stabilisation is: the relaxation time `tau` with which a
/// violation is corrected (docs/physics.md#spook-parameters).
///
/// With compliance 0 the SPOOK step's constraint obeys `(h^2/4) g'' + tau g' = -g` in the
/// limit of small `h` (for fixed `tau`): a violation decays as `g0 exp(-t/tau)`. The step's
/// coefficients need `d = tau / h_s` counted in substeps of length `h_s`;
/// [`SpookParams::substep`] is the one place that converts.
///
/// [`Relaxation::Time`] is the physics: its system behaves the same at any substep count (to
/// the step's first order in `h`), and what a scene's `relaxation` gives (`d` steps of its
/// `dt`). [`Relaxation::Substeps`] is the report's form and this type's default (a value made
/// without its step cannot hold a time): `d` counts substeps, so `k` substeps relax `k` times
/// faster (`tau = d h / k`). The accuracy planner's constraint error falls as `s^-2` in the
/// substeps for the second and `s^-1` for the first (docs/physics.md#planner-relaxation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Relaxation {
    /// `d` substeps: `tau = d h_s` follows the substep (the report's form).
    Substeps(Real),
    /// A relaxation time `tau` in seconds, whatever the step and its substeps.
    Time(Real),
}

impl Default for Relaxation {
    /// Four substeps.
    fn default() -> Self {
        Self::Substeps(4.0)
    }
}

impl Relaxation {
    /// Checks that the value is finite and `>= 0`.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] naming `field`.
    pub fn validate(self, field: &'static str) -> Result<(), SpookError> {
        let (v, unit) = match self {
            Self::Substeps(d) => (d, "substeps"),
            Self::Time(t) => (t, "s"),
        };
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(SpookError::InvalidInput {
                field,
                reason: format!("{v} {unit} (must be finite and >= 0)"),
            })
        }
    }

    /// `d` counted in substeps, for a step of length `h` taken in `substeps` substeps of
    /// `h_s = h / substeps`: `d` for [`Relaxation::Substeps`], `tau / h_s` for
    /// [`Relaxation::Time`].
    #[must_use]
    pub fn substep_steps(self, h: Real, substeps: u32) -> Real {
        let k = Real::from(substeps.max(1));
        match self {
            Self::Substeps(d) => d,
            Self::Time(t) => {
                // Mutant `relaxation_per_substep`: the time counted against the whole step
                // (`tau / h`), so `k` substeps relax `k` times faster.
                #[cfg(feature = "mutation")]
                if vsim_math::mutation::is("relaxation_per_substep") {
                    return t / h;
                }
                t / (h / k)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spook_params_follow_gamma_and_reject_bad_input() {
        // d = 0.75 -> gamma = 1/4; eps = 1e-3, h = 0.02 -> Sigma = 4 * 0.25 * 1e-3 / 4e-4 = 2.5
        let p = SpookParams::new(0.02, 1e-3, 0.75).unwrap();
        assert!((p.b - 0.25).abs() < 1e-15 && (p.a - 50.0).abs() < 1e-12);
        assert!((p.sigma - 2.5).abs() < 1e-12);
        assert!((p.q(0.01, 2.0) - (-0.5 + 0.5)).abs() < 1e-15);
        for (h, e, d) in [
            (0.0, 0.0, 1.0),
            (0.1, -1.0, 1.0),
            (0.1, 0.0, -1.0),
            (f64::NAN, 0.0, 1.0),
        ] {
            assert!(SpookParams::new(h, e, d).is_err());
        }
    }
}
