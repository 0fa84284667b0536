//! The `[particles]` spheres coupled to the other systems: cloth and rope particles colliding
//! with them (`[[collide]] spheres = "particles"`) and a rope hung from one (`[[couple]]
//! particles = i`). Oracles: the conserved total linear momentum (and, frictionless, angular
//! momentum) of a closed system; the simple pendulum's small-angle period; the static tension
//! of a hanging rope.

use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

/// A particle-system sphere thrown off-centre through a free cloth into a free rope, no
/// gravity, no obstacles: nothing outside acts on the world. The contacts are frictionless:
/// a sphere of the particle system does not rotate, so a friction impulse's moment about its
/// centre would go nowhere and only the linear momentum would be conserved.
const CLOSED: &str = r#"
[world]
dt = 0.002
steps = 500
gravity = [0.0, 0.0, 0.0]

[particles]

[[particles.spheres]]
position = [0.1, 0.05, 0.6]
velocity = [0.0, 0.0, -3.0]
radius = 0.25
mass = 1.0
friction = 0.0

[cloth]
nu = 11
nv = 11
origin = [-0.5, -0.5, 0.0]
u_extent = [1.0, 0.0, 0.0]
v_extent = [0.0, 1.0, 0.0]
mass = 0.01
stiffness = 200.0
damping = 0.0
integrator = "symplectic_euler"
pins = "none"

[[ropes]]
particles = 12
start = [-0.6, 0.1, -0.5]
end = [0.6, -0.1, -0.5]
mass = 0.02
pinned = "none"
solver = "gauss_seidel"

[[collide]]
particles = "cloth"
spheres = "particles"
radius = 0.01
friction = 0.0

[[collide]]
particles = "rope"
rope = 0
spheres = "particles"
radius = 0.01
friction = 0.0
"#;

fn scene(text: &str) -> Scene {
    Scene::from_bytes(Path::new("closed.toml"), text.as_bytes()).unwrap()
}

/// Total linear and angular momentum (about the origin) of every body.
fn momentum(w: &World) -> (Vec3, Vec3) {
    let (mut p, mut l) = (Vec3::ZERO, Vec3::ZERO);
    let mut add = |m: &[Real], x: &[Vec3], v: &[Vec3]| {
        for ((&m, &x), &v) in m.iter().zip(x).zip(v) {
            p += m * v;
            l += m * x.cross(v);
        }
    };
    let ps = w.particles().unwrap();
    add(ps.masses(), ps.positions(), ps.velocities());
    let c = w.cloth().unwrap();
    add(c.masses(), c.positions(), c.velocities());
    for r in w.ropes() {
        add(r.masses(), r.positions(), r.velocities());
    }
    (p, l)
}

fn sum_p(m: &[Real], v: &[Vec3]) -> Vec3 {
    m.iter().zip(v).map(|(&m, &v)| m * v).sum()
}

#[test]
fn particle_spheres_in_a_closed_coupled_system_conserve_momentum() {
    let s = scene(CLOSED);
    let mut w = World::new(&s).unwrap();
    let (p0, l0) = momentum(&w);
    let mut contacts = 0;
    let mut worst = (0.0 as Real, 0.0 as Real);
    for _ in 0..s.steps {
        contacts += w.step().unwrap().contacts;
        let (p, l) = momentum(&w);
        worst.0 = worst.0.max((p - p0).length() / p0.length());
        worst.1 = worst.1.max((l - l0).length() / l0.length());
    }
    assert!(worst.0 <= 1e-12, "linear momentum drifted by {:e}", worst.0);
    assert!(
        worst.1 <= 1e-12,
        "angular momentum drifted by {:e}",
        worst.1
    );
    // Not vacuous: the cloth and the rope took momentum from the sphere.
    let ps = w.particles().unwrap();
    assert!(contacts > 100, "only {contacts} contacts");
    assert!(
        ps.velocities()[0].z > -2.5,
        "the sphere kept {}: nothing hit it",
        ps.velocities()[0]
    );
    let c = w.cloth().unwrap();
    assert!(sum_p(c.masses(), c.velocities()).z < -0.1, "the cloth");
    let r = &w.ropes()[0];
    assert!(sum_p(r.masses(), r.velocities()).z < -0.01, "the rope");
}

#[test]
fn particle_collide_where_nothing_touches_is_bit_identical_to_no_collide() {
    let away = CLOSED.replace("velocity = [0.0, 0.0, -3.0]", "velocity = [0.0, 0.0, 3.0]");
    let cut = away.find("[[collide]]").unwrap();
    let mut a = World::new(&scene(&away)).unwrap();
    let mut b = World::new(&scene(&away[..cut])).unwrap();
    for i in 0..200 {
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(a.state_hash(), b.state_hash(), "step {}", i + 1);
    }
}

#[test]
fn bad_particle_collide_and_couple_entries_name_their_field() {
    // No [particles] section to collide with.
    let text = CLOSED.replacen("spheres = \"particles\"", "spheres = \"rigid\"", 1);
    let e = Scene::from_bytes(Path::new("bad.toml"), text.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("collide[0].spheres"), "{e}");
    assert!(e.to_string().contains("no [rigid]"), "{e}");
    let text = CLOSED.replacen("spheres = \"particles\"", "spheres = \"bubbles\"", 1);
    let e = Scene::from_bytes(Path::new("bad.toml"), text.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("collide[0].spheres"), "{e}");
    // [[couple]] with both or neither sphere index, or an index past the end.
    for (couple, field, what) in [
        (
            "rope = 0\nparticles = 0\nrigid = 0\n",
            "couple[0]",
            "not both",
        ),
        ("rope = 0\n", "couple[0].rigid", "required"),
        (
            "rope = 0\nparticles = 1\n",
            "couple[0].particles",
            "no particles sphere 1",
        ),
    ] {
        let text = format!("{CLOSED}\n[[couple]]\n{couple}");
        let e = Scene::from_bytes(Path::new("bad.toml"), text.as_bytes()).unwrap_err();
        assert!(e.to_string().contains(field), "{couple}: {e}");
        assert!(e.to_string().contains(what), "{couple}: {e}");
    }
}

const G: Real = 9.81;
/// Pivot to the rope's one free particle, and that particle to the sphere's centre, m.
const L1: Real = 0.5;
const L2: Real = 0.5;
/// The sphere's mass and the rope particle's, kg (a plain SPOOK rope holds an end up to a few
/// hundred times its particles' mass).
const M2: Real = 1.0;
const M1: Real = 1e-2;

/// The double pendulum's slow mode: `(w^2, th2 / th1)`. Small angles: mass matrix
/// `[[M L1^2, M2 L1 L2], [M2 L1 L2, M2 L2^2]]`, stiffness `diag(M g L1, M2 g L2)`, `M = M1 + M2`.
fn slow_mode() -> (Real, Real) {
    let m = M1 + M2;
    // det(K - s A) = 0:  M1 M2 L1^2 L2^2 s^2 - M g L1 L2 (L1 + L2) M2 s + M M2 g^2 L1 L2 = 0.
    let a = M1 * M2 * L1 * L1 * L2 * L2;
    let b = m * M2 * G * L1 * L2 * (L1 + L2);
    let c = m * M2 * G * G * L1 * L2;
    let s = (b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    (s, m * (G - s * L1) / (s * M2 * L2))
}

/// A `[particles]` sphere of mass `M2` on a rope of one free particle (`M1`) pinned at the
/// origin, attached at its centre, the rope at `th1` and the joining link at `th2` from the
/// vertical.
fn pendulum(dt: Real, th1: Real, th2: Real) -> World {
    let end = L1 * Vec3::new(th1.sin(), -th1.cos(), 0.0);
    let c = end + L2 * Vec3::new(th2.sin(), -th2.cos(), 0.0);
    let text = format!(
        r#"
[world]
dt = {dt:?}
steps = 1
gravity = [0.0, -{G:?}, 0.0]

[particles]

[[particles.spheres]]
position = [{:?}, {:?}, 0.0]
radius = 0.05
mass = {M2:?}

[[ropes]]
particles = 2
start = [0.0, 0.0, 0.0]
end = [{:?}, {:?}, 0.0]
mass = {M1:?}
pinned = "first"

[[couple]]
rope = 0
particles = 0
"#,
        c.x, c.y, end.x, end.y
    );
    World::new(&Scene::from_bytes(Path::new("pendulum.toml"), text.as_bytes()).unwrap()).unwrap()
}

#[test]
fn a_particle_sphere_on_a_rope_swings_with_the_double_pendulums_slow_period() {
    // Closed form: the slow mode of the double pendulum (light rope particle, heavy sphere);
    // started in its shape at 0.01 rad (the amplitude's own period change ~ th^2/16 = 6e-6).
    // Threshold set before the run: 2e-3 at h = T/1600 over 4 periods.
    let (s, ratio) = slow_mode();
    let exact = 2.0 * std::f64::consts::PI / s.sqrt();
    let simple = 2.0 * std::f64::consts::PI * ((L1 + L2) / G).sqrt();
    // Not vacuous: the rope's particle moves the period away from the simple pendulum's.
    assert!(
        (exact - simple).abs() > 1e-3 * simple,
        "{exact} vs {simple}"
    );
    let dt = exact / 1600.0;
    let th1 = 0.01;
    let mut w = pendulum(dt, th1, th1 * ratio);
    let x = |w: &World| w.particles().unwrap().positions()[0].x;
    let mut prev = x(&w);
    let mut crossings = Vec::new();
    while crossings.len() <= 4 {
        w.step().unwrap();
        let now = x(&w);
        if prev < 0.0 && now >= 0.0 {
            crossings.push(w.time() - dt * now / (now - prev));
        }
        prev = now;
        assert!(w.time() < 20.0 * exact, "no swing");
    }
    let t = (crossings[4] - crossings[0]) / 4.0;
    let e = (t - exact).abs() / exact;
    assert!(
        e <= 2e-3,
        "period {t} s vs {exact} s ({e:e}); simple pendulum {simple} s"
    );
}

#[test]
fn a_particle_sphere_hanging_still_is_held_by_its_weight_in_tension() {
    // Statics: at rest the joining link carries the sphere's weight M2 g, the rope's link
    // from the pivot (M1 + M2) g, and the sphere hangs straight below the pivot at L1 + L2.
    let h = 1.0 / 240.0;
    let mut w = pendulum(h, 0.0, 0.0);
    for _ in 0..480 {
        w.step().unwrap();
    }
    let x = w.particles().unwrap().positions()[0];
    let v = w.particles().unwrap().velocities()[0];
    assert!((x.y + L1 + L2).abs() <= 1e-3 * (L1 + L2), "sphere at {x}");
    // The particle system's exact free flight ends its step at v0 + g h from x0 + v0 h +
    // g h^2 / 2: a sphere held still reads v = -g h / 2.
    assert!(
        x.x.abs() <= 1e-12 && v.length() <= G * h,
        "sphere at {x}, {v}"
    );
    let r = &w.ropes()[0];
    let joint = r.attachment_lambda().unwrap().abs() / h;
    assert!(
        (joint - M2 * G).abs() <= 1e-2 * M2 * G,
        "the joining link holds {joint} N vs {} N",
        M2 * G
    );
    let top = r.lambdas().next().unwrap().abs() / h;
    assert!(
        (top - (M1 + M2) * G).abs() <= 1e-2 * (M1 + M2) * G,
        "the top link holds {top} N vs {} N",
        (M1 + M2) * G
    );
}
