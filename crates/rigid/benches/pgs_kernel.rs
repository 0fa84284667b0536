//! The projected Gauss–Seidel contact kernel alone, on the contact problem of the settled
//! 10 000-sphere pit (4 s at 20 sweeps, with and without rotation), one thread, f64.
//!
//! Times are the solving thread's CPU time (`/proc/thread-self/schedstat`; the wall clock
//! where it is missing): on a shared machine the wall clock also counts the time the thread
//! waited for a core. The rows' copy before each solve is not timed.
//!
//! Each problem is solved with `ContactMethod::Pgs` from its own warm start at 0 sweeps
//! (preparation, warm start and restitution only) and at 20 sweeps by three kernels: the
//! per-row reference in row order (`ContactSolver::set_row_order`), and the coloured block
//! kernel with its blocks one row at a time (`ContactSolver::set_one_row_at_a_time`) or
//! lane-parallel (the default; the same bits), the last also with a fresh colouring at every
//! solve (`_fresh`; the others solve the same rows again and so reuse theirs). A kernel's cost per contact (normal row +
//! friction disc) per sweep is `(t(sweeps_20_*) - t(sweeps_0)) / (20 contacts)`, for the
//! coloured kernel including its colouring, gather and scatter; its sweep alone is
//! `(t(sweeps_20_coloured_lanes) - t(sweeps_1_coloured_lanes)) / (19 contacts)`. The contact
//! count is printed once per problem. Criterion's throughput of the multi-sweep entries
//! counts contact-sweeps including the fixed part. After the rotating group, the sweep alone
//! with rotation and without it on the same rows, interleaved (`interleaved`): the like for
//! like ratio when the machine's load drifts between criterion's entries.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsim_math::Vec3;
use vsim_rigid::{ContactMethod, RigidConfig};
use vsim_spook_solver::{ContactBodies, ContactSettings, ContactSolver};
use vsim_testkit::cpu::thread_cpu;
use vsim_testkit::scenes::rigid::pit;

fn pgs_kernel(c: &mut Criterion) {
    // `-- threads` runs only the thread comparison (skips this group's settling).
    if std::env::args().any(|a| a == "threads") {
        return;
    }
    for rotation in [false, true] {
        let cfg = RigidConfig {
            iterations: 20,
            rotation,
            ..RigidConfig::default()
        };
        let sc = pit(10_000, 0.05, 0.15, 5.0, 0.5, cfg, 7);
        let mut sys = sc.build().expect("pit builds");
        for _ in 0..(4.0 / sc.h) as usize {
            sys.step(sc.h).expect("pit steps");
        }
        let (rows, v, w) = sys.contact_problem(sc.h).expect("contact problem");
        let n = sys.len();
        let (omega, inv_i): (Vec<Vec3>, Vec<f64>) = if rotation {
            let mut om = sys.angular_velocities().to_vec();
            om.push(Vec3::ZERO);
            let (m, r) = (sys.masses(), sys.radii());
            let mut ii: Vec<f64> = (0..n).map(|i| 1.0 / (0.4 * m[i] * r[i] * r[i])).collect();
            ii.push(0.0);
            (om, ii)
        } else {
            (Vec::new(), Vec::new())
        };
        let m = rows.len();
        eprintln!("pgs_kernel pit_10k rotation={rotation}: {m} contacts");
        let name = if rotation {
            "pgs_kernel_pit_10k_rot"
        } else {
            "pgs_kernel_pit_10k"
        };
        let mut g = c.benchmark_group(name);
        g.sample_size(10);
        g.measurement_time(Duration::from_secs(4));
        for (sweeps, kernel) in [
            (0u32, "sweeps_0"),
            (20, "sweeps_20_row_order"),
            (1, "sweeps_1_coloured_lanes"),
            (20, "sweeps_20_coloured_one_row"),
            (20, "sweeps_20_coloured_lanes"),
            (20, "sweeps_20_coloured_lanes_fresh"),
        ] {
            let settings = ContactSettings {
                method: ContactMethod::Pgs,
                iterations: sweeps,
                ..ContactSettings::default()
            };
            if sweeps > 0 {
                g.throughput(Throughput::Elements(m as u64 * u64::from(sweeps)));
            }
            let mut solver = ContactSolver::new();
            solver.set_row_order(kernel.ends_with("row_order"));
            solver.set_one_row_at_a_time(kernel.ends_with("one_row"));
            solver.set_fresh_colours(kernel.ends_with("fresh"));
            let (mut r, mut vel, mut om) = (rows.clone(), v.clone(), omega.clone());
            g.bench_function(kernel, |b| {
                b.iter_custom(|iters| {
                    let mut cpu = Duration::ZERO;
                    for _ in 0..iters {
                        r.clone_from(&rows);
                        vel.copy_from_slice(&v);
                        om.copy_from_slice(&omega);
                        let mut bodies = ContactBodies {
                            v: &mut vel,
                            inv_mass: &w,
                            omega: &mut om,
                            inv_inertia: &inv_i,
                        };
                        let t0 = thread_cpu();
                        black_box(solver.solve(&mut r, &mut bodies, &settings));
                        cpu += thread_cpu() - t0;
                    }
                    cpu
                });
            });
        }
        g.finish();
        if rotation {
            interleaved(&rows, &v, &w, &omega, &inv_i);
        }
    }
}

/// The sweep alone, like for like on a loaded machine: on the rotating problem's rows, the
/// lane-parallel kernel's one-sweep and 20-sweep solves with rotation and with it off (the
/// same rows, angular velocities and inertias left out), run interleaved in 15 rounds; each
/// one's fastest round (thread CPU time) gives `(t20 - t1) / (19 contacts)`, printed with
/// their ratio.
fn interleaved(
    rows: &vsim_spook_solver::ContactRows,
    v: &[Vec3],
    w: &[f64],
    omega: &[Vec3],
    inv_i: &[f64],
) {
    let forms = [(1u32, true), (20, true), (1, false), (20, false)];
    let mut solvers: Vec<ContactSolver> = forms.iter().map(|_| ContactSolver::new()).collect();
    let mut best = [f64::INFINITY; 4];
    let (mut r, mut vel, mut om) = (rows.clone(), v.to_vec(), omega.to_vec());
    for _ in 0..15 {
        for (k, &(sweeps, rot)) in forms.iter().enumerate() {
            let settings = ContactSettings {
                method: ContactMethod::Pgs,
                iterations: sweeps,
                ..ContactSettings::default()
            };
            r.clone_from(rows);
            vel.copy_from_slice(v);
            om.copy_from_slice(omega);
            let (om, ii): (&mut [Vec3], &[f64]) = if rot {
                (&mut om, inv_i)
            } else {
                (&mut [], &[])
            };
            let mut bodies = ContactBodies {
                v: &mut vel,
                inv_mass: w,
                omega: om,
                inv_inertia: ii,
            };
            let t0 = thread_cpu();
            black_box(solvers[k].solve(&mut r, &mut bodies, &settings));
            best[k] = best[k].min((thread_cpu() - t0).as_secs_f64());
        }
    }
    let per = |t1: f64, t20: f64| (t20 - t1) / (19.0 * rows.len() as f64) * 1e9;
    let (rot, lin) = (per(best[0], best[1]), per(best[2], best[3]));
    println!(
        "pgs_kernel pit_10k_rot rows ({} contacts), interleaved, fastest of 15 rounds: \
         coloured lane-parallel sweep {rot:.1} ns per contact per sweep with rotation, \
         {lin:.1} ns without ({:.2}x)",
        rows.len(),
        rot / lin
    );
}

/// Threads (feature `parallel`): whole steps of the settled 10k pit (rotation off and on, 20
/// sweeps, `ContactMethod::Pgs` so every island goes to the coloured kernel, and the default
/// `Auto`), serial against `set_parallel(true)` on rayon pools of 1 and 2 threads. On a shared
/// machine whose load drifts, the three run interleaved in 8 rounds of 5 steps each from the
/// same state; each one's fastest round (wall clock) is printed, so the ratios compare like
/// with like. `cargo bench -p vsim-rigid --features parallel --bench pgs_kernel -- threads`.
#[cfg(feature = "parallel")]
fn threads(_: &mut Criterion) {
    if !std::env::args().any(|a| a == "threads") {
        return;
    }
    for (rotation, method) in [
        (false, ContactMethod::Pgs),
        (true, ContactMethod::Pgs),
        (false, ContactMethod::Auto),
    ] {
        let cfg = RigidConfig {
            iterations: 20,
            rotation,
            solver: method,
            ..RigidConfig::default()
        };
        let sc = pit(10_000, 0.05, 0.15, 5.0, 0.5, cfg, 7);
        let mut base = sc.build().expect("pit builds");
        for _ in 0..(4.0 / sc.h) as usize {
            base.step(sc.h).expect("pit steps");
        }
        let pools = vsim_testkit::cores::pools_1_2();
        let mut best = [f64::INFINITY; 3];
        let round = |sys: &mut vsim_rigid::RigidSpheres| {
            let t = std::time::Instant::now();
            for _ in 0..5 {
                black_box(sys.step(sc.h).expect("steps"));
            }
            t.elapsed().as_secs_f64() / 5.0
        };
        // The machine's own ceiling, interleaved: an embarrassingly parallel compute loop on
        // the same pools (a second thread helps only as much as a second core is free).
        let mut work = vec![0.0f64; 1 << 14];
        let mut ceil = [f64::INFINITY; 2];
        for _ in 0..8 {
            let mut serial = base.clone();
            best[0] = best[0].min(round(&mut serial));
            for (k, pool) in pools.iter().enumerate() {
                let mut sys = base.clone();
                sys.set_parallel(true);
                best[k + 1] = best[k + 1].min(pool.install(|| round(&mut sys)));
                ceil[k] = ceil[k].min(pool.install(|| vsim_testkit::cores::spin(&mut work)));
            }
        }
        black_box(&work);
        println!(
            "machine ceiling, interleaved: a compute-only parallel loop runs {:.2}x faster on 2 \
             threads than on 1",
            ceil[0] / ceil[1]
        );
        println!(
            "threads pit_10k rotation={rotation} solver={method:?} 20 sweeps, interleaved, \
             fastest of 8 rounds of 5 steps: serial {:.2} ms/step, parallel 1 thread {:.2} ms \
             ({:.2}x serial), 2 threads {:.2} ms ({:.2}x faster than serial, {:.2}x than 1 \
             thread)",
            best[0] * 1e3,
            best[1] * 1e3,
            best[1] / best[0],
            best[2] * 1e3,
            best[0] / best[2],
            best[1] / best[2]
        );
    }
}

#[cfg(not(feature = "parallel"))]
fn threads(_: &mut Criterion) {}

criterion_group!(benches, pgs_kernel, threads);
criterion_main!(benches);
