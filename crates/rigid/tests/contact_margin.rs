//! The speculative margin is bounded by the geometry, whatever the step (issue 12, item 8),
//! and distances between tiny spheres do not underflow.

use vsim_math::{Real, Vec3};
use vsim_rigid::contact::MAX_REACH;
use vsim_rigid::{RigidConfig, RigidSpheres, SphereDesc};
use vsim_testkit::scenes::rigid::pit;

#[test]
fn candidate_pairs_of_a_pit_are_bounded_by_packing_at_h_10() {
    // Equal radii r = 0.1 on a non-overlapping lattice. Each sphere's inflated radius is at
    // most R = (1 + 2 margin + 2 MAX_REACH) r, so a candidate's centre lies within 2R; at most
    // ((2R + r) / r)^3 non-overlapping spheres of radius r have their centre in that ball
    // (volume argument), which bounds the pairs by n/2 times that. Without the cap, the margin
    // at h = 10 is |g| h^2 ~ 1000 m and every pair is a candidate: n (n - 1) / 2.
    let n = 3000;
    let r = 0.1;
    let scene = pit(n, r, r, 3.0, 0.3, RigidConfig::default(), 5);
    let sys = scene.build().unwrap();
    for h in [1.0 / 60.0, 1.0, 10.0] {
        // One step from the lattice (its broad phase counts the pairs; whether the long step
        // then diverges does not matter here).
        let mut s = sys.clone();
        let _ = s.step(h);
        let pairs = s.stats().candidate_pairs;
        let big_r = (1.0 + 2.0 * RigidConfig::default().margin + 2.0 * MAX_REACH) * r;
        let per_sphere = ((2.0 * big_r + r) / r).powi(3);
        let bound = (n as Real * per_sphere / 2.0) as usize;
        assert!(
            pairs <= bound && pairs < n * (n - 1) / 20,
            "h = {h}: {pairs} candidate pairs, bound {bound}, all pairs {}",
            n * (n - 1) / 2
        );
    }
}

#[test]
fn tiny_spheres_are_not_coincident() {
    // Radii of 1e-300 m, 3e-300 m apart along x: the squared distance (9e-600) underflows to 0;
    // the gap must still be measured along x (normal +x, gap 1e-300), not as coincident.
    let r = 1e-300;
    let sphere = |x: Real| SphereDesc {
        position: Vec3::new(x, 0.0, 0.0),
        velocity: Vec3::ZERO,
        mass: 1.0,
        radius: r,
        restitution: 0.0,
        friction: 0.0,
    };
    let config = RigidConfig {
        gravity: Vec3::ZERO,
        ..RigidConfig::default()
    };
    let mut sys = RigidSpheres::new(config, &[sphere(0.0), sphere(3e-300)], &[]).unwrap();
    sys.step(1.0 / 60.0).unwrap();
    // Apart and at rest: nothing pushes them, so they stay exactly where they were.
    assert_eq!(sys.positions()[0], Vec3::ZERO);
    assert_eq!(sys.positions()[1], Vec3::new(3e-300, 0.0, 0.0));
    assert_eq!(sys.stats().max_penetration, 0.0);
}
