//! The report's cloth: falling onto the cuboid, determinism, grid structure, errors.

use vsim_math::{Sphere, Vec3};
use vsim_springs::{
    ClothBuilder, Integrator, Obstacle, Particle, PinSet, REPORT_H, Spring, SpringError,
    SpringSystem, SystemConfig, max_penetration, report_cuboid,
};

#[test]
fn report_cloth_comes_to_rest_on_the_cuboid_with_no_particle_inside() {
    for integrator in [Integrator::SymplecticEuler, Integrator::ImplicitEuler] {
        let mut sys = ClothBuilder::report()
            .integrator(integrator)
            .obstacle(report_cuboid())
            .build()
            .unwrap();
        let mut ke_contact = None;
        let mut before = (0.0, 0.0); // (time, kinetic energy) of the last step without contact
        let mut worst: f64 = 0.0;
        // 400 s: the cloth lands at ~14.3 s (a 1 m fall at g = 0.00981), then settles.
        for n in 0..(400.0 / REPORT_H) as usize {
            let s = sys.step(REPORT_H).unwrap();
            if s.contacts > 0 && ke_contact.is_none() {
                ke_contact = Some(sys.kinetic_energy());
            }
            if ke_contact.is_none() {
                before = ((n + 1) as f64 * REPORT_H, sys.kinetic_energy());
            }
            worst = worst.max(max_penetration(&sys));
        }
        let ke0 = ke_contact.expect("the cloth reached the cuboid");
        // Damped free fall from rest: v(t) = (g/r)(1 - exp(-r t)), r = c/m = 0.025.
        let (g, r) = (0.00981, 0.025);
        let v = g / r * (1.0 - (-r * before.0).exp());
        let free_fall = 441.0 * 0.5 * 0.5 * v * v;
        assert!(
            (before.1 / free_fall - 1.0).abs() < 0.01,
            "{before:?} vs {free_fall}"
        );
        // The fall ends after the 1 m gap to the top face, within two steps' travel (one for
        // the step that lands, one for the integrator's first-order position error).
        let fallen = g / r * (before.0 - (1.0 - (-r * before.0).exp()) / r);
        assert!((fallen - 1.0).abs() < 2.0 * v * REPORT_H, "{fallen}");
        assert_eq!(worst, 0.0, "{}", integrator.name());
        assert!(
            sys.kinetic_energy() < 1e-3 * ke0,
            "{}",
            sys.kinetic_energy()
        );
        // Middle particle rests on the top face y = 4.
        assert!((sys.positions()[220].y - 4.0).abs() < 1e-6);
    }
}

#[test]
fn two_runs_are_bit_identical() {
    for integrator in Integrator::ALL {
        let run = || {
            let mut sys = ClothBuilder::report()
                .integrator(integrator)
                .pins(PinSet::TwoCorners)
                .obstacle(report_cuboid())
                .obstacle(Obstacle::ground(0.0, 0.3))
                .build()
                .unwrap();
            for _ in 0..600 {
                sys.step(REPORT_H).unwrap();
            }
            sys.positions()
                .iter()
                .chain(sys.velocities())
                .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                .collect::<Vec<u64>>()
        };
        assert_eq!(run(), run(), "{}", integrator.name());
    }
}

#[test]
fn grid_has_the_expected_springs_and_triangles() {
    let b = ClothBuilder::report();
    let sys = b.build().unwrap();
    // 21x21: structural 2*20*21, shear 2*20*20.
    assert_eq!(sys.springs().len(), 2 * 20 * 21 + 2 * 20 * 20);
    assert_eq!(sys.triangles().len(), 2 * 20 * 20);
    assert_eq!(
        sys.positions()[b.index(20, 20) as usize],
        Vec3::new(2.0, 5.0, 4.0)
    );
    assert_eq!(
        sys.positions()[b.index(20, 0) as usize],
        Vec3::new(2.0, 5.0, 0.0)
    );
    let bend = ClothBuilder::report().bend(Some(0.1)).build().unwrap();
    assert_eq!(bend.springs().len(), sys.springs().len() + 2 * 19 * 21);
    assert_eq!(sys.max_strain(), 0.0);
    assert_eq!(sys.spring_energy(), 0.0);
    let edge = ClothBuilder::report().pins(PinSet::Edge).build().unwrap();
    assert_eq!(
        (0..441)
            .filter(|&i| edge.is_pinned(i) == Some(true))
            .count(),
        21
    );
}

#[test]
fn cloth_falls_onto_a_sphere_and_the_ground() {
    let mut sys = ClothBuilder::report()
        .integrator(Integrator::ImplicitEuler)
        .obstacle(Obstacle::Sphere {
            sphere: Sphere::new(Vec3::new(1.0, 3.0, 2.0), 1.0),
            friction: 0.2,
        })
        .obstacle(Obstacle::ground(2.5, 0.5))
        .build()
        .unwrap();
    for _ in 0..(120.0 / REPORT_H) as usize {
        sys.step(REPORT_H).unwrap();
    }
    assert!(max_penetration(&sys) < 1e-12);
    // The middle of the cloth lies on top of the sphere.
    assert!(
        (sys.positions()[220].y - 4.0).abs() < 1e-3,
        "{}",
        sys.positions()[220]
    );
    assert!(sys.positions().iter().all(|p| p.y >= 2.5));
}

#[test]
fn divergence_is_an_error_naming_the_step() {
    // Symplectic Euler at k x5000 is far past h w_max = 2 for the report's cloth.
    let mut sys = ClothBuilder::report()
        .integrator(Integrator::SymplecticEuler)
        .pins(PinSet::TwoCorners)
        .stiffness_factor(5000.0)
        .build()
        .unwrap();
    let err = (0..10_000)
        .find_map(|_| sys.step(REPORT_H).err())
        .expect("diverges");
    match &err {
        SpringError::Diverged(d) => {
            assert!(d.step > 0 && d.step < 10_000);
            assert!(["strain", "position", "velocity"].contains(&d.quantity));
        }
        e => panic!("{e:?}"),
    }
    assert!(err.to_string().starts_with("diverged at step"));
}

#[test]
fn bad_input_is_an_error() {
    let p = [Particle::new(Vec3::ZERO, 1.0), Particle::new(Vec3::X, 1.0)];
    let s = |a, b, l, k| Spring {
        a,
        b,
        rest_length: l,
        stiffness: k,
        damping: 0.0,
    };
    let c = SystemConfig::default();
    assert!(matches!(
        SpringSystem::new(&p, &[s(0, 2, 1.0, 1.0)], c),
        Err(SpringError::InvalidSpring { index: 0, .. })
    ));
    assert!(SpringSystem::new(&p, &[s(0, 0, 1.0, 1.0)], c).is_err());
    assert!(SpringSystem::new(&p, &[s(0, 1, -1.0, 1.0)], c).is_err());
    assert!(SpringSystem::new(&p, &[s(0, 1, 1.0, f64::NAN)], c).is_err());
    let bad_mass = [Particle::new(Vec3::ZERO, 0.0)];
    assert!(matches!(
        SpringSystem::new(&bad_mass, &[], c),
        Err(SpringError::InvalidParticle { index: 0, .. })
    ));
    let mut bad_c = c;
    bad_c.damping = -1.0;
    assert!(SpringSystem::new(&p, &[], bad_c).is_err());
    let mut sys = SpringSystem::new(&p, &[s(0, 1, 1.0, 1.0)], c).unwrap();
    assert!(matches!(
        sys.step(0.0),
        Err(SpringError::InvalidStep { .. })
    ));
    assert!(sys.step(f64::NAN).is_err());
    assert_eq!(sys.step_count(), 0);
    assert!(
        sys.add_obstacle(Obstacle::Sphere {
            sphere: Sphere::new(Vec3::ZERO, -1.0),
            friction: 0.0
        })
        .is_err()
    );
    assert!(
        ClothBuilder::grid(1, 5, Vec3::ZERO, Vec3::X, Vec3::Z)
            .build()
            .is_err()
    );
    assert!(
        ClothBuilder::report()
            .pins(PinSet::Indices(vec![441]))
            .build()
            .is_err()
    );
}

/// Velocity Verlet reuses the force of the last step's end. Undamped, that force is the one a
/// fresh force pass computes, so forcing a recomputation every step (by `set_velocity` with the
/// same value) must give the same bits, also across contacts with the ground (after which the
/// stored force is stale and must be recomputed, or the runs would part).
#[test]
fn verlet_stored_force_equals_a_fresh_one() {
    let build = || {
        let mut b = ClothBuilder::report()
            .integrator(Integrator::Verlet)
            .pins(PinSet::TwoCorners)
            .obstacle(Obstacle::ground(4.9, 0.3));
        b.config.damping = 0.0;
        b.build().unwrap()
    };
    let (mut a, mut b) = (build(), build());
    let mut contacts = 0;
    for _ in 0..600 {
        contacts += a.step(REPORT_H).unwrap().contacts;
        let v = b.velocities()[5];
        b.set_velocity(5, v).unwrap();
        b.step(REPORT_H).unwrap();
    }
    assert!(contacts > 0, "the cloth reaches the ground");
    assert_eq!(a.positions(), b.positions());
    assert_eq!(a.velocities(), b.velocities());
}
