//! `SpringSystem::set_velocity` (interactive dragging): a free particle takes the velocity and
//! the next step integrates from it; pinned, missing and non-finite are refused.

use vsim_math::Vec3;
use vsim_springs::{ClothBuilder, Integrator, PinSet, SpringError};

#[test]
fn a_free_particle_takes_the_velocity_and_pins_refuse_it() {
    let build = || {
        ClothBuilder::report()
            .integrator(Integrator::SymplecticEuler)
            .pins(PinSet::TwoCorners)
            .build()
            .unwrap()
    };
    let (mut pulled, mut alone) = (build(), build());
    let n = pulled.positions().len();
    let far = n - 1;
    let v = Vec3::new(0.0, 2.0, 0.0);
    pulled.set_velocity(far, v).unwrap();
    assert_eq!(pulled.velocities()[far], v);
    let h = 0.01;
    pulled.step(h).unwrap();
    alone.step(h).unwrap();
    // Symplectic Euler: x1 = x0 + h (v0 + h a); the springs start at rest, so the difference
    // of the two runs is h v up to the O(h^2) damping term (c = 0.0125 on m = 0.5: 2.5e-4 of it).
    let moved = pulled.positions()[far] - alone.positions()[far];
    assert!((moved - v * h).length() < 1e-3 * h * v.length(), "{moved}");
    // Pinned (particle 0), out of range, non-finite: refused, nothing changed.
    for (i, w) in [(0, v), (n, v), (far, Vec3::new(f64::NAN, 0.0, 0.0))] {
        assert!(matches!(
            pulled.set_velocity(i, w),
            Err(SpringError::InvalidParticle { .. })
        ));
    }
    assert_eq!(pulled.velocities()[0], Vec3::ZERO);
}
