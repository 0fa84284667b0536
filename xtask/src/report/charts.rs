//! The report's charts, each drawn from a CSV that a verification scenario (or `cargo xtask
//! bench`) wrote. A chart whose CSV is missing (its scenario was filtered out with `--only`)
//! comes back as `Err(note)`, and the report says so instead of drawing it.

use super::chart::{Axis, Chart, Legend, Series, Style};
use super::csv::Table;
use std::path::Path;

/// A chart builder: the system it belongs to and the function that draws it from a folder.
pub struct Spec {
    /// System heading the chart goes under (`cloth`, `rope`, `particles`).
    pub system: &'static str,
    /// The CSV it draws (relative to `target/verify/`; one `*` stands for any text), named in
    /// the skip note. The report lists every CSV no chart draws as a table.
    pub csv: &'static str,
    /// The CSV holds more than the chart shows, so the report lists it as a table as well.
    pub also_table: bool,
    /// Builds the chart from the CSVs under the folder.
    pub build: fn(&Path) -> Result<Chart, String>,
}

/// Every chart of the verification report, in order.
pub fn all() -> Vec<Spec> {
    vec![
        Spec {
            system: "cloth",
            csv: "cloth_accuracy.csv",
            also_table: false,
            build: cloth_work_precision,
        },
        Spec {
            system: "cloth",
            csv: "cloth_stability.csv",
            also_table: false,
            build: cloth_stability,
        },
        Spec {
            system: "cloth",
            csv: "plan_cloth.csv",
            also_table: false,
            build: plan_cloth_hanging,
        },
        Spec {
            system: "cloth",
            csv: "plan_cloth.csv",
            also_table: false,
            build: plan_cloth_cuboid,
        },
        Spec {
            system: "rigid",
            csv: "plan_contacts.csv",
            also_table: false,
            build: plan_contacts,
        },
        Spec {
            system: "rope",
            csv: "plan_ropes.csv",
            also_table: false,
            build: plan_ropes,
        },
        Spec {
            system: "rope",
            csv: "../bench/rope_work_precision.csv",
            also_table: false,
            build: rope_work_precision,
        },
        Spec {
            system: "rope",
            csv: "rope_iters_mass_ratio.csv",
            also_table: true,
            build: rope_iters_mass_ratio,
        },
        Spec {
            system: "rope",
            csv: "rope_iters_length.csv",
            also_table: true,
            build: rope_iters_length,
        },
        Spec {
            system: "rope",
            csv: "rope_convergence.csv",
            also_table: false,
            build: rope_convergence,
        },
        Spec {
            system: "rope",
            csv: "rope_heavy_end.csv",
            also_table: true,
            build: rope_heavy_end_damping,
        },
        Spec {
            system: "rigid",
            csv: "rigid_iterations_vs_mass_ratio.csv",
            also_table: false,
            build: rigid_iters_mass_ratio,
        },
        Spec {
            system: "rigid",
            csv: "rigid_iterations_vs_height.csv",
            also_table: false,
            build: rigid_iters_height,
        },
        Spec {
            system: "rigid",
            csv: "rigid_pyramid_sweeps_vs_mass_ratio.csv",
            also_table: false,
            build: rigid_pyramid_sweeps,
        },
        Spec {
            system: "particles",
            csv: "particles_bounce_e*.csv",
            also_table: false,
            build: particles_bounce,
        },
        Spec {
            system: "particles",
            csv: "particles_box_300.csv",
            also_table: false,
            build: particles_box,
        },
    ]
}

/// Whether a chart draws the CSV `name` completely, so the report does not list it as a table:
/// derived from the specs ([`Spec::csv`], [`Spec::also_table`]).
pub fn charted(name: &str) -> bool {
    all()
        .iter()
        .any(|s| !s.also_table && csv_matches(s.csv, name))
}

/// `name` against a spec's CSV pattern, where one `*` stands for any text.
fn csv_matches(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        Some((head, tail)) => {
            name.len() >= head.len() + tail.len() && name.starts_with(head) && name.ends_with(tail)
        }
        None => pattern == name,
    }
}

fn read(dir: &Path, name: &str) -> Result<Table, String> {
    let t = Table::read(&dir.join(name)).ok_or_else(|| format!("`{name}` not found"))?;
    if t.rows.is_empty() {
        return Err(format!("`{name}` has no rows"));
    }
    Ok(t)
}

fn pretty(name: &str) -> String {
    name.replace('_', " ")
}

fn cloth_work_precision(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "cloth_accuracy.csv")?;
    let mut c = Chart::new(
        "cloth_work_precision",
        "Cloth integrators: work-precision",
        "Measured: max over 10 samples (1 s apart) of the RMS particle position error against \
         a converged reference (velocity Verlet at h/256), against the wall time of the 10 s run \
         (one thread, release build, shared machine). Scene: the report's 2 m x 4 m cloth, \
         21 x 21 particles, mass 0.5 kg, k = 0.5, damping 0.0125, hung by two corners under \
         gravity. Settings: h = 0.0166 s / d, d = 1, 2, 4, 8, 16 (points labelled by h). \
         Explicit, symplectic and implicit Euler are first order (slope 1), Verlet and BDF2 \
         second order (slope 2). Down-left is better.",
        Axis::log("wall time of the 10 s run [ms]"),
        Axis::log("max RMS position error [m]"),
    );
    let mut reference = None;
    for (k, name) in t.distinct("integrator").iter().enumerate() {
        if name.starts_with("reference") {
            reference = t
                .rows
                .iter()
                .find(|r| t.s(r, "integrator") == name)
                .and_then(|r| t.f(r, "error"));
            continue;
        }
        let mut s = Series::new(pretty(name), Style::LineMarkers, k);
        for r in t.rows.iter().filter(|r| t.s(r, "integrator") == name) {
            if let (Some(w), Some(e), Some(h)) = (t.f(r, "wall_ms"), t.f(r, "error"), t.f(r, "h")) {
                s.points.push((w, e));
                s.labels.push(format!("h={h:.3e}"));
            }
        }
        c.series.push(s);
    }
    if let Some(e) = reference {
        let (lo, hi) = span(&c, |p| p.0);
        let mut s = Series::new("reference's own error (h/128 vs h/256)", Style::Dashed, 7);
        s.points = vec![(lo, e), (hi, e)];
        c.series.push(s);
    }
    Ok(c)
}

fn plan_cloth_hanging(dir: &Path) -> Result<Chart, String> {
    plan_cloth(dir, "cloth_hanging.toml", "plan_cloth_hanging")
}

fn plan_cloth_cuboid(dir: &Path) -> Result<Chart, String> {
    plan_cloth(dir, "cloth_cuboid.toml", "plan_cloth_cuboid")
}

/// The accuracy planner on one cloth scene: every grid point the brute force ran (integrator ×
/// substeps: largest position error against the converged reference vs cost), the Pareto
/// front of those points, and the planner's choice for each budget.
fn plan_cloth(dir: &Path, scene: &str, file: &str) -> Result<Chart, String> {
    let t = read(dir, "plan_cloth.csv")?;
    let mut c = Chart::new(
        file,
        &format!("Accuracy planner: {scene}"),
        "Measured: largest particle position error over every output step against a converged \
         reference (symplectic Euler at dt/128), against the run's cost (work units counted by the \
         system: substeps x particles and springs, CG iterations x a stiffness product). Points: the brute-force grid \
         (integrator x substeps per output step), labelled by substeps; dashed: its Pareto front; \
         large markers: the planner's choice for each budget (labelled), whose error must be below \
         the budget and cost at most 1.5x the cheapest grid point meeting it. Down-left is better.",
        Axis::log("cost of the run [work units counted by the system]"),
        Axis::log("largest position error [m]"),
    );
    let rows: Vec<_> = t.rows.iter().filter(|r| t.s(r, "scene") == scene).collect();
    let Some(first_budget) = rows.first().map(|r| t.s(r, "budget").to_string()) else {
        return Err(format!("no rows for {scene}"));
    };
    // The grid points are the same for every budget: draw them once (the first budget's rows).
    let grid: Vec<_> = rows
        .iter()
        .filter(|r| t.s(r, "budget") == first_budget)
        .filter_map(|r| {
            let (cost, err) = (t.f(r, "cost")?, t.f(r, "error")?);
            (err > 0.0).then(|| {
                (
                    t.s(r, "integrator").to_string(),
                    t.s(r, "substeps").to_string(),
                    cost,
                    err,
                )
            })
        })
        .collect();
    for (k, name) in t.distinct("integrator").iter().enumerate() {
        let mut s = Series::new(pretty(name), Style::LineMarkers, k);
        for (i, sub, cost, err) in &grid {
            if i == name {
                s.points.push((*cost, *err));
                s.labels.push(format!("x{sub}"));
            }
        }
        if !s.points.is_empty() {
            c.series.push(s);
        }
    }
    let mut sorted: Vec<_> = grid.iter().map(|g| (g.2, g.3)).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut front = Series::new("Pareto front of the grid", Style::Dashed, 6);
    let mut best = f64::INFINITY;
    for (cost, err) in sorted {
        if err < best {
            best = err;
            front.points.push((cost, err));
        }
    }
    c.series.push(front);
    let mut chosen = Series::new("planner's choice (budget)", Style::Markers, 7);
    for r in rows.iter().filter(|r| t.s(r, "chosen") == "1") {
        if let (Some(cost), Some(err)) = (t.f(r, "cost"), t.f(r, "error")) {
            chosen.points.push((cost, err));
            chosen.labels.push(format!(
                "{} x{}, budget {}",
                pretty(t.s(r, "integrator")),
                t.s(r, "substeps"),
                t.s(r, "budget")
            ));
        }
    }
    c.series.push(chosen);
    Ok(c)
}

fn plan_contacts(dir: &Path) -> Result<Chart, String> {
    plan_grid(
        dir,
        "plan_contacts.csv",
        "square pyramid of 3 layers; mu 0.5",
        "plan_contacts",
        "largest penetration [fraction of the smallest radius]",
    )
}

fn plan_ropes(dir: &Path) -> Result<Chart, String> {
    plan_grid(
        dir,
        "plan_ropes.csv",
        "report rope released horizontal (rope_report.toml)",
        "plan_ropes",
        "largest relative link stretch",
    )
}

/// A constraint planner on one scene (`plan/contacts`, `plan/ropes`): every grid point the
/// brute force ran (solver × substeps × sweeps: largest violation of the exact constraint vs
/// cost), the Pareto front of those points, and the planner's choice for each budget.
fn plan_grid(
    dir: &Path,
    csv: &str,
    scene: &str,
    file: &str,
    ylabel: &str,
) -> Result<Chart, String> {
    let t = read(dir, csv)?;
    let mut c = Chart::new(
        file,
        &format!("Accuracy planner: {scene}"),
        "Measured: the largest violation of the exact constraint over every output step of the          whole run, against the run's cost (work units counted by the          system: bodies, rows built and swept, direct factors' nonzeros). Points: the brute-force grid (solver x substeps x sweeps, cheapest          predicted first), labelled substeps x sweeps; dashed: its Pareto front; large markers:          the planner's choice for each budget (labelled), whose violation must be below the          budget and cost at most 1.5x the cheapest grid point meeting it. Down-left is better.",
        Axis::log("cost of the run [work units counted by the system]"),
        Axis::log(ylabel),
    );
    let rows: Vec<_> = t.rows.iter().filter(|r| t.s(r, "scene") == scene).collect();
    let Some(first_budget) = rows.first().map(|r| t.s(r, "budget").to_string()) else {
        return Err(format!("no rows for {scene}"));
    };
    let grid: Vec<_> = rows
        .iter()
        .filter(|r| t.s(r, "budget") == first_budget)
        .filter_map(|r| {
            let (cost, err) = (t.f(r, "cost")?, t.f(r, "error")?);
            (err > 0.0 && cost > 0.0).then(|| {
                (
                    t.s(r, "method").to_string(),
                    format!("{}x{}", t.s(r, "substeps"), t.s(r, "sweeps")),
                    cost,
                    err,
                )
            })
        })
        .collect();
    for (k, name) in t.distinct("method").iter().enumerate() {
        let mut s = Series::new(name.clone(), Style::Markers, k);
        for (m, set, cost, err) in &grid {
            if m == name {
                s.points.push((*cost, *err));
                s.labels.push(set.clone());
            }
        }
        if !s.points.is_empty() {
            c.series.push(s);
        }
    }
    let mut sorted: Vec<_> = grid.iter().map(|g| (g.2, g.3)).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut front = Series::new("Pareto front of the grid", Style::Dashed, 6);
    let mut best = f64::INFINITY;
    for (cost, err) in sorted {
        if err < best {
            best = err;
            front.points.push((cost, err));
        }
    }
    c.series.push(front);
    let mut chosen = Series::new("planner's choice (budget)", Style::Markers, 7);
    for r in rows.iter().filter(|r| t.s(r, "chosen") == "1") {
        if let (Some(cost), Some(err)) = (t.f(r, "cost"), t.f(r, "error"))
            && err > 0.0
        {
            chosen.points.push((cost, err));
            chosen.labels.push(format!(
                "{} {}x{}, budget {}",
                t.s(r, "method"),
                t.s(r, "substeps"),
                t.s(r, "sweeps"),
                t.s(r, "budget")
            ));
        }
    }
    c.series.push(chosen);
    Ok(c)
}

/// Smallest and largest finite positive coordinate (by `f`) over the chart's points.
fn span(c: &Chart, f: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    c.series
        .iter()
        .flat_map(|s| &s.points)
        .map(f)
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

fn cloth_stability(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "cloth_stability.csv")?;
    const CLIP: f64 = 60.0;
    let mut c = Chart::new(
        "cloth_stability",
        "Cloth integrators: stability map",
        "Measured: simulated time until the run diverges (a spring strain > 100 or non-finite \
         state), per integrator and stiffness factor; a point at 60 s survived the whole 60 s \
         clip. Scene: the report's cloth (21 x 21, 2 m x 4 m, mass 0.5 kg, k = 0.5 x factor) \
         falling onto the cuboid, h = 0.0166 s. Dashed: the prediction from the largest \
         eigenfrequency (explicit Euler: growth rate h w^2 - c/m after contact, times ln B, the \
         blow-up factor FITTED on the x10 run, so the dashed explicit curve passes through the \
         x10 point by construction and only the other factors test it; symplectic Euler and \
         velocity Verlet: limit h w < 2, power iteration, and its Gershgorin bound; implicit \
         Euler and BDF2: no limit).",
        Axis::log("stiffness factor (k / 0.5) [-]"),
        Axis::lin("time to divergence [s] (60 = survived the clip)"),
    );
    c.legend = Legend::LowerLeft;
    let contact = t.rows.first().and_then(|r| t.f(r, "contact_time"));
    for (k, name) in t.distinct("integrator").iter().enumerate() {
        let rows: Vec<&Vec<String>> = t
            .rows
            .iter()
            .filter(|r| t.s(r, "integrator") == name)
            .collect();
        let mut s = Series::new(format!("{}: measured", pretty(name)), Style::LineMarkers, k);
        let mut pred = Series::new(
            if name.starts_with("explicit") {
                format!("{}: fitted on x10 (ln B)", pretty(name))
            } else {
                format!("{}: predicted time", pretty(name))
            },
            Style::Dashed,
            k,
        );
        for r in &rows {
            let Some(f) = t.f(r, "k_factor") else {
                continue;
            };
            let td = t.f(r, "time_to_divergence").unwrap_or(CLIP);
            s.points.push((f, td));
            if let Some(p) = t
                .f(r, "predicted_time_to_divergence")
                .filter(|p| *p <= CLIP)
            {
                pred.points.push((f, p));
            }
        }
        c.series.push(s);
        if !pred.points.is_empty() {
            c.series.push(pred);
        }
        let first = rows.first().copied();
        for (col, what) in [
            ("predicted_limit_factor", "predicted limit"),
            ("gershgorin_limit_factor", "Gershgorin bound"),
        ] {
            let Some(lim) = first
                .and_then(|r| t.f(r, col))
                .filter(|v| v.is_finite() && *v > 0.0)
            else {
                continue;
            };
            // For explicit Euler the predicted limit is the largest factor that survives the
            // clip (its linear limit is below every factor run).
            let label = if name.starts_with("explicit") && col == "predicted_limit_factor" {
                format!(
                    "{}: fitted (ln B on x10) to survive 60 s up to x{lim:.3}",
                    pretty(name)
                )
            } else {
                format!("{}: {what} x{lim:.0}", pretty(name))
            };
            let mut v = Series::new(label, Style::Dashed, k);
            v.points = vec![(lim, 0.0), (lim, CLIP)];
            c.series.push(v);
        }
    }
    if let Some(tc) = contact {
        let (lo, hi) = span(&c, |p| p.0);
        let mut s = Series::new(
            format!("the cloth reaches the cuboid ({tc:.1} s)"),
            Style::Dashed,
            7,
        );
        s.points = vec![(lo, tc), (hi, tc)];
        c.series.push(s);
    }
    Ok(c)
}

/// Iterations chart of the rope studies: `x` is the swept column.
fn rope_iters(dir: &Path, csv: &str, x: &str, fixed: &str) -> Result<Chart, String> {
    let t = read(dir, csv)?;
    let by_ratio = x == "mass_ratio";
    let (file, title, xaxis) = if by_ratio {
        (
            "rope_iters_mass_ratio",
            "Rope solvers: iterations needed against mass ratio",
            Axis::log("mass ratio of the bottom particle [-]"),
        )
    } else {
        (
            "rope_iters_length",
            "Rope solvers: iterations needed against chain length",
            Axis::log("particles in the chain [-]"),
        )
    };
    let cap = t
        .rows
        .first()
        .and_then(|r| t.f(r, "gs_cap"))
        .unwrap_or(4000.0);
    let mut c = Chart::new(
        file,
        title,
        &format!(
            "Measured: the smallest fixed Gauss-Seidel iteration count (1..{cap}) at which the \
             hanging rope holds (no link stretched past the hold limit over the run), plain \
             SPOOK and with geometric stiffness; and the mean GS sweeps per step to reach a \
             1e-9 m/s residual. The direct (banded, exact) solver needs one factorisation per \
             step: marked at 1, labelled holds/fails. Scene: a rope of links 0.1 m, masses \
             0.5 kg, top pinned, bottom particle heavier ({fixed}), nudged at 0.1 m/s; \
             h = 1/60 s. Points labelled with h*omega, the stiffest transverse mode. Missing \
             plain-SPOOK GS points: the direct solve of plain SPOOK fails too (linearisation \
             limit)."
        ),
        xaxis,
        Axis::log("iterations (sweeps) per step [-]"),
    );
    c.legend = Legend::UpperLeft;
    let mut plain = Series::new(
        "GS min iterations to hold (plain SPOOK)",
        Style::LineMarkers,
        0,
    );
    let mut stiff = Series::new(
        "GS min iterations to hold (geometric stiffness)",
        Style::LineMarkers,
        1,
    );
    let mut tol = Series::new(
        "GS mean sweeps to 1e-9 m/s (geometric stiffness)",
        Style::LineMarkers,
        2,
    );
    let mut direct = Series::new("direct: 1 solve per step (plain SPOOK)", Style::Markers, 3);
    for r in &t.rows {
        let Some(xv) = t.f(r, x) else { continue };
        let ho = t
            .f(r, "h_omega")
            .map_or(String::new(), |v| format!("hw={v:.2}"));
        let push = |s: &mut Series, v: Option<f64>, label: String| match v {
            Some(v) if v > 0.0 => {
                s.points.push((xv, v));
                s.labels.push(label);
            }
            Some(-1.0) => {
                s.points.push((xv, cap));
                s.labels.push(format!("> cap {cap}"));
            }
            _ => {}
        };
        push(&mut plain, t.f(r, "gs_min_iters_to_hold"), ho.clone());
        push(
            &mut stiff,
            t.f(r, "gs_min_iters_to_hold_geometric_stiffness"),
            String::new(),
        );
        let sweeps = t.f(r, "gs_mean_sweeps_to_1e-9_geometric_stiffness");
        push(
            &mut tol,
            sweeps,
            if sweeps.is_some_and(|v| v >= 50_000.0) {
                "at the 50000 cap".into()
            } else {
                String::new()
            },
        );
        let holds = t.s(r, "direct_holds") == "true";
        direct.points.push((xv, 1.0));
        direct
            .labels
            .push(if holds { "holds" } else { "fails" }.to_string());
    }
    c.series.extend([plain, stiff, tol, direct]);
    Ok(c)
}

fn rope_iters_mass_ratio(dir: &Path) -> Result<Chart, String> {
    rope_iters(dir, "rope_iters_mass_ratio.csv", "mass_ratio", "n = 20")
}

fn rope_iters_length(dir: &Path) -> Result<Chart, String> {
    rope_iters(dir, "rope_iters_length.csv", "n", "mass ratio 1")
}

fn rope_convergence(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "rope_convergence.csv")?;
    let mut c = Chart::new(
        "rope_convergence",
        "Rope: Gauss-Seidel convergence at several mass ratios",
        "Measured: max relative error of the Gauss-Seidel multipliers against the direct \
         solve, after each forward sweep (warm-started from the previous sweep's result). Scene: \
         one step's Schur system of a 20-particle vertical rope at rest (links along y, masses \
         0.5 kg, top pinned, bottom particle mass-ratio times heavier), SPOOK h = 1/60 s, \
         relaxation 4 steps.",
        Axis::log("Gauss-Seidel sweeps [-]"),
        Axis::log("max |lambda_GS - lambda_direct| / max |lambda_direct| [-]"),
    );
    c.legend = Legend::LowerLeft;
    for (k, ratio) in t.distinct("mass_ratio").iter().enumerate() {
        let mut s = Series::new(format!("mass ratio {ratio}"), Style::Line, k);
        for r in t.rows.iter().filter(|r| t.s(r, "mass_ratio") == ratio) {
            if let (Some(x), Some(y)) = (t.f(r, "sweep"), t.f(r, "rel_error_vs_direct")) {
                s.points.push((x, y));
            }
        }
        c.series.push(s);
    }
    Ok(c)
}

/// Numerical damping against cost of every heavy-end rope method that survives its 10 s swing
/// (the CSV is also listed as a table in the report, for its other columns).
fn rope_heavy_end_damping(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "rope_heavy_end.csv")?;
    let mut c = Chart::new(
        "rope_heavy_end_damping",
        "Heavy-end rope: numerical damping against cost, per method",
        "Measured: the swing energy each method loses in 10 s beyond a converged reference \
         (over the swing energy; floored at 1e-5), against its linear solves per step (chain \
         Schur solves, or banded KKT solves for the implicit Newton, BDF2 and midpoint steps). \
         Scenes: a rope of links 0.1 m released horizontal at h = 1/60 s, the first particle \
         pinned; 20 particles with a 1000x end (reference: implicit midpoint at h/100) and 51 \
         particles with a 1e5x end (reference: BDF2 at h/20). Methods that diverge are left out \
         (see the CSV tables).",
        Axis::log("linear solves per step [-]"),
        Axis::log("energy lost beyond the reference / swing energy [-]"),
    );
    c.legend = Legend::LowerRight;
    let mut add = |t: &Table, name: &str, k: usize| {
        let mut sr = Series::new(name.to_string(), Style::Markers, k);
        for r in &t.rows {
            let (Some(x), Some(y)) = (
                t.f(r, "linear_solves_per_step"),
                t.f(r, "energy_lost_vs_reference"),
            ) else {
                continue;
            };
            if !y.is_finite() {
                continue;
            }
            sr.points.push((x, y.max(1e-5)));
            sr.labels.push(t.s(r, "method").to_string());
        }
        c.series.push(sr);
    };
    add(&t, "20 particles, 1000x end", 0);
    if let Ok(t5) = read(dir, "rope_heavy_end_1e5.csv") {
        add(&t5, "51 particles, 1e5x end", 1);
    }
    if c.drawable_points() == 0 {
        return Err("no method with a finite energy loss in `rope_heavy_end.csv`".into());
    }
    Ok(c)
}

fn rope_work_precision(dir: &Path) -> Result<Chart, String> {
    let bench = dir.parent().map(|p| p.join("bench")).unwrap_or_default();
    let t = read(&bench, "rope_work_precision.csv")
        .map_err(|e| format!("{e} (written by `cargo xtask bench`)"))?;
    let mut c = Chart::new(
        "rope_work_precision",
        "Rope: Gauss-Seidel against the direct solver, work-precision",
        "Measured: max relative error of the link multipliers against the direct (banded) \
         solve of the same system, against the wall time of one solve (median of repetitions, \
         one thread, release; written by `cargo xtask bench`). System: one step's Schur system \
         of a vertical rope of n particles at rest (links 0.1 m, 0.5 kg, top pinned, the \
         bottom particle mass-ratio times heavier), SPOOK h = 1/60 s, relaxation 4 steps. GS: \
         forward sweeps from zero (cold start), points labelled by the sweep count; the direct \
         solve is exact (its error drawn at 1e-16).",
        Axis::log("wall time per solve [us]"),
        Axis::log("max relative multiplier error [-]"),
    );
    c.legend = Legend::LowerRight;
    let mut cases: Vec<(String, String)> = Vec::new();
    for r in &t.rows {
        let key = (t.s(r, "n").to_string(), t.s(r, "mass_ratio").to_string());
        if !cases.contains(&key) {
            cases.push(key);
        }
    }
    for (k, (n, ratio)) in cases.iter().enumerate() {
        let what = format!("n = {n}, mass ratio {ratio}");
        let mut gs = Series::new(format!("Gauss-Seidel, {what}"), Style::LineMarkers, k);
        let mut d = Series::new(format!("direct, {what}"), Style::Markers, k);
        for r in t
            .rows
            .iter()
            .filter(|r| t.s(r, "n") == n && t.s(r, "mass_ratio") == ratio)
        {
            let (Some(us), Some(e)) = (t.f(r, "step_us"), t.f(r, "rel_error")) else {
                continue;
            };
            if t.s(r, "solver") == "direct" {
                d.points.push((us, e.max(1e-16)));
                d.labels.push("direct".into());
            } else {
                gs.points.push((us, e.max(1e-16)));
                gs.labels.push(t.s(r, "iterations").to_string());
            }
        }
        c.series.push(gs);
        c.series.push(d);
    }
    Ok(c)
}

fn particles_bounce(dir: &Path) -> Result<Chart, String> {
    let mut files: Vec<(String, Table)> = std::fs::read_dir(dir)
        .map_err(|e| e.to_string())?
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().to_string();
            (name.starts_with("particles_bounce_e") && name.ends_with(".csv"))
                .then(|| Some((name.clone(), Table::read(&dir.join(&name))?)))?
        })
        .collect();
    if files.is_empty() {
        return Err("no `particles_bounce_e*.csv` found".into());
    }
    files.sort_by(|a, b| a.0.cmp(&b.0));
    let mut c = Chart::new(
        "particles_bounce",
        "Particles: bouncing ball height",
        "Measured: height of a sphere dropped onto the floor, per coefficient of restitution e. \
         Scene: the bouncing-ball scenario (one sphere, dropped from rest), h = 1/60 s. The \
         apex after each bounce should be e^2 times the previous apex.",
        Axis::lin("time [s]"),
        Axis::lin("height y [m]"),
    );
    for (k, (name, t)) in files.iter().enumerate() {
        let e = name
            .trim_start_matches("particles_bounce_e")
            .trim_end_matches(".csv");
        let mut s = Series::new(format!("e = {e}"), Style::Line, k);
        for r in &t.rows {
            if let (Some(x), Some(y)) = (t.f(r, "t"), t.f(r, "y")) {
                s.points.push((x, y));
            }
        }
        c.series.push(s);
    }
    Ok(c)
}

fn particles_box(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "particles_box_300.csv")?;
    let mut c = Chart::new(
        "particles_box_300",
        "Particles: 300 spheres in a box, penetration and kinetic energy",
        "Measured: the deepest sphere-sphere or sphere-wall overlap and the total kinetic \
         energy at each step. Scene: the report's 300 spheres (radii 0.1..0.3 m) dropped into a \
         box, h = 1/60 s, 10 s.",
        Axis::lin("time [s]"),
        Axis::log("max penetration [m]; kinetic energy [J]"),
    );
    let mut pen = Series::new("max penetration [m]", Style::Line, 0);
    let mut ke = Series::new("kinetic energy [J]", Style::Line, 1);
    for r in &t.rows {
        let Some(x) = t.f(r, "t") else { continue };
        if let Some(p) = t.f(r, "max_penetration") {
            pen.points.push((x, p));
        }
        if let Some(k) = t.f(r, "kinetic") {
            ke.points.push((x, k));
        }
    }
    c.series.extend([pen, ke]);
    Ok(c)
}

/// Sweeps a contact solver needs to hold a stack, against mass ratio or stack height, one line
/// per method; `>N` (never held within N sweeps) is drawn at N, the exact chain solve (0 sweeps)
/// at 1.
fn rigid_iters(dir: &Path, csv: &str, x: &str) -> Result<Chart, String> {
    let t = read(dir, csv)?;
    let by_ratio = x == "mass_ratio";
    let (file, title, xaxis, scene) = if by_ratio {
        (
            "rigid_iters_mass_ratio",
            "Contact solvers: sweeps needed against mass ratio",
            Axis::log("mass ratio of the top sphere [-]"),
            "a column of 10 spheres (radii 0.1-0.3 m, mass 0.5 kg) on a box floor, the top one heavier",
        )
    } else {
        (
            "rigid_iters_height",
            "Contact solvers: sweeps needed against stack height",
            Axis::log("spheres in the stack [-]"),
            "a column of n spheres (radii 0.1-0.3 m, mass 0.5 kg) on a box floor",
        )
    };
    let mut c = Chart::new(
        file,
        title,
        &format!(
            "Measured: the smallest Gauss-Seidel sweep count per step at which the stack holds \
             (no divergence, largest penetration below 2 % of the smallest radius, kinetic \
             energy over the last 10 % of the run below 1e-6 of sum m g y). Scene: {scene}; \
             h = 0.02 s, 5 s. Substepping counts sweeps over all substeps. A point at the top \
             labelled > N never held within N sweeps; the exact chain solve of the normal rows \
             needs no sweep (drawn at 1)."
        ),
        xaxis,
        Axis::log("Gauss-Seidel sweeps per step [-]"),
    );
    c.legend = Legend::UpperLeft;
    c.series.extend(sweeps_needed_series(&t, x));
    Ok(c)
}

/// One series per `method` of a sweeps-needed CSV against column `x`: a `>N` entry (never held
/// within N) is drawn at N with the label `> N`, an exact solve (0 sweeps) at 1 labelled `exact`.
fn sweeps_needed_series(t: &Table, x: &str) -> Vec<Series> {
    let mut out = Vec::new();
    for (k, m) in t.distinct("method").iter().enumerate() {
        let mut series = Series::new(pretty(m), Style::LineMarkers, k);
        for r in t.rows.iter().filter(|r| t.s(r, "method") == m.as_str()) {
            let Some(xv) = t.f(r, x) else { continue };
            let raw = t.s(r, "sweeps_needed");
            if let Some(cap) = raw.strip_prefix('>').and_then(|v| v.parse::<f64>().ok()) {
                series.points.push((xv, cap));
                series.labels.push(format!("> {cap}"));
            } else if let Ok(v) = raw.parse::<f64>() {
                series.points.push((xv, v.max(1.0)));
                series.labels.push(if v == 0.0 {
                    "exact".into()
                } else {
                    String::new()
                });
            }
        }
        out.push(series);
    }
    out
}

fn rigid_iters_mass_ratio(dir: &Path) -> Result<Chart, String> {
    rigid_iters(dir, "rigid_iterations_vs_mass_ratio.csv", "mass_ratio")
}

fn rigid_iters_height(dir: &Path) -> Result<Chart, String> {
    rigid_iters(dir, "rigid_iterations_vs_height.csv", "height")
}

/// Sweeps each method needs to hold the 3-2-1 pyramid, against the top sphere's mass ratio.
fn rigid_pyramid_sweeps(dir: &Path) -> Result<Chart, String> {
    let t = read(dir, "rigid_pyramid_sweeps_vs_mass_ratio.csv")?;
    let mut c = Chart::new(
        "rigid_pyramid_sweeps",
        "3-2-1 pyramid: sweeps needed against the top's mass ratio",
        "Measured: the smallest Gauss-Seidel sweep count per step at which the pyramid holds \
         over 10 s (no divergence, top sink below 1 % of its radius, kinetic energy over the \
         last second below 1e-8 of sum m g y). Scene: six frictionless spheres (r = 0.5 m, \
         mass 1 kg) in a box whose floor is exactly three diameters wide, the top one heavier; \
         h = 1/60 s. A point at the top labelled > N never held within N sweeps; the direct \
         sparse LDLT of the normal rows with an active set needs no sweep (drawn at 1).",
        Axis::log("mass ratio of the top sphere [-]"),
        Axis::log("Gauss-Seidel sweeps per step [-]"),
    );
    c.legend = Legend::UpperLeft;
    c.series.extend(sweeps_needed_series(&t, "mass_ratio"));
    Ok(c)
}

#[cfg(test)]
mod spec_tests {
    use super::{charted, csv_matches};

    #[test]
    fn a_pattern_matches_its_star_and_nothing_else() {
        assert!(csv_matches(
            "particles_bounce_e*.csv",
            "particles_bounce_e0.5.csv"
        ));
        assert!(!csv_matches(
            "particles_bounce_e*.csv",
            "particles_bounce_e0.5.svg"
        ));
        assert!(!csv_matches(
            "particles_bounce_e*.csv",
            "particles_bounce_e.cs"
        ));
        assert!(csv_matches("cloth_stability.csv", "cloth_stability.csv"));
        assert!(!csv_matches(
            "cloth_stability.csv",
            "cloth_stability.csv.tmp"
        ));
    }

    #[test]
    fn a_csv_with_more_than_its_chart_is_still_tabled() {
        // Drawn completely: not tabled. Drawn in part (`also_table`) or not drawn: tabled.
        assert!(charted("cloth_stability.csv") && charted("particles_bounce_e0.9.csv"));
        assert!(!charted("rope_heavy_end.csv") && !charted("rope_iters_length.csv"));
        assert!(!charted("rope_heavy_end_1e5.csv") && !charted("rigid_stack.csv"));
    }
}
