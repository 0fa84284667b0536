//! Verification scenarios of the cloth (report §2, `vsim-springs`); see `mod.rs` for the
//! contract.
//!
//! - `cloth/stability_map`: the report's scene (cloth falling onto a cuboid) per integrator
//!   and stiffness factor ×1 .. ×5000 at h = 0.0166 over a 60 s clip: time to divergence
//!   against the linear-stability prediction from the largest eigenfrequency (power iteration,
//!   Gershgorin bound). CSV `cloth_stability.csv`.
//! - `cloth/accuracy`: the report's cloth hung by two corners; position error against a
//!   converged reference run (h/256) versus wall time, per integrator and h. CSV
//!   `cloth_accuracy.csv`.
//! - `cloth/cuboid`: the report's scene comes to rest on the cuboid with no particle inside.
//!   CSV `cloth_cuboid.csv`.
//! - `cloth/strain`: largest spring strain of the cloth hung by two corners, per integrator
//!   (Provot's super-elastic effect), and the static drape after 600 s. CSV `cloth_strain.csv`.

use super::{Check, Rows, Scenario};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;
use vsim_math::Vec3;
use vsim_springs::stability::{
    explicit_euler_growth_rate, explicit_euler_max_omega, gershgorin_omega_max,
    power_iteration_omega_max, stiffness_factor_limit, symplectic_euler_max_omega,
};
use vsim_springs::{
    ClothBuilder, Integrator, PinSet, REPORT_H, SpringError, SpringSystem, max_penetration,
    report_cuboid,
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
            name: "cloth/cuboid",
            run: cuboid,
        },
        Scenario {
            name: "cloth/strain",
            run: strain,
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
    let mut b = ClothBuilder::report()
        .integrator(integrator)
        .stiffness_factor(factor)
        .pins(PinSet::TwoCorners);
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
            Err(SpringError::Diverged { step, quantity, .. }) => {
                out.diverged_at = Some((step + 1) as f64 * h);
                out.quantity = quantity;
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
    rows.check(
        "w_max^2 at k x1, power iteration",
        w_p * w_p,
        w_g * w_g,
        Check::AtMost,
    )
    .closed_form();
    let symp_p = stiffness_factor_limit(w_p, symplectic_euler_max_omega(h, DAMPING_RATE));
    let symp_g = stiffness_factor_limit(w_g, symplectic_euler_max_omega(h, DAMPING_RATE));
    let expl_lin = stiffness_factor_limit(w_p, explicit_euler_max_omega(h, DAMPING_RATE));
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
            Integrator::ImplicitEuler => (f64::NAN, f64::INFINITY, f64::INFINITY, f64::INFINITY),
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
    // Symplectic Euler: measured limit brackets the power-iteration prediction and is above
    // the Gershgorin one.
    let (s_ok, s_bad) = (
        largest_survivor(Integrator::SymplecticEuler),
        first_failure(Integrator::SymplecticEuler),
    );
    rows.check(
        "symplectic: largest surviving k factor >= Gershgorin limit",
        s_ok,
        symp_g,
        Check::AtLeast,
    )
    .closed_form();
    rows.check(
        "symplectic: largest surviving k factor <= power-iteration limit",
        s_ok,
        symp_p,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "symplectic: first diverging k factor >= power-iteration limit",
        s_bad,
        symp_p,
        Check::AtLeast,
    )
    .closed_form();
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
    rows.check(
        "implicit: largest surviving k factor",
        largest_survivor(Integrator::ImplicitEuler),
        5000.0,
        Check::AtLeast,
    )
    .regression();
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
/// returns the positions at every sample time and the wall time.
const SAMPLES: usize = 10;
const SAMPLE_STEPS: usize = 60;
fn sampled(integrator: Integrator, d: usize) -> (Vec<Vec<Vec3>>, f64) {
    let mut sys = hanging(integrator, 1.0);
    let h = REPORT_H / d as f64;
    let mut out = Vec::with_capacity(SAMPLES);
    let t0 = Instant::now();
    for _ in 0..SAMPLES {
        for _ in 0..SAMPLE_STEPS * d {
            sys.step(h).expect("hanging cloth stays finite");
        }
        out.push(sys.positions().to_vec());
    }
    (out, t0.elapsed().as_secs_f64() * 1e3)
}

fn traj_error(a: &[Vec<Vec3>], b: &[Vec<Vec3>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| rms_diff(x, y))
        .fold(0.0, f64::max)
}

fn accuracy(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    // Reference: symplectic Euler at h/256; its own error estimated against h/128.
    let (reference, _) = sampled(Integrator::SymplecticEuler, 256);
    let (ref_half, _) = sampled(Integrator::SymplecticEuler, 128);
    let ref_err = traj_error(&ref_half, &reference);
    let mut csv = String::from("integrator,h,steps,wall_ms,error\n");
    let divs = [1usize, 2, 4, 8, 16];
    let mut smallest: f64 = f64::INFINITY;
    for integrator in Integrator::ALL {
        let mut pts = Vec::new();
        for &d in &divs {
            let (traj, wall) = sampled(integrator, d);
            let e = traj_error(&traj, &reference);
            smallest = smallest.min(e);
            let h = REPORT_H / d as f64;
            let _ = writeln!(
                csv,
                "{},{},{},{},{}",
                integrator.name(),
                h,
                SAMPLES * SAMPLE_STEPS * d,
                wall,
                e
            );
            pts.push((h.ln(), e.ln()));
        }
        // Least-squares slope of log error against log h: the observed order.
        let n = pts.len() as f64;
        let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let (mx, my) = (sx / n, sy / n);
        let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let den: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        rows.check(
            format!("{}: observed order", integrator.name()),
            num / den,
            1.0,
            Check::Abs(0.3),
        )
        .closed_form();
    }
    let _ = writeln!(csv, "reference_symplectic_h/128_vs_h/256,,,,{ref_err}");
    write_csv(dir, "cloth_accuracy.csv", &csv, &mut rows);
    rows.check(
        "reference error estimate (h/128 vs h/256)",
        ref_err,
        smallest / 3.0,
        Check::AtMost,
    )
    .converged("h/256");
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
    ] {
        let mut sys = report_scene(integrator, 1.0);
        let steps = (t_end / h).round() as u64;
        let mut pen: f64 = 0.0;
        let mut ke_contact = f64::NAN;
        let mut ok = true;
        for _ in 0..steps {
            match sys.step(h) {
                Ok(s) => {
                    if s.contacts > 0 && ke_contact.is_nan() {
                        ke_contact = sys.kinetic_energy();
                    }
                }
                Err(_) => {
                    ok = false;
                    break;
                }
            }
            pen = pen.max(max_penetration(&sys));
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
        rows.check(
            format!("{name}: max inside-depth over the run"),
            pen,
            0.0,
            Check::AtMost,
        )
        .closed_form();
        if t_end > CLIP {
            rows.check(
                format!("{name}: final KE / KE at contact"),
                ke / ke_contact,
                1e-3,
                Check::AtMost,
            )
            .regression();
            rows.check(
                format!("{name}: centre particle height (top face 4)"),
                centre.y,
                4.0,
                Check::Abs(1e-6),
            )
            .closed_form();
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
                rows.check(
                    format!("{name} x{f}: largest strain in 60 s (limit 100)"),
                    clip.max_strain,
                    100.0,
                    Check::AtMost,
                )
                .regression();
                rows.check_true(
                    format!("{name} x{f}: most strained spring ends at a pinned corner"),
                    diverged.is_none() && worst_spring_at_pin(&sys),
                )
                .regression();
                finals.push(at_end);
            }
        }
        // Symplectic and implicit Euler settle on the same static drape.
        rows.check(
            format!("x{f}: static strain, symplectic vs implicit"),
            finals[0],
            finals[1],
            Check::Rel(1e-4),
        )
        .oracle();
    }
    write_csv(dir, "cloth_strain.csv", &csv, &mut rows);
    rows
}
