//! Cloth and rope particles on rigid spheres, two-way (`[[collide]]`,
//! docs/physics.md#particle-sphere-contact).
//!
//! - `couple/closed_momentum`: a closed system (no gravity, no obstacles, no per-particle
//!   drag): a rotating rigid ball thrown off-centre through a free cloth and a free rope into
//!   two resting rigid spheres, and two `[particles]` spheres thrown into the cloth and the
//!   rope (frictionless: a particle-system sphere does not rotate, so a friction impulse's
//!   moment about its centre would go nowhere). Conserved: total linear and angular momentum
//!   (1e-12 relative over 1 000 steps); energy never above the start (contacts are inelastic;
//!   the symplectic cloth's own energy error is allowed 1 % of the start). Mutants that drop
//!   the rigid sphere's or the particle-system sphere's side of each impulse
//!   (`couple_sphere_side_dropped`, `couple_particle_sphere_side_dropped`) must fail it.
//! - `couple/trampoline`: a ball resting on a cloth pinned along its border, frictionless,
//!   settled, the particles alone colliding (`surface = false`: the oracle's contacts), against the statics of the same spring net solved directly
//!   ([`super::cloth_statics`]: the net's energy minimised with the particles outside the
//!   sphere, for a given sphere centre) with the centre's height found so the contact forces
//!   carry the ball's weight (bisection). At the scene's stiffness and at 1000 times it.
//! - `couple/small_ball_on_coarse_net`: a 5 cm ball dropped on a 5×5 net of 0.5 m spacing
//!   pinned along its border. With the particles alone colliding (`surface = false`) it falls
//!   between them; with the triangles (`surface = true`, the default) it is held: its centre
//!   never closer to the cloth's surface than `R + r_p` less 1 % of `R` (brute force: every
//!   triangle on a fine barycentric grid), at rest at the end. A mutant that drops the sphere's
//!   side of a surface row (`couple_surface_sphere_side_dropped`) fails `couple/closed_momentum`.
//! - `couple/cloth_on_pile`: a 31x31 cloth (its particles colliding, `surface = false`: the
//!   check is on the particles) dropped on a settled pile of 1 000 rigid spheres:
//!   no cloth particle deeper inside a sphere than 1 % of its radius (brute force over every
//!   pair), and the pile's penetration near the uncoupled pile's over the same 1.5 s.

use super::cloth_statics::Problem;
use super::{Check, Rows, Scenario};
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "couple/closed_momentum",
            run: closed_momentum,
        },
        Scenario {
            name: "couple/trampoline",
            run: trampoline,
        },
        Scenario {
            name: "couple/small_ball_on_coarse_net",
            run: small_ball_on_coarse_net,
        },
        Scenario {
            name: "couple/cloth_on_pile",
            run: cloth_on_pile,
        },
    ]
}

fn scene(name: &str, text: &str) -> Scene {
    Scene::from_bytes(Path::new(name), text.as_bytes()).expect("scene")
}

const CLOSED: &str = r#"
[world]
dt = 0.002
steps = 1000
gravity = [0.0, 0.0, 0.0]

[rigid]
rotation = true

[[rigid.spheres]]
position = [0.1, 0.05, 0.6]
velocity = [0.0, 0.0, -3.0]
radius = 0.25
mass = 1.0
friction = 0.5

[[rigid.spheres]]
position = [0.25, 0.0, -1.2]
radius = 0.2
mass = 0.5
friction = 0.5

[[rigid.spheres]]
position = [-0.25, 0.1, -1.25]
radius = 0.2
mass = 0.5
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
spring_damping = 0.02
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

[particles]

[[particles.spheres]]
position = [0.3, 0.3, -0.35]
velocity = [0.0, 0.0, 1.0]
radius = 0.1
mass = 0.3
friction = 0.0

[[particles.spheres]]
position = [-0.3, 0.6, -0.5]
velocity = [0.0, -1.0, 0.0]
radius = 0.1
mass = 0.3
friction = 0.0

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

/// Total linear and angular momentum (about the origin) of every body.
fn momentum(w: &World) -> (Vec3, Vec3) {
    let (mut p, mut l) = (Vec3::ZERO, Vec3::ZERO);
    let mut add = |m: &[Real], x: &[Vec3], v: &[Vec3]| {
        for ((&m, &x), &v) in m.iter().zip(x).zip(v) {
            p += m * v;
            l += m * x.cross(v);
        }
    };
    let rb = w.rigid().expect("rigid");
    add(rb.masses(), rb.positions(), rb.velocities());
    let ps = w.particles().expect("particles");
    add(ps.masses(), ps.positions(), ps.velocities());
    let c = w.cloth().expect("cloth");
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

fn closed_momentum(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let s = scene("closed_momentum.toml", CLOSED);
    let mut w = World::new(&s).expect("world");
    let (p0, l0) = momentum(&w);
    let e0 = w.kinetic_energy() + w.potential_energy();
    let (mut dp, mut dl, mut rise) = (0.0 as Real, 0.0 as Real, Real::NEG_INFINITY);
    let mut contacts = 0;
    let mut failed = None;
    for _ in 0..s.steps {
        match w.step() {
            Ok(r) => contacts += r.contacts,
            Err(e) => {
                failed = Some(e.to_string());
                break;
            }
        }
        let (p, l) = momentum(&w);
        dp = dp.max((p - p0).length() / p0.length());
        dl = dl.max((l - l0).length() / l0.length());
        rise = rise.max((w.kinetic_energy() + w.potential_energy() - e0) / e0);
    }
    rows.check_true("1000 steps without divergence", failed.is_none())
        .conserved();
    rows.record("contacts over the run (all systems)", contacts as f64);
    rows.check(
        "max |P - P0| / |P0| over 1000 steps",
        dp,
        1e-12,
        Check::AtMost,
    )
    .conserved();
    rows.check(
        "max |L - L0| / |L0| over 1000 steps (about the origin, spin included)",
        dl,
        1e-12,
        Check::AtMost,
    )
    .conserved();
    rows.check(
        "max (E - E0) / E0 over 1000 steps (inelastic contacts; symplectic cloth within 1 %)",
        rise,
        1e-2,
        Check::AtMost,
    )
    .conserved();
    // Not vacuous: the cloth and the rope took a share of the ball's momentum.
    let c = w.cloth().expect("cloth");
    let pc: Vec3 = c
        .masses()
        .iter()
        .zip(c.velocities())
        .map(|(&m, &v)| m * v)
        .sum();
    let r = &w.ropes()[0];
    let pr: Vec3 = r
        .masses()
        .iter()
        .zip(r.velocities())
        .map(|(&m, &v)| m * v)
        .sum();
    rows.record(
        "cloth's share of P0 at the end",
        pc.dot(p0) / p0.length_squared(),
    );
    rows.record(
        "rope's share of P0 at the end",
        pr.dot(p0) / p0.length_squared(),
    );
    rows.check_true(
        "the cloth and the rope each took at least 1 % of P0",
        pc.dot(p0) >= 0.01 * p0.length_squared() && pr.dot(p0) >= 0.01 * p0.length_squared(),
    )
    .conserved();
    // Not vacuous for the particle-system spheres: each was turned by what it hit.
    let ps = w.particles().expect("particles");
    let v0 = [Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, -1.0, 0.0)];
    let change = |i: usize| ps.masses()[i] * (ps.velocities()[i] - v0[i]).length();
    rows.record(
        "|m dv| of the [particles] sphere thrown into the cloth, over |P0|",
        change(0) / p0.length(),
    );
    rows.record(
        "|m dv| of the [particles] sphere thrown into the rope, over |P0|",
        change(1) / p0.length(),
    );
    rows.check_true(
        "each [particles] sphere's momentum changed by at least 1 % of |P0|",
        change(0) >= 0.01 * p0.length() && change(1) >= 0.01 * p0.length(),
    )
    .conserved();
    rows
}

/// Grid side, particles: even, so the ball sits over a cell between four particles (on a
/// single particle of the stiff net a frictionless ball rolls off, as it should).
const N: usize = 12;
const BALL_R: Real = 0.2;
const BALL_M: Real = 0.5;
const PARTICLE_R: Real = 0.01;
const G: Real = 9.81;

fn trampoline_scene(k: Real, dt: Real, steps: u64) -> Scene {
    let border: Vec<String> = (0..N * N)
        .filter(|i| {
            let (a, b) = (i % N, i / N);
            a == 0 || b == 0 || a == N - 1 || b == N - 1
        })
        .map(|i| i.to_string())
        .collect();
    let text = format!(
        r#"
[world]
dt = {dt:?}
steps = {steps}
gravity = [0.0, -{G:?}, 0.0]

[rigid]

[[rigid.spheres]]
position = [0.0, {y:?}, 0.0]
radius = {BALL_R:?}
mass = {BALL_M:?}
friction = 0.0

[cloth]
nu = {N}
nv = {N}
origin = [-0.5, 0.0, -0.5]
u_extent = [1.0, 0.0, 0.0]
v_extent = [0.0, 0.0, 1.0]
mass = 0.01
stiffness = {k:?}
damping = 0.2
spring_damping = {c:?}
integrator = "symplectic_euler"
pin_indices = [{pins}]

[[collide]]
particles = "cloth"
radius = {PARTICLE_R:?}
friction = 0.0
surface = false
"#,
        y = BALL_R + PARTICLE_R + 1e-3,
        c = 0.2 * (k / 50.0).sqrt(),
        pins = border.join(", "),
    );
    scene("trampoline.toml", &text)
}

/// The oracle: the ball's centre height at which the net's frictionless contact forces carry
/// its weight, and the net's positions there.
fn trampoline_oracle(w: &World) -> Option<(Real, Vec<Vec3>)> {
    let c = w.cloth()?;
    let n = c.positions().len();
    let pinned: Vec<bool> = (0..n).map(|i| c.is_pinned(i) == Some(true)).collect();
    let springs: Vec<(usize, usize, Real, Real)> = c
        .springs()
        .iter()
        .zip(c.rest_lengths().iter().zip(c.stiffnesses()))
        .map(|(&[a, b], (&l, &k))| (a as usize, b as usize, l, k))
        .collect();
    let radius = BALL_R + PARTICLE_R;
    let mut x: Vec<Vec3> = c.positions().to_vec();
    let mut on = vec![false; n];
    // Upward force on the ball minus its weight, at centre height `y`, from the last solution.
    let carry = |y: Real, x: &mut Vec<Vec3>, on: &mut Vec<bool>| -> Option<Real> {
        let centre = Vec3::new(0.0, y, 0.0);
        for i in 0..n {
            if !pinned[i] && x[i].distance(centre) < radius {
                on[i] = true;
            }
        }
        let p = Problem {
            pinned: &pinned,
            mass: c.masses(),
            springs: &springs,
            gravity: Vec3::new(0.0, -G, 0.0),
            centre,
            radius,
        };
        let s = p.solve(x, on, 1e-11)?;
        let up: Real = (0..n)
            .filter(|&i| s.on_sphere[i])
            .map(|i| -s.lambda[i] * (s.x[i] - centre).normalize().y)
            .sum();
        *x = s.x;
        *on = s.on_sphere;
        Some(up - BALL_M * G)
    };
    // Walk the centre down from just touching the flat net until the net carries the ball,
    // then bisect.
    let mut hi = radius;
    let mut lo = hi;
    let mut f_lo = carry(lo, &mut x, &mut on)?;
    while f_lo < 0.0 {
        hi = lo;
        lo -= 0.01;
        if lo < -0.5 {
            return None;
        }
        f_lo = carry(lo, &mut x, &mut on)?;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if carry(mid, &mut x, &mut on)? >= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let y = 0.5 * (lo + hi);
    carry(y, &mut x, &mut on)?;
    Some((y, x))
}

fn trampoline(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    for (factor, dt, seconds) in [(1.0, 5e-4, 6.0), (1000.0, 1e-4, 6.0)] {
        let k = 50.0 * factor;
        let steps = (seconds / dt) as u64;
        let what = format!("k = {k} N/m");
        let mut w = World::new(&trampoline_scene(k, dt, steps)).expect("world");
        let mut failed = None;
        for _ in 0..steps {
            if let Err(e) = w.step() {
                failed = Some(e.to_string());
                break;
            }
        }
        rows.check_true(
            format!("{what}: settles without divergence"),
            failed.is_none(),
        )
        .oracle();
        let ke = w.kinetic_energy();
        rows.record(format!("{what}: kinetic energy at the end, J"), ke);
        let y_sim = w.rigid().expect("rigid").positions()[0].y;
        let Some((y_ref, x_ref)) = trampoline_oracle(&w) else {
            rows.check_true(format!("{what}: the statics oracle converged"), false)
                .oracle();
            continue;
        };
        let sag = BALL_R + PARTICLE_R - y_ref;
        rows.record(format!("{what}: oracle sag of the ball, m"), sag);
        rows.record(
            format!("{what}: simulated sag of the ball, m"),
            BALL_R + PARTICLE_R - y_sim,
        );
        // Thresholds set before the first run: the settled state is the discrete statics
        // (SPOOK holds gap -> 0 at rest, no compliance), up to what has not yet settled.
        rows.check(
            format!("{what}: |sag - sag_oracle| / sag_oracle"),
            (y_sim - y_ref).abs() / sag,
            1e-3,
            Check::AtMost,
        )
        .oracle();
        let dx = w
            .cloth()
            .expect("cloth")
            .positions()
            .iter()
            .zip(&x_ref)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, Real::max);
        rows.check(
            format!("{what}: max particle distance from the oracle / sag"),
            dx / sag,
            1e-3,
            Check::AtMost,
        )
        .oracle();
    }
    rows
}

/// `couple/small_ball_on_coarse_net`'s ball radius and the net's half-thickness, m.
const SMALL_R: Real = 0.05;
const NET_R: Real = 0.01;

fn coarse_net(surface: bool) -> Scene {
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
radius = {SMALL_R:?}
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
radius = {NET_R:?}
surface = {surface}
"#,
        border.join(", ")
    );
    scene("coarse_net.toml", &text)
}

/// The smallest distance from `p` to the cloth's triangles, by a barycentric grid of 100
/// steps per edge on each.
fn distance_to_cloth(w: &World, p: Vec3) -> Real {
    let c = w.cloth().expect("cloth");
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

fn small_ball_on_coarse_net(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    // Particles alone: the ball falls between them (what `surface` mends).
    let s = coarse_net(false);
    let mut w = World::new(&s).expect("world");
    let ok = (0..s.steps).all(|_| w.step().is_ok());
    let y = w.rigid().expect("rigid").positions()[0].y;
    rows.record("surface = false: the ball's height after 2 s, m", y);
    rows.check_true(
        "surface = false: the ball falls through the net (below -1 m after 2 s)",
        ok && y < -1.0,
    )
    .oracle();
    // Triangles too: held.
    let s = coarse_net(true);
    let mut w = World::new(&s).expect("world");
    let mut closest = Real::INFINITY;
    let mut failed = false;
    for step in 0..s.steps {
        if w.step().is_err() {
            failed = true;
            break;
        }
        if step % 20 == 19 {
            let p = w.rigid().expect("rigid").positions()[0];
            closest = closest.min(distance_to_cloth(&w, p));
        }
    }
    let rb = w.rigid().expect("rigid");
    let (p, v) = (rb.positions()[0], rb.velocities()[0]);
    rows.check_true("surface = true: 1000 steps without divergence", !failed)
        .oracle();
    rows.record("surface = true: the ball's height after 2 s, m", p.y);
    rows.record(
        "surface = true: the ball's speed after 2 s, m/s",
        v.length(),
    );
    // Set before the run: 1 % of R (the grid's spacing, 5 mm at 0.5 m triangles, costs at
    // most 3e-5 m of distance at 6 cm).
    rows.check(
        "surface = true: min distance of the ball's centre to the cloth (every 20th step) - (R + r_p), over R",
        (closest - (SMALL_R + NET_R)) / SMALL_R,
        -1e-2,
        Check::AtLeast,
    )
    .oracle();
    rows.check(
        "surface = true: the ball's speed after 2 s, m/s",
        v.length(),
        0.05,
        Check::AtMost,
    )
    .oracle();
    rows
}

/// Spheres in the pile of `couple/cloth_on_pile`.
const PILE: usize = 1000;
/// Cloth particles' collision radius there, m.
const CLOTH_R: Real = 0.01;

/// The box, floor and rigid section of the pile; `spheres` the settled pile (explicit) or
/// `None` for the random drop that settles it.
fn pile_text(spheres: Option<&[(Vec3, Real)]>) -> String {
    let mut t = String::from(
        r#"
[world]
dt = 0.004166666666666667
gravity = [0.0, -9.81, 0.0]

[[obstacles.planes]]
normal = [0.0, 1.0, 0.0]
offset = 0.0

[[obstacles.boxes]]
min = [-1.0, -0.1, -1.0]
max = [1.0, 6.0, 1.0]
kind = "walls"

[rigid]
rotation = true
iterations = 20
"#,
    );
    match spheres {
        None => t.push_str(&format!(
            r#"
[[rigid.random]]
count = {PILE}
seed = 18
min = [-0.9, 0.1, -0.9]
max = [0.9, 5.4, 0.9]
radius = [0.08, 0.12]
mass = 0.1
restitution = 0.0
friction = 0.5
"#
        )),
        Some(s) => {
            for (x, r) in s {
                t.push_str(&format!(
                    "\n[[rigid.spheres]]\nposition = [{:?}, {:?}, {:?}]\nradius = {r:?}\nmass = 0.1\nrestitution = 0.0\nfriction = 0.5\n",
                    x.x, x.y, x.z
                ));
            }
        }
    }
    t
}

/// Largest depth of a cloth particle (radius [`CLOTH_R`]) inside a sphere, relative to the
/// sphere's radius (brute force over all pairs).
/// Also the particles within 1 % of a radius of a sphere's surface (touching).
fn cloth_depth(w: &World) -> (Real, usize) {
    let rb = w.rigid().expect("rigid");
    let (c, r) = (rb.positions(), rb.radii());
    let mut worst: Real = 0.0;
    let mut touching = 0;
    for p in w.cloth().expect("cloth").positions() {
        let mut touches = false;
        for (ci, &ri) in c.iter().zip(r) {
            let depth = ri + CLOTH_R - p.distance(*ci);
            if depth > 0.0 {
                worst = worst.max(depth / ri);
            }
            touches |= depth > -0.01 * ri;
        }
        touching += usize::from(touches);
    }
    (worst, touching)
}

fn cloth_on_pile(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    // 1. The pile settles alone (3 s).
    let mut settle = World::new(&scene("pile.toml", &pile_text(None))).expect("world");
    for _ in 0..720 {
        if settle.step().is_err() {
            rows.check_true("the pile settles without divergence", false)
                .oracle();
            return rows;
        }
    }
    let rb = settle.rigid().expect("rigid");
    let pile: Vec<(Vec3, Real)> = rb
        .positions()
        .iter()
        .copied()
        .zip(rb.radii().iter().copied())
        .collect();
    rows.record("pile: kinetic energy after 3 s, J", settle.kinetic_energy());
    let top = pile.iter().map(|(x, r)| x.y + r).fold(0.0, Real::max);
    rows.record("pile: top, m", top);
    // 2. From the settled positions at rest, 1.5 s more without and with a cloth dropped from
    //    5 cm above the top.
    let base = pile_text(Some(&pile));
    let cloth = format!(
        r#"
[cloth]
nu = 31
nv = 31
origin = [-1.2, {y:?}, -1.2]
u_extent = [2.4, 0.0, 0.0]
v_extent = [0.0, 0.0, 2.4]
mass = 0.003
stiffness = 20.0
damping = 0.01
integrator = "symplectic_euler"
pins = "none"

[[collide]]
particles = "cloth"
radius = {CLOTH_R:?}
friction = 0.5
surface = false
"#,
        y = top + CLOTH_R + 0.05
    );
    let mut pen = [0.0 as Real; 2];
    let mut depth: Real = 0.0;
    let mut touching = 0;
    for (k, text) in [base.clone(), base + &cloth].into_iter().enumerate() {
        let mut w = World::new(&scene("cloth_on_pile.toml", &text)).expect("world");
        for step in 0..360 {
            match w.step() {
                Ok(r) => pen[k] = pen[k].max(r.max_penetration_ratio),
                Err(e) => {
                    rows.check_true(format!("run {k} without divergence ({e})"), false)
                        .oracle();
                    return rows;
                }
            }
            if k == 1 && step % 4 == 3 {
                let (d, t) = cloth_depth(&w);
                depth = depth.max(d);
                touching = t;
            }
        }
    }
    rows.record(
        "pile alone: max sphere penetration / smallest radius",
        pen[0],
    );
    rows.record(
        "pile under the cloth: max sphere penetration / smallest radius",
        pen[1],
    );
    // Thresholds set before the first run: the issue's 1 % for the cloth; the pile's figures
    // within 1.5 times the uncoupled pile's (the cloth adds 3 % of the pile's weight) plus
    // 1e-4 of the radius.
    rows.check(
        "max cloth particle depth inside a sphere / its radius (every 4th step, 1.5 s)",
        depth,
        1e-2,
        Check::AtMost,
    )
    .oracle();
    rows.record(
        "cloth particles touching a sphere at the end",
        touching as f64,
    );
    rows.check_true(
        "the cloth rests on the pile (at least 100 of its 961 particles touch a sphere)",
        touching >= 100,
    )
    .oracle();
    rows.check(
        "pile's max penetration under the cloth vs alone (<= 1.5 x + 1e-4)",
        pen[1],
        1.5 * pen[0] + 1e-4,
        Check::AtMost,
    )
    .oracle();
    rows
}
