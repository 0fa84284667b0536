//! `[[collide]] surface`: a sphere smaller than the particle spacing against a cloth's triangles
//! and a rope's links (docs/physics.md#particle-sphere-contact). Oracles: the sphere's distance
//! to the cloth's surface by brute force over every triangle (a fine barycentric grid); the
//! conserved linear momentum of a closed system.

use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

/// Sphere radius, m: a tenth of the cloth's 0.5 m spacing.
const R: Real = 0.05;
/// The cloth's half-thickness, m.
const THICK: Real = 0.01;

/// A 5×5 cloth of 2 m pinned along its border, a small rigid ball dropped onto the middle of a
/// triangle; `surface` as given.
fn net(surface: bool) -> Scene {
    let border: Vec<String> = (0..25)
        .filter(|i| {
            let (a, b) = (i % 5, i / 5);
            a == 0 || b == 0 || a == 4 || b == 4
        })
        .map(|i: usize| i.to_string())
        .collect();
    let text = format!(
        r#"
[world]
dt = 0.002
steps = 1000
gravity = [0.0, -9.81, 0.0]

[rigid]

[[rigid.spheres]]
position = [0.15, 0.5, -0.35]
radius = {R:?}
mass = 0.1
friction = 0.5

[cloth]
nu = 5
nv = 5
origin = [-1.0, 0.0, -1.0]
u_extent = [2.0, 0.0, 0.0]
v_extent = [0.0, 0.0, 2.0]
mass = 0.05
stiffness = 500.0
damping = 0.5
integrator = "symplectic_euler"
pin_indices = [{}]

[[collide]]
particles = "cloth"
radius = {THICK:?}
surface = {surface}
"#,
        border.join(", ")
    );
    Scene::from_bytes(Path::new("net.toml"), text.as_bytes()).unwrap()
}

/// The smallest distance from `p` to the cloth's triangles, by a barycentric grid per triangle.
fn distance_to_cloth(w: &World, p: Vec3) -> Real {
    let c = w.cloth().unwrap();
    let x = c.positions();
    let n = 100;
    let mut best = Real::INFINITY;
    for t in c.triangles() {
        let (a, b, d) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as Real / n as Real, j as Real / n as Real);
                best = best.min((a + u * (b - a) + v * (d - a)).distance(p));
            }
        }
    }
    best
}

#[test]
fn a_small_sphere_falls_between_the_particles_of_a_coarse_cloth_without_surface_rows() {
    // What `surface = false` does (the particles alone collide): the ball drops through.
    let s = net(false);
    let mut w = World::new(&s).unwrap();
    for _ in 0..s.steps {
        w.step().unwrap();
    }
    let y = w.rigid().unwrap().positions()[0].y;
    assert!(y < -1.0, "the ball is at y = {y}: held by particles alone?");
}

#[test]
fn a_small_sphere_dropped_on_a_coarse_cloth_is_held_by_its_triangles() {
    let s = net(true);
    let mut w = World::new(&s).unwrap();
    let mut closest = Real::INFINITY;
    for step in 0..s.steps {
        w.step().unwrap();
        if step % 20 == 19 {
            let p = w.rigid().unwrap().positions()[0];
            closest = closest.min(distance_to_cloth(&w, p));
        }
    }
    let rb = w.rigid().unwrap();
    let (p, v) = (rb.positions()[0], rb.velocities()[0]);
    // Held above the cloth: the centre stays at R + thickness from the surface, up to 1 % of
    // R (and the brute-force grid's spacing, 0.5 m / 100 here: below 1e-3 R at this depth).
    assert!(p.y > -0.5, "the ball fell through: {p}");
    assert!(
        closest >= (R + THICK) - 1e-2 * R,
        "the ball sank into the cloth: centre {closest} m from its surface"
    );
    assert!(v.length() < 0.05, "the ball has not come to rest: {v}");
}

#[test]
fn a_small_sphere_dropped_on_a_rope_is_held_by_its_links() {
    // A rope of 3 particles pinned at both ends, 1 m between particles; a 5 cm ball dropped
    // between two of them.
    let scene = |surface: bool| {
        let text = format!(
            r#"
[world]
dt = 0.002
steps = 1000
gravity = [0.0, -9.81, 0.0]

[rigid]

[[rigid.spheres]]
position = [0.4, 0.3, 0.0]
radius = {R:?}
mass = 0.01

[[ropes]]
particles = 3
start = [-1.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
mass = 0.1
pinned = "both"

[[collide]]
particles = "rope"
rope = 0
radius = {THICK:?}
surface = {surface}
"#
        );
        Scene::from_bytes(Path::new("rope.toml"), text.as_bytes()).unwrap()
    };
    for (surface, held) in [(false, false), (true, true)] {
        let s = scene(surface);
        let mut w = World::new(&s).unwrap();
        for _ in 0..s.steps {
            w.step().unwrap();
        }
        let p = w.rigid().unwrap().positions()[0];
        assert_eq!(p.y > -0.5, held, "surface = {surface}: the ball is at {p}");
        if held {
            // On the link: its centre R + thickness above the segment from (0, y1) to (1, 0)
            // between the middle particle and the end (the middle particle sags).
            let r = &w.ropes()[0];
            let (a, b) = (r.positions()[1], r.positions()[2]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            let d = p.distance(a + t * (b - a));
            assert!(
                (d - (R + THICK)).abs() <= 1e-2 * R,
                "the ball's centre is {d} m from the link"
            );
        }
    }
}

#[test]
fn surface_rows_keep_a_closed_systems_linear_momentum() {
    // The coarse net unpinned, no gravity, the ball thrown at a triangle's interior.
    let s = {
        let t = r#"
[world]
dt = 0.002
steps = 400
gravity = [0.0, 0.0, 0.0]

[rigid]
rotation = true

[[rigid.spheres]]
position = [0.15, 0.4, -0.35]
velocity = [0.3, -2.0, 0.1]
radius = 0.05
mass = 0.1
friction = 0.5

[cloth]
nu = 5
nv = 5
origin = [-1.0, 0.0, -1.0]
u_extent = [2.0, 0.0, 0.0]
v_extent = [0.0, 0.0, 2.0]
mass = 0.05
stiffness = 500.0
damping = 0.0
integrator = "symplectic_euler"

[[collide]]
particles = "cloth"
radius = 0.01
"#;
        Scene::from_bytes(Path::new("closed.toml"), t.as_bytes()).unwrap()
    };
    let mut w = World::new(&s).unwrap();
    let momentum = |w: &World| -> Vec3 {
        let rb = w.rigid().unwrap();
        let c = w.cloth().unwrap();
        let p: Vec3 = rb
            .masses()
            .iter()
            .zip(rb.velocities())
            .map(|(&m, &v)| m * v)
            .sum();
        p + c
            .masses()
            .iter()
            .zip(c.velocities())
            .map(|(&m, &v)| m * v)
            .sum::<Vec3>()
    };
    let p0 = momentum(&w);
    let mut worst: Real = 0.0;
    for _ in 0..s.steps {
        w.step().unwrap();
        worst = worst.max((momentum(&w) - p0).length() / p0.length());
    }
    assert!(worst <= 1e-12, "linear momentum drifted by {worst:e}");
    // Not vacuous: the ball bounced off the cloth between its particles.
    let v = w.rigid().unwrap().velocities()[0];
    assert!(v.y > -1.5, "the ball kept {v}: nothing stopped it");
}
