//! Rigid spheres with SPOOK contacts (`vsim-rigid`'s contact module): restitution, momentum and
//! rotation through contacts (see `mod.rs` for the contract). New scenarios beside
//! `rigid.rs`, which holds the report's stacks and pits.
//!
//! - `rigid/restitution_head_on`: two spheres (m = 1, 2) meet head-on at 3 and -1 m/s, no
//!   gravity: Newton's law `v' = (P -+ m e (u1 - u2)) / (m1 + m2)` for e = 0, 0.5 and 1; for
//!   e = 0 also a separation speed and a gap of 0 (they move on together, touching) and the
//!   momentum.
//! - `rigid/spin_transfer`: an oblique hit with friction between rotating spheres, no gravity
//!   or walls: linear momentum and the angular momentum (`sum m x × v + I w` about the
//!   origin, `I = 2/5 m r^2`) are conserved, and friction spins the hit sphere up.
//! - `rigid/pit_rotation`: the 300-sphere pit with rotation on settles inside its box.

use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_rigid::{RigidConfig, RigidSpheres, SphereDesc};
use vsim_testkit::scenes::rigid::pit;

use super::{Check, Rows, Scenario};

const H: Real = 1.0 / 60.0;

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "rigid/restitution_head_on",
            run: restitution_head_on,
        },
        Scenario {
            name: "rigid/spin_transfer",
            run: spin_transfer,
        },
        Scenario {
            name: "rigid/pit_rotation",
            run: pit_rotation,
        },
    ]
}

fn sphere(x: Vec3, v: Vec3, m: Real, e: Real, mu: Real) -> SphereDesc {
    SphereDesc {
        position: x,
        velocity: v,
        mass: m,
        radius: 0.1,
        restitution: e,
        friction: mu,
    }
}

fn no_gravity(rotation: bool) -> RigidConfig {
    RigidConfig {
        gravity: Vec3::ZERO,
        rotation,
        ..RigidConfig::default()
    }
}

fn restitution_head_on(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (m1, m2, u1, u2) = (1.0, 2.0, 3.0, -1.0);
    for e in [0.0, 0.5, 1.0] {
        let s = [
            sphere(Vec3::new(-0.15, 0.0, 0.0), Vec3::X * u1, m1, e, 0.0),
            sphere(Vec3::new(0.15, 0.0, 0.0), Vec3::X * u2, m2, e, 0.0),
        ];
        let mut sys = RigidSpheres::new(no_gravity(false), &s, &[]).expect("valid");
        for _ in 0..30 {
            sys.step(H).expect("no divergence");
        }
        let v = sys.velocities();
        let p = m1 * u1 + m2 * u2;
        let v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2);
        let v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2);
        if e == 0.0 {
            // Perfectly inelastic: they move on together, touching. (The SPOOK row once kept
            // b G v0 of the approach at gap 0 and separated them at 2/27 m/s.)
            rows.check(
                "e=0: separation speed v2' - v1' [m/s]",
                v[1].x - v[0].x,
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                "e=0: gap after 30 steps [m]",
                sys.positions()[1].x - sys.positions()[0].x - 0.2,
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                "e=0: momentum after [kg m/s]",
                m1 * v[0].x + m2 * v[1].x,
                p,
                Check::Abs(1e-12),
            )
            .conserved();
        }
        rows.check(format!("e={e}: v1' [m/s]"), v[0].x, v1, Check::Abs(1e-12))
            .closed_form();
        rows.check(format!("e={e}: v2' [m/s]"), v[1].x, v2, Check::Abs(1e-12))
            .closed_form();
    }
    rows
}

fn angular_momentum(sys: &RigidSpheres) -> Vec3 {
    let (x, v, w, m, r) = (
        sys.positions(),
        sys.velocities(),
        sys.angular_velocities(),
        sys.masses(),
        sys.radii(),
    );
    (0..x.len())
        .map(|i| m[i] * x[i].cross(v[i]) + 0.4 * m[i] * r[i] * r[i] * w[i])
        .fold(Vec3::ZERO, |a, b| a + b)
}

fn spin_transfer(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let s = [
        sphere(
            Vec3::new(-0.3, 0.05, 0.0),
            Vec3::new(3.0, 0.0, 0.5),
            1.0,
            0.5,
            0.5,
        ),
        sphere(
            Vec3::new(0.3, -0.05, 0.02),
            Vec3::new(-1.0, 0.0, 0.0),
            2.0,
            0.5,
            0.5,
        ),
    ];
    let mut sys = RigidSpheres::new(no_gravity(true), &s, &[]).expect("valid");
    let (p0, l0) = (sys.momentum(), angular_momentum(&sys));
    for _ in 0..30 {
        sys.step(H).expect("no divergence");
    }
    let (p1, l1) = (sys.momentum(), angular_momentum(&sys));
    let w = sys.angular_velocities();
    rows.check(
        "|P - P0| / |P0|",
        (p1 - p0).length() / p0.length(),
        0.0,
        Check::Abs(1e-14),
    )
    .conserved();
    // Equal and opposite impulses at one contact point (the midpoint of the two surface
    // points) leave the angular momentum unchanged; the levers r_a n and -r_b n at a nonzero
    // gap once changed it by 3.6 %.
    rows.check(
        "|L - L0| / |L0|",
        (l1 - l0).length() / l0.length(),
        1e-12,
        Check::AtMost,
    )
    .conserved();
    rows.check(
        "spin of the hit sphere [rad/s]",
        w[1].length(),
        0.0,
        Check::AtLeast,
    )
    .closed_form();
    rows
}

fn pit_rotation(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let cfg = RigidConfig {
        rotation: true,
        ..RigidConfig::default()
    };
    let sc = pit(300, 0.05, 0.15, 1.0, 0.5, cfg, 11);
    let mut sys = sc.build().expect("pit builds");
    let steps = (4.0 / sc.h) as usize;
    let mut ok = true;
    for _ in 0..steps {
        if sys.step(sc.h).is_err() {
            ok = false;
            break;
        }
    }
    let p = vsim_testkit::rigid::penetration_stats(&sys);
    let spin = sys
        .angular_velocities()
        .iter()
        .map(|w| w.length())
        .fold(0.0, Real::max);
    let contained = sys
        .positions()
        .iter()
        .all(|x| x.y > 0.0 && x.x.abs() < 1.0 && x.z.abs() < 1.0);
    rows.check_true("no divergence in 4 s", ok).closed_form();
    rows.check_true("all spheres inside the box", contained)
        .closed_form();
    rows.check("p99 penetration / r_min", p.p99, 0.02, Check::AtMost)
        .regression();
    rows.record("largest spin at 4 s [rad/s]", spin);
    rows
}
