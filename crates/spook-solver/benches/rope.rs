//! Rope and solver speed: one rope step (direct vs Gauss–Seidel to tolerance), one Gauss–Seidel
#![allow(clippy::needless_range_loop, missing_docs)]
//! sweep per row, one direct chain solve per link, and the heavy-end remedies' cost per step.
//!
//! `CARGO_TARGET_DIR=/work/target-spook cargo bench -p vsim-spook-solver --bench rope`

use criterion::{BatchSize, Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use vsim_math::{Real, Vec3};
use vsim_spook_solver::{
    Block, Bodies, GsSettings, Rope, RopeMethod, Row, Solver, SolverKind, SweepOrder,
};
use vsim_testkit::cpu::thread_cpu;
use vsim_testkit::scenes::rope::heavy_end_rope;

const H: Real = 1.0 / 60.0;

/// A rope of `n` particles hanging from a pin, tilted 10 degrees and swinging (geometric
/// stiffness keeps long ropes stable at h = 1/60), after 20 warm-up steps (shared with
/// `cargo xtask bench`).
fn swinging(n: usize, solver: SolverKind) -> Rope {
    vsim_testkit::sets::swinging_rope(n, solver)
}

fn rope_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("rope_step");
    g.sample_size(10);
    for n in [10usize, 100, 1000] {
        for (kind, name) in [
            (SolverKind::Direct, "direct"),
            (SolverKind::GaussSeidel, "gs_tol_1e-6"),
        ] {
            let rope = swinging(n, kind);
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(format!("{name}/{n}"), |b| {
                b.iter_batched_ref(
                    || rope.clone(),
                    |r| black_box(r.step(H).expect("step")),
                    BatchSize::SmallInput,
                )
            });
        }
    }
    g.finish();
}

fn chain_rows(n: usize) -> (Vec<Row>, Vec<Real>, Vec<Vec3>) {
    let mut inv_mass = vec![2.0; n + 1];
    inv_mass[0] = 0.0;
    let rows = (0..n)
        .map(|k| {
            let u = Vec3::new((k as Real * 0.1).sin(), 1.0, 0.0).normalize();
            let mut r = Row::new(
                Block::linear(k as u32, u),
                Some(Block::linear(k as u32 + 1, -u)),
            );
            r.q = 0.01;
            r
        })
        .collect();
    let v = vec![Vec3::new(0.0, -0.1, 0.0); n + 1];
    (rows, inv_mass, v)
}

/// One direct solve of an `n`-link chain, by three paths in one run: `generic_residual` is the path as it was before the
/// fused chain solve (tree factor in leaves-first order, separate RHS, assembly, permuted
/// substitutions, impulse and residual passes); `generic` the same without the residual;
/// `chain` the fused chain solve (one pass down, one back), the default for a rope.
///
/// Timed as the thread's CPU time over a whole batch of solves (the schedstat clock advances
/// in scheduler ticks of ~4 ms, so single solves cannot be timed with it; 40 equal batches of
/// ~200 ms, so a batch's tick error is ~2 %). The solves of a
/// batch follow each other from the velocities the last one left (reset per batch): a direct
/// solve does the same work whatever the values (no branch depends on them but the pivot
/// test, and the rows stay fixed), so this times the solve alone.
fn direct_chain_solve(c: &mut Criterion) {
    let mut g = c.benchmark_group("direct_chain_solve");
    // Equal batches (not criterion's growing ones): each sample must span many ticks.
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(40);
    g.measurement_time(Duration::from_secs(8));
    for n in [10usize, 1000, 10_000, 100_000] {
        for (name, generic, residual) in [
            ("generic_residual", true, true),
            ("generic", true, false),
            ("chain", false, false),
        ] {
            let (mut rows, im, v0) = chain_rows(n);
            let mut s =
                Solver::new(&rows, &im, SolverKind::Direct, GsSettings::default()).expect("solver");
            s.set_generic_direct(generic);
            s.set_direct_residual(residual);
            let mut v = v0.clone();
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(format!("{name}/{n}"), |b| {
                b.iter_custom(|iters| {
                    v.copy_from_slice(&v0);
                    let t0 = thread_cpu();
                    for _ in 0..iters {
                        black_box(
                            s.solve(
                                &mut rows,
                                &mut Bodies {
                                    inv_mass: &im,
                                    inv_inertia: &[],
                                    v: &mut v,
                                    w: &mut [],
                                },
                            )
                            .expect("solve"),
                        );
                    }
                    thread_cpu() - t0
                })
            });
        }
    }
    g.finish();
}

fn gs_sweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("gs_sweep");
    for n in [10usize, 1000, 100_000] {
        let (mut rows, im, v0) = chain_rows(n);
        let gs = GsSettings {
            max_iterations: 1,
            tolerance: 0.0,
            order: SweepOrder::Forward,
            warm_start: false,
        };
        let mut s = Solver::new(&rows, &im, SolverKind::GaussSeidel, gs).expect("solver");
        let mut v = v0.clone();
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{n}"), |b| {
            b.iter(|| {
                v.copy_from_slice(&v0);
                black_box(
                    s.solve(
                        &mut rows,
                        &mut Bodies {
                            inv_mass: &im,
                            inv_inertia: &[],
                            v: &mut v,
                            w: &mut [],
                        },
                    )
                    .expect("solve"),
                )
            })
        });
    }
    g.finish();
}

fn heavy_end_methods(c: &mut Criterion) {
    let mut g = c.benchmark_group("heavy_end_step");
    let base = RopeMethod {
        newton_tolerance: 1e-9,
        ..RopeMethod::default()
    };
    let gs = RopeMethod {
        geometric_stiffness: 1.0,
        ..base
    };
    for (name, m) in [
        ("plain", base),
        ("geometric_stiffness", gs),
        (
            "gs+projection1",
            RopeMethod {
                projection_iterations: 1,
                ..gs
            },
        ),
        (
            "gs+projection3",
            RopeMethod {
                projection_iterations: 3,
                ..gs
            },
        ),
        (
            "substeps10",
            RopeMethod {
                substeps: 10,
                ..base
            },
        ),
        (
            "implicit_newton2",
            RopeMethod {
                implicit_newton: 2,
                ..base
            },
        ),
        (
            "implicit_newton5",
            RopeMethod {
                implicit_newton: 5,
                ..base
            },
        ),
        (
            "implicit_bdf2_20",
            RopeMethod {
                implicit_bdf2: 20,
                ..base
            },
        ),
        (
            "implicit_midpoint50",
            RopeMethod {
                implicit_midpoint: 50,
                ..base
            },
        ),
        (
            "implicit_gauss_newton100",
            RopeMethod {
                implicit_iterations: 100,
                ..base
            },
        ),
    ] {
        let mut d = heavy_end_rope(20, 1000.0);
        d.method = m;
        let mut r = d.build().expect("scene");
        for _ in 0..30 {
            r.step(H).expect("warm-up");
        }
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || r.clone(),
                |r| black_box(r.step(H).expect("step")),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    rope_step,
    direct_chain_solve,
    gs_sweep,
    heavy_end_methods
);
criterion_main!(benches);
