//! Gauss–Seidel iterations to hold a hanging chain against its mass ratio and its length,
//! beside the direct chain solver (docs/physics.md#gauss-seidel, #direct-solve), and the
//! convergence curves of both.

use super::write_csv;
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_spook_solver::{
    Block, Bodies, GsSettings, RopeDesc, Row, Solver, SolverKind, SpookParams, SweepOrder,
};
use vsim_testkit::scenes::rope::{HoldStats, hold_test};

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
    // The step as defined: one substep (the substep rule would take more where h omega > sqrt 2).
    d.method.max_auto_substeps = 0;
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

/// The estimate (docs/physics.md#rope-remedies) of the fastest transverse mode a linearised step misses: a light
/// particle of mass `m` between links of length `l` under the top tension `T` has
/// `omega = sqrt(2 T / (m l))`. Kept as the CSV's column; the prediction is [`h_omega_max`].
fn h_omega(n: usize, ratio: Real) -> Real {
    let (m, l, g) = (0.5, 0.1, 9.81);
    let tension = ((n - 2) as Real * m + m * ratio) * g;
    H_STUDY * (2.0 * tension / (m * l)).sqrt()
}

/// `h omega_max` of the hanging rope's transverse modes (docs/physics.md#rope-substep-rule),
/// from first principles and independent of the solver: the static tensions
/// `T_k = g * (mass below link k)` give the transverse stiffness `K` (tridiagonal,
/// `K_ii = (T_{i-1} + T_i) / l`, `K_{i,i+1} = -T_i / l`), and `omega_max^2` is the largest
/// eigenvalue of `M^-1/2 K M^-1/2`, found by Sturm-sequence bisection to 1e-12.
///
/// The prediction, stated before the runs: plain SPOOK takes the link directions at the start
/// of the step, so it advances these modes by symplectic Euler, which is stable exactly for
/// `h omega < 2`; the rope holds iff `h omega_max < 2`.
fn h_omega_max(n: usize, ratio: Real) -> Real {
    let (m, l, g) = (0.5, 0.1, 9.81);
    let mut mass = vec![m; n];
    mass[n - 1] = m * ratio;
    let tension: Vec<Real> = (0..n - 1)
        .map(|k| g * mass[k + 1..].iter().sum::<Real>())
        .collect();
    // Free particles 1..n-1; scaled entries of M^-1/2 K M^-1/2.
    let nf = n - 1;
    let diag: Vec<Real> = (1..n)
        .map(|i| {
            let k = tension[i - 1] + if i + 1 < n { tension[i] } else { 0.0 };
            k / l / mass[i]
        })
        .collect();
    let off: Vec<Real> = (1..n - 1)
        .map(|i| -tension[i] / l / (mass[i] * mass[i + 1]).sqrt())
        .collect();
    // Eigenvalues below x (Sturm count of the LDL^T pivots).
    let below = |x: Real| {
        let (mut c, mut q) = (0usize, 1.0);
        for i in 0..nf {
            q = diag[i]
                - x
                - if i > 0 {
                    off[i - 1] * off[i - 1] / q
                } else {
                    0.0
                };
            if q == 0.0 {
                q = -Real::MIN_POSITIVE;
            }
            if q < 0.0 {
                c += 1;
            }
        }
        c
    };
    let mut hi = (0..nf)
        .map(|i| {
            diag[i].abs()
                + if i > 0 { off[i - 1].abs() } else { 0.0 }
                + if i < nf - 1 { off[i].abs() } else { 0.0 }
        })
        .fold(0.0, Real::max);
    let mut lo = 0.0;
    while hi - lo > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if below(mid) >= nf { hi = mid } else { lo = mid }
    }
    H_STUDY * hi.sqrt()
}

/// Whether plain SPOOK (exact solve) held against the prediction of [`h_omega_max`]: holds iff
/// `h omega_max < 2`. (The old split `h omega ~ 1.4` of [`h_omega`] was read off these same
/// runs; it is that prediction in the cruder single-particle estimate, which runs about
/// `sqrt 2` low, and is kept only as the CSV column.)
fn check_plain(rows: &mut Rows, what: &str, n: usize, ratio: Real, s: &HoldStats) {
    let hw = h_omega_max(n, ratio);
    let predicted = hw < 2.0;
    rows.check_true(
        format!(
            "direct plain SPOOK {} as predicted (h omega_max = {hw:.3} {} 2), {what}",
            if predicted { "holds" } else { "fails" },
            if predicted { "<" } else { ">=" }
        ),
        s.holds() == predicted,
    )
    .closed_form();
}

/// Held-out points for [`check_plain`], chosen after the prediction and closest to its
/// boundary `h omega_max = 2`: (n, mass ratio) = (20, 20) at 1.915, (40, 1) at 1.942 must hold;
/// (20, 25), (45, 1) at 2.07 and (20, 30) at 2.171 must fail (300 steps, as the study).
fn held_out_plain(rows: &mut Rows) {
    for (n, ratio) in [
        (20usize, 20.0),
        (40, 1.0),
        (20, 25.0),
        (45, 1.0),
        (20, 30.0),
    ] {
        let s = hold_test(
            &hanging(n, ratio, SolverKind::Direct, 1, 0.0, false),
            H_STUDY,
            300,
        )
        .expect("scene");
        check_plain(
            rows,
            &format!("held out: n = {n}, ratio {ratio}"),
            n,
            ratio,
            &s,
        );
    }
}

pub(super) fn iterations_vs_mass_ratio(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let n = 20;
    let mut csv = format!("mass_ratio,n,h_omega,{STUDY_HEADER}");
    let mut prev: Option<u32> = None;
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
        // Each at least the last one's (harder); the first has none before it (an
        // iteration count >= 0 cannot fail), so it is recorded.
        let q = format!("GS + geometric stiffness min iterations to hold, ratio {ratio}");
        match prev {
            None => rows.record(q, Real::from(m)),
            Some(p) => rows
                .check(q, Real::from(m), Real::from(p), Check::AtLeast)
                .regression(),
        }
        prev = Some(m);
    }
    write_csv(dir, "rope_iters_mass_ratio.csv", &csv, &mut rows);
    rows
}

pub(super) fn iterations_vs_length(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut csv = format!("n,mass_ratio,h_omega,{STUDY_HEADER}");
    let mut prev: Option<u32> = None;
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
        // Each at least the last one's (harder); the first has none before it (an
        // iteration count >= 0 cannot fail), so it is recorded.
        let q = format!("GS + geometric stiffness min iterations to hold, n = {n}");
        match prev {
            None => rows.record(q, Real::from(m)),
            Some(p) => rows
                .check(q, Real::from(m), Real::from(p), Check::AtLeast)
                .regression(),
        }
        prev = Some(m);
    }
    held_out_plain(&mut rows);
    write_csv(dir, "rope_iters_length.csv", &csv, &mut rows);
    rows
}

pub(super) fn convergence(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let n = 20;
    let mut csv = String::from("mass_ratio,sweep,residual,rel_error_vs_direct\n");
    let (mut prev_err, mut prev_ratio) = (0.0, 0.0);
    for ratio in [1.0, 10.0, 100.0, 1000.0, 10000.0] {
        // The hanging rope at rest: one step's Schur system (gravity pulls, links hold).
        let (mut rows_c, inv_mass, vstar) = chain_system(n, ratio);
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

/// The Schur system of one step (`h = 1/60`, `d = 4`, rigid links) of an `n`-particle vertical
/// rope at rest, top pinned, masses 0.5 and the bottom `ratio` times heavier: the rows, inverse
/// masses and the unconstrained velocities `v* = h g`. Shared by the convergence scenario and
/// `cargo xtask bench`'s work-precision run.
pub(crate) fn chain_system(n: usize, ratio: Real) -> (Vec<Row>, Vec<Real>, Vec<Vec3>) {
    let h = H_STUDY;
    let p = SpookParams::new(h, 0.0, 4.0).expect("params");
    let mut inv_mass = vec![2.0; n];
    inv_mass[0] = 0.0;
    inv_mass[n - 1] = 2.0 / ratio;
    let rows = (0..n - 1)
        .map(|k| {
            let mut r = Row::new(
                Block::linear(k as u32, Vec3::Y),
                Some(Block::linear(k as u32 + 1, -Vec3::Y)),
            );
            r.set_spook(&p, 0.0, 0.0);
            r
        })
        .collect();
    let vstar = (0..n)
        .map(|i| {
            if i == 0 {
                Vec3::ZERO
            } else {
                Vec3::new(0.0, -9.81 * h, 0.0)
            }
        })
        .collect();
    (rows, inv_mass, vstar)
}
