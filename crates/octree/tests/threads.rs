//! Threads (feature `parallel`): the pair loop on rayon pools of 1, 2, 4 and 8 threads gives
//! the serial pairs in the serial order, and the same narrow-test count.
#![cfg(feature = "parallel")]

use vsim_math::SplitMix64;
use vsim_octree::{Octree, OctreeConfig, Sphere, Vec3};

#[test]
fn threads_give_the_serial_pairs_in_order() {
    let mut rng = SplitMix64::new(21);
    // 40 000 spheres at about 30 % volume fraction, radii spread 10x: hundreds of leaves.
    let spheres: Vec<Sphere> = (0..40_000)
        .map(|_| {
            Sphere::new(
                rng.uniform_vec(Vec3::splat(-4.0), Vec3::splat(4.0)),
                rng.uniform(0.02, 0.2),
            )
        })
        .collect();
    let mut tree = Octree::new(OctreeConfig::default());
    tree.build(&spheres);
    let mut serial = Vec::new();
    tree.pairs(&mut serial);
    let tests = tree.stats().narrow_tests;
    assert!(serial.len() > 10_000);
    assert!(
        tree.stats().leaves > 4 * 64,
        "too few leaves for several tasks"
    );
    tree.set_parallel(true);
    for threads in [1, 2, 4, 8] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut got = vec![[7, 7]];
        pool.install(|| tree.pairs(&mut got));
        assert!(got == serial, "{threads} threads: pairs or order differ");
        assert_eq!(tree.stats().narrow_tests, tests);
        // Reuse: a second call allocates nothing and gives the same.
        let bytes = tree.heap_bytes();
        pool.install(|| tree.pairs(&mut got));
        assert!(got == serial);
        assert_eq!(tree.heap_bytes(), bytes);
    }
}
