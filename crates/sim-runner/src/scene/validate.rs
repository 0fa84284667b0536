//! Range checks on scene values, each naming the field it rejects.

use vsim_math::{Real, Vec3};

/// A rejected field: its path (`particles.spheres[3].mass`) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Invalid {
    /// The field's path.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

/// Result of a validation step.
pub type Check<T = ()> = Result<T, Invalid>;

/// Rejects `field` with `message`.
pub fn invalid<T>(field: impl Into<String>, message: impl Into<String>) -> Check<T> {
    Err(Invalid {
        field: field.into(),
        message: message.into(),
    })
}

/// `x` is finite.
pub fn finite(field: &str, x: Real) -> Check<Real> {
    if x.is_finite() {
        Ok(x)
    } else {
        invalid(field, format!("must be a finite number (got {x})"))
    }
}

/// `x` is finite and `> 0`.
pub fn positive(field: &str, x: Real) -> Check<Real> {
    finite(field, x)?;
    if x > 0.0 {
        Ok(x)
    } else {
        invalid(field, format!("must be > 0 (got {x})"))
    }
}

/// Smallest sphere radius, m: below it `r^2` (inertia, squared distances) underflows.
pub const MIN_RADIUS: Real = 1e-150;

/// A sphere radius: finite and at least [`MIN_RADIUS`].
pub fn radius(field: &str, r: Real) -> Check<Real> {
    positive(field, r)?;
    if r < MIN_RADIUS {
        return invalid(
            field,
            format!(
                "{} m is below the smallest radius, {MIN_RADIUS:e} m (its square would underflow)",
                num(r)
            ),
        );
    }
    Ok(r)
}

/// `x` is finite and `>= 0`.
pub fn non_negative(field: &str, x: Real) -> Check<Real> {
    finite(field, x)?;
    if x >= 0.0 {
        Ok(x)
    } else {
        invalid(field, format!("must be >= 0 (got {x})"))
    }
}

/// A section's SPOOK softness from its `relaxation` (`d` steps of `dt`) or `relaxation_time`
/// (s) under `section`: at most one of them, finite and `>= 0`; neither gives `default_steps`
/// steps of `dt`. Both are a time, `Relaxation::Time(d dt)` or `Relaxation::Time(tau)`, so
/// substeps (the scene's, the rope's substep rule's or the planner's) refine the same physics
/// (docs/physics.md#spook-parameters).
pub fn relaxation(
    section: &str,
    steps: Option<Real>,
    time: Option<Real>,
    dt: Real,
    default_steps: Real,
) -> Check<vsim_spook_solver::Relaxation> {
    use vsim_spook_solver::Relaxation;
    match (steps, time) {
        (Some(_), Some(_)) => invalid(
            format!("{section}.relaxation_time"),
            "give either `relaxation` (steps of dt) or `relaxation_time` (seconds), not both",
        ),
        (Some(d), None) => Ok(Relaxation::Time(
            non_negative(&format!("{section}.relaxation"), d)? * dt,
        )),
        (None, Some(t)) => Ok(Relaxation::Time(non_negative(
            &format!("{section}.relaxation_time"),
            t,
        )?)),
        (None, None) => Ok(Relaxation::Time(default_steps * dt)),
    }
}

/// `x` is finite and in `[lo, hi]`.
pub fn in_range(field: &str, x: Real, lo: Real, hi: Real) -> Check<Real> {
    finite(field, x)?;
    if (lo..=hi).contains(&x) {
        Ok(x)
    } else {
        invalid(field, format!("must be in [{lo}, {hi}] (got {x})"))
    }
}

/// Every component finite; names the component that is not.
pub fn finite_vec(field: &str, v: [Real; 3]) -> Check<Vec3> {
    for (i, c) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *c)?;
    }
    Ok(Vec3::from_array(v))
}

/// A count in `1..=max`.
pub fn count(field: &str, n: u64, max: u64) -> Check<usize> {
    if n == 0 {
        return invalid(field, "must be at least 1");
    }
    if n > max {
        return invalid(field, format!("{n} exceeds the limit of {max}"));
    }
    usize::try_from(n).or_else(|_| invalid(field, format!("{n} does not fit this machine")))
}

/// A number for a message: plain when of ordinary size, in exponent form otherwise (`1e308`
/// rather than 309 digits).
#[must_use]
pub fn num(x: Real) -> String {
    if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A vector for a message, each component as [`num`].
#[must_use]
pub fn vec(v: Vec3) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}
