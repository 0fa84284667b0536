//! One step of a cloth grid per integrator (21×21, 64×64, 256×256; the implicit ones also at
//! k×1000), and a 64×64 cloth resting
//! on a field of 1000 obstacles, octree against the plain loop (`cloth_obstacles/…`).
//!
//! Throughput is the spring count, so criterion prints springs per second; ns per spring-step
//! and per particle-step are its inverse over the counts the bench prints.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use vsim_math::{Sphere, SplitMix64, Vec3};
use vsim_springs::{ClothBuilder, Cuboid, Integrator, Obstacle, REPORT_H, SpringSystem};

/// The report's cloth hung by its top edge (shared with `cargo xtask bench`).
fn cloth(n: u32, integrator: Integrator, factor: f64) -> SpringSystem {
    vsim_testkit::sets::cloth_grid(n, integrator, factor)
}

fn bench(c: &mut Criterion) {
    for &(n, factor) in &[
        (21u32, 1.0),
        (64, 1.0),
        (256, 1.0),
        (21, 1000.0),
        (64, 1000.0),
    ] {
        let mut group = c.benchmark_group(format!("cloth_step/{n}x{n}/k_x{factor}"));
        if n >= 256 {
            group.sample_size(10);
            group.measurement_time(Duration::from_secs(4));
        } else {
            group.sample_size(20);
            group.measurement_time(Duration::from_secs(2));
        }
        group.warm_up_time(Duration::from_millis(500));
        for integrator in Integrator::ALL {
            // Stiff cloths: only the implicit methods are stable there.
            if factor > 1.0 && !integrator.is_implicit() {
                continue;
            }
            let base = cloth(n, integrator, factor);
            println!(
                "# {n}x{n} k x{factor} {}: {} particles, {} springs",
                integrator.name(),
                base.positions().len(),
                base.springs().len()
            );
            group.throughput(Throughput::Elements(base.springs().len() as u64));
            group.bench_function(BenchmarkId::from_parameter(integrator.name()), |b| {
                b.iter_custom(|iters| {
                    // Restart from the built state every 2000 steps so that explicit Euler's
                    // slow growth never reaches the measured steps.
                    let mut sys = base.clone();
                    let mut total = Duration::ZERO;
                    for i in 0..iters {
                        if i % 2000 == 1999 {
                            sys = base.clone();
                        }
                        let t = Instant::now();
                        let r = sys.step(black_box(REPORT_H));
                        total += t.elapsed();
                        black_box(r.ok());
                    }
                    total
                });
            });
        }
        group.finish();
    }
    interleaved_integrators();
}

/// Cost per step of every integrator on the report-sized cloth (21×21, k×1, hung by its top
/// edge), like for like on a shared machine: the integrators alternate in 15 rounds of 200
/// steps and each keeps its fastest round; printed as ratios to symplectic Euler. Run alone
/// with `cargo bench -p vsim-springs --bench cloth_step -- cloth_step/21x21/k_x1/`.
fn interleaved_integrators() {
    let bases: Vec<SpringSystem> = Integrator::ALL.iter().map(|&i| cloth(21, i, 1.0)).collect();
    let mut best = vec![f64::INFINITY; bases.len()];
    for _ in 0..15 {
        for (k, base) in bases.iter().enumerate() {
            let mut sys = base.clone();
            let t = Instant::now();
            for _ in 0..200 {
                black_box(sys.step(black_box(REPORT_H)).ok());
            }
            best[k] = best[k].min(t.elapsed().as_secs_f64() / 200.0);
        }
    }
    let symp = Integrator::ALL
        .iter()
        .position(|&i| i == Integrator::SymplecticEuler)
        .expect("listed");
    let mut line = String::from(
        "cloth_step 21x21 k x1, interleaved, fastest of 15 rounds of 200 steps, per step:",
    );
    for (k, i) in Integrator::ALL.iter().enumerate() {
        line += &format!(
            " {} {:.1} us ({:.2}x symplectic);",
            i.name(),
            best[k] * 1e6,
            best[k] / best[symp]
        );
    }
    println!("{line}");
}

/// `count` small cuboids and spheres (alternating, bounding spheres at least 0.005 apart) under
/// a horizontal 2 × 4 cloth at `y = 5`.
fn obstacle_field(count: usize) -> Vec<Obstacle> {
    let bounds = |o: &Obstacle| match *o {
        Obstacle::Cuboid(c) => c.bounding_sphere(),
        Obstacle::Sphere { sphere, .. } => sphere,
        Obstacle::Plane { .. } => unreachable!(),
    };
    let mut rng = SplitMix64::new(7);
    let mut out: Vec<Obstacle> = Vec::with_capacity(count);
    while out.len() < count {
        let c = rng.uniform_vec(Vec3::new(-0.1, 4.6, -0.1), Vec3::new(2.1, 4.9, 4.1));
        let o = if out.len() % 2 == 0 {
            let h = rng.uniform_vec(Vec3::splat(0.02), Vec3::splat(0.05));
            Obstacle::Cuboid(Cuboid::new(c, h, 0.5))
        } else {
            Obstacle::Sphere {
                sphere: Sphere::new(c, rng.uniform(0.02, 0.05)),
                friction: 0.5,
            }
        };
        let s = bounds(&o);
        if out.iter().all(|q| {
            let t = bounds(q);
            (s.centre - t.centre).length() > s.radius + t.radius + 0.005
        }) {
            out.push(o);
        }
    }
    out.push(Obstacle::ground(0.0, 0.5));
    out
}

/// A 64×64 cloth over 1000 obstacles and a ground plane, one symplectic step, octree against
/// the plain loop (bit-identical results, tested in `tests/obstacles.rs`).
fn bench_obstacles(c: &mut Criterion) {
    // 1000 obstacles: the headline ratio; 8 … 64: where the default threshold (8) sits.
    for count in [1000usize, 8, 16, 32, 64] {
        bench_obstacle_count(c, count);
    }
}

fn bench_obstacle_count(c: &mut Criterion, count: usize) {
    let mut b = ClothBuilder::grid(
        64,
        64,
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 4.0),
    );
    b.obstacles = obstacle_field(count);
    b.config.obstacle_octree_threshold = 0;
    let mut base = b.build().expect("valid cloth");
    assert!(base.uses_obstacle_octree());
    // Let the cloth fall onto the field (it lands at about 4.5 s) so that the measured steps
    // have contacts.
    let mut contacts = 0;
    for _ in 0..600 {
        contacts = base.step(REPORT_H).expect("stable").contacts;
    }
    println!(
        "# cloth_obstacles: 64x64 cloth ({} particles), {} obstacles, {contacts} contacts per step",
        base.positions().len(),
        base.obstacles().len()
    );
    let mut plain = base.clone();
    plain.set_obstacle_octree_threshold(usize::MAX);
    let mut group = c.benchmark_group(format!("cloth_obstacles/64x64/{count}"));
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(3));
    group.warm_up_time(Duration::from_millis(500));
    group.throughput(Throughput::Elements(base.positions().len() as u64));
    for (name, sys0) in [("octree", &base), ("plain_loop", &plain)] {
        group.bench_function(BenchmarkId::from_parameter(name), |bch| {
            bch.iter_custom(|iters| {
                let mut sys: SpringSystem = sys0.clone();
                let mut total = Duration::ZERO;
                for i in 0..iters {
                    if i % 500 == 499 {
                        sys = sys0.clone();
                    }
                    let t = Instant::now();
                    let r = sys.step(black_box(REPORT_H));
                    total += t.elapsed();
                    black_box(r.ok());
                }
                total
            });
        });
    }
    group.finish();
}

/// Threads (feature `parallel`): the 256x256 cloth, symplectic Euler, serial loop against the
/// parallel pass on rayon pools of 1 and 2 threads (bit-identical results; see
/// `tests/threads.rs`). `cargo bench -p vsim-springs --features parallel --bench cloth_step --
/// cloth_threads`.
#[cfg(feature = "parallel")]
fn bench_threads(c: &mut Criterion) {
    let base = cloth(256, Integrator::SymplecticEuler, 1.0);
    let mut group = c.benchmark_group("cloth_threads/256x256/symplectic_euler");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(4));
    group.throughput(Throughput::Elements(base.springs().len() as u64));
    let time = |sys0: &SpringSystem, iters: u64| {
        let mut sys = sys0.clone();
        let mut total = Duration::ZERO;
        for i in 0..iters {
            if i % 2000 == 1999 {
                sys = sys0.clone();
            }
            let t = Instant::now();
            let r = sys.step(black_box(REPORT_H));
            total += t.elapsed();
            black_box(r.ok());
        }
        total
    };
    group.bench_function("serial", |b| b.iter_custom(|iters| time(&base, iters)));
    let mut par = base.clone();
    par.set_parallel(true);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        group.bench_function(BenchmarkId::new("parallel", threads), |b| {
            b.iter_custom(|iters| pool.install(|| time(&par, iters)))
        });
    }
    group.finish();
    interleaved(&base);
}

/// On a shared machine whose load drifts, criterion's groups run one after the other and see
/// different loads; this alternates the three configurations in 15 rounds of 20 steps and
/// prints each one's fastest round, so the ratios compare like with like.
#[cfg(feature = "parallel")]
fn interleaved(base: &SpringSystem) {
    let pools = vsim_testkit::cores::pools_1_2();
    let mut serial = base.clone();
    let mut par = [base.clone(), base.clone()];
    for p in &mut par {
        p.set_parallel(true);
    }
    let mut best = [f64::INFINITY; 3];
    let round = |sys: &mut SpringSystem| {
        let t = Instant::now();
        for _ in 0..20 {
            black_box(sys.step(REPORT_H).ok());
        }
        t.elapsed().as_secs_f64() / 20.0
    };
    // The machine's own ceiling, interleaved with the cloth: an embarrassingly parallel loop
    // (no memory traffic, fixed chunks) on the same two pools. On a shared machine a second
    // thread only helps as much as a second core is free; this says how much that was.
    let mut work = vec![0.0f64; 1 << 14];
    let mut ceil = [f64::INFINITY; 2];
    for _ in 0..15 {
        best[0] = best[0].min(round(&mut serial));
        for (k, pool) in pools.iter().enumerate() {
            let sys = &mut par[k];
            best[k + 1] = best[k + 1].min(pool.install(|| round(sys)));
            ceil[k] = ceil[k].min(pool.install(|| vsim_testkit::cores::spin(&mut work)));
        }
    }
    black_box(&work);
    println!(
        "machine ceiling, interleaved with the cloth: a compute-only parallel loop runs {:.2}x \
         faster on 2 threads than on 1 (fastest of 15)",
        ceil[0] / ceil[1]
    );
    println!(
        "cloth_threads 256x256 symplectic, interleaved, fastest of 15 rounds of 20 steps: \
         serial {:.3} ms, parallel 1 thread {:.3} ms ({:.2}x serial), 2 threads {:.3} ms \
         ({:.2}x faster than serial, {:.2}x than 1 thread)",
        best[0] * 1e3,
        best[1] * 1e3,
        best[1] / best[0],
        best[2] * 1e3,
        best[0] / best[2],
        best[1] / best[2]
    );
}

#[cfg(not(feature = "parallel"))]
fn bench_threads(_: &mut Criterion) {}

criterion_group!(benches, bench, bench_obstacles, bench_threads);
criterion_main!(benches);
