//! Composes one frame: the planes and the far walls of boxes as a backdrop, then every sphere,
//! cloth triangle, rope segment and box edge sorted far to near (the painter's algorithm).

use super::camera::{NEAR, View};
use super::canvas::{AMBIENT, Canvas, DIFFUSE, Light, Rgb, SUPERSAMPLE};
use super::snapshot::Snapshot;
use vsim_math::{Aabb, Real, Vec3};
use vsim_sim_runner::scene::BoxKind;
use vsim_sim_runner::scene::obstacles::Obstacles;

/// Background at the top of the image.
pub const SKY_TOP: Rgb = [0.80, 0.85, 0.91];
/// Background at the bottom of the image.
pub const SKY_BOTTOM: Rgb = [0.95, 0.96, 0.97];
/// Fill of planes.
pub const GROUND: Rgb = [0.78, 0.79, 0.76];
/// Grid lines on planes.
pub const GRID: Rgb = [0.45, 0.47, 0.45];
/// Contact shadows.
pub const SHADOW: Rgb = [0.2, 0.2, 0.22];
/// Box edges.
pub const EDGE: Rgb = [0.22, 0.24, 0.28];
/// Static spheres and solid boxes.
pub const STONE: Rgb = [0.62, 0.62, 0.64];
/// Front of a cloth.
pub const CLOTH_FRONT: Rgb = [0.90, 0.52, 0.20];
/// Back of a cloth.
pub const CLOTH_BACK: Rgb = [0.55, 0.62, 0.85];
/// Ropes.
pub const ROPE: Rgb = [0.25, 0.18, 0.12];

/// Direction towards the light in world coordinates (above, in front, a little to the left).
const LIGHT_DIR: Vec3 = Vec3::new(-0.35, 1.0, 0.55);

/// The colour of body `id`: hues spaced by the golden angle, so neighbours differ.
#[must_use]
pub fn body_color(id: usize) -> Rgb {
    let h = (id as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = (0.55, 0.92);
    let i = h.floor();
    let f = h - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i as u32 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [r as f32, g as f32, b as f32]
}

enum Shape {
    /// Centre (camera coordinates) and radius, m.
    Sphere(Vec3, Real, Rgb),
    /// A convex polygon in camera coordinates, already clipped to the near plane.
    Polygon(Vec<Vec3>, Rgb, f32),
    /// A segment in camera coordinates, width in output pixels.
    Line(Vec3, Vec3, Real, Rgb, f32),
    /// A dot of a fixed radius in output pixels.
    Dot(Vec3, Real, Rgb),
}

struct Painter<'a> {
    view: &'a View,
    light_world: Vec3,
    items: Vec<(Real, Shape)>,
}

/// Keeps the part of the polygon with `z ≥ NEAR` (Sutherland–Hodgman against one plane).
fn clip_near(poly: &[Vec3]) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ina, inb) = (a.z >= NEAR, b.z >= NEAR);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let t = (NEAR - a.z) / (b.z - a.z);
            out.push(a + (b - a) * t);
        }
    }
    out
}

fn clip_segment(a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
    match (a.z >= NEAR, b.z >= NEAR) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (ina, _) => {
            let t = (NEAR - a.z) / (b.z - a.z);
            let m = a + (b - a) * t;
            Some(if ina { (a, m) } else { (m, b) })
        }
    }
}

impl Painter<'_> {
    fn lambert(&self, base: Rgb, normal: Vec3) -> Rgb {
        let s = AMBIENT + DIFFUSE * normal.dot(self.light_world).max(0.0) as f32;
        [base[0] * s, base[1] * s, base[2] * s]
    }

    /// A world-space polygon, shaded by its normal (flipped to face the eye, with `back` for the
    /// side the normal points away from).
    fn polygon(&mut self, pts: &[Vec3], front: Rgb, back: Rgb, alpha: f32) {
        let n = (pts[1] - pts[0]).cross(pts[2] - pts[0]);
        let Some(n) = n.try_normalize() else {
            return;
        };
        let centroid = pts.iter().copied().sum::<Vec3>() / pts.len() as Real;
        let (n, base) = if n.dot(self.view.eye - centroid) >= 0.0 {
            (n, front)
        } else {
            (-n, back)
        };
        let color = self.lambert(base, n);
        let cam: Vec<Vec3> = pts.iter().map(|&p| self.view.to_camera(p)).collect();
        let clipped = clip_near(&cam);
        if clipped.len() >= 3 {
            let depth = self.view.to_camera(centroid).z;
            self.items
                .push((depth, Shape::Polygon(clipped, color, alpha)));
        }
    }

    fn line(&mut self, a: Vec3, b: Vec3, width: Real, color: Rgb, alpha: f32, pieces: usize) {
        for k in 0..pieces {
            let t0 = k as Real / pieces as Real;
            let t1 = (k + 1) as Real / pieces as Real;
            let (p, q) = (a + (b - a) * t0, a + (b - a) * t1);
            let (p, q) = (self.view.to_camera(p), self.view.to_camera(q));
            if let Some((p, q)) = clip_segment(p, q) {
                self.items
                    .push(((p.z + q.z) / 2.0, Shape::Line(p, q, width, color, alpha)));
            }
        }
    }

    fn paint(&self, canvas: &mut Canvas, shape: &Shape, light: &Light) {
        let s = SUPERSAMPLE as Real;
        match *shape {
            Shape::Sphere(c, r, color) => {
                if c.z > r.max(NEAR) {
                    let (x, y) = self.view.to_screen(c);
                    let pr = self.view.focal * r / (c.z * c.z - r * r).sqrt();
                    canvas.sphere(x, y, pr, color, light);
                }
            }
            Shape::Polygon(ref pts, color, alpha) => {
                let scr: Vec<(Real, Real)> = pts.iter().map(|&p| self.view.to_screen(p)).collect();
                for i in 1..scr.len() - 1 {
                    canvas.triangle([scr[0], scr[i], scr[i + 1]], color, alpha);
                }
            }
            Shape::Line(a, b, width, color, alpha) => {
                canvas.line(
                    self.view.to_screen(a),
                    self.view.to_screen(b),
                    width * s,
                    color,
                    alpha,
                );
            }
            Shape::Dot(c, r, color) => {
                if c.z > NEAR {
                    let (x, y) = self.view.to_screen(c);
                    canvas.disc(x, y, r * s, color);
                }
            }
        }
    }
}

/// A round grid spacing near `x`: 1, 2 or 5 times a power of ten.
fn nice_step(x: Real) -> Real {
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

/// Unit vectors spanning the plane with unit normal `n`.
fn plane_axes(n: Vec3) -> (Vec3, Vec3) {
    let helper = if n.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    let a = n.cross(helper).normalize();
    (a, n.cross(a))
}

/// The twelve edges of a box, as corner index pairs (bit 0 = x, bit 1 = y, bit 2 = z).
const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// The six faces of a box as corner indices (counter-clockwise seen from outside) and their
/// outward normals.
const BOX_FACES: [([usize; 4], Vec3); 6] = [
    ([0, 4, 6, 2], Vec3::NEG_X),
    ([1, 3, 7, 5], Vec3::X),
    ([0, 1, 5, 4], Vec3::NEG_Y),
    ([2, 6, 7, 3], Vec3::Y),
    ([0, 2, 3, 1], Vec3::NEG_Z),
    ([4, 5, 7, 6], Vec3::Z),
];

/// The eight corners of `b` (bit 0 of the index picks x, bit 1 y, bit 2 z).
#[must_use]
pub fn corners(b: &Aabb) -> [Vec3; 8] {
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        )
    })
}

/// Draws `snapshot` and the static `obstacles` as seen by `view`, on a canvas for a
/// `width × height` image. Planes are drawn as a grid patch around `focus` (the region the
/// camera was fitted to).
#[must_use]
pub fn draw(
    snapshot: &Snapshot,
    obstacles: &Obstacles,
    view: &View,
    focus: &Aabb,
    width: usize,
    height: usize,
) -> Canvas {
    let mut canvas = Canvas::new(width, height, SKY_TOP, SKY_BOTTOM);
    let light_world = LIGHT_DIR.normalize();
    let ldir = view.direction_to_camera(light_world);
    let half = (ldir + Vec3::new(0.0, 0.0, -1.0)).normalize();
    let light = Light {
        dir: [ldir.x as f32, ldir.y as f32, ldir.z as f32],
        half: [half.x as f32, half.y as f32, half.z as f32],
    };
    let mut backdrop = Painter {
        view,
        light_world,
        items: Vec::new(),
    };

    // Backdrop: planes (a filled patch with a grid) and the far walls of `walls` boxes.
    let radius = focus.half_extents().length().max(0.25);
    for &(n, offset) in &obstacles.planes {
        let c = focus.centre();
        let p0 = c - n * (n.dot(c) - offset);
        let (a, b) = plane_axes(n);
        let step = nice_step(radius * 1.3 / 5.0);
        let cells = (radius * 1.3 / step).ceil().max(1.0);
        let h = cells * step;
        // Snap the patch to the grid so lines fall on round coordinates.
        let (ca, cb) = (
            (p0.dot(a) / step).round() * step,
            (p0.dot(b) / step).round() * step,
        );
        let origin = p0 + a * (ca - p0.dot(a)) + b * (cb - p0.dot(b));
        let quad = [
            origin - a * h - b * h,
            origin + a * h - b * h,
            origin + a * h + b * h,
            origin - a * h + b * h,
        ];
        backdrop.polygon(&quad, GROUND, GROUND, 0.9);
        let lines = (2.0 * cells) as usize;
        for k in 0..=lines {
            let t = -h + k as Real * step;
            backdrop.line(
                origin + a * t - b * h,
                origin + a * t + b * h,
                1.0,
                GRID,
                0.6,
                16,
            );
            backdrop.line(
                origin - a * h + b * t,
                origin + a * h + b * t,
                1.0,
                GRID,
                0.6,
                16,
            );
        }
        // A soft contact shadow under each sphere, fading with its height above the plane.
        for &(x, r) in &snapshot.bodies {
            let height = n.dot(x) - offset;
            if x.is_finite() && r > 0.0 && height > -r {
                let foot = x - n * height + n * 1e-4;
                let alpha = (0.35 / (1.0 + (height.max(r) - r) / (2.0 * r))) as f32;
                let ring: Vec<Vec3> = (0..16)
                    .map(|k| {
                        let t = k as Real * std::f64::consts::TAU / 16.0;
                        foot + (a * t.cos() + b * t.sin()) * r
                    })
                    .collect();
                let cam: Vec<Vec3> = ring.iter().map(|&q| view.to_camera(q)).collect();
                let clipped = clip_near(&cam);
                if clipped.len() >= 3 {
                    let depth = view.to_camera(foot).z;
                    backdrop
                        .items
                        .push((depth, Shape::Polygon(clipped, SHADOW, alpha)));
                }
            }
        }
    }
    for &(aabb, kind) in &obstacles.boxes {
        if kind == BoxKind::Walls {
            let c = corners(&aabb);
            for (face, n) in BOX_FACES {
                let centre = (c[face[0]] + c[face[2]]) / 2.0;
                if n.dot(view.eye - centre) < 0.0 {
                    let pts = [c[face[0]], c[face[1]], c[face[2]], c[face[3]]];
                    backdrop.polygon(&pts, GROUND, GROUND, 0.45);
                }
            }
        }
    }
    sort_far_to_near(&mut backdrop.items);
    for (_, shape) in &backdrop.items {
        backdrop.paint(&mut canvas, shape, &light);
    }

    // Everything else, sorted by depth.
    let mut p = Painter {
        view,
        light_world,
        items: Vec::new(),
    };
    for &(aabb, kind) in &obstacles.boxes {
        let c = corners(&aabb);
        if kind == BoxKind::Solid {
            for (face, n) in BOX_FACES {
                let centre = (c[face[0]] + c[face[2]]) / 2.0;
                if n.dot(view.eye - centre) > 0.0 {
                    // Split the face into a grid of small quads, so the painter's depth order
                    // holds against what lies on it (a cloth draped over the top face).
                    const SPLIT: usize = 8;
                    let (o, du, dv) =
                        (c[face[0]], c[face[1]] - c[face[0]], c[face[3]] - c[face[0]]);
                    for a in 0..SPLIT {
                        for b in 0..SPLIT {
                            let at = |i: usize, j: usize| {
                                o + du * (i as Real / SPLIT as Real)
                                    + dv * (j as Real / SPLIT as Real)
                            };
                            let pts = [at(a, b), at(a + 1, b), at(a + 1, b + 1), at(a, b + 1)];
                            let before = p.items.len();
                            p.polygon(&pts, STONE, STONE, 1.0);
                            // Sort the face a little behind its true depth (half a cell), so
                            // what rests on it is painted over it.
                            if p.items.len() > before {
                                let bias = 0.5 * (du.length() + dv.length()) / SPLIT as Real;
                                p.items[before].0 += bias;
                            }
                        }
                    }
                }
            }
        }
        for (i, j) in BOX_EDGES {
            p.line(c[i], c[j], 1.5, EDGE, 0.9, 12);
        }
    }
    for s in &obstacles.spheres {
        let c = view.to_camera(s.centre);
        p.items.push((c.z, Shape::Sphere(c, s.radius, STONE)));
    }
    for (id, &(x, r)) in snapshot.bodies.iter().enumerate() {
        if x.is_finite() && r.is_finite() {
            let c = view.to_camera(x);
            p.items.push((c.z, Shape::Sphere(c, r, body_color(id))));
        }
    }
    for m in &snapshot.meshes {
        for t in &m.triangles {
            let idx = t.map(|i| i as usize);
            if idx.iter().all(|&i| i < m.positions.len()) {
                let pts = idx.map(|i| m.positions[i]);
                if pts.iter().all(|q| q.is_finite()) {
                    p.polygon(&pts, CLOTH_FRONT, CLOTH_BACK, 1.0);
                }
            }
        }
    }
    for l in &snapshot.polylines {
        for w in l.windows(2) {
            if w[0].is_finite() && w[1].is_finite() {
                p.line(w[0], w[1], 2.0, ROPE, 1.0, 1);
            }
        }
        for &q in l {
            if q.is_finite() {
                let c = view.to_camera(q);
                p.items.push((c.z - 1e-6, Shape::Dot(c, 2.5, ROPE)));
            }
        }
    }
    sort_far_to_near(&mut p.items);
    for (_, shape) in &p.items {
        p.paint(&mut canvas, shape, &light);
    }
    canvas
}

/// Stable sort by decreasing depth (ties keep their insertion order, so the result is
/// deterministic).
fn sort_far_to_near(items: &mut [(Real, Shape)]) {
    items.sort_by(|a, b| b.0.total_cmp(&a.0));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_are_one_two_five() {
        assert_eq!(nice_step(0.9), 1.0);
        assert_eq!(nice_step(0.23), 0.2);
        assert_eq!(nice_step(4.0), 5.0);
        assert_eq!(nice_step(80.0), 100.0);
    }

    #[test]
    fn near_clipping_keeps_only_the_front() {
        let tri = [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(-1.0, 0.0, 1.0),
        ];
        let c = clip_near(&tri);
        assert_eq!(c.len(), 4);
        assert!(c.iter().all(|p| p.z >= NEAR - 1e-12));
        assert!(clip_segment(Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 0.0, -2.0)).is_none());
    }
}
