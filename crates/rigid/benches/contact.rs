//! Rigid-sphere pits with SPOOK contacts: ms per step at the settings that meet the quality
//! figures (20 warm-started sweeps, one step of 1/60 s), split into broad phase, narrow phase
//! and solve (including integration).
//!
//! Each phase is timed by running whole steps with the system's phase timings on
//! (`RigidSpheres::set_timings`, the step statistics' `phases`) and returning only that
//! phase's time to criterion (`solve` includes the integration).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use vsim_rigid::{ContactMethod, RigidConfig, RigidSpheres};
use vsim_spook_solver::{
    ContactBodies, ContactRows, ContactSettings, ContactSolver,
    contact::{SparseLdl, SymCsc},
};
use vsim_testkit::scenes::rigid::{pit, pyramid_2d};

fn settled(n: usize, half: f64, seconds: f64) -> (RigidSpheres, f64) {
    let cfg = RigidConfig {
        iterations: 20,
        ..RigidConfig::default()
    };
    let sc = pit(n, 0.05, 0.15, half, 0.5, cfg, 7);
    let mut sys = sc.build().expect("pit builds");
    for _ in 0..(seconds / sc.h) as usize {
        sys.step(sc.h).expect("pit steps");
    }
    (sys, sc.h)
}

/// Times `iters` steps; returns the time of phase `which` (0 broad, 1 narrow, 2 solve and
/// integration, 3 the whole step) from the step statistics.
fn run(sys: &mut RigidSpheres, h: f64, iters: u64, which: usize) -> Duration {
    sys.set_timings(true);
    let mut t = [Duration::ZERO; 4];
    for _ in 0..iters {
        let p = sys.step(h).expect("pit steps").phases;
        t[0] += p.broad;
        t[1] += p.narrow;
        t[2] += p.solve + p.integrate;
        t[3] += p.total();
    }
    black_box(sys.positions()[0]);
    t[which]
}

fn pits(c: &mut Criterion) {
    for (name, n, half, secs) in [("pit_1k", 1000, 1.5, 4.0), ("pit_10k", 10_000, 5.0, 4.0)] {
        let (sys, h) = settled(n, half, secs);
        let mut g = c.benchmark_group(name);
        g.sample_size(10);
        g.measurement_time(Duration::from_secs(if n > 5000 { 8 } else { 3 }));
        for (which, phase) in ["broad", "narrow", "solve", "step"].iter().enumerate() {
            let mut s = sys.clone();
            g.bench_function(*phase, |b| {
                b.iter_custom(|iters| run(&mut s, h, iters, which))
            });
        }
        g.finish();
    }
}

/// One direct solve of the normal rows (no friction sweeps) of the contact problem
/// `(rows, v, w)`: with `cold`, a fresh solver (symbolic analysis included), else the same
/// solver again (the analysis reused: factorisation and solve only).
fn direct_solve(
    solver: &mut ContactSolver,
    rows: &ContactRows,
    v: &[vsim_math::Vec3],
    w: &[f64],
    cold: bool,
) -> vsim_spook_solver::ContactStats {
    if cold {
        *solver = ContactSolver::new();
    }
    let mut r = rows.clone();
    solve_rows(solver, &mut r, v, w)
}

fn solve_rows(
    solver: &mut ContactSolver,
    r: &mut ContactRows,
    v: &[vsim_math::Vec3],
    w: &[f64],
) -> vsim_spook_solver::ContactStats {
    let mut vel = v.to_vec();
    let mut bodies = ContactBodies {
        v: &mut vel,
        inv_mass: w,
        omega: &mut [],
        inv_inertia: &[],
    };
    let settings = ContactSettings {
        method: ContactMethod::Direct,
        iterations: 0,
        ..ContactSettings::default()
    };
    black_box(solver.solve(r, &mut bodies, &settings))
}

/// The direct island solve against island size: plane triangular pyramids of 3 to 50 layers
/// (one island each, after 10 steps) and the settled 1k and 10k pits (4 s), warm-started from
/// their own converged solution; `cold` includes the symbolic analysis (minimum degree,
/// elimination tree) and the buffers' first allocation, `warm` reuses them. Time per contact
/// row = time / rows (rows, active-set rounds and factor size printed once per problem).
fn direct_islands(c: &mut Criterion) {
    let mut problems = Vec::new();
    for layers in [3usize, 10, 20, 50] {
        let sc = pyramid_2d(layers, 1000.0, RigidConfig::default());
        let mut sys = sc.build().expect("pyramid builds");
        for _ in 0..10 {
            sys.step(sc.h).expect("pyramid steps");
        }
        problems.push((
            format!("pyramid_{layers}"),
            sys.contact_problem(sc.h).expect("contact problem"),
        ));
    }
    for (name, n, half) in [("pit_1k", 1000, 1.5), ("pit_10k", 10_000, 5.0)] {
        let (mut sys, h) = settled(n, half, 4.0);
        problems.push((
            name.to_string(),
            sys.contact_problem(h).expect("contact problem"),
        ));
    }
    // Steady state: warm-start every problem from its own converged direct solution, as a
    // step after a step solved the same way (the active set then settles in one round).
    for (_, (rows, v, w)) in &mut problems {
        let mut r = rows.clone();
        solve_rows(&mut ContactSolver::new(), &mut r, v, w);
        rows.lambda_n.clone_from(&r.lambda_n);
    }
    let mut g = c.benchmark_group("direct_island");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(2));
    for (name, (rows, v, w)) in &problems {
        for cold in [true, false] {
            let mut solver = ContactSolver::new();
            let st = direct_solve(&mut solver, rows, v, w, true);
            if cold {
                // The same problem from lambda = 0 (no warm start): the rounds a transient
                // costs.
                let mut r0 = rows.clone();
                r0.lambda_n.fill(0.0);
                let s0 = solve_rows(&mut ContactSolver::new(), &mut r0, v, w);
                eprintln!(
                    "direct_island/{name} from lambda = 0: {} factorisations, {} rounds \
                     (most per island {}), {} fallbacks",
                    s0.factorisations, s0.rounds, s0.max_island_rounds, s0.fallbacks
                );
                eprintln!(
                    "direct_island/{name}: {} contact rows, {} factorisations, {} projected-Newton \
                     rounds (most per island {}), factor nnz {}",
                    rows.len(),
                    st.factorisations,
                    st.rounds,
                    st.max_island_rounds,
                    st.factor_nnz
                );
            }
            let label = format!("{name}/{}", if cold { "cold" } else { "warm" });
            g.bench_function(label, |b| {
                b.iter(|| direct_solve(&mut solver, rows, v, w, cold));
            });
        }
    }
    g.finish();
    // The parts of one factorisation: symbolic analysis (minimum degree, elimination tree,
    // column counts: what a changed contact pattern costs) against the numeric `L D Lᵀ` (what
    // every step and every round with a new free set costs), over every direct island of the
    // problem with all rows free.
    let mut g = c.benchmark_group("direct_island_parts");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(2));
    for (name, (rows, v, w)) in &problems {
        let mut solver = ContactSolver::new();
        direct_solve(&mut solver, rows, v, w, true);
        let mats: Vec<SymCsc> = (0..)
            .map_while(|i| solver.direct_matrix(i).cloned())
            .collect();
        let mut ldls: Vec<SparseLdl> = mats
            .iter()
            .map(|a| {
                let mut l = SparseLdl::default();
                l.analyse(a);
                l
            })
            .collect();
        let active: Vec<Vec<bool>> = mats.iter().map(|a| vec![true; a.n]).collect();
        let nnz: usize = ldls.iter().map(SparseLdl::factor_nnz).sum();
        let n: usize = mats.iter().map(|a| a.n).sum();
        eprintln!(
            "direct_island_parts/{name}: {} islands, {n} rows, nnz(D) {}, nnz(L) {nnz}",
            mats.len(),
            mats.iter().map(|a| a.row_idx.len()).sum::<usize>()
        );
        g.bench_function(format!("{name}/analyse"), |b| {
            b.iter(|| {
                for (l, a) in ldls.iter_mut().zip(&mats) {
                    l.analyse(a);
                }
            });
        });
        g.bench_function(format!("{name}/factor"), |b| {
            b.iter(|| {
                for ((l, a), act) in ldls.iter_mut().zip(&mats).zip(&active) {
                    black_box(l.factor(a, act));
                }
            });
        });
    }
    g.finish();
}

criterion_group!(benches, pits, direct_islands);
criterion_main!(benches);
