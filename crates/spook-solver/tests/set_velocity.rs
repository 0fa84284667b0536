//! `Rope::set_velocity` (interactive dragging): a free particle takes the velocity; pinned,
//! missing and non-finite are refused.

use vsim_math::Vec3;
use vsim_spook_solver::{RopeDesc, SpookError};

#[test]
fn a_free_rope_particle_takes_the_velocity_and_the_pin_refuses_it() {
    let mut d = RopeDesc::straight(3, Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), 0.5);
    d.pinned = vec![0];
    d.gravity = Vec3::ZERO;
    let mut r = d.build().unwrap();
    // Along the rope's free end, perpendicular to its links: the links do not resist at first.
    let v = Vec3::new(0.0, 1.0, 0.0);
    r.set_velocity(2, v).unwrap();
    assert_eq!(r.velocities()[2], v);
    let p0 = r.positions()[2];
    r.step(0.01).unwrap();
    assert!(
        r.positions()[2].y > p0.y,
        "the particle did not move with its velocity"
    );
    for (i, w) in [(0, v), (3, v), (1, Vec3::new(0.0, f64::INFINITY, 0.0))] {
        assert!(matches!(
            r.set_velocity(i, w),
            Err(SpookError::InvalidInput { .. })
        ));
    }
    assert_eq!(r.velocities()[0], Vec3::ZERO);
}
