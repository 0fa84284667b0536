//! Rigid spheres with SPOOK contacts (`vsim-rigid`'s contact module): restitution, momentum and
//! rotation through contacts (see `mod.rs` for the contract). New scenarios beside
//! `rigid.rs`, which holds the report's stacks and pits.
//!
//! - `rigid/restitution_head_on`: two spheres (m = 1, 2) meet head-on at 3 and -1 m/s, no
//!   gravity: Newton's law `v' = (P -+ m e (u1 - u2)) / (m1 + m2)` for e = 0, 0.5 and 1; for
//!   e = 0 also a separation speed and a gap of 0 (they move on together, touching) and the
//!   momentum; the positions after the impact against the exact motion (contact at its time of
//!   impact, inside a step), with and without the restitution sweeps; a touching e = 0 impact
//!   with `restitution_iterations = 0` stops.
//! - `rigid/bounce_apex`: a ball dropped on a floor: each apex `e^2` times the last, within a
//!   bound from the step (symplectic Euler's exact free-flight invariant, the time of impact).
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
            name: "rigid/bounce_apex",
            run: bounce_apex,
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
    // Gap 0.1 m closing at 4 m/s: the exact motion touches at t_c = 0.025 s, inside the second
    // step (1.5 h), and the spheres move with Newton's velocities after it. The same closed
    // forms with the restitution sweeps off (the target is the main solve's `q`).
    for passes in [4, 0] {
        let tag = if passes == 0 {
            "restitution_iterations = 0, "
        } else {
            ""
        };
        for e in [0.0, 0.5, 1.0] {
            let x0 = [-0.15, 0.15];
            let s = [
                sphere(Vec3::new(x0[0], 0.0, 0.0), Vec3::X * u1, m1, e, 0.0),
                sphere(Vec3::new(x0[1], 0.0, 0.0), Vec3::X * u2, m2, e, 0.0),
            ];
            let cfg = RigidConfig {
                restitution_iterations: passes,
                ..no_gravity(false)
            };
            let mut sys = RigidSpheres::new(cfg, &s, &[]).expect("valid");
            let steps = 30;
            let mut smallest = Real::INFINITY;
            for _ in 0..steps {
                sys.step(H).expect("no divergence");
                let x = sys.positions();
                smallest = smallest.min(x[1].x - x[0].x - 0.2);
            }
            let (v, x) = (sys.velocities(), sys.positions());
            let p = m1 * u1 + m2 * u2;
            let v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2);
            let v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2);
            let tc = (x0[1] - x0[0] - 0.2) / (u1 - u2);
            let t = Real::from(steps) * H;
            let x1 = x0[0] + u1 * tc + v1 * (t - tc);
            let x2 = x0[1] + u2 * tc + v2 * (t - tc);
            rows.check(
                format!("{tag}e={e}: v1' [m/s]"),
                v[0].x,
                v1,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                format!("{tag}e={e}: v2' [m/s]"),
                v[1].x,
                v2,
                Check::Abs(1e-12),
            )
            .closed_form();
            // The impulse acts at the time of impact: the positions are the exact motion's
            // (touch at t_c, Newton's velocities after), to rounding. A bounce at the start of
            // the step (the former restitution pass: 1/3 step early here) misses by
            // (1 + e) 0.0333 m.
            rows.check(
                format!("{tag}e={e}: x1 after 30 steps [m] (contact at t_c = 0.025 s)"),
                x[0].x,
                x1,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                format!("{tag}e={e}: x2 after 30 steps [m]"),
                x[1].x,
                x2,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                format!("{tag}e={e}: smallest gap at a step end >= 0 (no penetration)"),
                smallest,
                -1e-15,
                Check::AtLeast,
            )
            .closed_form();
            if e == 0.0 {
                // Perfectly inelastic: they move on together, touching. (The SPOOK row once kept
                // b G v0 of the approach at gap 0 and separated them at 2/27 m/s.)
                rows.check(
                    format!("{tag}e=0: separation speed v2' - v1' [m/s]"),
                    v[1].x - v[0].x,
                    0.0,
                    Check::Abs(1e-12),
                )
                .closed_form();
                rows.check(
                    format!("{tag}e=0: gap after 30 steps [m]"),
                    x[1].x - x[0].x - 0.2,
                    0.0,
                    Check::Abs(1e-12),
                )
                .closed_form();
                rows.check(
                    format!("{tag}e=0: momentum after [kg m/s]"),
                    m1 * v[0].x + m2 * v[1].x,
                    p,
                    Check::Abs(1e-12),
                )
                .conserved();
            }
        }
    }
    inelastic_without_restitution_pass(&mut rows);
    rows
}

/// With `restitution_iterations = 0` a touching e = 0 impact (gap 0, approaching at 4 m/s)
/// must stop: its row's right-hand side is the Newton target plus the stabilisation,
/// `q = -a gap - e G v0 = 0`. (When the target lived only in the restitution sweeps, SPOOK's
/// `-a gap + b G v0` let the spheres in and pushed them out at 4/27 m/s.) Checked after one
/// step and after 30: the separation speed, the gap and the momentum.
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
    let mut done = 0;
    for steps in [1, 30] {
        while done < steps {
            sys.step(H).expect("no divergence");
            done += 1;
        }
        let (v, x) = (sys.velocities(), sys.positions());
        rows.check(
            format!("restitution_iterations = 0, touching e=0 impact, {steps} step(s): separation speed [m/s]"),
            v[1].x - v[0].x,
            0.0,
            Check::Abs(1e-12),
        )
        .closed_form();
        rows.check(
            format!("restitution_iterations = 0, touching e=0 impact, {steps} step(s): gap [m]"),
            x[1].x - x[0].x - 0.2,
            0.0,
            Check::Abs(1e-12),
        )
        .closed_form();
    }
    let v = sys.velocities();
    rows.check(
        "restitution_iterations = 0, touching e=0 impact: momentum after [kg m/s]",
        m1 * v[0].x + m2 * v[1].x,
        m1 * u1 + m2 * u2,
        Check::Abs(1e-12),
    )
    .conserved();
}

/// A ball (r = 0.1 m) dropped with its bottom `h0 = 1` m above a floor under `g`, `e` in
/// {0.5, 0.9}, three bounces, at `h = 1/60` and `h/4`. Symplectic Euler's free flight
/// (`v += -g h`, `y += h v`) keeps `A = y + v^2/(2g) - h v/2 + g h^2/8` exactly: the apex of the
/// parabola through its step ends (the drop starts at `A_0 = h0 + g h^2/8`). A bounce moves
/// with the step's velocity `-u` until the time of impact `t_c` and leaves at `e u`; `u` is the
/// parabola's slope at the middle of the step, `u = S + g delta`, `S = sqrt(2 g A)` the slope at
/// the floor, `delta = h/2 - t_c`, so (derivation in the rigid README)
/// `A' = e^2 A + e (1 + e) S delta + (e + e^2/2) g delta^2 + g h^2/8`, `|delta| <= h/2`:
/// each apex is `e^2` times the last to the step's resolution, and against `e^(2k) h0` the
/// bound accumulates as `B_k = e^2 B_(k-1) + e (1 + e) S_k h/2 + (e + e^2/2) g h^2/4 + g h^2/8`,
/// `B_0 = g h^2/8`, stated before the runs. (A bounce at the start of the step misses by up to
/// `(1 + e) u h` in height, beyond the bound.)
fn bounce_apex(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h0, r, g) = (1.0, 0.1, 9.81);
    for e in [0.5, 0.9] {
        for (label, h) in [("h=1/60", H), ("h=1/240", H / 4.0)] {
            let cfg = RigidConfig {
                gravity: Vec3::new(0.0, -g, 0.0),
                restitution_threshold: 0.1,
                ..RigidConfig::default()
            };
            let ball = [sphere(Vec3::new(0.0, h0 + r, 0.0), Vec3::ZERO, 1.0, e, 0.0)];
            let floor = [vsim_rigid::StaticShape::Plane {
                normal: Vec3::Y,
                offset: 0.0,
            }];
            let mut sys = RigidSpheres::new(cfg, &ball, &floor).expect("valid");
            let apex = |sys: &RigidSpheres| {
                let (y, v) = (sys.positions()[0].y - r, sys.velocities()[0].y);
                y + v * v / (2.0 * g) - h * v / 2.0 + g * h * h / 8.0
            };
            let mut apexes = Vec::new();
            let mut last = apex(&sys);
            let steps = (4.0 / h) as usize;
            for _ in 0..steps {
                sys.step(h).expect("no divergence");
                let a = apex(&sys);
                if (a - last).abs() > 1e-9 * h0 && apexes.len() < 3 {
                    apexes.push(a);
                }
                last = a;
            }
            let mut bound = g * h * h / 8.0;
            for k in 0..3 {
                let exact = e.powi(2 * k as i32) * h0;
                let s_k = (2.0 * g * (exact + bound)).sqrt();
                bound = e * e * bound
                    + e * (1.0 + e) * s_k * h / 2.0
                    + (e + e * e / 2.0) * g * h * h / 4.0
                    + g * h * h / 8.0;
                let target = e.powi(2 * (k as i32 + 1)) * h0;
                let got = apexes.get(k).copied().unwrap_or(Real::NAN);
                rows.check(
                    format!(
                        "e={e}, {label}: |apex {} - e^{} h0| / its step-resolution bound",
                        k + 1,
                        2 * (k + 1)
                    ),
                    (got - target).abs() / bound,
                    1.0,
                    Check::AtMost,
                )
                .closed_form();
                rows.record(
                    format!("e={e}, {label}: apex {} / e^{} h0", k + 1, 2 * (k + 1)),
                    got / target,
                );
            }
        }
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
    // An impact (solved at its time of impact, levers r_a, r_b) and the same hit below the
    // restitution threshold (a speculative row at a gap: levers r + gap/2 to the midpoint).
    for (tag, thr) in [("", 1.0), ("below the restitution threshold: ", 10.0)] {
        let cfg = RigidConfig {
            restitution_threshold: thr,
            ..no_gravity(true)
        };
        let mut sys = RigidSpheres::new(cfg, &s, &[]).expect("valid");
        let (p0, l0) = (sys.momentum(), angular_momentum(&sys));
        for _ in 0..30 {
            sys.step(H).expect("no divergence");
        }
        let (p1, l1) = (sys.momentum(), angular_momentum(&sys));
        let w = sys.angular_velocities();
        rows.check(
            format!("{tag}|P - P0| / |P0|"),
            (p1 - p0).length() / p0.length(),
            0.0,
            Check::Abs(1e-14),
        )
        .conserved();
        // Equal and opposite impulses at one contact point (the midpoint of the two surface
        // points) leave the angular momentum unchanged; the levers r_a n and -r_b n at a nonzero
        // gap once changed it by 3.6 %.
        rows.check(
            format!("{tag}|L - L0| / |L0|"),
            (l1 - l0).length() / l0.length(),
            1e-12,
            Check::AtMost,
        )
        .conserved();
        rows.check(
            format!("{tag}spin of the hit sphere [rad/s]"),
            w[1].length(),
            0.0,
            Check::AtLeast,
        )
        .closed_form();
    }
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
