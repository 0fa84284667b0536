//! Exact free flight and times of impact.

// `!(x < y)` is deliberate throughout: it is also true for NaN, which must not schedule or
// apply anything.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use vsim_math::{Aabb, Real, Sphere, Vec3};

use crate::statics::box_outside_contact;

/// Exact free flight under constant gravity `g` over `dt`:
/// `x(dt) = x + v dt + g dt^2/2`, `v(dt) = v + g dt`.
#[inline]
#[must_use]
pub fn free_flight(x: Vec3, v: Vec3, g: Vec3, dt: Real) -> (Vec3, Vec3) {
    // Mutant `free_flight_euler`: a symplectic Euler step `x + (v + g dt) dt` instead.
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("free_flight_euler") {
        return (x + (v + g * dt) * dt, v + g * dt);
    }
    (x + v * dt + g * (0.5 * dt * dt), v + g * dt)
}

/// A sphere holding a sphere of radius `r` along its whole free-flight path over `[0, dt]`.
///
/// The path deviates from the chord `x(0) -> x(dt)` by `g (t^2 - t dt)/2`, at most
/// `|g| dt^2/8`, and the chord lies within half its length of its midpoint, so the sphere
/// centred at the chord midpoint with radius `r + |x(dt) - x(0)|/2 + |g| dt^2/8` holds the path
/// (plus a few ulps of the coordinates against rounding).
#[inline]
#[must_use]
pub fn swept_sphere(x: Vec3, v: Vec3, g: Vec3, r: Real, dt: Real) -> Sphere {
    let (x1, _) = free_flight(x, v, g, dt);
    let chord = x1 - x;
    let ulps = 8.0 * Real::EPSILON * (x.abs().max_element() + x1.abs().max_element() + r);
    Sphere::new(
        (x + x1) * 0.5,
        r + 0.5 * chord.length() + g.length() * dt * dt * 0.125 + ulps,
    )
}

/// Smallest root `s > 0` of `a s^2 + b s + c` for `c > 0`, by the cancellation-free pair
/// `q = -(b + sign(b) sqrt(b^2 - 4ac))/2`, roots `q/a` and `c/q`.
#[inline]
pub(crate) fn smallest_positive_root(a: Real, b: Real, c: Real) -> Option<Real> {
    if a == 0.0 {
        return (b < 0.0).then(|| -c / b);
    }
    let disc = b * b - 4.0 * a * c;
    if !(disc >= 0.0) {
        return None;
    }
    let sq = disc.sqrt();
    let q = if b >= 0.0 {
        -0.5 * (b + sq)
    } else {
        -0.5 * (b - sq)
    };
    if q == 0.0 {
        return None;
    }
    let (r1, r2) = (q / a, c / q);
    let mut best = Real::INFINITY;
    for r in [r1, r2] {
        if r > 0.0 && r < best {
            best = r;
        }
    }
    best.is_finite().then_some(best)
}

/// Time of impact of two spheres whose relative position is `d = x_b - x_a` and relative
/// velocity `w = v_b - v_a` (gravity cancels, so the relative motion is linear):
/// the smallest `s` in `[0, t_max]` with `|d + w s| = R`, `R = r_a + r_b`, while approaching.
///
/// `|d + w s|^2 = R^2` is `a s^2 + 2 b s + c = 0` with `a = w·w`, `b = d·w`,
/// `c = |d|^2 - R^2`; the first root is `s = c / (-b + sqrt(b^2 - a c))` (no cancellation).
/// When the surfaces already touch (`|d| - R <= tol`) the impact is immediate if the normal
/// approach speed is at least `rest_speed`, and absent otherwise (the resting pass handles it).
pub(crate) fn pair_toi(
    d: Vec3,
    w: Vec3,
    big_r: Real,
    tol: Real,
    rest_speed: Real,
    t_max: Real,
) -> Option<Real> {
    let dist = d.length();
    let gap = dist - big_r;
    let b = d.dot(w);
    if gap <= tol {
        return (dist > 0.0 && -b / dist >= rest_speed).then_some(0.0);
    }
    if b >= 0.0 {
        return None;
    }
    let a = w.length_squared();
    let c = gap * (dist + big_r);
    let disc = b * b - a * c;
    if !(disc >= 0.0) {
        return None;
    }
    let s = c / (disc.sqrt() - b);
    (s <= t_max).then_some(s)
}

/// Time of impact of a sphere with a plane: the gap `phi(s) = gap + vn s + gn s^2/2`
/// (`vn = n·v`, `gn = n·g`) is a quadratic in `s`; the impact is its first root in
/// `[0, t_max]`. Touching (`gap <= tol`): immediate if `-vn >= rest_speed`, else none.
pub(crate) fn plane_toi(
    gap: Real,
    vn: Real,
    gn: Real,
    tol: Real,
    rest_speed: Real,
    t_max: Real,
) -> Option<Real> {
    if gap <= tol {
        return (-vn >= rest_speed).then_some(0.0);
    }
    let s = smallest_positive_root(0.5 * gn, vn, gap)?;
    (s <= t_max).then_some(s)
}

/// Most conservative-advancement iterations of [`box_toi`].
const CA_ITERATIONS: usize = 200;
/// Newton polishing iterations of [`box_toi`].
const NEWTON_ITERATIONS: usize = 8;

/// Time of impact of a sphere (centre `x`, velocity `v`, radius `r`, gravity `g`) with the
/// outside of box `b`, within `[0, t_max]`.
///
/// The gap `phi(s) = dist(x(s), box) - r` is quadratic in `s` against a face but quartic
/// against an edge or corner, so it is found by conservative advancement (Mirtich 1996):
/// `phi` is 1-Lipschitz in `x` and `|dx/ds| <= L = max(|v|, |v + g t_max|)` (the speed is a
/// convex function of `s`), so `s += phi(s)/L` never steps past the first contact. Once
/// `phi <= 1e-4 r`, Newton steps `s -= phi/phi'` with `phi' = n·v(s)` polish the root to
/// rounding (distance to a convex set is C¹ outside it, so the polish crosses feature
/// boundaries smoothly). If the advancement runs out of iterations (a grazing path) the last
/// conservative time is returned; the impulse is then applied only if the sphere approaches.
#[allow(clippy::too_many_arguments)]
pub(crate) fn box_toi(
    b: &Aabb,
    x: Vec3,
    v: Vec3,
    g: Vec3,
    r: Real,
    tol: Real,
    rest_speed: Real,
    t_max: Real,
) -> Option<Real> {
    let (n0, gap0) = box_outside_contact(b, x, r);
    if gap0 <= tol {
        return (-v.dot(n0) >= rest_speed).then_some(0.0);
    }
    let speed = v.length().max((v + g * t_max).length());
    if !(speed > 0.0) {
        return None;
    }
    let near = 1e-4 * r + tol;
    let mut s = 0.0;
    let mut gap = gap0;
    let mut converged = false;
    for _ in 0..CA_ITERATIONS {
        s += gap / speed;
        if !(s <= t_max) {
            return None;
        }
        let (xs, _) = free_flight(x, v, g, s);
        gap = box_outside_contact(b, xs, r).1;
        if gap <= near {
            converged = true;
            break;
        }
    }
    if !converged {
        return Some(s);
    }
    for _ in 0..NEWTON_ITERATIONS {
        let (xs, vs) = free_flight(x, v, g, s);
        let (n, gap) = box_outside_contact(b, xs, r);
        let dphi = n.dot(vs);
        if !(dphi < 0.0) {
            // Not approaching any more: the path only grazes the box within `near`.
            return (gap <= tol).then_some(s);
        }
        let next = (s - gap / dphi).max(0.0);
        if next == s {
            break;
        }
        s = next;
    }
    (s <= t_max).then_some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swept_sphere_holds_the_path() {
        let g = Vec3::new(0.0, -9.81, 0.0);
        let x = Vec3::new(1.0, 2.0, 3.0);
        let v = Vec3::new(3.0, 1.0, -2.0);
        let r = 0.1;
        let dt = 0.3;
        let s = swept_sphere(x, v, g, r, dt);
        for k in 0..=100 {
            let (p, _) = free_flight(x, v, g, dt * Real::from(k) / 100.0);
            assert!(p.distance(s.centre) + r <= s.radius);
        }
    }

    #[test]
    fn pair_toi_matches_closed_form() {
        // Spheres 3 apart, radii sum 1, closing at 4: contact after 0.5.
        let s = pair_toi(
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(-4.0, 0.0, 0.0),
            1.0,
            1e-12,
            0.0,
            1.0,
        );
        assert_eq!(s, Some(0.5));
        // Receding: none.
        assert_eq!(pair_toi(Vec3::X * 3.0, Vec3::X, 1.0, 1e-12, 0.0, 1.0), None);
        // Missing (offset by 2 sideways): none.
        assert_eq!(
            pair_toi(Vec3::new(3.0, 2.0, 0.0), -Vec3::X, 1.0, 1e-12, 0.0, 10.0),
            None
        );
    }

    #[test]
    fn plane_toi_of_a_falling_ball() {
        // gap 1, at rest, gravity 9.81: s = sqrt(2/9.81).
        let s = plane_toi(1.0, 0.0, -9.81, 1e-12, 0.1, 1.0).unwrap();
        assert!((s - (2.0 / 9.81f64).sqrt()).abs() < 1e-15);
        // Thrown up at 1 m/s from gap 1: 1 + s - 4.905 s^2 = 0.
        let s = plane_toi(1.0, 1.0, -9.81, 1e-12, 0.1, 10.0).unwrap();
        let exact = (1.0 + (1.0f64 + 4.0 * 4.905).sqrt()) / (2.0 * 4.905);
        assert!((s - exact).abs() < 1e-15);
        // Touching and approaching slower than the rest speed: no event.
        assert_eq!(plane_toi(0.0, -0.05, -9.81, 1e-12, 0.1, 1.0), None);
        assert_eq!(plane_toi(0.0, -0.5, -9.81, 1e-12, 0.1, 1.0), Some(0.0));
    }

    #[test]
    fn box_toi_face_edge_corner() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let g = Vec3::new(0.0, -9.81, 0.0);
        // Face: dropped from 1 above the top face.
        let s = box_toi(
            &b,
            Vec3::new(0.5, 2.2, 0.5),
            Vec3::ZERO,
            g,
            0.2,
            1e-12,
            0.0,
            1.0,
        )
        .unwrap();
        assert!((s - (2.0 / 9.81f64).sqrt()).abs() < 1e-12, "{s}");
        // Corner: moving straight at the corner (1,1,1) along the diagonal, no gravity.
        let dir = Vec3::ONE.normalize();
        let x = Vec3::ONE + dir * 2.0;
        let s = box_toi(&b, x, -dir, Vec3::ZERO, 0.5, 1e-12, 0.0, 5.0).unwrap();
        assert!((s - 1.5).abs() < 1e-12, "{s}");
        // Edge: a path along -x at height and depth such that it hits the edge y=1,z=1
        // obliquely: x(s) = (3 - s, 1 + 0.3, 1 + 0.3); contact when the (y,z) distance 0.3*sqrt2
        // ... never, if r < 0.3 sqrt 2 and the path stays beyond the edge.
        let none = box_toi(
            &b,
            Vec3::new(3.0, 1.3, 1.3),
            -Vec3::X,
            Vec3::ZERO,
            0.4,
            1e-12,
            0.0,
            10.0,
        );
        assert_eq!(none, None);
        let hit = box_toi(
            &b,
            Vec3::new(3.0, 1.3, 1.3),
            -Vec3::X,
            Vec3::ZERO,
            0.5,
            1e-12,
            0.0,
            10.0,
        )
        .unwrap();
        // Distance to edge region beyond x = 1: sqrt((x-1)^2 + 0.18) = 0.5 => x - 1 = 0.2646
        let exact = 2.0 - (0.25f64 - 0.18).sqrt();
        assert!((hit - exact).abs() < 1e-10, "{hit} vs {exact}");
    }
}
