//! Threads (feature `parallel`): the same cloth stepped serially and on rayon pools of 1, 2, 4
//! and 8 threads gives bit-identical positions, velocities and strains at every step, for both
//! explicit integrators, with spring damping on, and through a divergence (NaN strain kept).
#![cfg(feature = "parallel")]

use vsim_math::Vec3;
use vsim_springs::{ClothBuilder, DivergenceLimits, Integrator, PinSet, SpringSystem};

fn cloth(n: u32, integrator: Integrator, factor: f64) -> SpringSystem {
    let mut b = ClothBuilder::grid(
        n,
        n,
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::new(2.0, 0.0, 0.3),
        Vec3::new(0.0, -4.0, 0.1),
    )
    .stiffness_factor(factor)
    .pins(PinSet::TwoCorners)
    .bend(Some(0.2))
    .integrator(integrator);
    b.spring_damping = 0.01;
    let mut sys = b.build().expect("cloth");
    sys.set_limits(DivergenceLimits {
        max_strain: f64::INFINITY,
        max_kinetic_energy: f64::INFINITY,
    })
    .expect("limits");
    sys
}

/// One step's bits: positions, velocities, strain.
type StepBits = (Vec<[u64; 3]>, Vec<[u64; 3]>, u64);

/// Every step's bits.
fn run(mut sys: SpringSystem, steps: usize, h: f64) -> Vec<StepBits> {
    let bits = |v: &[Vec3]| -> Vec<[u64; 3]> {
        v.iter()
            .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .collect()
    };
    (0..steps)
        .map(|_| {
            let st = sys.step(h);
            let strain = st.map_or(u64::MAX, |s| s.max_strain.to_bits());
            (bits(sys.positions()), bits(sys.velocities()), strain)
        })
        .collect()
}

#[test]
fn threads_give_the_serial_bits() {
    // 70 x 70: 4 900 particles, about 19 000 springs: several chunks of each kind.
    for (integrator, factor, steps) in [
        (Integrator::SymplecticEuler, 1.0, 40),
        (Integrator::ExplicitEuler, 1.0, 40),
        (Integrator::Verlet, 1.0, 40),
        // Symplectic Euler far past its limit: blows up within the run (see below).
        (Integrator::SymplecticEuler, 1.0e5, 200),
    ] {
        let h = 1.0 / 60.0;
        let serial = run(cloth(70, integrator, factor), steps, h);
        for threads in [1, 2, 4, 8] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let mut sys = cloth(70, integrator, factor);
            sys.set_parallel(true);
            assert!(sys.is_parallel());
            let par = pool.install(|| run(sys, steps, h));
            for (k, (a, b)) in serial.iter().zip(&par).enumerate() {
                assert!(
                    a == b,
                    "{} k x{factor}, {threads} threads: step {k} differs from serial",
                    integrator.name()
                );
            }
        }
    }
}

#[test]
fn the_stiff_case_diverges() {
    let mut sys = cloth(70, Integrator::SymplecticEuler, 1.0e5);
    sys.set_parallel(true);
    let nan = (0..200).any(|_| match sys.step(1.0 / 60.0) {
        Ok(s) => s.max_strain.is_nan(),
        Err(_) => true,
    });
    assert!(nan, "the k x1e5 cloth must blow up within 200 steps");
}
