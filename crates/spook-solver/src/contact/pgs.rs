//! Projected Gauss–Seidel on contact rows: warm start, sweeps (normal rows and friction
//! discs, or friction only around fixed normals), restitution sweeps.

use vsim_math::{Real, Vec3};

use super::rows::{ContactBodies, ContactRows};

/// Applies the normal impulse change `dl` of row `k`.
#[inline]
pub(crate) fn apply_normal(r: &ContactRows, v: &mut [Vec3], k: usize, dl: Real) {
    let (a, b) = (r.a[k] as usize, r.b[k] as usize);
    let p = dl * r.n[k];
    v[b] += r.wb[k] * p;
    v[a] -= r.wa[k] * p;
}

/// Applies the friction impulse change `dp` (on `b`, `-dp` on `a`) at the contact point.
#[inline]
fn apply_tangent<const ROT: bool>(
    r: &ContactRows,
    bodies: &mut ContactBodies<'_>,
    k: usize,
    dp: Vec3,
) {
    let (a, b) = (r.a[k] as usize, r.b[k] as usize);
    bodies.v[b] += r.wb[k] * dp;
    bodies.v[a] -= r.wa[k] * dp;
    if ROT {
        let n = r.n[k];
        bodies.omega[b] += r.ib[k] * (-r.rb[k] * n).cross(dp);
        bodies.omega[a] -= r.ia[k] * (r.ra[k] * n).cross(dp);
    }
}

/// Clamps the warm-start impulses of `rows` to their bounds and applies them.
pub(crate) fn warm(r: &mut ContactRows, bodies: &mut ContactBodies<'_>, idx: &[u32]) {
    if bodies.rotates() {
        warm_impl::<true>(r, bodies, idx);
    } else {
        warm_impl::<false>(r, bodies, idx);
    }
}

fn warm_impl<const ROT: bool>(r: &mut ContactRows, bodies: &mut ContactBodies<'_>, idx: &[u32]) {
    for &k in idx {
        let k = k as usize;
        let ln = r.lambda_n[k].max(0.0);
        r.lambda_n[k] = ln;
        let lim = r.mu[k] * ln;
        let lt = r.lambda_t[k].length();
        if lt > lim {
            r.lambda_t[k] *= if lt > 0.0 { lim / lt } else { 0.0 };
        }
        apply_normal(r, bodies.v, k, ln);
        let t = r.lambda_t[k];
        apply_tangent::<ROT>(r, bodies, k, t);
    }
}

/// One projected Gauss–Seidel sweep over the rows `idx` in order. With `NORMAL` each contact
/// updates its normal row
///
/// ```text
/// r = G_n v + Sigma lambda_n - q,   lambda_n <- max(lambda_n - r / D_kk, 0)
/// ```
///
/// (the accumulated impulse is clamped, not the increment) and then its friction disc
///
/// ```text
/// lambda_t <- clamp_{|.| <= mu lambda_n}(lambda_t - u_t / K_t)
/// ```
///
/// applying each change to the velocities at once (docs/physics.md#gauss-seidel). Without `NORMAL`
/// only the friction discs are swept, around fixed normal impulses (the friction half of the
/// split solver). Returns `sqrt(sum (D_kk dlambda_n)^2)` over the normal rows (0 without
/// `NORMAL`), which is zero at a fixed point of the projected map.
pub(crate) fn sweep(
    r: &mut ContactRows,
    bodies: &mut ContactBodies<'_>,
    idx: &[u32],
    normal: bool,
) -> Real {
    match (bodies.rotates(), normal) {
        (true, true) => sweep_impl::<true, true>(r, bodies, idx),
        (true, false) => sweep_impl::<true, false>(r, bodies, idx),
        (false, true) => sweep_impl::<false, true>(r, bodies, idx),
        (false, false) => sweep_impl::<false, false>(r, bodies, idx),
    }
}

fn sweep_impl<const ROT: bool, const NORMAL: bool>(
    r: &mut ContactRows,
    bodies: &mut ContactBodies<'_>,
    idx: &[u32],
) -> Real {
    let mut xi = 0.0;
    for &k in idx {
        let k = k as usize;
        let (a, b) = (r.a[k] as usize, r.b[k] as usize);
        let n = r.n[k];
        if NORMAL {
            let vn = n.dot(bodies.v[b] - bodies.v[a]);
            let res = vn + r.sigma[k] * r.lambda_n[k] - r.q[k];
            let new = (r.lambda_n[k] - res * r.inv_dn[k]).max(0.0);
            let dl = new - r.lambda_n[k];
            r.lambda_n[k] = new;
            apply_normal(r, bodies.v, k, dl);
            let e = dl / r.inv_dn[k];
            xi += e * e;
        }
        let mu = r.mu[k];
        if mu > 0.0 {
            let mut u = bodies.v[b] - bodies.v[a];
            if ROT {
                u += bodies.omega[b].cross(-r.rb[k] * n) - bodies.omega[a].cross(r.ra[k] * n);
            }
            let ut = u - n * n.dot(u);
            let old = r.lambda_t[k];
            let mut pt = old - ut * r.inv_kt[k];
            let lim = mu * r.lambda_n[k];
            let len = pt.length();
            #[cfg(feature = "mutation")]
            let wanted = pt;
            if len > lim {
                pt *= lim / len;
            }
            // Mutant `friction_box`: each tangent component clamped on its own (a box, the
            // pyramid model) instead of the impulse to the disc.
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("friction_box") {
                let (t1, t2) = n.any_orthonormal_pair();
                let c = |t: vsim_math::Vec3| wanted.dot(t).clamp(-lim, lim);
                pt = t1 * c(t1) + t2 * c(t2);
            }
            r.lambda_t[k] = pt;
            apply_tangent::<ROT>(r, bodies, k, pt - old);
        }
    }
    xi.sqrt()
}

/// Brings every friction impulse of `idx` back into its disc `|lambda_t| <= mu lambda_n`
/// (after the normal impulses changed) and applies the change.
pub(crate) fn clamp_friction(r: &mut ContactRows, bodies: &mut ContactBodies<'_>, idx: &[u32]) {
    let rot = bodies.rotates();
    for &k in idx {
        let k = k as usize;
        let lim = r.mu[k] * r.lambda_n[k];
        let old = r.lambda_t[k];
        let len = old.length();
        if len > lim {
            let new = old * if len > 0.0 { lim / len } else { 0.0 };
            r.lambda_t[k] = new;
            if rot {
                apply_tangent::<true>(r, bodies, k, new - old);
            } else {
                apply_tangent::<false>(r, bodies, k, new - old);
            }
        }
    }
}

/// Restitution sweeps: the normal rows with a target (`bounce` not NaN) that carry an impulse
/// are swept toward `G v = bounce`, `lambda_n >= 0`.
pub(crate) fn restitution(r: &mut ContactRows, v: &mut [Vec3], iterations: u32) {
    for _ in 0..iterations {
        for k in 0..r.len() {
            let target = r.bounce[k];
            if target.is_nan() || r.lambda_n[k] <= 0.0 {
                continue;
            }
            let (a, b) = (r.a[k] as usize, r.b[k] as usize);
            let vn = r.n[k].dot(v[b] - v[a]);
            let new = (r.lambda_n[k] - (vn - target) * r.inv_dn[k]).max(0.0);
            let dl = new - r.lambda_n[k];
            r.lambda_n[k] = new;
            apply_normal(r, v, k, dl);
        }
    }
}
