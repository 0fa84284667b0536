//! Threads (feature `parallel`): a settling pit of 3 000 rigid spheres (rotating and not),
//! stepped on rayon pools of 1, 2, 4 and 8 threads, gives the serial positions, velocities and
//! angular velocities bit for bit.
#![cfg(feature = "parallel")]

use vsim_rigid::{ContactMethod, RigidConfig, RigidSpheres};
use vsim_testkit::scenes::rigid::pit;

fn state(sys: &RigidSpheres) -> Vec<u64> {
    let mut out = Vec::new();
    for v in [sys.positions(), sys.velocities(), sys.angular_velocities()] {
        out.extend(v.iter().flat_map(|x| x.to_array()).map(f64::to_bits));
    }
    out
}

#[test]
fn threads_give_the_serial_bits() {
    for rotation in [false, true] {
        let cfg = RigidConfig {
            rotation,
            solver: ContactMethod::Pgs,
            ..RigidConfig::default()
        };
        let sc = pit(3000, 0.05, 0.15, 2.2, 0.5, cfg, 11);
        // Let the spheres fall into contact, then compare 8 steps of the pile.
        let mut base = sc.build().expect("pit builds");
        for _ in 0..40 {
            base.step(sc.h).expect("steps");
        }
        let mut serial = base.clone();
        for _ in 0..8 {
            serial.step(sc.h).expect("steps");
        }
        let rows = serial.stats().contacts;
        assert!(
            rows > 2048,
            "{rows} contacts: too few for the threaded sweeps"
        );
        let want = state(&serial);
        for threads in [1, 2, 4, 8] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let mut sys = base.clone();
            sys.set_parallel(true);
            pool.install(|| {
                for _ in 0..8 {
                    sys.step(sc.h).expect("steps");
                }
            });
            assert!(
                state(&sys) == want,
                "rotation {rotation}, {threads} threads: state differs"
            );
        }
    }
}
