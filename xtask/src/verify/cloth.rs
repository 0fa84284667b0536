//! Verification scenarios of the cloth (docs/physics.md#springs, `vsim-springs`); see `mod.rs` for the
//! contract.
//!
//! - `cloth/stability_map`: the report's scene (cloth falling onto a cuboid) per integrator
//!   and stiffness factor ×1 .. ×5000 at h = 0.0166 over a 60 s clip: time to divergence
//!   against the linear-stability prediction from the largest eigenfrequency (power iteration,
//!   Gershgorin bound). CSV `cloth_stability.csv`.
//! - `cloth/accuracy`: the report's cloth hung by two corners; position error against a
//!   converged reference run (Verlet at h/256) versus wall time and counted work, per
//!   integrator and h; observed orders, and the second-order front against the first-order
//!   one at the report's step. CSV `cloth_accuracy.csv`.
//! - `cloth/order_second`: the second-order methods' observed order on a short range of h
//!   (cheap, for the mutation test).
//! - `cloth/cuboid`: the report's scene comes to rest on the cuboid; depth before projection
//!   within one step's travel, springs and triangles inside the box within their geometric
//!   bounds. CSV `cloth_cuboid.csv`.
//! - `cloth/strain`: largest spring strain of the cloth hung by two corners, per integrator
//!   (Provot's super-elastic effect), and the static drape after 600 s. CSV `cloth_strain.csv`.
//! - `cloth/cuboid_contact`: a small cloth dropped on a cube: depth before projection within
//!   one step's travel; springs and triangles inside the cube within their geometric bounds.
//! - `cloth/cuboid_rest`: a cloth resting flat on a cube's top face: the depth before
//!   projection per integrator against its closed form (`h^2 g`, `h^2 g / 2`, ...).
//! - `cloth/spring_column`: a hanging spring column against its static solution.
//! - `cloth/energy`: the undamped hanging cloth's energy per integrator over the 60 s clip.
//! - `cloth/sphere_drape`: a cloth at rest on a sphere against static equilibrium and symmetry.
//! - `cloth/sphere_statics`: a cloth pinned at its corners draped over a frictionless sphere,
//!   run to rest, against an independent active-set Newton solve of the static problem
//!   (`cloth_statics.rs`): positions, contact set, and the depth before projection.

use super::mesh_depth::{MeshDepths, mesh_depths};
use super::{Check, Rows, Scenario};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;
use vsim_math::Vec3;
use vsim_springs::stability::{
    explicit_euler_growth_rate, explicit_euler_max_omega, gershgorin_omega_max,
    power_iteration_omega_max, stiffness_factor_limit, symplectic_euler_max_omega,
    verlet_max_omega,
};
use vsim_springs::{
    ClothBuilder, Cuboid, Integrator, Obstacle, Particle, PinSet, REPORT_H, Spring, SpringError,
    SpringSystem, SystemConfig, max_penetration, report_cuboid,
};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "cloth/stability_map",
            run: stability_map,
        },
        Scenario {
            name: "cloth/accuracy",
            run: accuracy,
        },
        Scenario {
            name: "cloth/order_second",
            run: order_second,
        },
        Scenario {
            name: "cloth/order_first",
            run: order_first,
        },
        Scenario {
            name: "cloth/cuboid",
            run: cuboid,
        },
        Scenario {
            name: "cloth/strain",
            run: strain,
        },
        Scenario {
            name: "cloth/cuboid_contact",
            run: cuboid_contact,
        },
        Scenario {
            name: "cloth/cuboid_rest",
            run: cuboid_rest,
        },
        Scenario {
            name: "cloth/spring_column",
            run: spring_column,
        },
        Scenario {
            name: "cloth/energy",
            run: energy,
        },
        Scenario {
            name: "cloth/sphere_drape",
            run: sphere_drape,
        },
        Scenario {
            name: "cloth/sphere_statics",
            run: sphere_statics,
        },
    ]
}

const FACTORS: [f64; 13] = [
    1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0,
];
/// The clip length: the report's video, 60 s of simulated time at 60 steps per second.
const CLIP: f64 = 60.0;
/// Damping rate `c/m` of the report's cloth.
const DAMPING_RATE: f64 = 0.0125 / 0.5;

fn write_csv(dir: &Path, name: &str, text: &str, rows: &mut Rows) {
    let ok = super::write_atomic(&dir.join(name), text.as_bytes()).is_ok();
    rows.wrote(format!("{name} written"), ok);
}

/// The report's scene: its cloth above the cuboid.
fn report_scene(integrator: Integrator, factor: f64) -> SpringSystem {
    ClothBuilder::report()
        .integrator(integrator)
        .stiffness_factor(factor)
        .obstacle(report_cuboid())
        .build()
        .expect("the report's scene is valid")
}

/// The report's cloth turned vertical (2 wide, 4 tall, in the x–y plane) and hung by its two
/// top corners, with the default divergence limits (strain 100).
fn hanging(integrator: Integrator, factor: f64) -> SpringSystem {
    hanging_damped(integrator, factor, SystemConfig::report().damping)
}

/// [`hanging`] with per-particle damping `c`.
fn hanging_damped(integrator: Integrator, factor: f64, c: f64) -> SpringSystem {
    let mut b = ClothBuilder::report()
        .integrator(integrator)
        .stiffness_factor(factor)
        .pins(PinSet::TwoCorners);
    b.config.damping = c;
    b.v_extent = Vec3::new(0.0, -4.0, 0.0);
    b.build().expect("the hanging cloth is valid")
}

/// Whether the most strained spring has a pinned end (Provot: over-stretch at the corners).
fn worst_spring_at_pin(sys: &SpringSystem) -> bool {
    let p = sys.positions();
    let mut worst = (0.0, 0usize);
    for (s, &[a, b]) in sys.springs().iter().enumerate() {
        let l0 = sys.rest_lengths()[s];
        let e = ((p[a as usize] - p[b as usize]).length() - l0).abs() / l0;
        if e > worst.0 {
            worst = (e, s);
        }
    }
    let [a, b] = sys.springs()[worst.1];
    sys.is_pinned(a as usize) == Some(true) || sys.is_pinned(b as usize) == Some(true)
}

struct Outcome {
    /// Time of the step that diverged, or `None` when the clip was survived.
    diverged_at: Option<f64>,
    quantity: &'static str,
    /// Time of the first cloth–cuboid contact.
    contact_at: Option<f64>,
    max_strain: f64,
}

fn run_clip(sys: &mut SpringSystem, h: f64, t_end: f64) -> Outcome {
    let steps = (t_end / h).round() as u64;
    let mut out = Outcome {
        diverged_at: None,
        quantity: "",
        contact_at: None,
        max_strain: 0.0,
    };
    for n in 0..steps {
        match sys.step(h) {
            Ok(s) => {
                out.max_strain = out.max_strain.max(s.max_strain);
                if s.contacts > 0 && out.contact_at.is_none() {
                    out.contact_at = Some((n + 1) as f64 * h);
                }
            }
            Err(SpringError::Diverged(d)) => {
                // The step is counted from 1: it ends at `step h`.
                out.diverged_at = Some(d.step as f64 * h);
                out.quantity = d.quantity;
                break;
            }
            Err(e) => panic!("unexpected error {e}"),
        }
    }
    out
}

fn stability_map(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let h = REPORT_H;
    let base = report_scene(Integrator::ExplicitEuler, 1.0);
    let w_p = power_iteration_omega_max(&base, 3000, 1);
    let w_g = gershgorin_omega_max(&base);
    rows.record("w_max at k x1, power iteration [rad/s]", w_p);
    rows.record("w_max at k x1, Gershgorin bound [rad/s]", w_g);
    // The power iteration against a closed form: a straight chain of 20 free particles
    // (m = 1) between two pins, springs k = 1 at rest length, has axial eigenfrequencies
    // w_j = 2 sqrt(k/m) sin(j pi / (2 (n + 1))), the largest at j = n.
    let n = 20usize;
    let chain: Vec<Particle> = (0..n + 2)
        .map(|i| {
            let x = Vec3::new(i as f64, 0.0, 0.0);
            if i == 0 || i == n + 1 {
                Particle::pinned(x, 1.0)
            } else {
                Particle::new(x, 1.0)
            }
        })
        .collect();
    let links: Vec<Spring> = (1..=(n + 1) as u32)
        .map(|i| Spring {
            a: i - 1,
            b: i,
            rest_length: 1.0,
            stiffness: 1.0,
            damping: 0.0,
        })
        .collect();
    let chain = SpringSystem::new(&chain, &links, SystemConfig::default()).expect("valid chain");
    let exact = 2.0 * (n as f64 * std::f64::consts::PI / (2.0 * (n as f64 + 1.0))).sin();
    rows.check(
        "chain of 20: w_max by power iteration (3000 it) [rad/s]",
        power_iteration_omega_max(&chain, 3000, 1),
        exact,
        Check::Rel(1e-9),
    )
    .closed_form();
    let symp_p = stiffness_factor_limit(w_p, symplectic_euler_max_omega(h, DAMPING_RATE));
    let symp_g = stiffness_factor_limit(w_g, symplectic_euler_max_omega(h, DAMPING_RATE));
    let expl_lin = stiffness_factor_limit(w_p, explicit_euler_max_omega(h, DAMPING_RATE));
    // Velocity Verlet: h w < 2 whatever the damping (see `verlet_max_omega`).
    let verlet_p = stiffness_factor_limit(w_p, verlet_max_omega(h, DAMPING_RATE));
    let verlet_g = stiffness_factor_limit(w_g, verlet_max_omega(h, DAMPING_RATE));
    let sigma = |f: f64| explicit_euler_growth_rate(h, w_p * f.sqrt(), DAMPING_RATE);

    let mut results: Vec<(Integrator, f64, Outcome)> = Vec::new();
    for integrator in Integrator::ALL {
        for &f in &FACTORS {
            let mut sys = report_scene(integrator, f);
            let o = run_clip(&mut sys, h, CLIP);
            results.push((integrator, f, o));
        }
    }
    let find = |i: Integrator, f: f64| {
        results
            .iter()
            .find(|r| r.0 == i && r.1 == f)
            .map(|r| &r.2)
            .expect("swept")
    };
    // Explicit Euler: the prediction T = t_contact + ln(B)/sigma(k), the blow-up factor B
    // (from the excitation at contact to the strain limit) calibrated on the x10 run only.
    let calib = find(Integrator::ExplicitEuler, 10.0);
    let ln_b = match (calib.diverged_at, calib.contact_at) {
        (Some(t), Some(c)) => (t - c) * sigma(10.0),
        _ => f64::NAN,
    };
    rows.check(
        "explicit: calibrated ln(blow-up factor), x10",
        ln_b,
        0.0,
        Check::AtLeast,
    )
    .fitted("ln B on the x10 run");
    let predicted_tdiv = |f: f64, contact: f64| contact + ln_b / sigma(f);
    // Clip-survival limit: the factor whose predicted time to divergence equals the clip
    // (contact time taken from the x10 run), by bisection on log f.
    let contact10 = calib.contact_at.unwrap_or(f64::NAN);
    let (mut lo, mut hi) = (0.0f64, 12.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        let f = mid.exp();
        if sigma(f) > 0.0 && predicted_tdiv(f, contact10) < CLIP {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let expl_clip = (0.5 * (lo + hi)).exp();

    let mut csv = String::from(
        "integrator,k_factor,survived,time_to_divergence,contact_time,diverged_quantity,\
         max_strain,growth_rate_per_s,predicted_time_to_divergence,predicted_limit_factor,\
         gershgorin_limit_factor,linear_limit_factor\n",
    );
    for (i, f, o) in &results {
        let (pred_t, pred_lim, g_lim, lin) = match i {
            Integrator::ExplicitEuler => (
                o.contact_at.map_or(f64::NAN, |c| predicted_tdiv(*f, c)),
                expl_clip,
                f64::NAN,
                expl_lin,
            ),
            Integrator::SymplecticEuler => (f64::NAN, symp_p, symp_g, symp_p),
            Integrator::Verlet => (f64::NAN, verlet_p, verlet_g, verlet_p),
            Integrator::ImplicitEuler | Integrator::Bdf2 => {
                (f64::NAN, f64::INFINITY, f64::INFINITY, f64::INFINITY)
            }
        };
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            i.name(),
            f,
            o.diverged_at.is_none(),
            o.diverged_at
                .map_or(String::from("survived 60"), |t| format!("{t}")),
            o.contact_at.unwrap_or(f64::NAN),
            o.quantity,
            o.max_strain,
            sigma(*f),
            pred_t,
            pred_lim,
            g_lim,
            lin
        );
    }
    write_csv(dir, "cloth_stability.csv", &csv, &mut rows);

    let largest_survivor = |i: Integrator| {
        FACTORS
            .iter()
            .copied()
            .filter(|&f| find(i, f).diverged_at.is_none())
            .fold(0.0, f64::max)
    };
    let first_failure = |i: Integrator| {
        FACTORS
            .iter()
            .copied()
            .find(|&f| find(i, f).diverged_at.is_some())
            .unwrap_or(f64::INFINITY)
    };
    // Symplectic Euler and velocity Verlet: the measured limit brackets the power-iteration
    // prediction and is above the Gershgorin one (neither fitted).
    for (i, who, lim_p, lim_g) in [
        (Integrator::SymplecticEuler, "symplectic", symp_p, symp_g),
        (Integrator::Verlet, "verlet", verlet_p, verlet_g),
    ] {
        let (ok, bad) = (largest_survivor(i), first_failure(i));
        rows.record(
            format!("{who}: predicted limit k factor (h w_max < ..)"),
            lim_p,
        );
        rows.check(
            format!("{who}: largest surviving k factor >= Gershgorin limit"),
            ok,
            lim_g,
            Check::AtLeast,
        )
        .closed_form();
        rows.check(
            format!("{who}: largest surviving k factor <= power-iteration limit"),
            ok,
            lim_p,
            Check::AtMost,
        )
        .closed_form();
        rows.check(
            format!("{who}: first diverging k factor >= power-iteration limit"),
            bad,
            lim_p,
            Check::AtLeast,
        )
        .closed_form();
    }
    // Explicit Euler.
    rows.check(
        "explicit: linear stability limit factor (h w^2 < c/m)",
        expl_lin,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    let (e_ok, e_bad) = (
        largest_survivor(Integrator::ExplicitEuler),
        first_failure(Integrator::ExplicitEuler),
    );
    rows.check(
        "explicit: largest k factor surviving 60 s <= predicted",
        e_ok,
        expl_clip,
        Check::AtMost,
    )
    .fitted("ln B on the x10 run");
    rows.check(
        "explicit: first k factor diverging in 60 s >= predicted",
        e_bad,
        expl_clip,
        Check::AtLeast,
    )
    .fitted("ln B on the x10 run");
    for f in [5.0, 20.0, 30.0, 50.0] {
        let o = find(Integrator::ExplicitEuler, f);
        let ratio = match (o.diverged_at, o.contact_at) {
            (Some(t), Some(c)) => (t - c) / (ln_b / sigma(f)),
            _ => f64::NAN,
        };
        rows.check(
            format!("explicit x{f}: (t_div - t_contact) measured/predicted"),
            ratio,
            1.0,
            Check::Abs(0.5),
        )
        .fitted("ln B on the x10 run");
    }
    let t30 = find(Integrator::ExplicitEuler, 30.0).diverged_at;
    let t50 = find(Integrator::ExplicitEuler, 50.0).diverged_at;
    rows.check(
        "explicit x30: time to divergence [s]",
        t30.unwrap_or(CLIP),
        CLIP,
        Check::AtMost,
    )
    .report();
    rows.check(
        "explicit x50: time to divergence [s]",
        t50.unwrap_or(CLIP),
        t30.unwrap_or(CLIP),
        Check::AtMost,
    )
    .report();
    for i in [Integrator::ImplicitEuler, Integrator::Bdf2] {
        rows.check(
            format!("{}: largest surviving k factor", i.name()),
            largest_survivor(i),
            5000.0,
            Check::AtLeast,
        )
        .regression();
    }
    rows
}

/// RMS over particles of the position difference.
fn rms_diff(a: &[Vec3], b: &[Vec3]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length_squared())
        .sum();
    (s / a.len() as f64).sqrt()
}

/// Runs the hanging cloth for `SAMPLES * SAMPLE_STEPS` report steps at `h = REPORT_H / d` and
/// returns the positions at every sample time, the wall time, and the work: spring passes
/// (one force pass, one Jacobian assembly or one conjugate-gradient product is one pass over
/// the springs), the dominant, machine-independent part of the cost.
const SAMPLES: usize = 10;
const SAMPLE_STEPS: usize = 60;
struct Sampled {
    traj: Vec<Vec<Vec3>>,
    wall_ms: f64,
    spring_passes: u64,
}
fn sampled(integrator: Integrator, d: usize) -> Sampled {
    let mut sys = hanging(integrator, 1.0);
    let h = REPORT_H / d as f64;
    let mut traj = Vec::with_capacity(SAMPLES);
    let mut spring_passes = 0u64;
    let t0 = Instant::now();
    for _ in 0..SAMPLES {
        for _ in 0..SAMPLE_STEPS * d {
            let st = sys.step(h).expect("hanging cloth stays finite");
            spring_passes += if integrator.is_implicit() {
                2 + u64::from(st.cg_iterations)
            } else {
                1
            };
        }
        traj.push(sys.positions().to_vec());
    }
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    Sampled {
        traj,
        wall_ms,
        spring_passes,
    }
}

fn traj_error(a: &[Vec<Vec3>], b: &[Vec<Vec3>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| rms_diff(x, y))
        .fold(0.0, f64::max)
}

/// Least-squares slope of `ln y` against `ln x`.
fn log_slope(pts: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = pts.iter().map(|p| (p.0.ln(), p.1.ln())).collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    num / den
}

/// The work-precision chart of every integrator on the hanging report cloth (damped, k x1),
/// against a converged reference: velocity Verlet (second order) at h/256, its own error
/// estimated from h/128 (for order 2 the h/256 run's error is about a third of that
/// difference). The same range of
/// steps h = 0.0166 / d, d = 1 .. 16, for every method; the observed order is the log-log
/// slope. At the report's step the best second-order method must have at least 10x less
/// error than the best first-order one at no more than 1.5x its work (spring passes, counted;
/// wall times are figures, on a shared machine).
fn accuracy(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let reference = sampled(Integrator::Verlet, 256).traj;
    let ref_half = sampled(Integrator::Verlet, 128).traj;
    let ref_err = traj_error(&ref_half, &reference);
    let mut csv = String::from("integrator,order,h,steps,wall_ms,spring_passes,error\n");
    let divs = [1usize, 2, 4, 8, 16];
    let mut smallest: f64 = f64::INFINITY;
    // Per integrator: (error, spring passes, wall ms) at the report's step.
    let mut at_report: Vec<(Integrator, f64, u64, f64)> = Vec::new();
    for integrator in Integrator::ALL {
        let mut pts = Vec::new();
        for &d in &divs {
            let run = sampled(integrator, d);
            let e = traj_error(&run.traj, &reference);
            smallest = smallest.min(e);
            let h = REPORT_H / d as f64;
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{}",
                integrator.name(),
                integrator.order(),
                h,
                SAMPLES * SAMPLE_STEPS * d,
                run.wall_ms,
                run.spring_passes,
                e
            );
            if d == 1 {
                at_report.push((integrator, e, run.spring_passes, run.wall_ms));
            }
            pts.push((h, e));
        }
        let order = f64::from(integrator.order());
        rows.check(
            format!("{}: observed order", integrator.name()),
            log_slope(&pts),
            order,
            Check::Abs(if order == 1.0 { 0.1 } else { 0.2 }),
        )
        .converged("Verlet at h/256");
    }
    let _ = writeln!(csv, "reference_verlet_h/128_vs_h/256,,,,,,{ref_err}");
    write_csv(dir, "cloth_accuracy.csv", &csv, &mut rows);
    rows.check(
        "reference error estimate (Verlet h/128 vs h/256)",
        ref_err,
        smallest / 3.0,
        Check::AtMost,
    )
    .converged("h/256");
    // The front: the best first-order point at the report's step against the best
    // second-order one at the same step within 1.5x its work.
    let best = |order: u32, max_work: u64| {
        at_report
            .iter()
            .filter(|r| r.0.order() == order && r.2 <= max_work)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .copied()
    };
    let first = best(1, u64::MAX).expect("first-order methods ran");
    let budget = first.2 + first.2 / 2;
    let second = best(2, budget);
    rows.record(
        format!(
            "best first order at h = 0.0166: {} error [m]",
            first.0.name()
        ),
        first.1,
    );
    match second {
        Some(s) => {
            rows.record(
                format!(
                    "best second order at h = 0.0166 within 1.5x work: {} error [m]",
                    s.0.name()
                ),
                s.1,
            );
            rows.check(
                format!(
                    "error, best first order ({}) / best second order ({}) at h = 0.0166",
                    first.0.name(),
                    s.0.name()
                ),
                first.1 / s.1,
                10.0,
                Check::AtLeast,
            )
            .converged("Verlet at h/256");
            rows.check(
                format!("work (spring passes), {} / {}", s.0.name(), first.0.name()),
                s.2 as f64 / first.2 as f64,
                1.5,
                Check::AtMost,
            )
            .regression();
            rows.record(
                format!(
                    "wall time, {} / {} (one run, figure)",
                    s.0.name(),
                    first.0.name()
                ),
                s.3 / first.3,
            );
        }
        None => {
            rows.check_true(
                "a second-order method within 1.5x the best first-order work",
                false,
            )
            .closed_form();
        }
    }
    rows
}

/// The second-order methods' observed order, cheaply (for the mutation test): the hanging
/// report cloth over the same 10 s, h = 0.0166 / d for d = 1, 2, 4, against Verlet at h/64
/// (its own error estimated from h/32 and held below a third of the smallest error).
fn order_second(_: &Path) -> Rows {
    short_orders(&[Integrator::Verlet, Integrator::Bdf2], 0.2)
}

/// The first-order methods' observed order, cheaply (for the mutation test), as
/// [`order_second`]: explicit, symplectic and implicit Euler at h = 0.0166 / d, d = 1, 2, 4,
/// slope 1 within the 0.1 of `cloth/accuracy` (stated before the run on this shorter range).
fn order_first(_: &Path) -> Rows {
    short_orders(
        &[
            Integrator::ExplicitEuler,
            Integrator::SymplecticEuler,
            Integrator::ImplicitEuler,
        ],
        0.1,
    )
}

fn short_orders(methods: &[Integrator], tol: f64) -> Rows {
    let mut rows = Rows::default();
    let reference = sampled(Integrator::Verlet, 64).traj;
    let ref_err = traj_error(&sampled(Integrator::Verlet, 32).traj, &reference);
    let mut smallest = f64::INFINITY;
    for &integrator in methods {
        let pts: Vec<(f64, f64)> = [1usize, 2, 4]
            .iter()
            .map(|&d| {
                let e = traj_error(&sampled(integrator, d).traj, &reference);
                smallest = smallest.min(e);
                (REPORT_H / d as f64, e)
            })
            .collect();
        rows.check(
            format!("{}: observed order (h/1 .. h/4)", integrator.name()),
            log_slope(&pts),
            f64::from(integrator.order()),
            Check::Abs(tol),
        )
        .converged("Verlet at h/64");
    }
    rows.check(
        "reference error estimate (Verlet h/32 vs h/64)",
        ref_err,
        smallest / 3.0,
        Check::AtMost,
    )
    .converged("h/64");
    rows
}

fn cuboid(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let h = REPORT_H;
    let mut csv = String::from(
        "integrator,sim_time,max_penetration,kinetic_energy,kinetic_energy_at_contact,\
         centre_height,max_strain\n",
    );
    for (integrator, t_end) in [
        (Integrator::ExplicitEuler, CLIP),
        (Integrator::SymplecticEuler, 600.0),
        (Integrator::ImplicitEuler, 600.0),
        (Integrator::Verlet, 600.0),
        (Integrator::Bdf2, 600.0),
    ] {
        let mut sys = report_scene(integrator, 1.0);
        let steps = (t_end / h).round() as u64;
        let mut pen: f64 = 0.0;
        let mut ke_contact = f64::NAN;
        let mut ok = true;
        // Depth before projection against the step-travel bound, over the first 60 s (the
        // fall and the impact; the bound costs a pass over the springs).
        let (mut pre_ratio, mut pre_depth) = (0.0f64, 0.0f64);
        // The springs' and triangles' deepest points inside the box, sampled.
        let mut mesh = MeshDepths::default();
        let aabb = match report_cuboid() {
            Obstacle::Cuboid(c) => c.aabb,
            _ => unreachable!("the report's obstacle is a cuboid"),
        };
        for k in 0..steps {
            let bound = if (k as f64) * h < CLIP {
                step_travel_bound(&sys, h)
            } else {
                f64::INFINITY
            };
            match sys.step(h) {
                Ok(s) => {
                    if s.contacts > 0 && ke_contact.is_nan() {
                        ke_contact = sys.kinetic_energy();
                    }
                    pre_depth = pre_depth.max(s.max_contact_depth);
                    pre_ratio = pre_ratio.max(s.max_contact_depth / bound);
                }
                Err(_) => {
                    ok = false;
                    break;
                }
            }
            pen = pen.max(max_penetration(&sys));
            // Every 10th step over the fall and the drape (60 s), every 60th after it.
            let every = if (k as f64) * h < CLIP { 10 } else { 60 };
            if k % every == every - 1 || k + 1 == steps {
                mesh.worst(&mesh_depths(
                    &aabb,
                    sys.positions(),
                    sys.springs(),
                    sys.triangles(),
                ));
            }
        }
        // The particle at the middle of the cloth, (10, 10).
        let centre = sys.positions()[10 * 21 + 10];
        let ke = sys.kinetic_energy();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            integrator.name(),
            t_end,
            pen,
            ke,
            ke_contact,
            centre.y,
            sys.max_strain()
        );
        let name = integrator.name();
        rows.check_true(format!("{name}: no divergence in {t_end} s"), ok)
            .closed_form();
        // Every particle lies on or outside the box after the collision pass (the pass puts
        // it there, so that is no check); what the particle-only collision allows is edges
        // and faces cutting the box's edges and corners, bounded by geometry (mesh_depth.rs):
        // a spring of length L by L / (2 sqrt 2), a triangle by sqrt(2/3) times its
        // circumradius.
        rows.record(
            format!("{name}: deepest particle before projection [m]"),
            pre_depth,
        );
        rows.record(
            format!("{name}: deepest spring point inside the box, sampled [m]"),
            mesh.edge,
        );
        rows.check(
            format!("{name}: spring depth inside the box / (L / 2 sqrt 2), worst"),
            mesh.edge_ratio,
            1.0,
            Check::AtMost,
        )
        .closed_form();
        rows.record(
            format!("{name}: deepest triangle point inside the box, sampled [m]"),
            mesh.face,
        );
        rows.check(
            format!("{name}: triangle depth inside the box / (sqrt(2/3) circumradius), worst"),
            mesh.face_ratio,
            1.0,
            Check::AtMost,
        )
        .closed_form();
        if !integrator.is_implicit() {
            // Explicit steps move a particle by h v (Verlet: h v_{n+1/2} = h (v + h a / 2))
            // with v, a bounded by the state before the step; the implicit methods' v_new
            // solves a linear system, so the bound does not hold.
            rows.check(
                format!("{name}: depth before projection / step travel bound (first 60 s)"),
                pre_ratio,
                1.0,
                Check::AtMost,
            )
            .closed_form();
        }
        if t_end > CLIP {
            rows.check(
                format!("{name}: final KE / KE at contact"),
                ke / ke_contact,
                1e-3,
                Check::AtMost,
            )
            .regression();
            // The centre particle sits on the top face (y = 4) by the projection itself, so its
            // height is a figure, not a check.
            rows.record(format!("{name}: centre particle height [m]"), centre.y);
        }
    }
    write_csv(dir, "cloth_cuboid.csv", &csv, &mut rows);
    rows
}

fn strain(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let h = REPORT_H;
    let mut csv =
        String::from("integrator,k_factor,max_strain_60s,strain_at_60s,strain_at_end,diverged\n");
    for f in [1.0, 30.0] {
        let mut finals = Vec::new();
        for integrator in Integrator::ALL {
            let mut sys = hanging(integrator, f);
            let clip = run_clip(&mut sys, h, CLIP);
            let at_clip = sys.max_strain();
            // 600 s: long enough to settle (300 s is not: strains still differ by 2e-4).
            let t_long = 600.0;
            let rest = run_clip(&mut sys, h, t_long - CLIP);
            let diverged = clip.diverged_at.or(rest.diverged_at.map(|t| t + CLIP));
            let at_end = if diverged.is_some() {
                f64::NAN
            } else {
                sys.max_strain()
            };
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{}",
                integrator.name(),
                f,
                clip.max_strain,
                at_clip,
                at_end,
                diverged.map_or(String::new(), |t| format!("{t}"))
            );
            let name = integrator.name();
            if integrator == Integrator::ExplicitEuler {
                // Explicit Euler is linearly unstable here (h w^2 > c/m): it must diverge.
                rows.check_true(
                    format!("{name} x{f}: diverges within 600 s (h w^2 > c/m)"),
                    diverged.is_some(),
                )
                .closed_form();
                rows.check(
                    format!("{name} x{f}: time to divergence [s]"),
                    diverged.unwrap_or(f64::NAN),
                    600.0,
                    Check::AtMost,
                )
                .closed_form();
            } else {
                // Below the power-iteration limit (x1408 for symplectic Euler; implicit Euler
                // has none) the run must not diverge; the largest strain is a figure (the
                // divergence threshold is 100, so "strain <= 100" would only restate it).
                rows.check_true(
                    format!("{name} x{f}: no divergence in 600 s (below the stability limit)"),
                    diverged.is_none(),
                )
                .closed_form();
                rows.record(
                    format!("{name} x{f}: largest strain in 60 s"),
                    clip.max_strain,
                );
                rows.check_true(
                    format!("{name} x{f}: most strained spring ends at a pinned corner"),
                    diverged.is_none() && worst_spring_at_pin(&sys),
                )
                .regression();
                finals.push(at_end);
            }
        }
        // Every stable integrator settles on the same static drape (symplectic Euler's).
        for (k, other) in [
            (1, Integrator::ImplicitEuler),
            (2, Integrator::Verlet),
            (3, Integrator::Bdf2),
        ] {
            rows.check(
                format!("x{f}: static strain, symplectic vs {}", other.name()),
                finals[0],
                finals[k],
                Check::Rel(1e-4),
            )
            .oracle();
        }
    }
    write_csv(dir, "cloth_strain.csv", &csv, &mut rows);
    rows
}

/// A bound on how far any free particle can move in the next symplectic, explicit or Verlet
/// step of length `h`: `h (|v| + h |a|)`, with `|a| <= |g| + (c |v| + sum_springs k |l - l0|) / m` at the
/// current state (the spring sum over the springs at the particle). A particle outside every
/// obstacle at the step's start cannot be deeper than this before the collision pass.
fn step_travel_bound(sys: &SpringSystem, h: f64) -> f64 {
    let (x, v, m) = (sys.positions(), sys.velocities(), sys.masses());
    let mut force = vec![0.0; x.len()];
    for (s, &[a, b]) in sys.springs().iter().enumerate() {
        let (a, b) = (a as usize, b as usize);
        let f = sys.stiffnesses()[s] * ((x[a] - x[b]).length() - sys.rest_lengths()[s]).abs();
        force[a] += f;
        force[b] += f;
    }
    let (g, c) = (sys.config().gravity.length(), sys.config().damping);
    (0..x.len())
        .filter(|&i| sys.is_pinned(i) == Some(false))
        .map(|i| {
            let speed = v[i].length();
            h * (speed + h * (g + (c * speed + force[i]) / m[i]))
        })
        .fold(0.0, f64::max)
}

/// A 9×9 cloth (0.8 m square, 10 g particles, k = 20 N/m) dropped from 0.1 m onto a 0.4 m
/// cube under full gravity, symplectic Euler at h = 1/600 for 2 s. A step moves a particle by
/// `h v_new`, so none can enter the cube deeper than [`step_travel_bound`] before the collision
/// pass (the depth before projection, `StepStats::max_contact_depth`). The cloth's edges hang
/// over the cube's edges: a particle-only collision lets springs and triangles cut the cube's
/// edges and corners, by at most `L / (2 sqrt 2)` for a spring of length `L` and
/// `sqrt(2/3)` times the circumradius for a triangle while every particle is outside (`mesh_depth.rs`); both are
/// checked after every step, the depths recorded.
fn cuboid_contact(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h, g) = (1.0 / 600.0, 9.81);
    let cube = Cuboid::new(Vec3::ZERO, Vec3::splat(0.2), 0.5);
    let mut b = ClothBuilder::grid(
        9,
        9,
        Vec3::new(-0.4, 0.3, -0.4),
        Vec3::new(0.8, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 0.8),
    )
    .obstacle(Obstacle::Cuboid(cube));
    b.particle_mass = 0.01;
    b.structural_stiffness = 20.0;
    b.shear_stiffness = Some(20.0);
    b.config = SystemConfig {
        gravity: Vec3::new(0.0, -g, 0.0),
        damping: 0.001,
        ..SystemConfig::default()
    };
    let mut sys = b.build().expect("valid cloth");
    let (mut worst_ratio, mut worst_pre, mut inside_after, mut contacts) =
        (0.0f64, 0.0f64, 0.0f64, 0u64);
    let mut mesh = MeshDepths::default();
    let mut ok = true;
    for _ in 0..1200 {
        let bound = step_travel_bound(&sys, h);
        match sys.step(h) {
            Ok(st) => {
                contacts += u64::from(st.contacts);
                worst_pre = worst_pre.max(st.max_contact_depth);
                worst_ratio = worst_ratio.max(st.max_contact_depth / bound);
                inside_after = inside_after.max(max_penetration(&sys));
                mesh.worst(&mesh_depths(
                    &cube.aabb,
                    sys.positions(),
                    sys.springs(),
                    sys.triangles(),
                ));
            }
            Err(_) => {
                ok = false;
                break;
            }
        }
    }
    rows.record("deepest particle before projection [m]", worst_pre);
    rows.check_true("no divergence in 2 s", ok).closed_form();
    rows.check(
        "contacts resolved over the run",
        contacts as f64,
        1.0,
        Check::AtLeast,
    )
    .closed_form();
    rows.check(
        "depth before projection / step travel bound, worst step",
        worst_ratio,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    // The collision pass moves every particle it finds inside onto the surface, so this is a
    // figure (it is 0 unless the pass misses a particle); cloth/cuboid_rest checks the pass.
    rows.record(
        "max particle depth after the collision pass [m]",
        inside_after,
    );
    rows.record("deepest spring point inside the cube [m]", mesh.edge);
    rows.check(
        "spring depth inside the cube / (L / 2 sqrt 2), worst step",
        mesh.edge_ratio,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows.record("deepest triangle point inside the cube [m]", mesh.face);
    rows.check(
        "triangle depth inside the cube / (sqrt(2/3) circumradius), worst step",
        mesh.face_ratio,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows
}

/// The depth before projection against its prediction: a 9×9 cloth (0.3 m square, 10 g
/// particles, k = 20 N/m, c = 0.001 N s/m, random in-plane velocities up to 0.1 m/s) dropped
/// flat from 0.05 m onto the top face of a 0.4 m cube (mu = 0.5), h = 1/600, 1 s. Every
/// particle lands on the face in the same step; from then on every spring lies in the face's
/// plane, so the vertical force on each particle is its weight alone and, with the collision
/// pass leaving `v_y = 0`, each step lets every particle in by (from the update formulas, not
/// the run): symplectic Euler `h^2 g`; explicit Euler `h^2 g` every second step (its position
/// moves with the old velocity, 0 right after a contact); velocity Verlet `h^2 g / 2` (the
/// half kick); implicit Euler and BDF2 (restarted to backward Euler after each contact)
/// `h^2 g / (1 + h c / m)` (the vertical rows of the linear system decouple: uniform vertical
/// motion does not change horizontal springs). Checked over the last 0.5 s: the deepest
/// particle per step, its largest and smallest value, and every particle in contact on each
/// step with a contact. A pass that left particles inside (they sink on), kept their normal
/// velocity, or projected to another face fails.
fn cuboid_rest(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h, g, m, c) = (1.0 / 600.0, 9.81, 0.01, 0.001);
    let cube = Cuboid::new(Vec3::ZERO, Vec3::splat(0.2), 0.5);
    for integrator in Integrator::ALL {
        let mut b = ClothBuilder::grid(
            9,
            9,
            Vec3::new(-0.15, 0.25, -0.15),
            Vec3::new(0.3, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 0.3),
        )
        .obstacle(Obstacle::Cuboid(cube));
        b.particle_mass = m;
        b.structural_stiffness = 20.0;
        b.shear_stiffness = Some(20.0);
        b.config = SystemConfig {
            gravity: Vec3::new(0.0, -g, 0.0),
            damping: c,
            integrator,
            ..SystemConfig::default()
        };
        let mut sys = b.build().expect("valid cloth");
        let mut rng = vsim_math::SplitMix64::new(81);
        for i in 0..81 {
            let v = rng.uniform_vec(Vec3::splat(-0.1), Vec3::splat(0.1));
            sys.set_velocity(i, Vec3::new(v.x, 0.0, v.z))
                .expect("a free particle");
        }
        let predicted = match integrator {
            Integrator::ExplicitEuler | Integrator::SymplecticEuler => h * h * g,
            Integrator::Verlet => 0.5 * h * h * g,
            Integrator::ImplicitEuler | Integrator::Bdf2 => h * h * g / (1.0 + h * c / m),
        };
        let (mut hi, mut lo, mut all_in, mut contact_steps) = (0.0f64, f64::INFINITY, true, 0u32);
        let mut ok = true;
        for k in 0..600 {
            let Ok(st) = sys.step(h) else {
                ok = false;
                break;
            };
            if k >= 300 && st.contacts > 0 {
                contact_steps += 1;
                hi = hi.max(st.max_contact_depth);
                lo = lo.min(st.max_contact_depth);
                all_in &= st.contacts == 81;
            }
        }
        let name = integrator.name();
        rows.check_true(format!("{name}: no divergence in 1 s"), ok)
            .closed_form();
        // The implicit methods solve by CG to 1e-10 of the right-hand side.
        let tol = if integrator.is_implicit() { 1e-6 } else { 1e-9 };
        rows.check(
            format!("{name}: largest depth before projection, last 0.5 s [m]"),
            hi,
            predicted,
            Check::Rel(tol),
        )
        .closed_form();
        rows.check(
            format!("{name}: smallest depth before projection, last 0.5 s [m]"),
            lo,
            predicted,
            Check::Rel(tol),
        )
        .closed_form();
        rows.check_true(
            format!("{name}: all 81 particles in contact on each contact step"),
            all_in && contact_steps > 0,
        )
        .closed_form();
        rows.check(
            format!("{name}: steps with contacts in the last 300"),
            f64::from(contact_steps),
            if integrator == Integrator::ExplicitEuler {
                150.0
            } else {
                300.0
            },
            Check::Exact,
        )
        .closed_form();
    }
    rows
}

/// A column of 10 particles (0.1 kg, 0.1 m apart) hung from a pin by springs of k = 100 N/m
/// under gravity 9.81, damped (c = 0.5 N s/m per particle) to rest over 30 s at h = 0.01. The
/// static solution is independent of any integrator: spring j carries the weight of the
/// particles below it, `T_j = (n - j) m g`, and stretches by `T_j / k`, so particle i hangs at
/// `y_i = -sum_{j <= i} (l0 + T_j / k)`.
fn spring_column(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (n, m, l0, k, g, c) = (10usize, 0.1, 0.1, 100.0, 9.81, 0.5);
    let mut y_static = vec![0.0; n];
    for i in 1..n {
        let tension = (n - i) as f64 * m * g;
        y_static[i] = y_static[i - 1] - (l0 + tension / k);
    }
    for integrator in [Integrator::SymplecticEuler, Integrator::ImplicitEuler] {
        let particles: Vec<Particle> = (0..n)
            .map(|i| {
                let x = Vec3::new(0.0, -(i as f64) * l0, 0.0);
                if i == 0 {
                    Particle::pinned(x, m)
                } else {
                    Particle::new(x, m)
                }
            })
            .collect();
        let springs: Vec<Spring> = (1..n as u32)
            .map(|i| Spring {
                a: i - 1,
                b: i,
                rest_length: l0,
                stiffness: k,
                damping: 0.0,
            })
            .collect();
        let config = SystemConfig {
            gravity: Vec3::new(0.0, -g, 0.0),
            damping: c,
            integrator,
            ..SystemConfig::default()
        };
        let mut sys = SpringSystem::new(&particles, &springs, config).expect("valid column");
        let ok = (0..3000).all(|_| sys.step(0.01).is_ok());
        let err = sys
            .positions()
            .iter()
            .zip(&y_static)
            .map(|(p, y)| (p.y - y).abs() + p.x.abs() + p.z.abs())
            .fold(0.0, f64::max);
        let name = integrator.name();
        rows.check_true(format!("{name}: no divergence in 30 s"), ok)
            .closed_form();
        rows.check(
            format!("{name}: max |x - x_static| at rest [m]"),
            if ok { err } else { f64::NAN },
            0.0,
            Check::Abs(1e-9),
        )
        .closed_form();
    }
    rows
}

/// Energy of the undamped hanging cloth (the report's cloth hung by two corners, k x1, c = 0)
/// over the 60 s clip at h = 0.0166, per integrator, against the integrators' closed-form
/// energy behaviour on a linear(ised) spring system: explicit Euler multiplies every mode's
/// energy by `1 + h^2 w^2` per step (the energy never falls), symplectic Euler and velocity
/// Verlet conserve a modified energy (the error stays bounded: no growth between the two
/// halves of the run, and no drift of the mean), implicit Euler divides it by `1 + h^2 w^2`
/// (the energy never rises), and BDF2 multiplies it by `|xi|^2 = 1 - (h w)^4/2 + ..`, always
/// closer to 1 than implicit Euler's factor, so it loses less per second at equal step.
fn energy(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let h = REPORT_H;
    // Energy lost per second over the clip, per implicit method.
    let mut loss = Vec::new();
    for integrator in Integrator::ALL {
        let mut sys = hanging_damped(integrator, 1.0, 0.0);
        let e0 = sys.total_energy();
        let (mut rises, mut falls, mut prev) = (0u32, 0u32, e0);
        let (mut dev1, mut dev2): (f64, f64) = (0.0, 0.0);
        let (mut mean1, mut mean2, mut ke_max) = (0.0, 0.0, 0.0f64);
        let steps = (CLIP / h).round() as usize;
        let mut ok = true;
        for k in 0..steps {
            if sys.step(h).is_err() {
                ok = false;
                break;
            }
            let e = sys.total_energy();
            ke_max = ke_max.max(sys.kinetic_energy());
            // Changes below rounding of the total are neither.
            if e > prev + 1e-12 * prev.abs() {
                rises += 1;
            }
            if e < prev - 1e-12 * prev.abs() {
                falls += 1;
            }
            prev = e;
            if k < steps / 2 {
                dev1 = dev1.max((e - e0).abs());
                mean1 += e / (steps / 2) as f64;
            } else {
                dev2 = dev2.max((e - e0).abs());
                mean2 += e / (steps - steps / 2) as f64;
            }
        }
        let name = integrator.name();
        rows.check_true(format!("{name}: no divergence in 60 s"), ok)
            .closed_form();
        rows.record(format!("{name}: (E(60 s) - E0) / E0"), (prev - e0) / e0);
        match integrator {
            Integrator::ExplicitEuler => rows
                .check(
                    format!("{name}: steps in which the energy fell"),
                    f64::from(falls),
                    0.0,
                    Check::Exact,
                )
                .closed_form(),
            Integrator::SymplecticEuler | Integrator::Verlet => {
                rows.check(
                    format!("{name}: max |E - E0|, second half / first half"),
                    dev2 / dev1,
                    1.0,
                    Check::Abs(0.25),
                )
                .closed_form();
                if integrator == Integrator::Verlet {
                    // Drift: the mean energy of the second half against the first, relative
                    // to the energy in motion (the largest kinetic energy of the clip).
                    rows.record(
                        format!("{name}: max |E - E0| / max KE"),
                        dev2.max(dev1) / ke_max,
                    );
                    rows.check(
                        format!("{name}: |mean E second half - first half| / max KE"),
                        (mean2 - mean1).abs() / ke_max,
                        1e-3,
                        Check::AtMost,
                    )
                    .conserved();
                }
            }
            Integrator::ImplicitEuler | Integrator::Bdf2 => {
                loss.push((integrator, (e0 - prev) / CLIP));
                if integrator == Integrator::ImplicitEuler {
                    rows.check(
                        format!("{name}: steps in which the energy rose"),
                        f64::from(rises),
                        0.0,
                        Check::Exact,
                    )
                    .closed_form();
                }
                rows.record(
                    format!("{name}: energy lost per second [J/s]"),
                    (e0 - prev) / CLIP,
                );
            }
        }
    }
    if let [(_, be), (_, bdf2)] = loss[..] {
        rows.check(
            "bdf2: energy lost per second, > 0 (A-stable, damped)",
            bdf2,
            0.0,
            Check::AtLeast,
        )
        .closed_form();
        rows.check(
            "energy lost per second at h = 0.0166, bdf2 / implicit_euler",
            bdf2 / be,
            1.0,
            Check::AtMost,
        )
        .closed_form();
    }
    rows
}

/// A cloth draped on a sphere against its static equilibrium, not another integrator: an
/// 11×11 cloth (1 m square, 10 g particles, k = 20 N/m, damping 0.05 N s/m) dropped centred
/// onto a sphere of radius 0.3 (friction 0.5) under full gravity, symplectic Euler at
/// h = 1/600 for 10 s. At rest the net static force (gravity + springs, from the positions
/// alone) vanishes on every free particle, presses every particle on the sphere into it
/// (`F·n <= 0`) within Coulomb's cone (`|F_t| <= mu |F·n|`), and the drape keeps the problem's
/// mirror symmetry `x -> -x`.
fn sphere_drape(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h, g, radius) = (1.0 / 600.0, 9.81, 0.3);
    let ball = vsim_math::Sphere::new(Vec3::ZERO, radius);
    let mut b = ClothBuilder::grid(
        11,
        11,
        Vec3::new(-0.5, 0.35, -0.5),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )
    .obstacle(Obstacle::Sphere {
        sphere: ball,
        friction: 0.5,
    });
    b.particle_mass = 0.01;
    b.structural_stiffness = 20.0;
    b.shear_stiffness = Some(20.0);
    b.config = SystemConfig {
        gravity: Vec3::new(0.0, -g, 0.0),
        damping: 0.05,
        ..SystemConfig::default()
    };
    let mut sys = b.build().expect("valid cloth");
    let ok = (0..6000).all(|_| sys.step(h).is_ok());
    rows.check_true("no divergence in 10 s", ok).closed_form();
    if !ok {
        return rows;
    }
    let p = sys.positions();
    // Mirror symmetry x -> -x: particle (i, j) against (10 - i, j).
    let mut asym: f64 = 0.0;
    for j in 0..11 {
        for i in 0..11 {
            let (a, c) = (p[j * 11 + i], p[j * 11 + 10 - i]);
            asym = asym.max((a.x + c.x).abs() + (a.y - c.y).abs() + (a.z - c.z).abs());
        }
    }
    let on = p
        .iter()
        .filter(|x| (x.length() - radius).abs() < 1e-9)
        .count();
    // Net static force per particle: gravity + springs.
    let mut f: Vec<Vec3> = sys
        .masses()
        .iter()
        .map(|m| Vec3::new(0.0, -g, 0.0) * *m)
        .collect();
    for (s, &[a, c]) in sys.springs().iter().enumerate() {
        let (a, c) = (a as usize, c as usize);
        let d = p[a] - p[c];
        let l = d.length();
        let fs = sys.stiffnesses()[s] * (sys.rest_lengths()[s] - l) * d / l;
        f[a] += fs;
        f[c] -= fs;
    }
    let mg = 0.01 * g;
    let (mut free_res, mut cone, mut pull): (f64, f64, f64) = (0.0, 0.0, f64::NEG_INFINITY);
    for (x, fi) in p.iter().zip(&f) {
        if (x.length() - radius).abs() < 1e-9 {
            let n = *x / x.length();
            let fnn = fi.dot(n);
            pull = pull.max(fnn / mg);
            cone = cone.max((*fi - fnn * n).length() / (0.5 * (-fnn)).max(1e-300));
        } else {
            free_res = free_res.max(fi.length() / mg);
        }
    }
    rows.record("particles on the sphere at 10 s", on as f64);
    rows.record("kinetic energy at 10 s [J]", sys.kinetic_energy());
    rows.check(
        "mirror asymmetry x -> -x at 10 s [m]",
        asym,
        0.0,
        Check::Abs(1e-10),
    )
    .closed_form();
    rows.check(
        "free particles: max |net static force| / m g at 10 s",
        free_res,
        0.0,
        Check::Abs(1e-5),
    )
    .closed_form();
    rows.check(
        "particles on the sphere: max F·n / m g (pressed, not pulled)",
        pull,
        0.0,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "particles on the sphere: max |F_t| / (mu |F·n|)",
        cone,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows
}

/// A cloth pinned at its four corners draped over a frictionless sphere, run to rest, against
/// the static problem solved independently (`cloth_statics.rs`: an active-set Newton solve of
/// springs + gravity + non-negative normal forces, contact only on the surface). An 11×11
/// cloth (1 m square at y = 0.35, 10 g particles, structural and shear k = 20 N/m, damping
/// 0.05 N s/m, i.e. every mode decays at c/m = 5/s) over a sphere of radius 0.3 at the origin,
/// symplectic Euler at h = 1/600 for 10 s. At the fixed point of the step a particle on the
/// sphere is moved in by `h^2 lambda_i / m_i` before the collision pass moves it back, so the
/// depth before projection of the last step is checked against the static normal forces.
fn sphere_statics(_: &Path) -> Rows {
    use super::cloth_statics::Problem;
    let mut rows = Rows::default();
    let (h, g, radius, nu) = (1.0 / 600.0, 9.81, 0.3, 11usize);
    let ball = vsim_math::Sphere::new(Vec3::ZERO, radius);
    let corners = [0, nu - 1, nu * (nu - 1), nu * nu - 1];
    let mut b = ClothBuilder::grid(
        nu as u32,
        nu as u32,
        Vec3::new(-0.5, 0.35, -0.5),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )
    .pins(PinSet::Indices(corners.iter().map(|&i| i as u32).collect()))
    .obstacle(Obstacle::Sphere {
        sphere: ball,
        friction: 0.0,
    });
    b.particle_mass = 0.01;
    b.structural_stiffness = 20.0;
    b.shear_stiffness = Some(20.0);
    b.config = SystemConfig {
        gravity: Vec3::new(0.0, -g, 0.0),
        damping: 0.05,
        ..SystemConfig::default()
    };
    let mut sys = b.build().expect("valid cloth");
    let x0 = sys.positions().to_vec();
    let (mut worst_ratio, mut last_depth, mut ok) = (0.0f64, 0.0f64, true);
    for _ in 0..6000 {
        let bound = step_travel_bound(&sys, h);
        match sys.step(h) {
            Ok(st) => {
                worst_ratio = worst_ratio.max(st.max_contact_depth / bound);
                last_depth = st.max_contact_depth;
            }
            Err(_) => {
                ok = false;
                break;
            }
        }
    }
    rows.check_true("no divergence in 10 s", ok).closed_form();
    if !ok {
        return rows;
    }
    // The static problem from the input data alone, solved from the flat start.
    let n = x0.len();
    let pinned: Vec<bool> = (0..n).map(|i| corners.contains(&i)).collect();
    let springs: Vec<(usize, usize, f64, f64)> = sys
        .springs()
        .iter()
        .zip(sys.rest_lengths().iter().zip(sys.stiffnesses()))
        .map(|(&[a, c], (&l, &k))| (a as usize, c as usize, l, k))
        .collect();
    let problem = Problem {
        pinned: &pinned,
        mass: sys.masses(),
        springs: &springs,
        gravity: Vec3::new(0.0, -g, 0.0),
        centre: Vec3::ZERO,
        radius,
    };
    let over: Vec<bool> = x0
        .iter()
        .map(|p| p.x * p.x + p.z * p.z < radius * radius)
        .collect();
    let mg = 0.01 * g;
    let Some(st) = problem.solve(&x0, &over, 1e-13 * mg) else {
        rows.check_true("static solve converged", false).oracle();
        return rows;
    };
    rows.check(
        "static solve: KKT residual / m g",
        st.residual / mg,
        1e-12,
        Check::AtMost,
    )
    .oracle();
    let p = sys.positions();
    let err = p
        .iter()
        .zip(&st.x)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    rows.check(
        "max |x_run - x_static| at 10 s [m]",
        err,
        1e-9,
        Check::AtMost,
    )
    .oracle();
    let run_on: Vec<bool> = p
        .iter()
        .map(|x| (x.length() - radius).abs() < 1e-9)
        .collect();
    let mismatch = run_on
        .iter()
        .zip(&st.on_sphere)
        .filter(|(a, b)| a != b)
        .count();
    rows.record(
        "particles on the sphere (static solve)",
        st.on_sphere.iter().filter(|&&o| o).count() as f64,
    );
    rows.check(
        "particles on the sphere: run and static solve differ",
        mismatch as f64,
        0.0,
        Check::Exact,
    )
    .oracle();
    let depth_static = st
        .lambda
        .iter()
        .zip(sys.masses())
        .map(|(l, m)| h * h * l / m)
        .fold(0.0, f64::max);
    rows.check(
        "depth before projection, last step [m] (h² max lambda_i / m_i)",
        last_depth,
        depth_static,
        Check::Rel(1e-6),
    )
    .oracle();
    rows.check(
        "depth before projection / step travel bound, worst step",
        worst_ratio,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows
}
