//! Sphere contacts with a cloth's triangles and a rope's links (`[[collide]] surface = true`,
//! docs/physics.md#particle-sphere-contact).
//!
//! A particle–sphere row (`contacts.rs`) holds a sphere off the particles only: a sphere smaller
//! than the particle spacing passes between them. A surface row holds it off the closest point
//! `x_c = sum_i w_i x_i` of a triangle (three vertices, barycentric weights `w_i >= 0`,
//! `sum w_i = 1`) or a link (two particles, `w = (1 - t, t)`), the cloth or rope a sheet or tube
//! of half-thickness `r_p`:
//!
//! ```text
//! gap = |x_c - c| - R - r_p,   n = (x_c - c) / |x_c - c|,
//! G v = n . (sum_i w_i v_i - v_s)          (the sphere's lever |x_c - c| lies along n),
//! G v + Sigma lambda = q,  lambda >= 0,    friction |lambda_t| <= mu lambda
//! ```
//!
//! with `q` as for a particle row (SPOOK when touching, `-gap / h` speculative). The impulse
//! `lambda n` on the point goes to the vertices by their weights, `w_i lambda n` each, and
//! `-lambda n` to the sphere at `x_c`: the vertices' impulses sum to the sphere's, so linear
//! momentum is kept exactly; the moment of the split about `x_c` is
//! `sum_i w_i (x_i - x_c) x n lambda = 0` (`sum w_i x_i = x_c`), so angular momentum is kept to
//! the same order as the particle rows'. The effective masses are
//! `K_n = 1/m_s + sum_i w_i^2 / m_i` and, along any tangent, `K_t = K_n + |x_c - c|^2 / I_s`.
//!
//! Only a feature's interior makes a row: a triangle whose closest point is inside its face
//! (every weight above [`INTERIOR`]) and a link or a cloth edge whose closest point is strictly
//! between its ends; a closest point at a particle is the particle row's. The rows are swept by
//! projected Gauss–Seidel after the particle rows' solve, over the same body velocities.

use vsim_math::{Real, Vec3};

/// The smallest weight of a feature's interior point: below it the closest point is on the
/// feature's boundary, which a lower feature (an edge, a particle) holds.
pub(crate) const INTERIOR: Real = 1e-9;

/// The closest point of the triangle `a, b, c` to `p` and its barycentric weights (Ericson,
/// *Real-Time Collision Detection*, 5.1.5: Voronoi regions of the vertices, then the edges,
/// then the face).
#[must_use]
pub(crate) fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, [Real; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + v * ab, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + w * ac, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + w * (c - b), [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// The closest point of the segment `a, b` to `p` and its parameter `t` (`a + t (b - a)`).
#[must_use]
pub(crate) fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> (Vec3, Real) {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 <= 0.0 || !len2.is_finite() {
        return (a, 0.0);
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    (a + t * ab, t)
}

/// One sphere–triangle or sphere–link contact: the sphere's solver body, up to three particle
/// bodies with their weights (unused slots weigh 0), the row's data and its impulses.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SurfaceRow {
    pub(crate) sphere: u32,
    pub(crate) bodies: [u32; 3],
    pub(crate) weights: [Real; 3],
    /// Unit normal from the sphere's centre to the closest point.
    pub(crate) n: Vec3,
    /// The sphere's lever `|x_c - c|` along `n`.
    pub(crate) lever: Real,
    pub(crate) q: Real,
    pub(crate) sigma: Real,
    pub(crate) mu: Real,
    pub(crate) lambda_n: Real,
    pub(crate) lambda_t: Vec3,
}

/// The solver bodies the sweeps read and change (the contact pass's arrays).
pub(crate) struct Bodies<'a> {
    pub(crate) v: &'a mut [Vec3],
    pub(crate) inv_mass: &'a [Real],
    /// Empty when nothing rotates.
    pub(crate) omega: &'a mut [Vec3],
    pub(crate) inv_inertia: &'a [Real],
}

/// `sweeps` projected Gauss–Seidel sweeps over `rows` in order, each row's normal impulse
/// clamped to `lambda >= 0` and its friction impulse to the disc `mu lambda` (the accumulated
/// impulses, not the increments), each change applied to the velocities at once.
pub(crate) fn solve(rows: &mut [SurfaceRow], b: &mut Bodies<'_>, sweeps: u32) {
    let rot = !b.omega.is_empty();
    for _ in 0..sweeps {
        for r in rows.iter_mut() {
            let s = r.sphere as usize;
            let ws = b.inv_mass[s];
            let mut kp = 0.0;
            let mut vp = Vec3::ZERO;
            for (&i, &w) in r.bodies.iter().zip(&r.weights) {
                if w != 0.0 {
                    kp += w * w * b.inv_mass[i as usize];
                    vp += w * b.v[i as usize];
                }
            }
            let n = r.n;
            // Normal row.
            let vn = n.dot(vp - b.v[s]);
            let res = vn + r.sigma * r.lambda_n - r.q;
            let new = (r.lambda_n - res / (kp + ws + r.sigma)).max(0.0);
            let dl = new - r.lambda_n;
            r.lambda_n = new;
            apply(r, b, dl * n, rot);
            if r.mu <= 0.0 {
                continue;
            }
            // Friction disc: the point's velocity against the sphere's surface point's.
            let mut u = -b.v[s];
            for (&i, &w) in r.bodies.iter().zip(&r.weights) {
                if w != 0.0 {
                    u += w * b.v[i as usize];
                }
            }
            let is = if rot { b.inv_inertia[s] } else { 0.0 };
            if rot {
                u -= b.omega[s].cross(r.lever * n);
            }
            let ut = u - n * n.dot(u);
            let kt = kp + ws + r.lever * r.lever * is;
            if kt <= 0.0 {
                continue;
            }
            let old = r.lambda_t;
            let mut pt = old - ut / kt;
            let lim = r.mu * r.lambda_n;
            let len2 = pt.length_squared();
            if len2 > lim * lim {
                pt *= lim / len2.sqrt();
            }
            r.lambda_t = pt;
            apply(r, b, pt - old, rot);
        }
    }
}

/// Applies the impulse `p` on the row's point: `w_i p` to each particle, `-p` to the sphere at
/// its lever.
fn apply(r: &SurfaceRow, b: &mut Bodies<'_>, p: Vec3, rot: bool) {
    if p == Vec3::ZERO {
        return;
    }
    for (&i, &w) in r.bodies.iter().zip(&r.weights) {
        if w != 0.0 {
            let i = i as usize;
            b.v[i] += (w * b.inv_mass[i]) * p;
        }
    }
    let s = r.sphere as usize;
    if sphere_side() {
        b.v[s] -= b.inv_mass[s] * p;
        if rot {
            b.omega[s] -= b.inv_inertia[s] * (r.lever * r.n).cross(p);
        }
    }
}

/// Whether the sphere's side of a surface row's impulse is applied (always, but for the mutant
/// `couple_surface_sphere_side_dropped`).
#[inline]
fn sphere_side() -> bool {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("couple_surface_sphere_side_dropped") {
        return false;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_point_of_a_triangle_against_brute_force() {
        // Brute force: the best of a fine barycentric grid, within the grid's spacing.
        let (a, b, c) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.2, 0.0),
            Vec3::new(0.3, 1.0, 0.4),
        );
        let mut rng = vsim_math::SplitMix64::new(7);
        for _ in 0..200 {
            let p = Vec3::new(
                rng.next_f64() * 3.0 - 1.0,
                rng.next_f64() * 3.0 - 1.0,
                rng.next_f64() * 3.0 - 1.0,
            );
            let (x, w) = closest_on_triangle(p, a, b, c);
            assert!((w.iter().sum::<Real>() - 1.0).abs() < 1e-12);
            assert!(w.iter().all(|&w| w >= 0.0));
            assert!((w[0] * a + w[1] * b + w[2] * c - x).length() < 1e-12);
            let n = 200;
            let mut best = Real::INFINITY;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (u, v) = (i as Real / n as Real, j as Real / n as Real);
                    let y = a + u * (b - a) + v * (c - a);
                    best = best.min(y.distance(p));
                }
            }
            let d = x.distance(p);
            assert!(d <= best + 1e-12, "{d} > brute force {best}");
            assert!(d >= best - 1e-2, "{d} far below brute force {best}");
        }
    }

    #[test]
    fn the_split_impulse_keeps_linear_momentum() {
        // A sphere body 0 pushed by a triangle of bodies 1..=3 of unequal masses.
        let mut v = vec![
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::ZERO,
            Vec3::ZERO,
            Vec3::ZERO,
        ];
        let inv_mass = [0.5, 10.0, 20.0, 5.0];
        let m = inv_mass.map(|w: Real| 1.0 / w);
        let p0: Vec3 = v.iter().zip(&m).map(|(&v, &m)| m * v).sum();
        let mut rows = [SurfaceRow {
            sphere: 0,
            bodies: [1, 2, 3],
            weights: [0.2, 0.3, 0.5],
            n: Vec3::new(0.0, -1.0, 0.0),
            lever: 0.1,
            q: 0.0,
            sigma: 0.0,
            mu: 0.5,
            lambda_n: 0.0,
            lambda_t: Vec3::ZERO,
        }];
        let mut b = Bodies {
            v: &mut v,
            inv_mass: &inv_mass,
            omega: &mut [],
            inv_inertia: &[],
        };
        solve(&mut rows, &mut b, 20);
        let p1: Vec3 = v.iter().zip(&m).map(|(&v, &m)| m * v).sum();
        assert!((p1 - p0).length() <= 1e-14, "{p0} -> {p1}");
        // The row is met: the point no longer approaches the sphere.
        let vp = 0.2 * v[1] + 0.3 * v[2] + 0.5 * v[3];
        assert!((vp - v[0]).dot(Vec3::new(0.0, -1.0, 0.0)).abs() <= 1e-12);
        assert!(rows[0].lambda_n > 0.0);
    }
}
