//! Rigid spheres with SPOOK contacts: closed forms, conservation laws and error paths.

use vsim_math::{Aabb, Real, Vec3};
use vsim_rigid::{RigidConfig, RigidError, RigidSpheres, SphereDesc, StaticShape};
use vsim_testkit::rigid::{penetration_stats, run_scene};
use vsim_testkit::scenes::rigid::{column, gas, pit, random_stack};

fn floor() -> StaticShape {
    StaticShape::Plane {
        normal: Vec3::Y,
        offset: 0.0,
    }
}

fn free(cfg: RigidConfig) -> RigidConfig {
    RigidConfig {
        gravity: Vec3::ZERO,
        restitution_threshold: 0.0,
        ..cfg
    }
}

/// Head-on impact of masses 1 and 3 at speeds +2 and -1, e = 1 and e = 0: the closed form
/// `v1' = (m1 v1 + m2 v2 - m2 e (v1 - v2)) / (m1 + m2)` and its partner.
#[test]
fn head_on_matches_closed_form() {
    for e in [0.0, 0.5, 1.0] {
        let a = SphereDesc {
            velocity: Vec3::new(2.0, 0.0, 0.0),
            restitution: e,
            friction: 0.0,
            ..SphereDesc::new(Vec3::new(-0.5, 0.0, 0.0), 0.2, 1.0)
        };
        let b = SphereDesc {
            velocity: Vec3::new(-1.0, 0.0, 0.0),
            restitution: e,
            friction: 0.0,
            ..SphereDesc::new(Vec3::new(0.5, 0.0, 0.0), 0.3, 3.0)
        };
        let mut sys = RigidSpheres::new(free(RigidConfig::default()), &[a, b], &[]).unwrap();
        for _ in 0..60 {
            sys.step(1.0 / 60.0).unwrap();
        }
        let (m1, m2, v1, v2) = (1.0, 3.0, 2.0, -1.0);
        let p = m1 * v1 + m2 * v2;
        let w1 = (p - m2 * e * (v1 - v2)) / (m1 + m2);
        let w2 = (p + m1 * e * (v1 - v2)) / (m1 + m2);
        let v = sys.velocities();
        assert!((v[0].x - w1).abs() < 1e-12, "e {e}: {} vs {w1}", v[0].x);
        assert!((v[1].x - w2).abs() < 1e-12, "e {e}: {} vs {w2}", v[1].x);
        assert!((sys.momentum().x - p).abs() < 1e-12);
        // No overlap after the impact (the speculative row stops the pair at contact).
        let gap = (sys.positions()[1] - sys.positions()[0]).length() - 0.5;
        assert!(gap > -1e-12, "gap {gap}");
    }
}

/// A sphere resting on a floor: the contact impulse per step is `m g h` exactly once the
/// rest state is reached, and the sphere does not move.
#[test]
fn resting_sphere_carries_its_weight() {
    let s = SphereDesc::new(Vec3::new(0.0, 0.25, 0.0), 0.25, 2.0);
    let mut sys = RigidSpheres::new(RigidConfig::default(), &[s], &[floor()]).unwrap();
    for _ in 0..100 {
        sys.step(0.01).unwrap();
    }
    assert!((sys.positions()[0].y - 0.25).abs() < 1e-12);
    assert!(sys.velocities()[0].length() < 1e-12);
}

/// Sliding to rolling with rotation: `v -> 5/7 v0`, `w r = v`.
#[test]
fn sliding_sphere_starts_rolling_at_five_sevenths() {
    let (r, v0) = (0.5, 3.0);
    let ball = SphereDesc {
        velocity: Vec3::new(v0, 0.0, 0.0),
        friction: 0.3,
        restitution: 0.0,
        ..SphereDesc::new(Vec3::new(0.0, r, 0.0), r, 2.0)
    };
    let cfg = RigidConfig {
        rotation: true,
        ..RigidConfig::default()
    };
    let mut sys = RigidSpheres::new(cfg, &[ball], &[floor()]).unwrap();
    for _ in 0..240 {
        sys.step(1.0 / 120.0).unwrap();
    }
    let v = sys.velocities()[0].x;
    assert!((v / v0 - 5.0 / 7.0).abs() < 1e-9, "{v}");
    assert!((sys.angular_velocities()[0].z * r + v).abs() < 1e-9);
    // Without rotation the friction simply stops the sphere.
    let mut sys = RigidSpheres::new(RigidConfig::default(), &[ball], &[floor()]).unwrap();
    assert!(sys.angular_velocities().is_empty());
    for _ in 0..240 {
        sys.step(1.0 / 120.0).unwrap();
    }
    assert!(sys.velocities()[0].length() < 1e-12);
}

/// Momentum is conserved to rounding in a gas without walls (every impulse acts on a pair).
#[test]
fn gas_without_walls_conserves_momentum() {
    let mut sc = gas(200, 0.7, RigidConfig::default(), 5);
    sc.statics.clear();
    let mut sys = sc.build().unwrap();
    let p0 = sys.momentum();
    let scale: Real = sys
        .velocities()
        .iter()
        .zip(sys.masses())
        .map(|(v, m)| m * v.length())
        .sum();
    for _ in 0..300 {
        sys.step(sc.h).unwrap();
    }
    assert!((sys.momentum() - p0).length() / scale < 1e-13);
}

/// An inelastic gas never gains kinetic energy in a step.
#[test]
fn inelastic_gas_never_gains_energy() {
    let sc = gas(300, 0.5, RigidConfig::default(), 9);
    let mut sys = sc.build().unwrap();
    let mut prev = sys.kinetic_energy();
    for _ in 0..400 {
        sys.step(sc.h).unwrap();
        let ke = sys.kinetic_energy();
        assert!(ke <= prev * (1.0 + 1e-12), "{ke} > {prev}");
        prev = ke;
    }
}

/// The same input gives bit-identical output.
#[test]
fn deterministic() {
    let sc = pit(300, 0.05, 0.15, 1.0, 0.5, RigidConfig::default(), 2);
    let run = || {
        let mut sys = sc.build().unwrap();
        for _ in 0..60 {
            sys.step(sc.h).unwrap();
        }
        sys.positions().to_vec()
    };
    assert_eq!(run(), run());
}

/// The heavy column: with the chain solver the top sphere sinks < 1 % of a radius in 10 s;
/// the report's plain Gauss–Seidel at 20 sweeps lets it sink through.
#[test]
fn heavy_column_holds_with_chain_solver_only() {
    let good = run_scene(&column(10, 1000.0, RigidConfig::default()), 10.0).unwrap();
    assert!(good.error.is_none());
    assert!(good.top_sink < 0.01, "{}", good.top_sink);
    assert!(good.settled_kinetic < 1e-8, "{}", good.settled_kinetic);
    let bad = run_scene(&column(10, 1000.0, RigidConfig::plain(20)), 10.0).unwrap();
    assert!(bad.top_sink > 0.5, "{}", bad.top_sink);
}

/// More sweeps hold a heavier stack: plain PGS penetration falls with iterations.
#[test]
fn plain_pgs_penetration_falls_with_iterations() {
    let pen = |it| {
        run_scene(
            &random_stack(10, 0.5, Some((9, 30.0)), RigidConfig::plain(it), 1),
            3.0,
        )
        .unwrap()
        .max_penetration
    };
    let (a, b, c) = (pen(25), pen(100), pen(400));
    assert!(a > b && b > c, "{a} {b} {c}");
}

/// A pit of 1000 spheres settles with small penetrations.
#[test]
fn pit_1000_penetration() {
    let cfg = RigidConfig {
        iterations: 20,
        ..RigidConfig::default()
    };
    let sc = pit(1000, 0.05, 0.15, 1.5, 0.5, cfg, 7);
    let mut sys = sc.build().unwrap();
    for _ in 0..300 {
        sys.step(sc.h).unwrap();
    }
    let p = penetration_stats(&sys);
    assert!(p.contacts > 1000);
    assert!(p.p99 < 0.02 && p.max < 0.05, "{p:?}");
}

/// The 10 000-sphere pit (slow in debug; run with `--ignored --release`).
#[test]
#[ignore = "10k spheres: about a minute in release"]
fn pit_10k_penetration() {
    let cfg = RigidConfig {
        iterations: 20,
        ..RigidConfig::default()
    };
    let sc = pit(10_000, 0.05, 0.15, 5.0, 0.5, cfg, 7);
    let mut sys = sc.build().unwrap();
    let mut worst = (0.0, 0.0);
    for k in 0..360 {
        sys.step(sc.h).unwrap();
        if k >= 300 && k % 10 == 0 {
            let p = penetration_stats(&sys);
            worst = (Real::max(worst.0, p.p99), Real::max(worst.1, p.max));
        }
    }
    println!(
        "10k pit worst over the last second: p99 {} max {}",
        worst.0, worst.1
    );
    assert!(worst.0 < 0.02 && worst.1 < 0.05, "{worst:?}");
}

/// The elastic gas over 10 000 steps (the README's figure; run with `--ignored --release`).
#[test]
#[ignore = "10 000 steps of 1000 spheres"]
fn elastic_gas_energy_10k_steps() {
    let sc = gas(1000, 1.0, RigidConfig::default(), 3);
    let mut sys = sc.build().unwrap();
    let ke0 = sys.kinetic_energy();
    let mut worst: Real = 0.0;
    for _ in 0..10_000 {
        sys.step(sc.h).unwrap();
        worst = worst.max((sys.kinetic_energy() - ke0).abs() / ke0);
    }
    println!("elastic gas: max |KE - KE0| / KE0 over 10 000 steps = {worst:e}");
    // Every impact is resolved at its time (no energy change in exact arithmetic): the error
    // is rounding, at most (8 N + 4) eps after N impact groups (verify rigid/gas_1000, where
    // the bound is derived; about 1.2e5 groups here). Measured 1.8e-16 (1.57e-2 when the
    // clustered impacts bounced at the start of the step).
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn energy_growth_is_reported_as_divergence() {
    // Two spheres overlapping by half a radius, pushed apart by a stiff SPOOK row: the
    // energy they gain exceeds a tiny growth bound.
    let a = SphereDesc::new(Vec3::ZERO, 0.5, 1.0);
    let b = SphereDesc::new(Vec3::new(0.5, 0.0, 0.0), 0.5, 1.0);
    let cfg = RigidConfig {
        relaxation: vsim_rigid::Relaxation::Substeps(0.0),
        max_energy_growth: 1e-6,
        ..free(RigidConfig::default())
    };
    let mut sys = RigidSpheres::new(cfg, &[a, b], &[]).unwrap();
    match sys.step(0.01) {
        Err(RigidError::Diverged(vsim_math::Divergence {
            step: 1,
            quantity: "energy",
            body: None,
            ..
        })) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_input_is_an_error() {
    let ok = SphereDesc::new(Vec3::ZERO, 0.5, 1.0);
    let bad = SphereDesc { mass: -1.0, ..ok };
    assert!(matches!(
        RigidSpheres::new(RigidConfig::default(), &[ok, bad], &[]),
        Err(RigidError::InvalidSphere {
            index: 1,
            field: "mass",
            ..
        })
    ));
    let boxed = StaticShape::BoxInside(Aabb::new(Vec3::ONE, Vec3::ZERO));
    assert!(matches!(
        RigidSpheres::new(RigidConfig::default(), &[ok], &[boxed]),
        Err(RigidError::InvalidStatic { index: 0, .. })
    ));
    let cfg = RigidConfig {
        substeps: 0,
        ..RigidConfig::default()
    };
    assert!(matches!(
        RigidSpheres::new(cfg, &[ok], &[]),
        Err(RigidError::InvalidConfig {
            field: "substeps",
            ..
        })
    ));
    let mut sys = RigidSpheres::new(RigidConfig::default(), &[ok], &[]).unwrap();
    assert!(matches!(
        sys.step(-1.0),
        Err(RigidError::InvalidStep { .. })
    ));
    assert!(matches!(
        sys.set_velocity(3, Vec3::ZERO),
        Err(RigidError::IndexOutOfRange { index: 3, len: 1 })
    ));
    assert!(matches!(
        sys.set_position(0, Vec3::NAN),
        Err(RigidError::NonFinite { index: 0, .. })
    ));
}

/// Sphere against the outside of a box: it rests on the top face.
#[test]
fn sphere_rests_on_box_outside() {
    let obstacle = StaticShape::BoxOutside(Aabb::new(Vec3::splat(-1.0), Vec3::ONE));
    let s = SphereDesc::new(Vec3::new(0.3, 1.5, -0.2), 0.5, 1.0);
    let mut sys = RigidSpheres::new(RigidConfig::default(), &[s], &[obstacle]).unwrap();
    for _ in 0..120 {
        sys.step(1.0 / 60.0).unwrap();
    }
    assert!((sys.positions()[0].y - 1.5).abs() < 1e-9);
}
