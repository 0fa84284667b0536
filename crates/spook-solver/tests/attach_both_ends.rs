//! A rope joined to two bodies at its ends ([`Rope::attach`] at both ends, one
//! [`Rope::step_coupled`] solve) against the same system written as one rope whose end
//! particles are the bodies (issue 11's two-ball chain): the oracle is that monolithic rope.
//!
//! The bodies are stepped here as a sphere system steps them (`v* = v + h g`, `x~ = x + h v*`,
//! then the joint's change `v += dv`, `x += h dv`). The SPOOK velocity step and backward
//! Euler then do the same arithmetic as the monolithic rope (only the row order differs), so
//! the two agree to rounding; BDF2's bodies take their own system's update instead of BDF2's,
//! so there the check is the constraint itself: every link, the joints included, held to the
//! Newton tolerance at the step's end.

use vsim_math::{Real, Vec3};
use vsim_spook_solver::{AttachedBody, Rope, RopeDesc, RopeEnd, RopeMethod};

const H: Real = 1.0 / 60.0;
const G: Vec3 = Vec3::new(0.0, -9.81, 0.0);
const LINKS: usize = 50;
const RATIO: Real = 1000.0;

/// Issue 11's chain: 51 points 0.1 m apart, the ends `RATIO` times the links' mass, thrown at
/// (2, 8, 0) m/s spinning at 3 rad/s about z, the middle point kicked sideways.
fn monolithic(method: RopeMethod) -> RopeDesc {
    let mut d = RopeDesc::straight(
        LINKS + 1,
        Vec3::new(-2.5, 0.0, 0.0),
        Vec3::new(2.5, 0.0, 0.0),
        1.0,
    );
    d.masses[0] = RATIO;
    d.masses[LINKS] = RATIO;
    d.pinned = Vec::new();
    d.gravity = G;
    let w = Vec3::new(0.0, 0.0, 3.0);
    d.velocities = d
        .positions
        .iter()
        .map(|x| Vec3::new(2.0, 8.0, 0.0) + w.cross(*x))
        .collect();
    d.velocities[25] += Vec3::new(0.0, 0.0, 1.0);
    d.method = method;
    d
}

/// The same chain as a rope of the 49 light points and two bodies joined at its ends.
fn coupled(method: RopeMethod) -> (Rope, [AttachedBody; 2]) {
    let m = monolithic(method);
    let mut d = m.clone();
    d.positions = m.positions[1..LINKS].to_vec();
    d.velocities = m.velocities[1..LINKS].to_vec();
    d.masses = m.masses[1..LINKS].to_vec();
    let mut rope = d.build().unwrap();
    let body = |i: usize| AttachedBody {
        position: m.positions[i],
        position_stepped: m.positions[i],
        orientation: vsim_math::Quat::IDENTITY,
        velocity_start: m.velocities[i],
        angular_velocity_start: Vec3::ZERO,
        velocity: m.velocities[i],
        angular_velocity: Vec3::ZERO,
        inv_mass: 1.0 / RATIO,
        inv_inertia: 0.0,
    };
    let bodies = [body(0), body(LINKS)];
    rope.attach(RopeEnd::Last, Vec3::ZERO, None, &bodies[1])
        .unwrap();
    rope.attach(RopeEnd::First, Vec3::ZERO, None, &bodies[0])
        .unwrap();
    assert_eq!(rope.attached_ends(), vec![RopeEnd::First, RopeEnd::Last]);
    (rope, bodies)
}

/// One step of the bodies' own system and the coupled rope.
fn step(rope: &mut Rope, bodies: &mut [AttachedBody; 2]) -> Vec<Vec3> {
    try_step(rope, bodies).unwrap()
}

fn try_step(
    rope: &mut Rope,
    bodies: &mut [AttachedBody; 2],
) -> Result<Vec<Vec3>, vsim_spook_solver::SpookError> {
    for b in bodies.iter_mut() {
        b.position = b.position_stepped;
        b.velocity_start = b.velocity;
        b.velocity += G * H;
        b.position_stepped = b.position + b.velocity * H;
    }
    let before = [bodies[0].velocity, bodies[1].velocity];
    rope.step_coupled(H, bodies)?;
    for (b, v) in bodies.iter_mut().zip(before) {
        b.position_stepped += (b.velocity - v) * H;
    }
    let mut all = vec![bodies[0].position_stepped];
    all.extend_from_slice(rope.positions());
    all.push(bodies[1].position_stepped);
    Ok(all)
}

fn worst_stretch(x: &[Vec3]) -> Real {
    x.windows(2)
        .map(|w| (((w[0] - w[1]).length() - 0.1) / 0.1).abs())
        .fold(0.0, Real::max)
}

fn agree(method: RopeMethod, steps: usize, tol: Real) {
    let mut mono = monolithic(method).build().unwrap();
    let (mut rope, mut bodies) = coupled(method);
    let mut worst: Real = 0.0;
    for _ in 0..steps {
        mono.step(H).unwrap();
        let x = step(&mut rope, &mut bodies);
        for (a, b) in x.iter().zip(mono.positions()) {
            worst = worst.max((*a - *b).length());
        }
    }
    // Not vacuous: the chain moved by decimetres at least, and a body left out of the solve
    // (its joint alternated with the links) would differ at the millimetre scale.
    assert!(mono.positions()[0].distance(Vec3::new(-2.5, 0.0, 0.0)) > 0.5);
    assert!(worst <= tol, "coupled vs monolithic: {worst:e} m");
}

#[test]
fn spook_velocity_step_with_both_ends_joined_is_the_monolithic_chain() {
    // The plain SPOOK step is not accurate on this chain (it tears it), but the coupled
    // solve is the same linear system in another row order: the two agree to rounding,
    // which the tearing chain amplifies (0 after 1 step, 7e-16 m after 5, 8e-11 after 20,
    // 8e-9 after 40): 20 steps, to 1e-9 m.
    // Neither side's substep rule nor stabilisation limiter (the attached step has neither).
    let plain = RopeMethod {
        max_auto_substeps: 0,
        stabilisation_trust: Real::INFINITY,
        ..RopeMethod::default()
    };
    agree(plain, 20, 1e-9);
}

#[test]
fn backward_euler_with_both_ends_joined_is_the_monolithic_chain() {
    let m = RopeMethod {
        implicit_newton: 30,
        newton_tolerance: 1e-12,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    agree(m, 180, 1e-8);
}

#[test]
fn bdf2_with_both_ends_joined_holds_every_link_and_joint() {
    let m = RopeMethod {
        implicit_bdf2: 20,
        newton_tolerance: 1e-9,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    let (mut rope, mut bodies) = coupled(m);
    let mut worst: Real = 0.0;
    let mut joints: Real = 0.0;
    for _ in 0..180 {
        let x = step(&mut rope, &mut bodies);
        worst = worst.max(worst_stretch(&x));
        joints = joints.max(worst_stretch(&x[..2]).max(worst_stretch(&x[LINKS - 1..])));
    }
    // Issue 11's bound is 0.1 %; the Newton tolerance is 1e-9.
    assert!(worst <= 1e-8, "largest stretch {worst:e}");
    assert!(joints <= 1e-8, "joints' stretch {joints:e}");
    // Not vacuous: the plain SPOOK step on the same coupled chain stretches beyond 1e-4.
    let (mut plain, mut pb) = coupled(RopeMethod::default());
    let mut loose: Real = 0.0;
    for _ in 0..180 {
        match try_step(&mut plain, &mut pb) {
            Ok(x) => loose = loose.max(worst_stretch(&x)),
            Err(_) => {
                loose = Real::INFINITY;
                break;
            }
        }
    }
    assert!(loose > 1e-4, "plain SPOOK {loose:e}");
}

#[test]
fn an_implicit_rope_refuses_an_off_centre_joint_and_a_second_joint_at_one_end() {
    let m = RopeMethod {
        implicit_bdf2: 20,
        ..RopeMethod::default()
    };
    let (mut rope, bodies) = coupled(m);
    let e = rope
        .attach(RopeEnd::Last, Vec3::ZERO, None, &bodies[1])
        .unwrap_err();
    assert!(e.to_string().contains("already attached"), "{e}");
    let mut d = monolithic(m);
    d.positions = d.positions[1..LINKS].to_vec();
    d.velocities = d.velocities[1..LINKS].to_vec();
    d.masses = d.masses[1..LINKS].to_vec();
    let mut r = d.build().unwrap();
    let e = r
        .attach(RopeEnd::Last, Vec3::new(0.0, 0.05, 0.0), None, &bodies[1])
        .unwrap_err();
    assert!(e.to_string().contains("centre"), "{e}");
}
