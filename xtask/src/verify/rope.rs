//! Rope scenarios (report §3, physics notes §3): the report's 4-particle claims with "holds"
//! as numbers, Gauss–Seidel iterations versus mass ratio and length beside the direct chain
//! solver, convergence curves, the pendulum period, and the 1000x heavy-end rope's remedies.

use std::fmt::Write as _;
use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_spook_solver::rope::scenes::{
    HoldStats, discrete_catenary, heavy_end_rope, hold_test, report_rope, slack_chain,
    two_ball_chain,
};
use vsim_spook_solver::{
    Block, Bodies, GsSettings, Rope, RopeDesc, RopeMethod, Row, Solver, SolverKind, SpookParams,
    SweepOrder,
};

use super::{Check, Rows, Scenario};

/// The relaxation (in steps) that reproduces the report's claims (see `report_d_sweep`).
const D_REPORT: Real = 0.75;
/// How the report's rope claims are reproduced: with a relaxation chosen for them.
const FIT_D: &str = "d = 0.75, tuned to reproduce the report's claims";
/// The report's step.
const H_REPORT: Real = 0.02;
/// 20 s at the report's step.
const STEPS_REPORT: u64 = 1000;
const ORDERS: [(SweepOrder, &str); 3] = [
    (SweepOrder::Forward, "forward"),
    (SweepOrder::Backward, "backward"),
    (SweepOrder::Symmetric, "symmetric"),
];

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "rope/report_4_equal",
            run: report_4_equal,
        },
        Scenario {
            name: "rope/report_4_heavy30",
            run: report_4_heavy30,
        },
        Scenario {
            name: "rope/iterations_vs_mass_ratio",
            run: iterations_vs_mass_ratio,
        },
        Scenario {
            name: "rope/iterations_vs_length",
            run: iterations_vs_length,
        },
        Scenario {
            name: "rope/convergence",
            run: convergence,
        },
        Scenario {
            name: "rope/pendulum_period",
            run: pendulum_period,
        },
        Scenario {
            name: "rope/catenary_50",
            run: catenary_50,
        },
        Scenario {
            name: "rope/heavy_end_1000",
            run: heavy_end_1000,
        },
        Scenario {
            name: "rope/heavy_end_1e5",
            run: heavy_end_1e5,
        },
        Scenario {
            name: "rope/two_ball_chain",
            run: two_ball_chain_thrown,
        },
        Scenario {
            name: "rope/slack_chain",
            run: slack_chain_settles,
        },
    ]
}

fn write_csv(dir: &Path, name: &str, text: &str, rows: &mut Rows) {
    let ok = super::write_atomic(&dir.join(name), text.as_bytes()).is_ok();
    rows.wrote(format!("wrote {name}"), ok);
}

fn hold(heavy: Real, it: u32, d: Real, order: SweepOrder) -> HoldStats {
    hold_test(&report_rope(heavy, it, d, order), H_REPORT, STEPS_REPORT).expect("valid scene")
}

/// Smallest fixed iteration count (1..=cap) at which the report's rope holds.
fn min_hold_iterations(heavy: Real, d: Real, order: SweepOrder, cap: u32) -> Option<u32> {
    (1..=cap).find(|&it| hold(heavy, it, d, order).holds())
}

fn record_hold(rows: &mut Rows, label: &str, s: &HoldStats, expect: bool) {
    if expect {
        rows.check(
            format!("{label} max rel violation"),
            s.max_violation,
            0.01,
            Check::AtMost,
        )
        .fitted(FIT_D);
        rows.check(
            format!("{label} energy growth / KE0"),
            s.energy_growth,
            0.1,
            Check::AtMost,
        )
        .fitted(FIT_D);
    } else {
        rows.check(
            format!("{label} max rel violation"),
            s.max_violation,
            0.01,
            Check::AtLeast,
        )
        .fitted(FIT_D);
    }
    rows.check_true(format!("{label} holds == {expect}"), s.holds() == expect)
        .fitted(FIT_D);
}

fn report_4_equal(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    for (order, name) in ORDERS {
        let s = hold(1.0, 10, D_REPORT, order);
        record_hold(&mut rows, &format!("m=0.5, 10 it, {name}:"), &s, true);
    }
    let min =
        min_hold_iterations(1.0, D_REPORT, SweepOrder::Forward, 120).map_or(Real::NAN, Real::from);
    rows.check(
        format!("min iterations to hold (d = {D_REPORT})"),
        min,
        10.0,
        Check::AtMost,
    )
    .fitted(FIT_D);
    // The d sweep: minimal iterations for equal masses and for the 30x bottom, every order.
    let mut csv = String::from(
        "d,gamma,order,min_iters_equal,min_iters_heavy30,heavy30_10it_violation,heavy30_65it_violation\n",
    );
    for d in [1.0 / 16.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, 8.0] {
        for (order, name) in ORDERS {
            let me = min_hold_iterations(1.0, d, order, 120).map_or(-1, i64::from);
            let mh = min_hold_iterations(30.0, d, order, 150).map_or(-1, i64::from);
            let v10 = hold(30.0, 10, d, order).max_violation;
            let v65 = hold(30.0, 65, d, order).max_violation;
            if d == 1.0 / 16.0 && order == SweepOrder::Forward {
                // The report's own gamma = 0.8 (d = 1/16): its claims do not hold there.
                rows.record(
                    "gamma = 0.8 (d = 1/16), forward: min iterations to hold, equal masses \
                     (report: 10)",
                    me as f64,
                );
                match mh {
                    -1 => rows.record(
                        "gamma = 0.8 (d = 1/16), forward: 30x bottom holds within 150 \
                         iterations (0 = did not; report: 65)",
                        0.0,
                    ),
                    _ => rows.record(
                        "gamma = 0.8 (d = 1/16), forward: min iterations to hold, 30x bottom \
                         (report: 65)",
                        mh as f64,
                    ),
                }
            }
            let _ = writeln!(
                csv,
                "{d},{},{name},{me},{mh},{v10:.4e},{v65:.4e}",
                1.0 / (1.0 + 4.0 * d)
            );
        }
    }
    write_csv(dir, "rope_report_d_sweep.csv", &csv, &mut rows);
    rows
}

fn report_4_heavy30(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut mins = Vec::new();
    // The report's claim is about the sweep *direction*: forward and backward.
    for (order, name) in &ORDERS[..2] {
        let s10 = hold(30.0, 10, D_REPORT, *order);
        record_hold(&mut rows, &format!("30x, 10 it, {name}:"), &s10, false);
        let s65 = hold(30.0, 65, D_REPORT, *order);
        record_hold(&mut rows, &format!("30x, 65 it, {name}:"), &s65, true);
        let min = min_hold_iterations(30.0, D_REPORT, *order, 150).map_or(Real::NAN, Real::from);
        mins.push(min);
        rows.check(
            format!("30x min iterations to hold, {name}"),
            min,
            65.0,
            Check::Rel(0.15),
        )
        .fitted(FIT_D);
    }
    rows.check(
        "min iterations: |forward - backward| / forward",
        (mins[0] - mins[1]).abs() / mins[0],
        0.1,
        Check::AtMost,
    )
    .fitted(FIT_D);
    // Symmetric (alternating) sweeps are a different iteration, recorded beside.
    let s10 = hold(30.0, 10, D_REPORT, SweepOrder::Symmetric);
    record_hold(&mut rows, "30x, 10 it, symmetric:", &s10, false);
    let min = min_hold_iterations(30.0, D_REPORT, SweepOrder::Symmetric, 150)
        .map_or(Real::NAN, Real::from);
    rows.check(
        "30x min iterations to hold, symmetric (alternating)",
        min,
        mins[0],
        Check::AtLeast,
    )
    .regression();
    rows
}

/// A hanging rope of `n` particles (links 0.1 m, masses 0.5, top pinned), the bottom `ratio`
/// times heavier and nudged sideways at 0.1 m/s; h = 1/60; `stiff` adds geometric stiffness.
fn hanging(
    n: usize,
    ratio: Real,
    solver: SolverKind,
    iterations: u32,
    tol: Real,
    stiff: bool,
) -> RopeDesc {
    let mut d = RopeDesc::straight(
        n,
        Vec3::ZERO,
        Vec3::new(0.0, -0.1 * (n - 1) as Real, 0.0),
        0.5,
    );
    d.masses[n - 1] = 0.5 * ratio;
    d.velocities = vec![Vec3::ZERO; n];
    d.velocities[n - 1] = Vec3::new(0.1, 0.0, 0.0);
    d.solver = solver;
    d.gauss_seidel = GsSettings {
        max_iterations: iterations,
        tolerance: tol,
        order: SweepOrder::Forward,
        warm_start: true,
    };
    if stiff {
        d.method.geometric_stiffness = 1.0;
    }
    d
}

const H_STUDY: Real = 1.0 / 60.0;
const GS_CAP: u32 = 4000;

/// Smallest fixed GS iteration count in 1..=GS_CAP at which the hanging rope holds: doubling,
/// then bisection (holding is taken as monotone in the count); `None` when the cap does not hold.
fn min_iters_bisect(n: usize, ratio: Real, stiff: bool, steps: u64) -> Option<u32> {
    let holds = |it: u32| {
        hold_test(
            &hanging(n, ratio, SolverKind::GaussSeidel, it, 0.0, stiff),
            H_STUDY,
            steps,
        )
        .expect("scene")
        .holds()
    };
    let mut hi = 1u32;
    while !holds(hi) {
        if hi >= GS_CAP {
            return None;
        }
        hi = (hi * 2).min(GS_CAP);
    }
    let mut lo = hi / 2; // fails (or 0)
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if holds(mid) { hi = mid } else { lo = mid }
    }
    Some(hi)
}

struct Study {
    gs_min: Option<u32>,
    gs_min_stiff: Option<u32>,
    mean_sweeps: Real,
    direct: HoldStats,
    direct_stiff: HoldStats,
}

/// Gauss–Seidel and direct on the hanging rope, plain SPOOK and with geometric stiffness; and
/// the mean GS sweeps per step to reach 1e-9 m/s (cap 50 000) over 30 steps (10 from n = 100) (with geometric
/// stiffness, which holds at every ratio, so the count measures the linear solve alone).
fn study(n: usize, ratio: Real, steps: u64) -> Study {
    let mut rope = hanging(n, ratio, SolverKind::GaussSeidel, 50_000, 1e-9, true)
        .build()
        .expect("scene");
    let mut sweeps = 0u64;
    let tol_steps = if n >= 100 { 10 } else { 30 };
    for _ in 0..tol_steps {
        sweeps += u64::from(rope.step(H_STUDY).map_or(50_000, |s| s.iterations));
    }
    let hold_of = |solver, stiff| {
        hold_test(&hanging(n, ratio, solver, 1, 0.0, stiff), H_STUDY, steps).expect("scene")
    };
    let direct = hold_of(SolverKind::Direct, false);
    Study {
        // Where the exact solve of plain SPOOK fails, the linearisation is the limit and the
        // search is skipped (-2 in the CSV); every such run with Gauss-Seidel failed too.
        gs_min: if direct.holds() {
            min_iters_bisect(n, ratio, false, steps)
        } else {
            Some(0)
        },
        gs_min_stiff: min_iters_bisect(n, ratio, true, steps),
        mean_sweeps: sweeps as Real / tol_steps as Real,
        direct,
        direct_stiff: hold_of(SolverKind::Direct, true),
    }
}

const STUDY_HEADER: &str = "gs_min_iters_to_hold,gs_min_iters_to_hold_geometric_stiffness,gs_cap,gs_mean_sweeps_to_1e-9_geometric_stiffness,direct_holds,direct_max_violation,direct_geometric_stiffness_holds,direct_geometric_stiffness_max_violation\n";

fn study_csv(s: &Study) -> String {
    let m = |x: Option<u32>| x.map_or(-1, |v| if v == 0 { -2 } else { i64::from(v) });
    format!(
        "{},{},{GS_CAP},{:.1},{},{:.3e},{},{:.3e}\n",
        m(s.gs_min),
        m(s.gs_min_stiff),
        s.mean_sweeps,
        s.direct.holds(),
        s.direct.max_violation,
        s.direct_stiff.holds(),
        s.direct_stiff.max_violation
    )
}

/// The physics notes' estimate of the fastest transverse mode a linearised step misses: a light
/// particle of mass `m` between links of length `l` under the top tension `T` has
/// `omega = sqrt(2 T / (m l))`. Plain SPOOK held in every run here with `h omega <= 1.23` and
/// failed in every run with `h omega >= 1.65` (a split read off these runs: recorded, not checked).
fn h_omega(n: usize, ratio: Real) -> Real {
    let (m, l, g) = (0.5, 0.1, 9.81);
    let tension = ((n - 2) as Real * m + m * ratio) * g;
    H_STUDY * (2.0 * tension / (m * l)).sqrt()
}

/// Whether plain SPOOK (exact solve) held, recorded beside `h omega`. The split at
/// `h omega ~ 1.4` between the runs that hold and those that fail was read off these same runs
/// (a fit, not a prediction), so it is not a check.
fn check_plain(rows: &mut Rows, what: &str, n: usize, ratio: Real, s: &HoldStats) {
    let ho = h_omega(n, ratio);
    rows.record(
        format!("direct plain SPOOK holds (1) or not (0) at h omega = {ho:.2}, {what}"),
        if s.holds() { 1.0 } else { 0.0 },
    );
}

fn iterations_vs_mass_ratio(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let n = 20;
    let mut csv = format!("mass_ratio,n,h_omega,{STUDY_HEADER}");
    let mut prev = 0;
    for ratio in [1.0, 10.0, 100.0, 1000.0, 10000.0] {
        let s = study(n, ratio, 300);
        let _ = write!(
            csv,
            "{ratio},{n},{:.3},{}",
            h_omega(n, ratio),
            study_csv(&s)
        );
        rows.check_true(
            format!("direct + geometric stiffness holds, ratio {ratio}"),
            s.direct_stiff.holds(),
        )
        .regression();
        check_plain(&mut rows, &format!("ratio {ratio}"), n, ratio, &s.direct);
        let m = s.gs_min_stiff.unwrap_or(GS_CAP + 1);
        rows.check(
            format!("GS + geometric stiffness min iterations to hold, ratio {ratio}"),
            Real::from(m),
            Real::from(prev),
            Check::AtLeast,
        )
        .regression();
        prev = m;
    }
    write_csv(dir, "rope_iters_mass_ratio.csv", &csv, &mut rows);
    rows
}

fn iterations_vs_length(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut csv = format!("n,mass_ratio,h_omega,{STUDY_HEADER}");
    let mut prev = 0u32;
    for n in [4usize, 10, 20, 50, 100, 200] {
        let steps = if n <= 20 { 300 } else { 120 };
        let s = study(n, 1.0, steps);
        let _ = write!(csv, "{n},1,{:.3},{}", h_omega(n, 1.0), study_csv(&s));
        rows.check_true(
            format!("direct + geometric stiffness holds, n = {n}"),
            s.direct_stiff.holds(),
        )
        .regression();
        check_plain(&mut rows, &format!("n = {n}"), n, 1.0, &s.direct);
        let m = s.gs_min_stiff.unwrap_or(GS_CAP + 1);
        rows.check(
            format!("GS + geometric stiffness min iterations to hold, n = {n}"),
            Real::from(m),
            Real::from(prev),
            Check::AtLeast,
        )
        .regression();
        prev = m;
    }
    write_csv(dir, "rope_iters_length.csv", &csv, &mut rows);
    rows
}

fn convergence(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let n = 20;
    let h = H_STUDY;
    let p = SpookParams::new(h, 0.0, 4.0).expect("params");
    let mut csv = String::from("mass_ratio,sweep,residual,rel_error_vs_direct\n");
    let (mut prev_err, mut prev_ratio) = (0.0, 0.0);
    for ratio in [1.0, 10.0, 100.0, 1000.0, 10000.0] {
        // The hanging rope at rest: one step's Schur system (gravity pulls, links hold).
        let mut inv_mass = vec![2.0; n];
        inv_mass[0] = 0.0;
        inv_mass[n - 1] = 2.0 / ratio;
        let mut rows_c: Vec<Row> = (0..n - 1)
            .map(|k| {
                let mut r = Row::new(
                    Block::linear(k as u32, Vec3::Y),
                    Some(Block::linear(k as u32 + 1, -Vec3::Y)),
                );
                r.set_spook(&p, 0.0, 0.0);
                r
            })
            .collect();
        let vstar: Vec<Vec3> = (0..n)
            .map(|i| {
                if i == 0 {
                    Vec3::ZERO
                } else {
                    Vec3::new(0.0, -9.81 * h, 0.0)
                }
            })
            .collect();
        let mut direct_rows = rows_c.clone();
        let mut ds = Solver::new(
            &direct_rows,
            &inv_mass,
            SolverKind::Direct,
            GsSettings::default(),
        )
        .expect("solver");
        let mut v = vstar.clone();
        ds.solve(
            &mut direct_rows,
            &mut Bodies {
                inv_mass: &inv_mass,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        )
        .expect("direct");
        let exact: Vec<Real> = direct_rows.iter().map(|r| r.lambda).collect();
        let scale = exact.iter().fold(0.0 as Real, |m, x| m.max(x.abs()));
        let gs = GsSettings {
            max_iterations: 1,
            tolerance: 0.0,
            order: SweepOrder::Forward,
            warm_start: true,
        };
        let mut s = Solver::new(&rows_c, &inv_mass, SolverKind::GaussSeidel, gs).expect("solver");
        let mut last = Real::NAN;
        let sweeps = 2000;
        for sweep in 1..=sweeps {
            let mut v = vstar.clone();
            let st = s
                .solve(
                    &mut rows_c,
                    &mut Bodies {
                        inv_mass: &inv_mass,
                        inv_inertia: &[],
                        v: &mut v,
                        w: &mut [],
                    },
                )
                .expect("gs");
            let err = rows_c
                .iter()
                .zip(&exact)
                .map(|(r, e)| (r.lambda - e).abs())
                .fold(0.0, Real::max)
                / scale;
            last = err;
            if sweep <= 100 || sweep % 20 == 0 {
                let _ = writeln!(csv, "{ratio},{sweep},{:.6e},{err:.6e}", st.residual);
            }
        }
        if ratio == 1.0 {
            rows.check(
                format!("GS rel error after {sweeps} sweeps, ratio 1"),
                last,
                1e-5,
                Check::AtMost,
            )
            .oracle();
        } else {
            rows.check(
                format!(
                    "GS rel error after {sweeps} sweeps, ratio {ratio} (worse than {prev_ratio})"
                ),
                last,
                prev_err,
                Check::AtLeast,
            )
            .regression();
        }
        prev_err = last;
        prev_ratio = ratio;
    }
    write_csv(dir, "rope_convergence.csv", &csv, &mut rows);
    rows
}

/// Complete elliptic integral of the first kind K(k) by the arithmetic-geometric mean.
fn elliptic_k(k: Real) -> Real {
    let (mut a, mut b) = (1.0 as Real, (1.0 - k * k).sqrt());
    while (a - b).abs() > 1e-16 * a {
        let an = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = an;
    }
    std::f64::consts::PI / (2.0 * a)
}

/// Period (mean over `periods`, from upward zero crossings) / T0, the largest energy gain and
/// the energy change at the end, relative to the swing energy,, of a 1 m pendulum released at theta0.
fn pendulum(theta0: Real, h: Real, periods: usize) -> (Real, Real, Real) {
    let l = 1.0;
    let g = 9.81;
    let desc = RopeDesc::straight(
        2,
        Vec3::ZERO,
        Vec3::new(l * theta0.sin(), -l * theta0.cos(), 0.0),
        1.0,
    );
    let mut r = desc.build().expect("scene");
    let e0 = r.kinetic_energy() + r.potential_energy();
    let swing = g * l * (1.0 - theta0.cos());
    let (mut prev, mut t, mut dev, mut crossings): (Real, Real, Real, Vec<Real>) =
        (r.positions()[1].x, 0.0, 0.0, Vec::new());
    while crossings.len() <= periods {
        r.step(h).expect("pendulum step");
        t += h;
        let x = r.positions()[1].x;
        if prev < 0.0 && x >= 0.0 {
            crossings.push(t - h * x / (x - prev));
        }
        prev = x;
        dev = dev.max((r.kinetic_energy() + r.potential_energy() - e0) / swing);
    }
    let drift = (r.kinetic_energy() + r.potential_energy() - e0) / swing;
    (
        (crossings[periods] - crossings[0])
            / periods as Real
            / (2.0 * std::f64::consts::PI * (l / g).sqrt()),
        dev,
        drift,
    )
}

fn pendulum_period(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let th = (30.0 as Real).to_radians();
    let exact = 2.0 * elliptic_k((th / 2.0).sin()) / std::f64::consts::PI;
    rows.check("T/T0 closed form (AGM)", exact, 1.017409, Check::Abs(1e-6))
        .literature("tabulated T/T0 of a 30 degree pendulum, physics notes");
    let (r60, gain60, drift60) = pendulum(th, 1.0 / 60.0, 10);
    rows.check(
        "T/T0 at h = 1/60 (10 periods)",
        r60,
        exact,
        Check::Rel(0.005),
    )
    .closed_form();
    let (r600, gain600, drift600) = pendulum(th, 1.0 / 600.0, 10);
    rows.check("T/T0 at h = 1/600", r600, exact, Check::Rel(5e-5))
        .closed_form();
    // Convergence: the period and energy errors at h = 1/60, 1/600, 1/6000; the observed
    // order between the two finer steps, where the error is asymptotic.
    let (r6000, gain6000, drift6000) = pendulum(th, 1.0 / 6000.0, 10);
    let (e60, e600, e6000) = (r60 - exact, r600 - exact, r6000 - exact);
    for (what, a, b, c) in [
        ("period error", e60, e600, e6000),
        ("energy excursion", gain60, gain600, gain6000),
        (
            "energy change over 10 periods",
            drift60,
            drift600,
            drift6000,
        ),
    ] {
        rows.record(format!("{what}: h = 1/60 over h = 1/600"), a / b);
        rows.record(format!("{what}: h = 1/600 over h = 1/6000"), b / c);
    }
    // Symplectic Euler, which SPOOK reduces to on a pendulum, has a phase error of order 2
    // (`w_h = (2/h) asin(w h / 2)`) and an energy oscillation of order 1.
    rows.check(
        "period error: observed order (1/600 to 1/6000)",
        (e600 / e6000).abs().log10(),
        2.0,
        Check::Abs(0.1),
    )
    .closed_form();
    rows.check(
        "energy excursion: observed order (1/600 to 1/6000)",
        (gain600 / gain6000).abs().log10(),
        1.0,
        Check::Abs(0.1),
    )
    .closed_form();
    rows.check(
        "energy change over 10 periods / swing, h = 1/60",
        drift60,
        -0.05,
        Check::AtLeast,
    )
    .regression();
    rows.check(
        "largest energy excursion above start / swing, h = 1/60",
        gain60,
        0.05,
        Check::AtMost,
    )
    .regression();
    rows
}

fn catenary_50(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (links, l, span, m, g) = (50usize, 0.1, 4.0, 0.5, 9.81);
    let reference = discrete_catenary(links, l, span, m, g);
    // Start: a V of the right link length; pin both ends; settle with drag.
    let ca = span / (links as Real * l);
    let sa = (1.0 - ca * ca).sqrt();
    let pos: Vec<Vec3> = (0..=links)
        .map(|i| {
            let down = i.min(links - i) as Real;
            Vec3::new(i as Real * l * ca, -down * l * sa, 0.0)
        })
        .collect();
    let mut desc = RopeDesc::straight(links + 1, Vec3::ZERO, Vec3::X, m);
    desc.positions = pos;
    desc.pinned = vec![0, links];
    desc.damping = 2.0;
    let mut rope = desc.build().expect("scene");
    for _ in 0..1800 {
        rope.step(1.0 / 60.0).expect("catenary step");
    }
    let err = rope
        .positions()
        .iter()
        .zip(&reference)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, Real::max);
    // The link tensions against the statics of the catenary shape (not the shape itself):
    // horizontal tension H = m g / (tan phi_{k+1} - tan phi_k), the same for every node, and
    // T_k = H / cos phi_k; the rope's tension is -lambda_k / h.
    let dirs: Vec<Vec3> = reference.windows(2).map(|w| (w[1] - w[0]) / l).collect();
    let hz = dirs
        .windows(2)
        .map(|d| m * g / (d[1].y / d[1].x - d[0].y / d[0].x))
        .sum::<Real>()
        / (links - 1) as Real;
    let tension_err = rope
        .lambdas()
        .zip(&dirs)
        .map(|(lam, d)| ((-lam * 60.0) / (hz / d.x) - 1.0).abs())
        .fold(0.0, Real::max);
    rows.check(
        "max |T_k / T_k statics - 1| after 30 s",
        tension_err,
        0.0,
        Check::Abs(1e-10),
    )
    .oracle();
    // Settled for 30 s with drag, the chain is at its static solution to rounding (both
    // figures are ~1e-14); 1e-10 leaves room for rounding only.
    rows.check(
        "max |x - x_catenary| / span after 30 s",
        err / span,
        0.0,
        Check::Abs(1e-10),
    )
    .oracle();
    rows.check(
        "kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    rows
}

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
                    vsim_spook_solver::SpookError::Diverged { step, .. } => Some(step),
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

/// What a method is expected to do on the heavy-end rope: the physics notes' numpy figures for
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

fn heavy_end_1000(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let tol = 1e-9;
    // The physics notes' methods as they define them, without this crate's stabilisation
    // limiter (it never engages on the methods that hold; on the failing plain ones it delays
    // the divergence: see the row "plain SPOOK + stabilisation limiter").
    let base = RopeMethod {
        newton_tolerance: tol,
        stabilisation_trust: Real::INFINITY,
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
            rows.record(
                format!("{name}: energy lost beyond the reference / swing energy"),
                reference.result.swing_end_energy - r.swing_end_energy,
            );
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
fn heavy_end_1e5(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (n, ratio) = (51, 1e5);
    let base = RopeMethod {
        newton_tolerance: 1e-9,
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
    let methods: [(&str, RopeMethod); 6] = [
        ("plain SPOOK", base),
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
            rows.record(
                format!("{name}: energy lost beyond the reference / swing energy"),
                lost,
            );
            rows.record(format!("{name}: swing max rel stretch"), r.swing_max);
        } else {
            rows.record(
                format!("{name}: diverged at step"),
                r.diverged_step.map_or(Real::NAN, |s| s as Real),
            );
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
    rows
}

/// Issue 11: two balls 1000 times a link's mass joined by 50 links, thrown spinning (3 and
/// 10 rad/s, with a sideways kick on the middle link so the chain does not stay straight),
/// 3 s of flight at h = 1/60: no link over 0.1 % with the implicit BDF2 and midpoint steps;
/// the midpoint step's energy is conserved. Every method's figures go to
/// `rope_two_ball_chain.csv`.
fn two_ball_chain_thrown(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let base = RopeMethod {
        newton_tolerance: 1e-9,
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
                            vsim_spook_solver::SpookError::Diverged { step, .. } => step,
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

/// Issue 11: a chain laid straight between two pins with links 25 % longer than the spacing
/// (50 links of 0.1 m over 4 m, masses 0.1, drag 2/s), `solver = auto`, h = 1/60, 30 s. At
/// the start `D` is singular (one dependent row); then nearly so. The direct solve keeps the
/// minimum-norm multipliers and the stabilisation limiter (trust `rho`) keeps the correction
/// from jumping along the near-null direction; it must settle on the discrete catenary. The
/// sweep of `rho` goes to `rope_slack_chain.csv`.
fn slack_chain_settles(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (links, l, span, m, g) = (50usize, 0.1, 4.0, 0.1, 9.81);
    let reference = discrete_catenary(links, l, span, m, g);
    let mut csv = String::from(
        "stabilisation_trust,max_rel_stretch,final_max_dist_to_catenary_over_span,final_kinetic_energy,limited_steps,diverged\n",
    );
    let default_rho = RopeMethod::default().stabilisation_trust;
    for rho in [0.02, 0.05, default_rho, 0.2, 0.5, Real::INFINITY] {
        let mut desc = slack_chain(links, l, span, m, 2.0);
        desc.method.stabilisation_trust = rho;
        let mut rope = desc.build().expect("scene");
        let (mut worst, mut limited, mut diverged): (Real, u64, Option<u64>) = (0.0, 0, None);
        for step in 0..1800 {
            match rope.step(1.0 / 60.0) {
                Ok(s) => {
                    worst = worst.max(s.max_rel_violation);
                    limited += u64::from(s.stabilisation_limited);
                    if step == 0 && rho == default_rho {
                        rows.check(
                            "dependent rows in the first step (straight chain between pins)",
                            rope.solver_mut().dependent_rows() as Real,
                            1.0,
                            Check::Exact,
                        )
                        .closed_form();
                    }
                }
                Err(e) => {
                    diverged = Some(match e {
                        vsim_spook_solver::SpookError::Diverged { step, .. } => step,
                        _ => 0,
                    });
                    break;
                }
            }
        }
        let err = if diverged.is_none() {
            rope.positions()
                .iter()
                .zip(&reference)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0, Real::max)
                / span
        } else {
            Real::INFINITY
        };
        let ke = rope.kinetic_energy();
        let _ = writeln!(
            csv,
            "{rho},{worst:.4e},{err:.4e},{ke:.4e},{limited},{}",
            diverged.map_or(String::new(), |s| format!("step {s}"))
        );
        if rho == default_rho {
            rows.check_true(
                "solver = auto chooses the direct solve",
                rope.solver_kind() == SolverKind::Direct,
            )
            .closed_form();
            rows.check(
                "max |x - x_catenary| / span after 30 s (default trust)",
                err,
                1e-4,
                Check::AtMost,
            )
            .oracle();
            rows.check(
                "kinetic energy after 30 s [J] (default trust)",
                ke,
                1e-8,
                Check::AtMost,
            )
            .closed_form();
        } else if rho.is_infinite() {
            rows.check(
                "without the limiter: diverges by step",
                diverged.map_or(Real::INFINITY, |s| s as Real),
                2.0,
                Check::AtMost,
            )
            .regression();
        } else {
            rows.record(format!("trust {rho}: max |x - x_catenary| / span"), err);
        }
    }
    // The second failure: with compliance 1e-9 the direct solve blew up at step 2. It
    // runs now, but with one substep it lands in a period-4 limit cycle of the SPOOK velocity
    // step (links stretched ~0.6 %, kinetic energy ~1e-2 J, not damped by the drag): the
    // rotating links stretch by h^2 |u_perp|^2 / (2 l) per step and the stabilisation's pull
    // back feeds the oscillation. The cycle is an attractor of the step itself, not of the
    // compliance: continued from it with compliance 0, or without the limiter, it stays
    // (recorded below); which transients reach it is chaotic (compliance 1e-8 and 1e-10
    // settle). Two substeps (h = 1/120) leave it and settle on the catenary, the check below.
    // Compliant links settle stretched by eps times the tension (~5e-9 m here, 1e-9 of the
    // span), far inside the 1e-4 tolerance, so the inextensible catenary is the oracle.
    let settle = |compliance: Real, substeps: u32, from: Option<&Rope>| {
        let mut desc = slack_chain(links, l, span, m, 2.0);
        desc.compliance = compliance;
        desc.method.substeps = substeps;
        if let Some(r) = from {
            desc.positions = r.positions().to_vec();
            desc.velocities = r.velocities().to_vec();
        }
        let mut rope = desc.build().expect("scene");
        let mut ok = true;
        for _ in 0..1800 {
            ok &= rope.step(1.0 / 60.0).is_ok();
        }
        let err = rope
            .positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max)
            / span;
        (rope, ok, err)
    };
    let (rope, ok, err) = settle(1e-9, 1, None);
    rows.check_true("compliance 1e-9: runs 30 s without divergence", ok)
        .closed_form();
    rows.record(
        "compliance 1e-9, 1 substep: max |x - x_catenary| / span after 30 s (limit cycle)",
        err,
    );
    rows.record(
        "compliance 1e-9, 1 substep: kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
    );
    let (cont, _, cont_err) = settle(0.0, 1, Some(&rope));
    rows.record(
        "the 1e-9 end state continued 30 s at compliance 0: max |x - x_catenary| / span",
        cont_err,
    );
    rows.record(
        "the 1e-9 end state continued 30 s at compliance 0: kinetic energy [J]",
        cont.kinetic_energy(),
    );
    let (rope2, ok2, err2) = settle(1e-9, 2, None);
    rows.check_true("compliance 1e-9, 2 substeps: runs 30 s", ok2)
        .closed_form();
    rows.check(
        "compliance 1e-9, 2 substeps: max |x - x_catenary| / span after 30 s",
        err2,
        1e-4,
        Check::AtMost,
    )
    .oracle();
    rows.check(
        "compliance 1e-9, 2 substeps: kinetic energy after 30 s [J]",
        rope2.kinetic_energy(),
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    write_csv(dir, "rope_slack_chain.csv", &csv, &mut rows);
    rows
}
