//! `cargo xtask bench [--quick] [--only NAME]`: scaling runs with fitted exponents.
//!
//! Each benchmark times one operation through the crates' public APIs with
//! [`std::time::Instant`] at a range of sizes: every repetition runs the operation enough times
//! to last about 2 ms and the median over the repetitions is taken. The exponent `p` of
//! `t = c N^p` is the least-squares slope of `ln t` against `ln N`. Output, under
//! `target/bench/`: `bench_<name>.csv`, `bench_<name>.svg` (log–log), `bench.md` (summary), and
//! `rope_work_precision.csv` for the verification report's rope chart.
//!
//! - `octree`: build + all overlapping pairs, N = 1k .. 1M spheres at 30 % volume fraction;
//! - `cloth`: one step per integrator, square grids of 16² .. 256² particles;
//! - `rope`: one step of a swinging rope, direct solver (10 .. 1000 particles) and Gauss–Seidel
//!   to 1e-6 m/s (10 .. 300); and the work-precision of Gauss–Seidel sweeps against the direct solve;
//! - `pit`: one step of the sphere pit after settling, N = 1k .. 30k spheres (`--quick`: 10k).
//!
//! Times are of this machine at the time of the run (one thread); compare ratios within a run.

use crate::report::chart::{Axis, Chart, Series, Style};
use crate::report::num;
use crate::util::Outcome;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;
use vsim_math::Real;
use vsim_octree::{Octree, OctreeConfig};
use vsim_spook_solver::{Bodies, GsSettings, Row, Solver, SolverKind, SweepOrder};
use vsim_springs::{Integrator, REPORT_H};
use vsim_testkit::scenes::particles::sphere_pit;
use vsim_testkit::sets::{cloth_grid, octree_set, swinging_rope};

/// Median and minimum seconds per call of `f` over `reps` repetitions, each of enough calls to
/// last about `target` seconds (calibrated on one call).
fn time(reps: usize, target: f64, mut f: impl FnMut()) -> (f64, f64) {
    let t0 = Instant::now();
    f();
    let once = t0.elapsed().as_secs_f64().max(1e-9);
    let inner = ((target / once).ceil() as usize).clamp(1, 1_000_000);
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..inner {
                f();
            }
            t.elapsed().as_secs_f64() / inner as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0])
}

/// Least-squares slope and intercept of `ln y` against `ln x` (points with x, y > 0).
pub fn fit_loglog(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let p: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

/// One timed series: a name and (size, median s, min s) points.
struct Curve {
    name: String,
    pts: Vec<(f64, f64, f64)>,
}

impl Curve {
    fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            pts: Vec::new(),
        }
    }
    fn exponent(&self) -> Option<f64> {
        fit_loglog(&self.pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>()).map(|f| f.0)
    }
}

/// A benchmark's result: curves and the text for its chart.
struct Bench {
    name: &'static str,
    title: &'static str,
    caption: String,
    x_label: &'static str,
    /// Divide times by this (1e-3 → ms) and label the y axis with `y_label`.
    unit: f64,
    y_label: &'static str,
    curves: Vec<Curve>,
}

fn octree(quick: bool) -> Bench {
    let sizes: &[usize] = if quick {
        &[1_000, 3_000, 10_000, 30_000, 100_000]
    } else {
        &[1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000]
    };
    let mut c = Curve::new("octree build + pairs");
    let mut pairs_per_sphere = Vec::new();
    for &n in sizes {
        let spheres = octree_set(n);
        let mut tree = Octree::new(OctreeConfig::default());
        let mut out = Vec::new();
        let reps = if n >= 300_000 { 3 } else { 7 };
        let (med, min) = time(reps, 2e-3, || {
            tree.build(black_box(&spheres));
            tree.pairs(&mut out);
            black_box(out.len());
        });
        pairs_per_sphere.push(out.len() as f64 / n as f64);
        c.pts.push((n as f64, med, min));
        eprintln!("  octree n={n}: {:.3} ms", med * 1e3);
    }
    let pps = pairs_per_sphere.iter().sum::<f64>() / pairs_per_sphere.len() as f64;
    Bench {
        name: "octree",
        title: "Octree broad phase: build + pairs against sphere count",
        caption: format!(
            "Measured: wall time of Octree::build then Octree::pairs (all overlapping pairs), \
             median of repetitions, one thread. Set: N spheres, radii uniform in [0.05, 0.15] m, \
             centres uniform in a cube sized for a 30 % volume fraction (SplitMix64 seed 1), \
             about {pps:.1} pairs per sphere; default OctreeConfig. Dashed: the fit t = c N^p."
        ),
        x_label: "spheres N [-]",
        unit: 1e-3,
        y_label: "time per build + pairs [ms]",
        curves: vec![c],
    }
}

fn cloth(quick: bool) -> Bench {
    let sizes: &[u32] = if quick {
        &[16, 32, 64, 128]
    } else {
        &[16, 32, 64, 128, 256]
    };
    let mut curves = Vec::new();
    for integrator in Integrator::ALL {
        let mut c = Curve::new(integrator.name());
        for &n in sizes {
            let base = cloth_grid(n, integrator, 1.0);
            let mut sys = base.clone();
            for _ in 0..10 {
                let _ = sys.step(REPORT_H);
            }
            let mut steps = 0u32;
            let reps = if n >= 256 { 3 } else { 5 };
            let (med, min) = time(reps, 2e-3, || {
                // Restart every 1000 steps so explicit Euler's slow growth never matters.
                steps += 1;
                if steps % 1000 == 0 {
                    sys = base.clone();
                }
                let _ = black_box(sys.step(black_box(REPORT_H)));
            });
            let particles = (n * n) as f64;
            c.pts.push((particles, med, min));
            eprintln!("  cloth {} {n}x{n}: {:.3} ms", integrator.name(), med * 1e3);
        }
        curves.push(c);
    }
    Bench {
        name: "cloth",
        title: "Cloth: one step against particle count, per integrator",
        caption: "Measured: wall time of one SpringSystem::step (h = 0.0166 s), median of \
                  repetitions, one thread. Scene: a square n x n grid cloth (2 m x 4 m, \
                  the report's mass and stiffness), top edge pinned, hanging under gravity, \
                  n = 16 .. 256 (structural, shear and bend springs), after 10 warm-up steps. \
                  Implicit Euler solves its linear system by preconditioned CG each step. \
                  Dashed: the fit t = c N^p."
            .into(),
        x_label: "particles N [-]",
        unit: 1e-3,
        y_label: "time per step [ms]",
        curves,
    }
}

fn rope(quick: bool) -> Bench {
    let sizes: &[usize] = if quick {
        &[10, 30, 100, 300]
    } else {
        &[10, 30, 100, 300, 1000]
    };
    let mut curves = Vec::new();
    for (kind, name) in [
        (SolverKind::Direct, "direct (banded factorisation)"),
        (SolverKind::GaussSeidel, "Gauss-Seidel to 1e-6 m/s"),
    ] {
        let mut c = Curve::new(name);
        for &n in sizes {
            // Gauss-Seidel to 1e-6 m/s needs of the order of n^2 sweeps: at 1000 particles a
            // step takes seconds, so it stops at 300 (criterion's rope bench has n = 1000).
            if kind == SolverKind::GaussSeidel && n > 300 {
                continue;
            }
            let base = swinging_rope(n, kind);
            let mut r = base.clone();
            let reps = if n >= 1000 { 3 } else { 5 };
            // Each call steps a fresh clone of the same state, so every call solves the same
            // system; the clone is a small part of the cost (it is O(n) like the step).
            let (med, min) = time(reps, 2e-3, || {
                r.clone_from(&base);
                black_box(r.step(1.0 / 60.0).ok());
            });
            c.pts.push((n as f64, med, min));
            eprintln!("  rope {name} n={n}: {:.4} ms", med * 1e3);
        }
        curves.push(c);
    }
    Bench {
        name: "rope",
        title: "Rope: one step against chain length, direct against Gauss-Seidel",
        caption: "Measured: wall time of one Rope::step (h = 1/60 s) from the same state, \
                  median of repetitions, one thread (includes copying the state). Scene: a \
                  rope of n particles (links 0.1 m, 0.5 kg) hanging from a pin, released 10 \
                  degrees from vertical, geometric stiffness on, after 20 warm-up steps. \
                  Gauss-Seidel: forward sweeps, warm-started, until the residual is below \
                  1e-6 m/s. Dashed: the fit t = c N^p."
            .into(),
        x_label: "particles n [-]",
        unit: 1e-3,
        y_label: "time per step [ms]",
        curves,
    }
}

/// Work-precision of the rope's linear solve: GS with a fixed sweep count (cold start) against
/// the direct solve. Writes `rope_work_precision.csv`.
fn rope_work_precision(dir: &Path, quick: bool) -> std::io::Result<String> {
    let mut csv = String::from("n,mass_ratio,solver,iterations,step_us,rel_error\n");
    let cases: &[(usize, Real)] = if quick {
        &[(20, 1.0), (20, 100.0)]
    } else {
        &[(20, 1.0), (20, 100.0), (200, 1.0)]
    };
    for &(n, ratio) in cases {
        let (rows0, im, v0) = crate::verify::chain_system(n, ratio);
        let solve = |kind, gs, rows: &mut Vec<Row>| {
            let mut s = Solver::new(rows, &im, kind, gs).expect("solver");
            let mut v = v0.clone();
            let run = || {
                for r in rows.iter_mut() {
                    r.lambda = 0.0;
                }
                v.copy_from_slice(&v0);
                s.solve(
                    rows,
                    &mut Bodies {
                        inv_mass: &im,
                        inv_inertia: &[],
                        v: &mut v,
                        w: &mut [],
                    },
                )
                .expect("solve");
            };
            // Every call starts cold from the same state, so the last call's multipliers are
            // every call's.
            let (med, _) = time(5, 2e-3, run);
            let lambdas: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
            (lambdas, med)
        };
        let mut rows = rows0.clone();
        let (exact, t_direct) = solve(SolverKind::Direct, GsSettings::default(), &mut rows);
        let scale = exact.iter().fold(0.0 as Real, |m, x| m.max(x.abs()));
        let _ = writeln!(csv, "{n},{ratio},direct,0,{},0", t_direct * 1e6);
        for it in [1u32, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000] {
            let gs = GsSettings {
                max_iterations: it,
                tolerance: 0.0,
                order: SweepOrder::Forward,
                warm_start: false,
            };
            let mut rows = rows0.clone();
            let (l, t) = solve(SolverKind::GaussSeidel, gs, &mut rows);
            let err = l
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, Real::max)
                / scale;
            let _ = writeln!(csv, "{n},{ratio},gauss_seidel,{it},{},{err:.6e}", t * 1e6);
        }
        eprintln!("  rope work-precision n={n} ratio {ratio}: done");
    }
    crate::verify::write_atomic(&dir.join("rope_work_precision.csv"), csv.as_bytes())?;
    Ok(csv)
}

fn pit(quick: bool) -> Bench {
    let sizes: &[usize] = if quick {
        &[1_000, 3_000, 10_000]
    } else {
        &[1_000, 3_000, 10_000, 30_000]
    };
    let mut c = Curve::new("particle step (broad + narrow phase, contacts)");
    for &n in sizes {
        // Same density of spheres per floor area as the 10k criterion scene (half = 5 m).
        let half = 5.0 * (n as Real / 10_000.0).sqrt();
        let mut sys = sphere_pit(n, 0.05, 0.15, half, 7)
            .build()
            .expect("valid scene");
        let settle = if n >= 30_000 { 60 } else { 120 };
        for _ in 0..settle {
            sys.step(1.0 / 60.0).expect("no divergence");
        }
        let reps = if n >= 30_000 { 3 } else { 5 };
        let (med, min) = time(reps, 5e-3, || {
            black_box(sys.step(1.0 / 60.0).ok());
        });
        c.pts.push((n as f64, med, min));
        eprintln!("  pit n={n}: {:.3} ms", med * 1e3);
    }
    Bench {
        name: "pit",
        title: "Sphere pit: one particle step against sphere count",
        caption: "Measured: wall time of one ParticleSystem::step (h = 1/60 s: octree broad \
                  phase on swept spheres, contacts, integration), median of repetitions, one \
                  thread, the system advancing between calls. Scene: sphere_pit(N, radii \
                  0.05..0.15 m, seed 7), floor area scaled with N (10k on a 10 m x 10 m floor), \
                  after 2 s of settling (1 s from 30k). Dashed: the fit t = c N^p."
            .into(),
        x_label: "spheres N [-]",
        unit: 1e-3,
        y_label: "time per step [ms]",
        curves: vec![c],
    }
}

fn chart(b: &Bench) -> Chart {
    let mut c = Chart::new(
        &format!("bench_{}", b.name),
        b.title,
        &b.caption,
        Axis::log(b.x_label),
        Axis::log(b.y_label),
    );
    for (k, cu) in b.curves.iter().enumerate() {
        let p = cu.exponent();
        let mut s = Series::new(
            match p {
                Some(p) => format!("{} (p = {p:.2})", cu.name),
                None => cu.name.clone(),
            },
            Style::LineMarkers,
            k,
        );
        s.points = cu.pts.iter().map(|q| (q.0, q.1 / b.unit)).collect();
        c.series.push(s);
        if let Some((slope, icpt)) =
            fit_loglog(&cu.pts.iter().map(|q| (q.0, q.1)).collect::<Vec<_>>())
        {
            let (lo, hi) = (cu.pts[0].0, cu.pts[cu.pts.len() - 1].0);
            let mut f = Series::new(format!("fit {}", cu.name), Style::Dashed, k);
            f.points = [lo, hi]
                .iter()
                .map(|&x| (x, (icpt + slope * x.ln()).exp() / b.unit))
                .collect();
            c.series.push(f);
        }
    }
    c
}

fn write_bench(dir: &Path, b: &Bench) -> std::io::Result<()> {
    let mut csv = String::from("series,n,median_s,min_s\n");
    for c in &b.curves {
        for p in &c.pts {
            let _ = writeln!(csv, "{},{},{:.6e},{:.6e}", c.name, p.0, p.1, p.2);
        }
    }
    crate::verify::write_atomic(&dir.join(format!("bench_{}.csv", b.name)), csv.as_bytes())?;
    let svg = chart(b).svg().map_err(std::io::Error::other)?;
    crate::verify::write_atomic(&dir.join(format!("bench_{}.svg", b.name)), svg.as_bytes())
}

/// A benchmark: runs at quick or full sizes.
type BenchFn = fn(bool) -> Bench;

/// Runs the benchmarks, writes `target/bench/*` and prints the summary table.
pub fn main(quick: bool, only: Option<&str>) -> Outcome {
    let dir = crate::util::target_dir().join("bench");
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return Err(format!("cannot create {}: {e}", dir.display()));
    }
    let wanted = |name: &str| only.is_none_or(|o| name.contains(o));
    let t0 = Instant::now();
    let runs: [(&str, BenchFn); 4] = [
        ("octree", octree),
        ("cloth", cloth),
        ("rope", rope),
        ("pit", pit),
    ];
    let mut done = Vec::new();
    for (name, f) in runs {
        if !wanted(name) {
            continue;
        }
        eprintln!("bench {name} ...");
        let b = f(quick);
        if let Err(e) = write_bench(&dir, &b) {
            return Err(format!("cannot write {name}: {e}"));
        }
        done.push(b);
    }
    let mut wp = None;
    if wanted("rope") {
        eprintln!("bench rope work-precision ...");
        match rope_work_precision(&dir, quick) {
            Ok(csv) => wp = Some(csv),
            Err(e) => {
                return Err(format!("cannot write rope_work_precision.csv: {e}"));
            }
        }
    }
    let mut md = String::from("# vsim scaling benchmarks\n\n");
    let _ = writeln!(
        md,
        "Written by `cargo xtask bench{}` in {:.0} s. Median wall time of repetitions, one \
         thread, this machine; the exponent p is the least-squares slope of ln t against ln N \
         (t = c N^p). Criterion micro benchmarks: `cargo bench`, report at \
         [../criterion/report/index.html](../criterion/report/index.html).\n",
        if quick { " --quick" } else { "" },
        t0.elapsed().as_secs_f64()
    );
    let mut table = String::from(
        "| benchmark | series | N range | time at smallest N | time at largest N | exponent p |\n\
         |---|---|---|---:|---:|---:|\n",
    );
    println!(
        "\n{:<8} {:<48} {:>18} {:>14} {:>14} {:>6}",
        "bench", "series", "N range", "t(N min)", "t(N max)", "p"
    );
    for b in &done {
        for c in &b.curves {
            let (Some(first), Some(last)) = (c.pts.first(), c.pts.last()) else {
                continue;
            };
            let p = c.exponent().map_or("-".into(), |p| format!("{p:.2}"));
            let range = format!("{}..{}", num(first.0), num(last.0));
            let t = |s: f64| format!("{} ms", num(s * 1e3));
            println!(
                "{:<8} {:<48} {:>18} {:>14} {:>14} {:>6}",
                b.name,
                c.name,
                range,
                t(first.1),
                t(last.1),
                p
            );
            let _ = writeln!(
                table,
                "| {} | {} | {} | {} | {} | {} |",
                b.name,
                c.name,
                range,
                t(first.1),
                t(last.1),
                p
            );
        }
    }
    md.push_str(&table);
    md.push('\n');
    for b in &done {
        let _ = writeln!(
            md,
            "## {}\n\n![{}](bench_{}.svg)\n\n{}\n\nData: [bench_{}.csv](bench_{}.csv)\n",
            b.title, b.title, b.name, b.caption, b.name, b.name
        );
    }
    if let Some(csv) = wp {
        let t = crate::report::csv::Table::parse(&csv);
        let _ = writeln!(
            md,
            "## Rope linear solve: Gauss-Seidel sweeps against the direct solve\n\n\
             Data: [rope_work_precision.csv](rope_work_precision.csv) (charted in the \
             verification report). Cold-started forward sweeps on one step's Schur system of \
             a vertical rope at rest, h = 1/60 s.\n\n\
             | n | mass ratio | solver | sweeps | time per solve [us] | max rel multiplier error |\n\
             |---:|---:|---|---:|---:|---:|"
        );
        for r in &t.rows {
            let _ = writeln!(md, "| {} |", r.join(" | "));
        }
        md.push('\n');
    }
    if let Err(e) = crate::verify::write_atomic(&dir.join("bench.md"), md.as_bytes()) {
        return Err(format!("cannot write bench.md: {e}"));
    }
    println!(
        "\nbench: {} in {:.0} s",
        dir.join("bench.md").display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::fit_loglog;

    #[test]
    fn fit_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [1.0, 10.0, 100.0, 1000.0]
            .iter()
            .map(|&x: &f64| (x, 3.0 * x.powf(1.5)))
            .collect();
        let (p, c) = fit_loglog(&pts).expect("fit");
        assert!((p - 1.5).abs() < 1e-12);
        assert!((c.exp() - 3.0).abs() < 1e-9);
        assert!(fit_loglog(&pts[..1]).is_none());
    }
}
