//! The heavy-end ropes (1000x and 10^5x) and the two-ball chain: each remedy of
//! docs/physics.md#rope-remedies against stretch, cost and the energy lost beside a converged
//! reference.

use super::write_csv;
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_spook_solver::{RopeDesc, RopeMethod};
use vsim_testkit::scenes::rope::{heavy_end_rope, two_ball_chain};

struct MethodResult {
    swing_max: Real,
    swing_end_energy: Real,
    rest_max: Real,
    solves_per_step: Real,
    diverged_step: Option<u64>,
    /// Position of the heavy end after 10 s.
    end: Vec3,
    /// Steps in which the stabilisation limiter engaged (swing and rest runs).
    limited: u64,
}

/// The heavy-end rope of `n` particles, end `ratio` times a link's mass, released horizontal:
/// 10 s of swing at `h = 1/60` (stretch, energy change over the swing energy, linear solves a
/// step, end position), then the same rope hanging straight down for 5 s (stretch at rest).
fn run_method(n: usize, ratio: Real, method: RopeMethod) -> MethodResult {
    let h = 1.0 / 60.0;
    let mut desc = heavy_end_rope(n, ratio);
    desc.method = method;
    let mut rope = desc.build().expect("scene");
    let e0 = rope.potential_energy();
    let mut out = MethodResult {
        swing_max: 0.0,
        swing_end_energy: Real::NAN,
        rest_max: Real::NAN,
        solves_per_step: 0.0,
        diverged_step: None,
        end: Vec3::splat(Real::NAN),
        limited: 0,
    };
    let steps = 600; // 10 s of swing
    let mut solves = 0u64;
    let mut taken = 0u64;
    for _ in 0..steps {
        match rope.step(h) {
            Ok(s) => {
                out.swing_max = out.swing_max.max(s.max_rel_violation);
                let implicit = method.implicit_iterations > 0
                    || method.implicit_newton > 0
                    || method.implicit_midpoint > 0
                    || method.implicit_bdf2 > 0;
                let vel = if implicit { 0 } else { method.substeps };
                solves += u64::from(vel) + u64::from(s.newton_iterations);
                out.limited += u64::from(s.stabilisation_limited > 0);
                taken += 1;
            }
            Err(e) => {
                out.diverged_step = match e {
                    vsim_spook_solver::SpookError::Diverged(d) => Some(d.step),
                    _ => Some(0),
                };
                out.swing_max = Real::INFINITY;
                break;
            }
        }
    }
    out.solves_per_step = solves as Real / taken.max(1) as Real;
    if out.diverged_step.is_none() {
        out.swing_end_energy = (rope.kinetic_energy() + rope.potential_energy() - e0)
            / (e0 - hanging_potential(&desc)).abs();
        out.end = rope.positions()[n - 1];
    }
    // At rest: the same rope hanging straight down from the start, 5 s.
    let mut rest = desc.clone();
    rest.positions = (0..n)
        .map(|i| Vec3::new(0.0, -0.1 * i as Real, 0.0))
        .collect();
    let mut rope = rest.build().expect("scene");
    let mut worst: Real = 0.0;
    for _ in 0..300 {
        match rope.step(h) {
            Ok(s) => {
                worst = worst.max(s.max_rel_violation);
                out.limited += u64::from(s.stabilisation_limited > 0);
            }
            Err(_) => {
                worst = Real::INFINITY;
                break;
            }
        }
    }
    out.rest_max = worst;
    out
}

/// A converged reference for a heavy-end swing: `method` at `h / substeps`, checked below to
/// conserve the energy (the inextensible rope's conserved quantity) to 1e-3 of the swing energy.
struct Reference {
    label: &'static str,
    result: MethodResult,
}

impl Reference {
    fn run(n: usize, ratio: Real, method: RopeMethod, label: &'static str) -> Self {
        Self {
            label,
            result: run_method(n, ratio, method),
        }
    }
}

fn hanging_potential(desc: &RopeDesc) -> Real {
    // potential of the rope hanging straight down (the lowest state)
    let g = desc.gravity;
    (1..desc.positions.len())
        .map(|i| -desc.masses[i] * g.dot(Vec3::new(0.0, -0.1 * i as Real, 0.0)))
        .sum()
}

/// What a method is expected to do on the heavy-end rope: the numpy figures of docs/physics.md#rope-remedies for
/// the first three, this crate's measurements for the rest (kept as regression checks).
#[derive(Clone, Copy, PartialEq)]
enum Expect {
    /// Diverges within 100 steps.
    Diverges,
    /// Diverges within the 10 s.
    DivergesLate,
    /// Survives, but stretches more than 1 % during the swing.
    Stretches,
    /// Holds 1 % during the swing and 1e-6 at rest, but at more than 10 linear solves a step.
    TooCostly,
    /// Meets the stretch and cost targets (1 % swing, 1e-6 at rest, <= 10 linear solves a
    /// step); not an energy target: geometric stiffness damps the swing (recorded per method).
    MeetsStretchAndCost,
    /// Holds 1 % during the swing and 1e-6 at rest; its linear solves are banded KKT solves,
    /// dearer than a chain Schur solve, so its cost is judged by the benchmark, not here.
    Accurate,
}

const METHOD_CSV_HEADER: &str = "method,swing_max_rel_stretch,rest_max_rel_stretch,linear_solves_per_step,solve_kind,swing_energy_change_rel,energy_lost_vs_reference,limiter_steps,meets_stretch_and_cost,diverged\n";

/// One CSV row of a heavy-end method: `energy_lost_vs_reference` is the swing energy the method
/// loses in 10 s beyond what the converged reference loses, over the swing energy (its
/// numerical damping; negative = it gained).
fn method_csv_row(name: &str, m: RopeMethod, r: &MethodResult, reference: &Reference) -> String {
    let meets = r.diverged_step.is_none() && r.swing_max <= 0.01 && r.rest_max <= 1e-6;
    let kind = if m.implicit_newton > 0 || m.implicit_midpoint > 0 || m.implicit_bdf2 > 0 {
        "banded KKT (time: bench)"
    } else {
        "chain Schur"
    };
    format!(
        "{name},{:.4e},{:.4e},{:.3},{kind},{:.4e},{:.4e},{},{meets},{}\n",
        r.swing_max,
        r.rest_max,
        r.solves_per_step,
        r.swing_end_energy,
        reference.result.swing_end_energy - r.swing_end_energy,
        r.limited,
        r.diverged_step
            .map_or(String::new(), |s| format!("step {s}"))
    )
}

/// The converged reference's own energy change: the inextensible rope conserves energy, so it
/// must be near 0 for the reference to be one.
fn record_reference(rows: &mut Rows, reference: &Reference) {
    let r = &reference.result;
    rows.check(
        format!(
            "reference ({}): |swing energy change| / swing energy",
            reference.label
        ),
        r.swing_end_energy.abs(),
        1e-3,
        Check::AtMost,
    )
    .conserved();
    rows.check(
        format!("reference ({}): swing max rel stretch", reference.label),
        r.swing_max,
        1e-6,
        Check::AtMost,
    )
    .closed_form();
    rows.record(
        format!(
            "reference ({}): linear solves per step of h = 1/60",
            reference.label
        ),
        r.solves_per_step,
    );
}

pub(super) fn heavy_end_1000(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let tol = 1e-9;
    // The methods as docs/physics.md#rope-remedies defines them, without this crate's stabilisation
    // limiter (it never engages on the methods that hold; on the failing plain ones it delays
    // the divergence: see the row "plain SPOOK + stabilisation limiter").
    let base = RopeMethod {
        newton_tolerance: tol,
        stabilisation_trust: Real::INFINITY,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    let gs = RopeMethod {
        geometric_stiffness: 1.0,
        ..base
    };
    let methods: [(&str, RopeMethod, Expect); 14] = [
        ("plain SPOOK", base, Expect::Diverges),
        (
            "plain SPOOK + stabilisation limiter",
            RopeMethod {
                stabilisation_trust: RopeMethod::default().stabilisation_trust,
                ..base
            },
            Expect::DivergesLate,
        ),
        (
            "10 substeps",
            RopeMethod {
                substeps: 10,
                ..base
            },
            Expect::Stretches,
        ),
        (
            "projection x3",
            RopeMethod {
                projection_iterations: 3,
                ..base
            },
            Expect::Diverges,
        ),
        (
            "10 substeps + projection x3",
            RopeMethod {
                substeps: 10,
                projection_iterations: 3,
                ..base
            },
            Expect::TooCostly,
        ),
        ("geometric stiffness", gs, Expect::Stretches),
        (
            "geometric stiffness + projection x1",
            RopeMethod {
                projection_iterations: 1,
                ..gs
            },
            Expect::MeetsStretchAndCost,
        ),
        (
            "geometric stiffness + projection x3",
            RopeMethod {
                projection_iterations: 3,
                ..gs
            },
            Expect::MeetsStretchAndCost,
        ),
        (
            "implicit Gauss-Newton <=10",
            RopeMethod {
                implicit_iterations: 10,
                ..base
            },
            Expect::Diverges,
        ),
        (
            "implicit Gauss-Newton <=100",
            RopeMethod {
                implicit_iterations: 100,
                ..base
            },
            Expect::TooCostly,
        ),
        (
            "implicit Newton (KKT) <=2",
            RopeMethod {
                implicit_newton: 2,
                ..base
            },
            Expect::Accurate,
        ),
        (
            "implicit Newton (KKT) <=5",
            RopeMethod {
                implicit_newton: 5,
                ..base
            },
            Expect::Accurate,
        ),
        (
            "implicit midpoint (discrete gradient) <=50",
            RopeMethod {
                implicit_midpoint: 50,
                ..base
            },
            Expect::DivergesLate,
        ),
        (
            "implicit BDF2 <=20",
            RopeMethod {
                implicit_bdf2: 20,
                ..base
            },
            Expect::Accurate,
        ),
    ];
    let (n, ratio) = (20, 1000.0);
    let reference = Reference::run(
        n,
        ratio,
        RopeMethod {
            implicit_midpoint: 50,
            substeps: 100,
            ..base
        },
        "implicit midpoint, h/100",
    );
    record_reference(&mut rows, &reference);
    let mut csv = String::from(METHOD_CSV_HEADER);
    for (name, m, expect) in methods {
        let r = run_method(n, ratio, m);
        csv.push_str(&method_csv_row(name, m, &r, &reference));
        if r.diverged_step.is_none() {
            // The exact motion keeps its energy; every step method here may only lose it
            // (numerical dissipation: the measured figure), never gain it.
            rows.check(
                format!("{name}: swing energy change over 10 s / swing energy (no gain)"),
                r.swing_end_energy,
                0.0,
                Check::AtMost,
            )
            .conserved();
            let lost = reference.result.swing_end_energy - r.swing_end_energy;
            if m.implicit_bdf2 > 0 {
                // BDF2's claim (docs/physics.md#rope-remedies): it barely damps the swing;
                // the 10 % target beyond the converged reference.
                rows.check(
                    format!("{name}: energy lost beyond the reference / swing energy"),
                    lost,
                    0.1,
                    Check::AtMost,
                )
                .converged(reference.label);
            } else {
                rows.record(
                    format!(
                        "{name}: energy lost beyond the reference / swing energy ({} the 10 % target; no energy claim)",
                        if lost <= 0.1 { "meets" } else { "fails" }
                    ),
                    lost,
                );
            }
        }
        match expect {
            Expect::Diverges => {
                let at = r.diverged_step.map_or(Real::INFINITY, |s| s as Real);
                rows.check(
                    format!("{name}: diverges by step"),
                    at,
                    100.0,
                    Check::AtMost,
                )
                .regression();
            }
            Expect::DivergesLate => {
                rows.check_true(
                    format!("{name}: diverges within 10 s"),
                    r.diverged_step.is_some(),
                )
                .regression();
                rows.record(
                    format!("{name}: diverged at step"),
                    r.diverged_step.map_or(Real::NAN, |s| s as Real),
                );
            }
            Expect::Stretches => {
                rows.check_true(format!("{name}: survives 10 s"), r.diverged_step.is_none())
                    .regression();
                rows.check(
                    format!("{name}: swing max rel stretch (> 1 %)"),
                    r.swing_max,
                    0.01,
                    Check::AtLeast,
                )
                .report();
            }
            Expect::Accurate => {
                rows.check(
                    format!("{name}: swing max rel stretch"),
                    r.swing_max,
                    0.01,
                    Check::AtMost,
                )
                .report();
                rows.check(
                    format!("{name}: at-rest max rel stretch"),
                    r.rest_max,
                    1e-6,
                    Check::AtMost,
                )
                .report();
            }
            Expect::TooCostly | Expect::MeetsStretchAndCost => {
                rows.check(
                    format!("{name}: swing max rel stretch"),
                    r.swing_max,
                    0.01,
                    Check::AtMost,
                )
                .report();
                rows.check(
                    format!("{name}: at-rest max rel stretch"),
                    r.rest_max,
                    1e-6,
                    Check::AtMost,
                )
                .report();
                let how = if expect == Expect::MeetsStretchAndCost {
                    Check::AtMost
                } else {
                    Check::AtLeast
                };
                rows.check(
                    format!("{name}: linear solves per step"),
                    r.solves_per_step,
                    10.0,
                    how,
                )
                .regression();
            }
        }
    }
    write_csv(dir, "rope_heavy_end.csv", &csv, &mut rows);
    rows
}

/// Issue 11: 50 links with an end mass 1e5 times a link's, released horizontal at h = 1/60.
/// Every method's stretch, cost and numerical damping (energy lost in 10 s beyond the converged
/// reference, BDF2 at h/20, whose own loss is checked against the conserved energy) goes to
/// `rope_heavy_end_1e5.csv`; the implicit BDF2 step must hold 0.1 % in the swing and 1e-6 at
/// rest, lose at most 10 % of the swing energy beyond the reference, and follow the
/// reference's trajectory (the heavy end within 1 % of the rope's length after 10 s).
pub(super) fn heavy_end_1e5(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (n, ratio) = (51, 1e5);
    let base = RopeMethod {
        newton_tolerance: 1e-9,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    let midpoint = RopeMethod {
        implicit_midpoint: 50,
        ..base
    };
    let bdf2 = RopeMethod {
        implicit_bdf2: 20,
        ..base
    };
    let reference = Reference::run(
        n,
        ratio,
        RopeMethod {
            substeps: 20,
            ..bdf2
        },
        "implicit BDF2, h/20",
    );
    record_reference(&mut rows, &reference);
    let methods: [(&str, RopeMethod); 7] = [
        ("plain SPOOK", base),
        (
            "plain SPOOK + substep rule (the default, <= 8 substeps)",
            RopeMethod {
                max_auto_substeps: RopeMethod::default().max_auto_substeps,
                ..base
            },
        ),
        (
            "geometric stiffness + projection x1",
            RopeMethod {
                geometric_stiffness: 1.0,
                projection_iterations: 1,
                ..base
            },
        ),
        (
            "implicit Newton (KKT) <=5",
            RopeMethod {
                implicit_newton: 5,
                ..base
            },
        ),
        ("implicit midpoint (discrete gradient) <=50", midpoint),
        (
            "implicit midpoint (discrete gradient) <=50 x 2 substeps",
            RopeMethod {
                substeps: 2,
                ..midpoint
            },
        ),
        ("implicit BDF2 <=20", bdf2),
    ];
    let mut csv = String::from(METHOD_CSV_HEADER);
    let length = 0.1 * (n - 1) as Real;
    for (name, m) in methods {
        let r = run_method(n, ratio, m);
        csv.push_str(&method_csv_row(name, m, &r, &reference));
        let lost = reference.result.swing_end_energy - r.swing_end_energy;
        if r.diverged_step.is_none() {
            // The target: at most 10 % of the swing energy lost beyond the reference.
            // Checked for the methods that claim an energy behaviour (BDF2 below; the midpoint
            // step conserves energy); for the others it is recorded with its verdict.
            let claims = m == midpoint || m == bdf2;
            if !claims {
                rows.record(
                    format!(
                        "{name}: energy lost beyond the reference / swing energy ({} the 10 % target; no energy claim)",
                        if lost <= 0.1 { "meets" } else { "fails" }
                    ),
                    lost,
                );
            }
            rows.record(format!("{name}: swing max rel stretch"), r.swing_max);
        } else {
            rows.record(
                format!("{name}: diverged at step"),
                r.diverged_step.map_or(Real::NAN, |s| s as Real),
            );
        }
        if m == midpoint {
            rows.check(
                format!("{name}: energy lost beyond the reference / swing energy"),
                lost,
                0.1,
                Check::AtMost,
            )
            .converged(reference.label);
            // Its claim: the discrete-gradient midpoint step conserves the energy of the
            // inextensible rope to the Newton tolerance (the same bound as the two-ball chain).
            rows.check(
                format!("{name}: |swing energy change| over 10 s / swing energy"),
                r.swing_end_energy.abs(),
                1e-6,
                Check::AtMost,
            )
            .conserved();
        }
        if m == bdf2 {
            rows.check(
                format!("{name}: swing max rel stretch"),
                r.swing_max,
                1e-3,
                Check::AtMost,
            )
            .closed_form();
            rows.check(
                format!("{name}: at-rest max rel stretch"),
                r.rest_max,
                1e-6,
                Check::AtMost,
            )
            .closed_form();
            rows.check(
                format!("{name}: energy lost beyond the reference / swing energy"),
                lost,
                0.1,
                Check::AtMost,
            )
            .converged(reference.label);
            rows.check(
                format!("{name}: |end - reference end| after 10 s / rope length"),
                (r.end - reference.result.end).length() / length,
                0.01,
                Check::AtMost,
            )
            .converged(reference.label);
        }
    }
    write_csv(dir, "rope_heavy_end_1e5.csv", &csv, &mut rows);
    small_swing_damping(&mut rows);
    rows
}

/// Issue 13's rope energy per method, against a prediction stated before the runs: the same
/// 50-link rope with the 1e5x end released at rest 5 degrees from the vertical is a compound
/// pendulum, `omega^2 = g sum m_i r_i / sum m_i r_i^2` (the light links add 2.5e-4 of the end's
/// moment). On this linear mode backward Euler (the implicit Newton KKT step) multiplies the
/// energy by exactly `1 / (1 + (h omega)^2)` a step, so it keeps `(1 + (h omega)^2)^-600`
/// after 10 s (loses 27.9 %); at 5 degrees the amplitude shifts `omega` by `theta0^2 / 16 =
/// 5e-4`, hence the 1 % tolerance. The midpoint step conserves energy (1e-6, its claim); BDF2
/// (its first step backward Euler) is recorded.
fn small_swing_damping(rows: &mut Rows) {
    let (n, ratio, h, steps) = (51usize, 1e5, 1.0 / 60.0, 600);
    let theta0 = (5.0 as Real).to_radians();
    let mut desc = heavy_end_rope(n, ratio);
    desc.positions = (0..n)
        .map(|i| {
            let r = 0.1 * i as Real;
            Vec3::new(r * theta0.sin(), -r * theta0.cos(), 0.0)
        })
        .collect();
    let g = 9.81;
    let (num, den) = (1..n).fold((0.0, 0.0), |(a, b), i| {
        let r = 0.1 * i as Real;
        (a + desc.masses[i] * r, b + desc.masses[i] * r * r)
    });
    let h_omega = h * (g * num / den).sqrt();
    let predicted_loss = 1.0 - (1.0 + h_omega * h_omega).powi(-steps);
    let base = RopeMethod {
        newton_tolerance: 1e-9,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    let bottom = hanging_potential(&desc);
    for (name, m) in [
        (
            "implicit Newton (KKT) <=5 (backward Euler)",
            RopeMethod {
                implicit_newton: 5,
                ..base
            },
        ),
        (
            "implicit midpoint (discrete gradient) <=50",
            RopeMethod {
                implicit_midpoint: 50,
                ..base
            },
        ),
        (
            "implicit BDF2 <=20",
            RopeMethod {
                implicit_bdf2: 20,
                ..base
            },
        ),
    ] {
        let mut d = desc.clone();
        d.method = m;
        let mut rope = d.build().expect("scene");
        let e0 = rope.kinetic_energy() + rope.potential_energy() - bottom;
        let ok = (0..steps).all(|_| rope.step(h).is_ok());
        let e = rope.kinetic_energy() + rope.potential_energy() - bottom;
        let loss = if ok { 1.0 - e / e0 } else { Real::NAN };
        let what = format!("5 degree swing, {name}: energy lost in 10 s / initial");
        if m.implicit_newton > 0 {
            rows.check(
                format!("{what} (predicted 1 - (1 + (h omega)^2)^-600 = {predicted_loss:.4})"),
                loss,
                predicted_loss,
                Check::Rel(0.01),
            )
            .closed_form();
        } else if m.implicit_midpoint > 0 {
            rows.check(
                format!("{what} (predicted 0)"),
                loss.abs(),
                1e-6,
                Check::AtMost,
            )
            .conserved();
        } else {
            rows.record(what, loss);
        }
    }
}

/// Issue 11: two balls 1000 times a link's mass joined by 50 links, thrown spinning (3 and
/// 10 rad/s, with a sideways kick on the middle link so the chain does not stay straight),
/// 3 s of flight at h = 1/60: no link over 0.1 % with the implicit BDF2 and midpoint steps;
/// the midpoint step's energy is conserved. Every method's figures go to
/// `rope_two_ball_chain.csv`.
pub(super) fn two_ball_chain_thrown(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let base = RopeMethod {
        newton_tolerance: 1e-9,
        max_auto_substeps: 0,
        ..RopeMethod::default()
    };
    let midpoint = RopeMethod {
        implicit_midpoint: 50,
        ..base
    };
    let bdf2 = RopeMethod {
        implicit_bdf2: 20,
        ..base
    };
    let methods: [(&str, RopeMethod); 4] = [
        ("plain SPOOK", base),
        (
            "geometric stiffness + projection x1",
            RopeMethod {
                geometric_stiffness: 1.0,
                projection_iterations: 1,
                ..base
            },
        ),
        ("implicit midpoint (discrete gradient) <=50", midpoint),
        ("implicit BDF2 <=20", bdf2),
    ];
    let mut csv = String::from(
        "method,spin_rad_s,max_rel_stretch,energy_change_over_kinetic,newton_iterations_per_step,diverged\n",
    );
    for spin in [3.0, 10.0] {
        for (name, m) in methods {
            let mut desc = two_ball_chain(50, 1000.0, Vec3::new(2.0, 8.0, 0.0), spin);
            desc.velocities[25] += Vec3::new(0.0, 0.0, 1.0);
            desc.method = m;
            let mut rope = desc.build().expect("scene");
            let k0 = rope.kinetic_energy();
            let e0 = k0 + rope.potential_energy();
            let (mut worst, mut its, mut diverged): (Real, u64, Option<u64>) = (0.0, 0, None);
            for _ in 0..180 {
                match rope.step(1.0 / 60.0) {
                    Ok(s) => {
                        worst = worst.max(s.max_rel_violation);
                        its += u64::from(s.newton_iterations);
                    }
                    Err(e) => {
                        diverged = Some(match e {
                            vsim_spook_solver::SpookError::Diverged(d) => d.step,
                            _ => 0,
                        });
                        worst = Real::INFINITY;
                        break;
                    }
                }
            }
            let de = (rope.kinetic_energy() + rope.potential_energy() - e0) / k0;
            let _ = writeln!(
                csv,
                "{name},{spin},{worst:.4e},{de:.4e},{:.2},{}",
                its as Real / 180.0,
                diverged.map_or(String::new(), |s| format!("step {s}"))
            );
            if m == midpoint {
                rows.check(
                    format!("{name}, spin {spin}: max rel stretch in 3 s"),
                    worst,
                    1e-3,
                    Check::AtMost,
                )
                .closed_form();
                rows.check(
                    format!("{name}, spin {spin}: |energy change| / initial kinetic"),
                    de.abs(),
                    1e-6,
                    Check::AtMost,
                )
                .conserved();
            } else if m == bdf2 {
                rows.check(
                    format!("{name}, spin {spin}: max rel stretch in 3 s"),
                    worst,
                    1e-3,
                    Check::AtMost,
                )
                .closed_form();
                rows.record(
                    format!("{name}, spin {spin}: energy change / initial kinetic (damping)"),
                    de,
                );
            } else if let Some(step) = diverged {
                rows.record(
                    format!("{name}, spin {spin}: diverged at step"),
                    step as Real,
                );
            } else {
                rows.record(format!("{name}, spin {spin}: max rel stretch"), worst);
            }
        }
    }
    write_csv(dir, "rope_two_ball_chain.csv", &csv, &mut rows);
    rows
}
