//! `[[collide]]`: cloth and rope particles against rigid spheres, two-way
//! (docs/physics.md#particle-sphere-contact). Oracles: the conserved total linear and angular
//! momentum of a closed system; bit identity with the uncoupled scene where nothing touches.

use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

/// A free rotating sphere thrown off-centre through a free cloth and then into a free rope,
/// no gravity, no obstacles, no per-particle drag: nothing outside acts on the world.
const CLOSED: &str = r#"
[world]
dt = 0.002
steps = 500
gravity = [0.0, 0.0, 0.0]

[rigid]
rotation = true

[[rigid.spheres]]
position = [0.1, 0.05, 0.6]
velocity = [0.0, 0.0, -3.0]
radius = 0.25
mass = 1.0
friction = 0.5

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
radius = 0.01
friction = 0.5

[[collide]]
particles = "rope"
rope = 0
radius = 0.01
friction = 0.3
"#;

fn scene(text: &str) -> Scene {
    Scene::from_bytes(Path::new("closed.toml"), text.as_bytes()).unwrap()
}

/// Total linear and angular momentum (about the origin) of every body, and the sum of
/// `m |x| |v|` (the scale of the angular momentum's rounding).
fn momentum(w: &World) -> (Vec3, Vec3) {
    let (mut p, mut l) = (Vec3::ZERO, Vec3::ZERO);
    let mut add = |m: &[Real], x: &[Vec3], v: &[Vec3]| {
        for ((&m, &x), &v) in m.iter().zip(x).zip(v) {
            p += m * v;
            l += m * x.cross(v);
        }
    };
    let rb = w.rigid().unwrap();
    add(rb.masses(), rb.positions(), rb.velocities());
    let c = w.cloth().unwrap();
    add(c.masses(), c.positions(), c.velocities());
    for r in w.ropes() {
        add(r.masses(), r.positions(), r.velocities());
    }
    for (i, om) in rb.angular_velocities().iter().enumerate() {
        let r = rb.radii()[i];
        l += 0.4 * rb.masses()[i] * r * r * *om;
    }
    (p, l)
}

#[test]
fn a_closed_coupled_system_conserves_linear_and_angular_momentum() {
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
    // Not vacuous: the cloth and the rope took momentum from the sphere, and friction spun it.
    let rb = w.rigid().unwrap();
    let v = rb.velocities()[0];
    assert!(contacts > 100, "only {contacts} contacts");
    assert!(v.z > -2.5, "the sphere kept {v}: nothing hit it");
    let c = w.cloth().unwrap();
    let pc: Vec3 = c
        .masses()
        .iter()
        .zip(c.velocities())
        .map(|(&m, &v)| m * v)
        .sum();
    assert!(pc.z < -0.1, "the cloth took {pc}");
    let r = &w.ropes()[0];
    let pr: Vec3 = r
        .masses()
        .iter()
        .zip(r.velocities())
        .map(|(&m, &v)| m * v)
        .sum();
    assert!(pr.z < -0.01, "the rope took {pr}");
    assert!(
        rb.angular_velocities()[0].length() > 1e-3,
        "friction did not spin the sphere"
    );
}

#[test]
fn collide_where_nothing_touches_is_bit_identical_to_no_collide() {
    // The same world with the sphere thrown away from the cloth and the rope.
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
fn bad_collide_entries_name_their_field() {
    let cases = [
        (
            "particles = \"cloth\"",
            "particles = \"hair\"",
            "collide[0].particles",
        ),
        ("rope = 0\n", "rope = 3\n", "collide[1].rope"),
        (
            "radius = 0.01\nfriction = 0.5",
            "radius = -1.0\nfriction = 0.5",
            "collide[0].radius",
        ),
        ("friction = 0.3", "friction = -0.3", "collide[1].friction"),
    ];
    for (from, to, field) in cases {
        let text = CLOSED.replacen(from, to, 1);
        let e = Scene::from_bytes(Path::new("bad.toml"), text.as_bytes()).unwrap_err();
        assert!(e.to_string().contains(field), "{to}: {e}");
    }
    let no_rigid = CLOSED.replace("[rigid]\nrotation = true\n", "").replace(
        "[[rigid.spheres]]\nposition = [0.1, 0.05, 0.6]\nvelocity = [0.0, 0.0, -3.0]\nradius = 0.25\nmass = 1.0\nfriction = 0.5\n",
        "",
    );
    let e = Scene::from_bytes(Path::new("bad.toml"), no_rigid.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("no [rigid]"), "{e}");
}
