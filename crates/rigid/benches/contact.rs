//! Rigid-sphere pits with SPOOK contacts: ms per step at the settings that meet the quality
//! figures (20 warm-started sweeps, one step of 1/60 s), split into broad phase, narrow phase
//! and solve (including integration).
//!
//! Each phase is timed by running whole steps through the public phase functions
//! (`broad_phase`, `narrow_phase`, `solve_phase`, exactly what `step` calls) and returning
//! only that phase's time to criterion.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use vsim_rigid::contact::scenes::pit;
use vsim_rigid::{RigidConfig, RigidSpheres};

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

/// Times `iters` steps; returns the time of phase `which` (0 broad, 1 narrow, 2 solve,
/// 3 the whole step).
fn run(sys: &mut RigidSpheres, h: f64, iters: u64, which: usize) -> Duration {
    let mut t = [Duration::ZERO; 4];
    for _ in 0..iters {
        let t0 = Instant::now();
        sys.broad_phase(h);
        let t1 = Instant::now();
        sys.narrow_phase(h);
        let t2 = Instant::now();
        sys.solve_phase(h);
        let t3 = Instant::now();
        t[0] += t1 - t0;
        t[1] += t2 - t1;
        t[2] += t3 - t2;
        t[3] += t3 - t0;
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

criterion_group!(benches, pits);
criterion_main!(benches);
