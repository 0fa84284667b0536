//! One step of a cloth grid per integrator (21×21, 64×64, 256×256).
//!
//! Throughput is the spring count, so criterion prints springs per second; ns per spring-step
//! and per particle-step are its inverse over the counts the bench prints.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use vsim_math::Vec3;
use vsim_springs::{ClothBuilder, DivergenceLimits, Integrator, PinSet, REPORT_H};

fn cloth(n: u32, integrator: Integrator, factor: f64) -> vsim_springs::SpringSystem {
    // The report's cloth (2 × 4, mass 0.5, k = 0.5 × factor) hung vertically by its top edge.
    let mut sys = ClothBuilder::grid(
        n,
        n,
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, -4.0, 0.0),
    )
    .stiffness_factor(factor)
    .pins(PinSet::Edge)
    .integrator(integrator)
    .build()
    .expect("valid cloth");
    sys.set_limits(DivergenceLimits {
        max_strain: f64::INFINITY,
        max_kinetic_energy: f64::INFINITY,
    })
    .expect("valid limits");
    sys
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
            if factor > 1.0 && integrator != Integrator::ImplicitEuler {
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
