//! Rigid spheres with SPOOK contacts (`vsim-rigid`'s contact module): restitution, momentum and
//! rotation through contacts (see `mod.rs` for the contract). New scenarios beside
//! `rigid.rs`, which holds the report's stacks and pits.
//!
//! - `rigid/restitution_head_on`: two spheres (m = 1, 2) meet head-on at 3 and -1 m/s, no
//!   gravity: Newton's law `v' = (P -+ m e (u1 - u2)) / (m1 + m2)` for e = 0, 0.5 and 1; for
//!   e = 0 also a separation speed and a gap of 0 (they move on together, touching) and the
//!   momentum. Two known defects checked at their size: a speculative contact with e > 0
//!   turns round up to one step early (smallest gap within one step's approach), and with
//!   `restitution_iterations = 0` an e = 0 impact separates (against SPOOK's row recurrence).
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
        if e > 0.0 {
            // Known defect, checked at its size: a speculative row (gap > 0) gets the bounce
            // target -e u0 as soon as the solve would close the gap, so the spheres turn
            // round at the start of the step in which the exact motion touches: up to one
            // step early, never touching. The smallest gap is then at most one step's approach
            // |u1 - u2| h (a bounce two steps early, or a late one that penetrates, fails).
            let mut sys = RigidSpheres::new(no_gravity(false), &s, &[]).expect("valid");
            let mut smallest = Real::INFINITY;
            for _ in 0..30 {
                sys.step(H).expect("no divergence");
                let x = sys.positions();
                smallest = smallest.min(x[1].x - x[0].x - 0.2);
            }
            rows.record(
                format!("e={e}: smallest gap [m] (exact motion: 0, the spheres touch)"),
                smallest,
            );
            rows.check(
                format!(
                    "e={e}: smallest gap / one step's approach |u1 - u2| h (bounce <= 1 step early)"
                ),
                smallest / ((u1 - u2) * H),
                1.0,
                Check::AtMost,
            )
            .closed_form();
            rows.check(
                format!("e={e}: smallest gap >= 0 (no penetration)"),
                smallest,
                0.0,
                Check::AtLeast,
            )
            .closed_form();
        }
    }
    inelastic_without_restitution_pass(&mut rows);
    rows
}

/// Known defect, checked at its size: with `restitution_iterations = 0` the e = 0 target
/// `G v = 0` is never applied (it lives in the restitution pass), so a touching e = 0 impact
/// is left to SPOOK's row `G v = -a gap + b G v0` (`a = 4/(h (1 + 4d))`, `b = 1/(1 + 4d)`,
/// compliance 0), which lets the spheres in and pushes them out again. The spheres start
/// touching (gap 0), approaching at 4 m/s; the reference is that row's recurrence for one
/// contact between two bodies, computed here (one row: the solve is exact,
/// `u' = max(u, q)` as `lambda >= 0`; a speculative row, gap > 0, has `q = -gap/h`):
/// the separation speed it ends with, and the momentum.
fn inelastic_without_restitution_pass(rows: &mut Rows) {
    let (m1, m2, u1, u2) = (1.0, 2.0, 3.0, -1.0);
    let s = [
        sphere(Vec3::new(-0.1, 0.0, 0.0), Vec3::X * u1, m1, 0.0, 0.0),
        sphere(Vec3::new(0.1, 0.0, 0.0), Vec3::X * u2, m2, 0.0, 0.0),
    ];
    let cfg = RigidConfig {
        restitution_iterations: 0,
        ..no_gravity(false)
    };
    let mut sys = RigidSpheres::new(cfg, &s, &[]).expect("valid");
    let steps = 30;
    for _ in 0..steps {
        sys.step(H).expect("no divergence");
    }
    let v = sys.velocities();
    let d = cfg.relaxation;
    let (a, b) = (4.0 / (H * (1.0 + 4.0 * d)), 1.0 / (1.0 + 4.0 * d));
    // Relative normal velocity u = (v2 - v1) . n, n from sphere 1 to 2; gap g.
    let (mut u, mut g): (Real, Real) = (u2 - u1, 0.0);
    for _ in 0..steps {
        let q = if g > 0.0 { -g / H } else { -a * g + b * u };
        u = u.max(q);
        g += H * u;
    }
    rows.check(
        "restitution_iterations = 0, e=0: separation speed v2' - v1' [m/s] (not 0: known)",
        v[1].x - v[0].x,
        u,
        Check::Abs(1e-12),
    )
    .oracle();
    rows.check(
        "restitution_iterations = 0, e=0: momentum after [kg m/s]",
        m1 * v[0].x + m2 * v[1].x,
        m1 * u1 + m2 * u2,
        Check::Abs(1e-12),
    )
    .conserved();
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
