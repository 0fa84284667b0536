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
//! - `rigid/clustered_impacts`: impacts in more than one contact and second hits within a
//!   step, each at its time: Newton's cradle of 3 and 5 touching balls (the last leaves with
//!   `v0`, the others stop), the same with small gaps (both hits inside one step), a ball
//!   hitting two touching balls symmetrically (the simultaneous Newton law in closed form,
//!   `e` = 0, 0.5, 1), with the exact positions and the kinetic energy.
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
            name: "rigid/clustered_impacts",
            run: clustered_impacts,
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

/// Velocities and positions of a frictionless run without gravity after `steps` steps.
fn run_free(s: &[SphereDesc], steps: usize) -> (Vec<Vec3>, Vec<Vec3>, usize) {
    let mut sys = RigidSpheres::new(no_gravity(false), s, &[]).expect("valid");
    let mut groups = 0;
    for _ in 0..steps {
        groups += sys.step(H).expect("no divergence").impacts;
    }
    (sys.velocities().to_vec(), sys.positions().to_vec(), groups)
}

fn kinetic(v: &[Vec3], m: &[Real]) -> Real {
    v.iter()
        .zip(m)
        .map(|(v, m)| 0.5 * m * v.length_squared())
        .sum()
}

/// Impacts in more than one contact and second hits within a step (frictionless, no gravity,
/// r = 0.1, m = 1, e = 1 unless stated; 30 steps of 1/60 s):
/// - Newton's cradle: ball 0 at `v0 = 2` m/s hits a row of `N - 1` touching balls at rest
///   (gap 0.15: `t_1 = 0.075` s, inside step 5). The impulse runs down the row at that
///   instant: balls `0..N-1` stop, the last leaves with `v0` (a simultaneous solve of the row
///   gives `(N-1)/N`-type shares instead: 2/3, 2/3 and -1/3 for N = 3). Positions: ball 0
///   stops at `x_0 + v0 t_1`, the last leaves from its place at `t_1`.
/// - The same with gaps of 5 mm between the balls: the second hit `0.005 / v0 = 2.5 ms` after
///   the first, both inside step 5 (a second hit within the step); positions against those
///   times. (The gap is inside the speculative margin `0.05 (r_a + r_b) = 0.01` m of two balls
///   at rest: a pair beyond it is not a contact of the step, and a hit on it is found only in
///   the next step, overlapping.)
/// - A ball hitting two touching balls symmetrically (centres at `(0, ±0.1)`, the ball on the
///   axis at `v0`): at contact the three centres form an equilateral triangle, the normals
///   are at ±30° to the motion. Simultaneous Newton law with equal impulses `J`:
///   `J = (1 + e) sqrt(3) v0 / 5` along each normal, the striker leaves at `(2 - 3e) v0 / 5`;
///   kinetic energy `(2 + 3 e^2) / 5` of the start (kept for e = 1). A sequential solution
///   (one contact, then the other) is asymmetric and fails the y components.
fn clustered_impacts(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let v0 = 2.0;
    let steps = 30;
    let t = Real::from(steps as u32) * H;
    for (n, gap) in [(3usize, 0.0), (5, 0.0), (3, 0.005)] {
        let tag = if gap > 0.0 {
            format!("cradle of {n}, gaps {gap} m")
        } else {
            format!("cradle of {n}")
        };
        // Ball 0 at -0.35, ball k >= 1 at (k - 1) (0.2 + gap).
        let x0: Vec<Real> = (0..n)
            .map(|k| {
                if k == 0 {
                    -0.35
                } else {
                    (k - 1) as Real * (0.2 + gap)
                }
            })
            .collect();
        let s: Vec<SphereDesc> = (0..n)
            .map(|k| {
                let v = if k == 0 { Vec3::X * v0 } else { Vec3::ZERO };
                sphere(Vec3::new(x0[k], 0.0, 0.0), v, 1.0, 1.0, 0.0)
            })
            .collect();
        let (v, x, groups) = run_free(&s, steps);
        // Hit k (ball k-1 on ball k) at t_k = 0.075 + (k - 1) gap / v0.
        let hit = |k: usize| 0.075 + (k - 1) as Real * gap / v0;
        for k in 0..n {
            let (vk, xk) = if k + 1 < n {
                // Moves from x0 at v0 from the hit before it (ball 0: from the start) to its own.
                let start = if k == 0 { 0.0 } else { hit(k) };
                let moved = if k == 0 {
                    v0 * hit(1)
                } else {
                    v0 * (hit(k + 1) - start)
                };
                (0.0, x0[k] + moved)
            } else {
                (v0, x0[k] + v0 * (t - hit(k)))
            };
            rows.check(format!("{tag}: v{k}' [m/s]"), v[k].x, vk, Check::Abs(1e-12))
                .closed_form();
            rows.check(
                format!("{tag}: x{k} after {steps} steps [m]"),
                x[k].x,
                xk,
                Check::Abs(1e-12),
            )
            .closed_form();
        }
        let m = vec![1.0; n];
        rows.check(
            format!("{tag}: KE after / KE before"),
            kinetic(&v, &m) / (0.5 * v0 * v0),
            1.0,
            Check::Abs(1e-12),
        )
        .conserved();
        rows.record(format!("{tag}: impact groups"), groups as Real);
    }
    let s3 = 3.0_f64.sqrt();
    for e in [0.0, 0.5, 1.0] {
        let s = [
            sphere(Vec3::new(-0.4, 0.0, 0.0), Vec3::X * v0, 1.0, e, 0.0),
            sphere(Vec3::new(0.0, 0.1, 0.0), Vec3::ZERO, 1.0, e, 0.0),
            sphere(Vec3::new(0.0, -0.1, 0.0), Vec3::ZERO, 1.0, e, 0.0),
        ];
        let (v, x, _) = run_free(&s, steps);
        let j = (1.0 + e) * s3 * v0 / 5.0;
        // Normals from the striker to the balls at contact: (sqrt(3)/2, ±1/2).
        let want = [
            Vec3::X * ((2.0 - 3.0 * e) * v0 / 5.0),
            Vec3::new(0.5 * s3, 0.5, 0.0) * j,
            Vec3::new(0.5 * s3, -0.5, 0.0) * j,
        ];
        // Contact when the striker's centre is at x = -sqrt(0.2^2 - 0.1^2) = -0.1 sqrt(3).
        let tc = (0.4 - 0.1 * s3) / v0;
        let start = [
            Vec3::new(-0.1 * s3, 0.0, 0.0),
            Vec3::new(0.0, 0.1, 0.0),
            Vec3::new(0.0, -0.1, 0.0),
        ];
        let tag = format!("ball on two touching balls, e={e}");
        for k in 0..3 {
            rows.check(
                format!("{tag}: |v{k}' - closed form| [m/s]"),
                (v[k] - want[k]).length(),
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
            rows.check(
                format!("{tag}: |x{k} - exact motion| after {steps} steps [m]"),
                (x[k] - (start[k] + want[k] * (t - tc))).length(),
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
        }
        rows.check(
            format!("{tag}: KE after / KE before = (2 + 3 e^2) / 5"),
            kinetic(&v, &[1.0; 3]) / (0.5 * v0 * v0),
            (2.0 + 3.0 * e * e) / 5.0,
            Check::Abs(1e-12),
        )
        .closed_form();
    }
    rows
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
        if thr < 3.0 {
            // The impact (faster than the threshold) is one pair impulse at its time of impact:
            // against its closed form, computed here from the start state.
            let want = oblique_spins(&s);
            for k in 0..2 {
                rows.check(
                    format!("{tag}|w{k} - closed form| [rad/s] (impulse at the time of impact)"),
                    (w[k] - want[k]).length(),
                    0.0,
                    Check::Abs(1e-12),
                )
                .closed_form();
            }
        } else {
            rows.check_true(
                format!("{tag}friction spins the hit sphere (|w| > 0)"),
                w[1].length() > 0.0,
            )
            .closed_form();
        }
    }
    rows
}

/// The spins after the one oblique impact of two spheres moving freely (no gravity, no spin
/// before; equal radii `r`), from the start state: the time of impact (smaller root of
/// `|d + w t| = 2 r`), the normal `n` there, the approach `u = -n·w`, Newton's normal impulse
/// `J_n = (1 + e) u / (1/m_a + 1/m_b)`; the tangential slip `u_t = w - (w·n) n` (no spin yet)
/// with `K_t = 1/m_a + 1/m_b + r^2 (1/I_a + 1/I_b)`, `I = 2/5 m r^2`: the friction impulse
/// `J_t = -u_t / K_t`, shortened to `mu J_n` if longer (Coulomb's disc); then
/// `w_a = -(r n × J) / I_a`, `w_b = (-r n × J) / I_b`, `J = J_n n + J_t` the impulse on `b`.
fn oblique_spins(s: &[SphereDesc; 2]) -> [Vec3; 2] {
    let (a, b) = (&s[0], &s[1]);
    let r = a.radius;
    let (d, w) = (b.position - a.position, b.velocity - a.velocity);
    let (qa, qb, qc) = (w.dot(w), d.dot(w), d.dot(d) - 4.0 * r * r);
    let t = (-qb - (qb * qb - qa * qc).sqrt()) / qa;
    let n = (d + w * t).normalize();
    let u = -n.dot(w);
    let (wa, wb) = (1.0 / a.mass, 1.0 / b.mass);
    let (ia, ib) = (0.4 * a.mass * r * r, 0.4 * b.mass * r * r);
    let jn = (1.0 + a.restitution.max(b.restitution)) * u / (wa + wb);
    let ut = w - n * n.dot(w);
    let kt = wa + wb + r * r * (1.0 / ia + 1.0 / ib);
    let mu = (a.friction * b.friction).sqrt();
    let mut jt = -ut / kt;
    if jt.length() > mu * jn {
        jt *= mu * jn / jt.length();
    }
    let j = n * jn + jt;
    [-(r * n).cross(j) / ia, (-r * n).cross(j) / ib]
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
