//! One particle step on the report's 300-sphere box scene and on a 10k-sphere box scene after
//! settling, and the broad phase alone on the same state (for the split broad phase / rest).
//!
//! Run: `CARGO_TARGET_DIR=... cargo bench -p vsim-rigid --bench particles`.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vsim_math::Sphere;
use vsim_octree::Octree;
use vsim_rigid::ParticleSystem;
use vsim_rigid::particles::swept_sphere;
use vsim_testkit::scenes::particles::sphere_pit;

const H: f64 = 1.0 / 60.0;

fn settled(n: usize, r_lo: f64, r_hi: f64, half: f64, steps: usize) -> ParticleSystem {
    let mut sys = sphere_pit(n, r_lo, r_hi, half, 7)
        .build()
        .expect("valid scene");
    for _ in 0..steps {
        sys.step(H).expect("no divergence");
    }
    sys
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("particles");
    group.sample_size(20);
    for (name, mut sys) in [
        ("box_300", settled(300, 0.1, 0.3, 1.5, 300)),
        ("box_10k", settled(10_000, 0.05, 0.15, 5.0, 240)),
    ] {
        let g = sys.config().gravity;
        let swept: Vec<Sphere> = (0..sys.len())
            .map(|i| {
                swept_sphere(
                    sys.positions()[i],
                    sys.velocities()[i],
                    g,
                    sys.radii()[i],
                    H,
                )
            })
            .collect();
        let mut tree = Octree::new(sys.config().octree);
        let mut pairs = Vec::new();
        group.bench_function(format!("{name}/broad_phase"), |b| {
            b.iter(|| {
                tree.build(black_box(&swept));
                tree.pairs(&mut pairs);
                pairs.len()
            });
        });
        group.bench_function(format!("{name}/step"), |b| {
            b.iter(|| sys.step(black_box(H)).expect("no divergence"));
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
