//! The Newton–Coulomb impulse law (report eq. 1.1–1.3, corrected: docs/physics.md#impulse-law).

// `!(x < y)` is deliberate throughout: it is also true for NaN, which must not schedule or
// apply anything.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use vsim_math::{Real, Vec3};

/// Result of [`newton_coulomb`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonCoulomb {
    /// Impulse on body `b` \[N s\]; body `a` receives `-impulse`.
    pub impulse: Vec3,
    /// Normal impulse magnitude `J_n >= 0`.
    pub normal: Real,
    /// `true` when the Coulomb bound was active (sliding), `false` when the tangential relative
    /// velocity was cancelled (sticking).
    pub sliding: bool,
}

/// The Newton–Coulomb impulse for a contact with unit normal `n` (from body `a` to body `b`),
/// relative velocity `u = v_b - v_a`, effective mass `m_eff = 1/(1/m_a + 1/m_b)` (`m_a` infinite
/// for a static), restitution `e` and friction `mu`. Returns `None` when `u_n = u·n >= 0` (the
/// bodies do not approach).
///
/// Particles do not rotate, so the contact-point relative velocity is `u` and one effective
/// mass serves both directions:
///
/// - normal: `u'_n = -e u_n`, so `J_n = -(1 + e) m_eff u_n >= 0`;
/// - tangential (Coulomb): the impulse cancelling the tangential velocity
///   `u_t = u - u_n n` is `J_stick = -m_eff u_t`; it is used when `|J_stick| <= mu J_n`
///   (sticking, `u'_t = 0`), otherwise `J_t = -mu J_n u_t/|u_t|` (sliding,
///   `u'_t = u_t (1 - mu J_n / (m_eff |u_t|))`).
///
/// The impulse `J = J_n n + J_t` acts as `v_b += J/m_b`, `v_a -= J/m_a`, so the momentum
/// `m_a v_a + m_b v_b` is unchanged (to rounding).
#[must_use]
pub fn newton_coulomb(u: Vec3, n: Vec3, m_eff: Real, e: Real, mu: Real) -> Option<NewtonCoulomb> {
    let un = u.dot(n);
    if !(un < 0.0) {
        return None;
    }
    #[cfg(feature = "mutation")]
    let e = if vsim_math::mutation::is("restitution_squared") {
        e * e
    } else {
        e
    };
    let jn = -(1.0 + e) * m_eff * un;
    let ut = u - n * un;
    let stick = -ut * m_eff;
    let bound = mu * jn;
    let (jt, sliding) = if stick.length_squared() <= bound * bound {
        (stick, false)
    } else {
        (-ut.normalize_or_zero() * bound, true)
    };
    #[cfg(feature = "mutation")]
    let jt = mutant_friction(jt, stick, n, bound);
    Some(NewtonCoulomb {
        impulse: n * jn + jt,
        normal: jn,
        sliding,
    })
}

/// Mutant `friction_box`: the tangential impulse `wanted` clamped component by component in a
/// tangent basis of `n` (a box, the pyramid friction model) instead of to the disc `|J_t| <=
/// bound`; otherwise `disc`, unchanged.
#[cfg(feature = "mutation")]
pub(crate) fn mutant_friction(disc: Vec3, wanted: Vec3, n: Vec3, bound: Real) -> Vec3 {
    if !vsim_math::mutation::is("friction_box") {
        return disc;
    }
    let (t1, t2) = n.any_orthonormal_pair();
    let c = |t: Vec3| wanted.dot(t).clamp(-bound, bound);
    t1 * c(t1) + t2 * c(t2)
}

/// Pair friction `sqrt(mu_a mu_b)` (Box2D's mixing rule: either surface being frictionless
/// makes the contact frictionless).
#[inline]
#[must_use]
pub fn pair_friction(mu_a: Real, mu_b: Real) -> Real {
    (mu_a * mu_b).sqrt()
}

/// Pair restitution `max(e_a, e_b)` (Box2D's mixing rule: the bouncier surface wins).
#[inline]
#[must_use]
pub fn pair_restitution(e_a: Real, e_b: Real) -> Real {
    e_a.max(e_b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sticking_and_sliding() {
        // Ball of mass 2 on a static floor, u = (3, -4, 0): J_n = (1+e) m 4.
        let m = 2.0;
        let u = Vec3::new(3.0, -4.0, 0.0);
        let r = newton_coulomb(u, Vec3::Y, m, 0.5, 0.1).unwrap();
        assert!(r.sliding);
        assert!((r.normal - 12.0).abs() < 1e-14);
        // Tangential velocity after: 3 - mu J_n / m = 3 - 0.6.
        let v = u + r.impulse / m;
        assert!((v.x - 2.4).abs() < 1e-14 && (v.y - 2.0).abs() < 1e-14);
        let r = newton_coulomb(u, Vec3::Y, m, 0.5, 1.0).unwrap();
        assert!(!r.sliding);
        let v = u + r.impulse / m;
        assert!(v.x.abs() < 1e-15 && (v.y - 2.0).abs() < 1e-14);
        assert!(newton_coulomb(-u, Vec3::Y, m, 0.5, 1.0).is_none());
    }
}
