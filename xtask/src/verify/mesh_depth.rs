//! How deep a cloth's edges and faces reach into a box: the exact deepest point of a segment
//! or a triangle inside an axis-aligned box, and the bounds a particle-only collision allows.
//!
//! Depth inside the box is `f(p) = min_k f_k(p)`, the six affine distances to the faces
//! (`p - min`, `max - p` per axis), concave and piecewise linear. Its maximum over a segment is
//! at an end or where two `f_k` are equal; over a triangle (the LP `max d`, `d <= f_k`, the
//! point in the triangle) at a vertex of the LP: a triangle vertex, a point of an edge where two
//! `f_k` are equal, or an interior point where three are. Every candidate is evaluated; the
//! largest `f` (clamped at 0) is exact up to rounding.
//!
//! Bounds, for a cloth whose particles are all on or outside the box (what the collision pass
//! of `vsim-springs` guarantees) and whose edges are shorter than the box's smallest extent:
//! - a segment of length `L` reaches at most `L / (2 sqrt 2)` inside: its chord through the box
//!   enters and leaves through two adjacent faces (the same face gives depth 0, opposite faces
//!   need `L >=` the extent); at a point of depth `d` on it, with unit direction `u`, the
//!   distances to the two faces along the chord are at least `d / u_x` and `d / |u_y|`, so
//!   `L >= d (1/u_x + 1/|u_y|) >= 2 sqrt 2 d` (`u_x^2 + u_y^2 <= 1`);
//! - a triangle whose edges are shorter than the box's smallest extent reaches at most
//!   `sqrt(2/3) R` inside, `R` its circumradius (the bound is met by a triangle with its
//!   vertices on the three faces at a corner, equilateral about the corner's diagonal). Let
//!   `P = sum l_i v_i` (barycentric) be its deepest point, at depth `d`, and `u_i = v_i - P`.
//!   Each vertex is outside through some face `k_i` (inward normal `e_k`): `e_k·u_i <= -d`.
//!   Two vertices outside through opposite faces would be an extent apart, so the faces used
//!   lie on distinct axes. With `O` the circumcentre, `sum l_i |v_i - O|^2 = |P - O|^2 +
//!   sum l_i |u_i|^2`, so `R^2 >= sum l_i |u_i|^2 = sum_k sum_i l_i (e_k·u_i)^2` (the axes
//!   are orthonormal). For axis `k`, the `z_i = e_k·u_i` have `sum l_i z_i = 0` (P is their
//!   mean) and `z_i <= -d` on the vertices of weight `L_k` outside through it; the least
//!   `sum l_i z_i^2` is then `d^2 L_k / (1 - L_k)` (the others at one value). So
//!   `R^2 >= d^2 sum_k L_k / (1 - L_k)` with `sum_k L_k = 1`, convex, least at `L_k = 1/3` on
//!   three axes: `R^2 >= 3/2 d^2` (two axes: `2 d^2`, one: impossible, the triangle is then
//!   outside). A triangle with a longer edge keeps the plain `d <= R` (the ball of radius `d`
//!   about the deepest point is inside the box, the vertices are not).

use vsim_math::{Aabb, Real, Vec3};

/// The six face distances of `p` (positive inside).
fn faces(b: &Aabb, p: Vec3) -> [Real; 6] {
    let lo = p - b.min;
    let hi = b.max - p;
    [lo.x, hi.x, lo.y, hi.y, lo.z, hi.z]
}

/// Depth of `p` inside `b` (0 outside).
fn depth(b: &Aabb, p: Vec3) -> Real {
    faces(b, p)
        .iter()
        .copied()
        .fold(Real::INFINITY, Real::min)
        .max(0.0)
}

/// Whether the boxes of `pts` and `b` are apart (then no point of their hull is inside).
fn apart(b: &Aabb, pts: &[Vec3]) -> bool {
    let (mut lo, mut hi) = (pts[0], pts[0]);
    for &p in &pts[1..] {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    hi.cmple(b.min).any() || lo.cmpge(b.max).any()
}

/// The deepest point of the segment `a`–`c` inside `b`: its depth (0 when it stays outside).
#[must_use]
pub fn segment_depth(b: &Aabb, a: Vec3, c: Vec3) -> Real {
    if apart(b, &[a, c]) {
        return 0.0;
    }
    let (fa, fc) = (faces(b, a), faces(b, c));
    let mut best = depth(b, a).max(depth(b, c));
    for i in 0..6 {
        for j in i + 1..6 {
            // f_i(t) = fa_i + t (fc_i - fa_i); equal where t = (fa_j - fa_i) / (slope_i - slope_j).
            let den = (fc[i] - fa[i]) - (fc[j] - fa[j]);
            if den == 0.0 {
                continue;
            }
            let t = (fa[j] - fa[i]) / den;
            if (0.0..=1.0).contains(&t) {
                best = best.max(depth(b, a + t * (c - a)));
            }
        }
    }
    best
}

/// The deepest point of the triangle `p0 p1 p2` inside `b`: its depth (0 when it stays outside).
#[must_use]
pub fn triangle_depth(b: &Aabb, p0: Vec3, p1: Vec3, p2: Vec3) -> Real {
    if apart(b, &[p0, p1, p2]) {
        return 0.0;
    }
    let mut best = segment_depth(b, p0, p1)
        .max(segment_depth(b, p1, p2))
        .max(segment_depth(b, p2, p0));
    // Interior candidates: p = p0 + s e1 + t e2 with f_i = f_j = f_k.
    let (e1, e2) = (p1 - p0, p2 - p0);
    let f0 = faces(b, p0);
    // Each f_k is f0_k + s g1_k + t g2_k, the slopes being the face distances' changes.
    let (f1, f2) = (faces(b, p1), faces(b, p2));
    let g1: [Real; 6] = std::array::from_fn(|k| f1[k] - f0[k]);
    let g2: [Real; 6] = std::array::from_fn(|k| f2[k] - f0[k]);
    for i in 0..6 {
        for j in i + 1..6 {
            for k in j + 1..6 {
                // f_i - f_j = 0, f_i - f_k = 0: two equations in (s, t).
                let (a11, a12, r1) = (g1[i] - g1[j], g2[i] - g2[j], f0[j] - f0[i]);
                let (a21, a22, r2) = (g1[i] - g1[k], g2[i] - g2[k], f0[k] - f0[i]);
                let det = a11 * a22 - a12 * a21;
                if det == 0.0 {
                    continue;
                }
                let s = (r1 * a22 - a12 * r2) / det;
                let t = (a11 * r2 - r1 * a21) / det;
                if s >= 0.0 && t >= 0.0 && s + t <= 1.0 {
                    best = best.max(depth(b, p0 + s * e1 + t * e2));
                }
            }
        }
    }
    best
}

/// Circumradius of a triangle (`abc / 4 area`; infinite for a degenerate one).
#[must_use]
pub fn circumradius(p0: Vec3, p1: Vec3, p2: Vec3) -> Real {
    let (a, b, c) = ((p1 - p2).length(), (p2 - p0).length(), (p0 - p1).length());
    let area2 = (p1 - p0).cross(p2 - p0).length();
    if area2 > 0.0 {
        a * b * c / (2.0 * area2)
    } else {
        Real::INFINITY
    }
}

/// The bound on a triangle's depth inside `b` while its vertices are outside (module docs):
/// `sqrt(2/3) R` when every edge is shorter than the box's smallest extent, else `R`.
#[must_use]
pub fn triangle_bound(b: &Aabb, p0: Vec3, p1: Vec3, p2: Vec3) -> Real {
    let extent = (b.max - b.min).min_element();
    let r = circumradius(p0, p1, p2);
    let longest = (p1 - p0)
        .length()
        .max((p2 - p1).length())
        .max((p0 - p2).length());
    if longest < extent {
        (2.0 / 3.0 as Real).sqrt() * r
    } else {
        r
    }
}

/// Slack on each bound for the rounding of the depths and lengths (a spring folded
/// symmetrically over a box edge meets `L / (2 sqrt 2)` exactly).
const ROUNDING: Real = 1.0 + 1e-12;

/// The cloth's edges and faces against box `b`, for a cloth with every particle on or outside
/// it: the deepest spring point and the deepest face point, each with its largest
/// depth / bound; the bound is `L / (2 sqrt 2)` per spring shorter than the box's smallest
/// extent (`L / 2` for a longer one: a point of depth `d` is at least `d` from both ends) and
/// `sqrt(2/3)` times the circumradius per triangle with edges shorter than that extent (the
/// circumradius for another; see the module docs), each times `1 + 1e-12` for rounding.
#[must_use]
pub fn mesh_depths(
    b: &Aabb,
    x: &[Vec3],
    springs: &[[u32; 2]],
    triangles: &[[u32; 3]],
) -> MeshDepths {
    let extent = (b.max - b.min).min_element();
    let mut out = MeshDepths::default();
    for &[i, j] in springs {
        let (p, q) = (x[i as usize], x[j as usize]);
        let l = (q - p).length();
        let d = segment_depth(b, p, q);
        out.edge = out.edge.max(d);
        if d > 0.0 {
            let bound = if l < extent {
                l / (2.0 * std::f64::consts::SQRT_2)
            } else {
                l / 2.0
            };
            out.edge_ratio = out.edge_ratio.max(d / (bound * ROUNDING));
        }
    }
    for &[i, j, k] in triangles {
        let (p, q, r) = (x[i as usize], x[j as usize], x[k as usize]);
        let d = triangle_depth(b, p, q, r);
        out.face = out.face.max(d);
        if d > 0.0 {
            out.face_ratio = out
                .face_ratio
                .max(d / (triangle_bound(b, p, q, r) * ROUNDING));
        }
    }
    out
}

/// What [`mesh_depths`] found.
#[derive(Clone, Copy, Debug, Default)]
pub struct MeshDepths {
    /// Deepest point of any spring inside the box \[m\].
    pub edge: Real,
    /// Largest spring depth / `(L / 2 sqrt 2)`.
    pub edge_ratio: Real,
    /// Deepest point of any triangle inside the box \[m\].
    pub face: Real,
    /// Largest triangle depth / its bound ([`triangle_bound`]: `sqrt(2/3)` times the
    /// circumradius for a triangle smaller than the box).
    pub face_ratio: Real,
}

impl MeshDepths {
    /// Keeps the worst of each figure.
    pub fn worst(&mut self, o: &Self) {
        self.edge = self.edge.max(o.edge);
        self.edge_ratio = self.edge_ratio.max(o.edge_ratio);
        self.face = self.face.max(o.face);
        self.face_ratio = self.face_ratio.max(o.face_ratio);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsim_math::SplitMix64;

    fn unit() -> Aabb {
        Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0))
    }

    #[test]
    fn segment_across_an_edge_at_45_degrees_meets_the_bound() {
        // From the top face to the side face, symmetric about the edge (1, 1, z).
        let l = 0.2;
        let a = Vec3::new(1.0 - l / 2f64.sqrt(), 1.0, 0.0);
        let c = Vec3::new(1.0, 1.0 - l / 2f64.sqrt(), 0.0);
        let d = segment_depth(&unit(), a, c);
        assert!((d - l / (2.0 * 2f64.sqrt())).abs() < 1e-15, "{d}");
    }

    #[test]
    fn box_corner_through_a_triangle() {
        // Vertices on the three faces meeting at the corner (1, 1, 1), none inside: the
        // corner pokes through the triangle's middle, deeper than any of its edges.
        let s = 0.3;
        let (p0, p1, p2) = (
            Vec3::new(1.0, 1.0 - s, 1.0 - s),
            Vec3::new(1.0 - s, 1.0, 1.0 - s),
            Vec3::new(1.0 - s, 1.0 - s, 1.0),
        );
        let d = triangle_depth(&unit(), p0, p1, p2);
        assert!((d - 2.0 * s / 3.0).abs() < 1e-12, "{d}");
        let edges = segment_depth(&unit(), p0, p1)
            .max(segment_depth(&unit(), p1, p2))
            .max(segment_depth(&unit(), p2, p0));
        assert!(edges < d);
        // Equilateral about the corner's diagonal, vertices on the faces: the bound is met.
        let bound = triangle_bound(&unit(), p0, p1, p2);
        assert!((d / bound - 1.0).abs() < 1e-12, "{}", d / bound);
        assert!((bound / circumradius(p0, p1, p2) - (2.0 / 3.0 as Real).sqrt()).abs() < 1e-15);
    }

    /// The exact depths against dense sampling (never below it, and within the sampling step's
    /// reach of it), and the bounds on random short segments/triangles with their vertices
    /// projected out of the box.
    #[test]
    fn exact_depths_match_sampling_and_respect_the_bounds() {
        let b = unit();
        let mut rng = SplitMix64::new(13);
        let out = |p: Vec3| -> Vec3 {
            // The nearest surface point for a point inside (the collision's projection).
            let f = faces(&b, p);
            let k = (0..6).min_by(|&i, &j| f[i].total_cmp(&f[j])).unwrap();
            if f[k] <= 0.0 {
                return p;
            }
            let mut q = p;
            let axis = k / 2;
            let v = if k % 2 == 0 { -1.0 } else { 1.0 };
            match axis {
                0 => q.x = v,
                1 => q.y = v,
                _ => q.z = v,
            }
            q
        };
        let n = 60;
        for _ in 0..400 {
            let c = rng.uniform_vec(Vec3::splat(-1.2), Vec3::splat(1.2));
            let r = 0.4;
            let p: Vec<Vec3> = (0..3)
                .map(|_| out(c + rng.uniform_vec(Vec3::splat(-r), Vec3::splat(r))))
                .collect();
            let d = triangle_depth(&b, p[0], p[1], p[2]);
            let mut sampled: Real = 0.0;
            for i in 0..=n {
                for j in 0..=n - i {
                    let (s, t) = (i as Real / n as Real, j as Real / n as Real);
                    sampled = sampled.max(depth(&b, p[0] + s * (p[1] - p[0]) + t * (p[2] - p[0])));
                }
            }
            let reach = ((p[1] - p[0]).length() + (p[2] - p[0]).length()) / n as Real;
            assert!(
                d >= sampled - 1e-12 && d <= sampled + reach,
                "{d} {sampled}"
            );
            assert!(d <= triangle_bound(&b, p[0], p[1], p[2]) * (1.0 + 1e-12));
            let e = segment_depth(&b, p[0], p[1]);
            if (p[1] - p[0]).length() >= 2.0 {
                continue; // the segment bound needs an edge shorter than the box
            }
            assert!(e <= (p[1] - p[0]).length() / (2.0 * 2f64.sqrt()) * (1.0 + 1e-12) + 1e-15);
        }
    }
}
