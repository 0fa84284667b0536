//! Particle-system physics against closed forms, conserved quantities and brute-force oracles.

use vsim_math::{Aabb, CompensatedSum, Real, Vec3, rel_diff};
use vsim_rigid::{ParticleConfig, ParticleSystem, RigidError, SphereDesc, StaticShape};
use vsim_testkit::scenes::particles::{ball, floor};
use vsim_testkit::scenes::particles::{converging_cloud, sphere_pit};

const G: Real = 9.81;
const H: Real = 1.0 / 60.0;

/// Trajectory of a ball dropped from `h0` (bottom of the ball above the floor): per step end,
/// `(t, height of the bottom above the floor, v_y)`.
fn drop_trajectory(e: Real, h0: Real, steps: usize) -> Vec<(Real, Real, Real)> {
    let r = 0.1;
    let mut sys = vsim_testkit::scenes::particles::ball_drop(e, h0)
        .build()
        .unwrap();
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        sys.step(H).unwrap();
        out.push((sys.time(), sys.positions()[0].y - r, sys.velocities()[0].y));
    }
    out
}

/// Rebound apexes measured from the trajectory. In free flight under constant gravity
/// `E = y + v_y^2/(2g)` is exactly constant and equals the apex height of that flight; an
/// impact changes it. So a step end whose `E` differs from the previous one is the first
/// sample of a new flight, and that `E` is the flight's apex, whether the ball is still rising
/// or already falling at the sample. This holds while every flight lasts longer than a step
/// (checked by the caller), so no step holds two impacts.
fn apexes(h0: Real, traj: &[(Real, Real, Real)], count: usize) -> Vec<Real> {
    let mut out = Vec::new();
    let mut e_prev = h0;
    for &(_, y, v) in traj {
        let e = y + v * v / (2.0 * G);
        if (e - e_prev).abs() > 1e-9 * h0 {
            out.push(e);
            if out.len() == count {
                break;
            }
        }
        e_prev = e;
    }
    out
}

#[test]
fn rebound_apexes_follow_e_to_the_2n() {
    let h0 = 1.0;
    for e in [0.3, 0.5, 0.9_f64] {
        // Flight n lasts 2 e^n sqrt(2 h0 / g), longer than a step for n <= 3 here.
        assert!(2.0 * e.powi(3) * (2.0 * h0 / G).sqrt() > H);
        let traj = drop_trajectory(e, h0, 400);
        let ap = apexes(h0, &traj, 3);
        assert_eq!(ap.len(), 3, "e = {e}: found {} apexes", ap.len());
        for (k, a) in ap.iter().enumerate() {
            let exact = e.powi(2 * (k as i32 + 1)) * h0;
            assert!(
                rel_diff(*a, exact) < 1e-6,
                "e = {e}, apex {}: {a} vs {exact} (rel {:e})",
                k + 1,
                rel_diff(*a, exact)
            );
        }
    }
}

#[test]
fn bounce_settling_time_matches_the_truncated_series() {
    // Impacts happen at T_0 = t0, T_k = T_(k-1) + 2 t0 e^k with speeds v0 e^k; the first impact
    // slower than v_rest = 2 g h is taken with e = 0 and ends the motion. The infinite series
    // sums to t0 (1+e)/(1-e); the truncation cuts 2 t0 e^(K+1)/(1-e) off it.
    let h0 = 1.0;
    let t0 = (2.0 * h0 / G).sqrt();
    let v0 = G * t0;
    let v_rest = ParticleConfig::default().rest_speed(H);
    for e in [0.3, 0.5, 0.9_f64] {
        let mut k = 0;
        let mut t_k = t0;
        while v0 * e.powi(k) >= v_rest {
            k += 1;
            t_k += 2.0 * t0 * e.powi(k);
        }
        let traj = drop_trajectory(e, h0, 900);
        // Settled: every later step ends on the floor.
        let last_air = traj.iter().rposition(|&(_, y, _)| y > 1e-9).unwrap();
        let t_settle = traj[last_air + 1].0;
        assert!(
            t_settle - H < t_k && t_k <= t_settle + 1e-12,
            "e = {e}: last impact predicted at {t_k}, settled at step end {t_settle}"
        );
        let t_inf = t0 * (1.0 + e) / (1.0 - e);
        let cut = 2.0 * t0 * e.powi(k + 1) / (1.0 - e);
        assert!(t_settle <= t_inf + H);
        assert!(
            (t_inf - t_settle - cut).abs() <= H,
            "e = {e}: t_inf {t_inf}, settled {t_settle}, cut {cut}"
        );
        // The ball then rests on the floor.
        let (_, y_end, v_end) = *traj.last().unwrap();
        assert!(y_end.abs() < 1e-9 && v_end.abs() < 1e-9, "{y_end} {v_end}");
    }
}

#[test]
fn head_on_impact_matches_the_closed_form() {
    let (m1, m2, u1, u2) = (1.0, 3.0, 2.0, -1.0);
    for e in [0.0, 0.5, 1.0] {
        let cfg = ParticleConfig {
            gravity: Vec3::ZERO,
            ..ParticleConfig::default()
        };
        let a = ball(Vec3::new(-1.0, 0.0, 0.0), Vec3::X * u1, 0.5, m1, e, 0.4);
        let b = ball(Vec3::new(1.0, 0.0, 0.0), Vec3::X * u2, 0.5, m2, e, 0.4);
        let mut sys = ParticleSystem::new(cfg, &[a, b], &[]).unwrap();
        let h = 0.1;
        for _ in 0..10 {
            sys.step(h).unwrap();
        }
        let p = m1 * u1 + m2 * u2;
        let v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2);
        let v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2);
        let v = sys.velocities();
        assert!((v[0].x - v1).abs() < 1e-12, "e = {e}: {} vs {v1}", v[0].x);
        assert!((v[1].x - v2).abs() < 1e-12, "e = {e}: {} vs {v2}", v[1].x);
        assert!(v[0].y.abs() + v[0].z.abs() + v[1].y.abs() + v[1].z.abs() < 1e-15);
        // Contact at t_c = gap / closing speed = 1/3; positions at t = 1 follow exactly.
        let tc = 1.0 / 3.0;
        let x1 = -1.0 + u1 * tc + v1 * (1.0 - tc);
        let x2 = 1.0 + u2 * tc + v2 * (1.0 - tc);
        let x = sys.positions();
        assert!((x[0].x - x1).abs() < 1e-12, "e = {e}: {} vs {x1}", x[0].x);
        assert!((x[1].x - x2).abs() < 1e-12, "e = {e}: {} vs {x2}", x[1].x);
    }
}

fn momentum_scale(sys: &ParticleSystem) -> Real {
    let mut s = CompensatedSum::new();
    for (v, m) in sys.velocities().iter().zip(sys.masses()) {
        s.add(m * v.length());
    }
    s.value()
}

#[test]
fn momentum_is_conserved_in_a_colliding_cloud() {
    let scene = converging_cloud(300, 0.7, 0.5, 11);
    let mut sys = scene.build().unwrap();
    let p0 = sys.momentum();
    let scale = momentum_scale(&sys);
    let mut impacts = 0;
    let mut contacts = 0;
    for _ in 0..600 {
        let st = sys.step(H).unwrap();
        impacts += st.impacts;
        contacts += st.contacts;
    }
    let drift = (sys.momentum() - p0).length() / scale;
    println!("momentum drift {drift:e}, impacts {impacts}, resting contacts {contacts}");
    assert!(impacts > 300, "too few impacts to test anything: {impacts}");
    assert!(drift < 1e-13, "relative momentum drift {drift:e}");
}

#[test]
fn elastic_frictionless_cloud_conserves_kinetic_energy() {
    let scene = converging_cloud(300, 1.0, 0.0, 12);
    let mut sys = scene.build().unwrap();
    let k0 = sys.kinetic_energy();
    let p0 = sys.momentum();
    let scale = momentum_scale(&sys);
    let mut impacts = 0;
    for _ in 0..600 {
        impacts += sys.step(H).unwrap().impacts;
    }
    let dk = rel_diff(sys.kinetic_energy(), k0);
    let dp = (sys.momentum() - p0).length() / scale;
    println!("kinetic energy rel drift {dk:e}, momentum {dp:e}, impacts {impacts}");
    assert!(impacts > 300, "{impacts}");
    assert!(dk < 1e-9, "kinetic energy relative drift {dk:e}");
    assert!(dp < 1e-13, "momentum relative drift {dp:e}");
}

/// One oblique impact on the floor without gravity (`scenes::oblique_impact`).
fn oblique(mu: Real) -> Vec3 {
    let mut sys = vsim_testkit::scenes::particles::oblique_impact(mu)
        .build()
        .unwrap();
    for _ in 0..12 {
        sys.step(H).unwrap();
    }
    assert!(sys.positions()[0].y > 0.1);
    sys.velocities()[0]
}

#[test]
fn oblique_impact_sliding_and_sticking() {
    // J_n = (1 + e) m |u_n| = 6; sticking needs m |u_t| = 6 <= mu J_n, i.e. mu >= 1.
    let v = oblique(0.2);
    // Sliding: |J_t| = mu J_n = 1.2, u'_t = 3 - 1.2 / 2 = 2.4.
    assert!((v.x - 2.4).abs() < 1e-12, "{v}");
    assert!((v.y - 1.0).abs() < 1e-12, "{v}");
    let v = oblique(1.5);
    assert!(v.x.abs() < 1e-12, "{v}");
    assert!((v.y - 1.0).abs() < 1e-12, "{v}");
    // At the bound exactly (mu = 1) both rules agree: u'_t = 0.
    let v = oblique(1.0);
    assert!(v.x.abs() < 1e-12, "{v}");
}

#[test]
fn sliding_sphere_stops_after_v0_squared_over_2_mu_g() {
    let (v0, mu, r) = (2.0, 0.4, 0.1);
    let b = ball(Vec3::new(0.0, r, 0.0), Vec3::X * v0, r, 1.0, 0.5, mu);
    let mut sys = ParticleSystem::new(ParticleConfig::default(), &[b], &[floor()]).unwrap();
    let mut steps = 0;
    while sys.velocities()[0].x > 0.0 && steps < 10_000 {
        sys.step(H).unwrap();
        steps += 1;
        assert!((sys.positions()[0].y - r).abs() < 1e-12);
    }
    let d = sys.positions()[0].x;
    let exact = v0 * v0 / (2.0 * mu * G);
    println!("stopped after {d} m (closed form {exact}), {steps} steps");
    assert!((d - exact).abs() <= v0 * H, "{d} vs {exact}");
    // Stopping time v0 / (mu g) to within a step.
    assert!((sys.time() - v0 / (mu * G)).abs() <= H);
    // It then stays put.
    for _ in 0..60 {
        sys.step(H).unwrap();
    }
    assert!((sys.positions()[0].x - d).abs() < 1e-12);
}

#[test]
fn sphere_stays_inside_box_inside() {
    let bounds = Aabb::new(Vec3::ZERO, Vec3::new(2.0, 3.0, 1.5));
    let r = 0.2;
    let b = ball(
        Vec3::new(1.0, 1.5, 0.7),
        Vec3::new(3.1, 4.2, -2.3),
        r,
        1.0,
        1.0,
        0.0,
    );
    let mut sys = ParticleSystem::new(
        ParticleConfig::default(),
        &[b],
        &[StaticShape::BoxInside(bounds)],
    )
    .unwrap();
    let e0 = sys.kinetic_energy() + sys.potential_energy();
    let mut impacts = 0;
    for _ in 0..6000 {
        impacts += sys.step(H).unwrap().impacts;
        let x = sys.positions()[0];
        assert!(
            (x - r).cmpge(bounds.min - 1e-12).all() && (x + r).cmple(bounds.max + 1e-12).all(),
            "escaped: {x}"
        );
    }
    // e = 1, mu = 0 and every impact fast: energy is conserved by the exact flight and TOI.
    let e1 = sys.kinetic_energy() + sys.potential_energy();
    println!("impacts {impacts}, energy rel drift {:e}", rel_diff(e0, e1));
    assert!(impacts > 300);
    assert!(rel_diff(e0, e1) < 1e-9, "{e0} {e1}");
}

#[test]
fn sphere_dropped_on_box_outside_rests_on_top() {
    let block = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
    let r = 0.25;
    let b = ball(Vec3::new(0.3, 3.0, -0.2), Vec3::ZERO, r, 1.0, 0.6, 0.5);
    let statics = [floor(), StaticShape::BoxOutside(block)];
    let mut sys = ParticleSystem::new(ParticleConfig::default(), &[b], &statics).unwrap();
    // First apex after the bounce on the top face: e^2 (3 - r - 1).
    let mut prev_vy = 0.0;
    let mut apex = None;
    for _ in 0..600 {
        sys.step(H).unwrap();
        let (x, v) = (sys.positions()[0], sys.velocities()[0]);
        if prev_vy < 0.0 && v.y > 0.0 && apex.is_none() {
            apex = Some(x.y - r - 1.0 + v.y * v.y / (2.0 * G));
        }
        prev_vy = v.y;
    }
    let apex = apex.unwrap();
    assert!(rel_diff(apex, 0.36 * 1.75) < 1e-9, "{apex}");
    let x = sys.positions()[0];
    assert!((x.y - (1.0 + r)).abs() < 1e-9, "{x}");
    assert!(
        (x.x - 0.3).abs() < 1e-12 && (x.z + 0.2).abs() < 1e-12,
        "{x}"
    );
    assert!(sys.velocities()[0].length() < 1e-9);
}

#[test]
fn sphere_dropped_on_a_box_edge_never_enters_it() {
    // Dropped beside the edge x = 1 of the top face, overlapping it by 0.1 r in x: it hits the
    // edge cylinder, slides off (particles do not rotate) and lands on the floor.
    let block = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
    let r = 0.25;
    let b = ball(
        Vec3::new(1.0 + 0.9 * r, 2.0, 0.0),
        Vec3::ZERO,
        r,
        1.0,
        0.3,
        0.2,
    );
    let statics = [floor(), StaticShape::BoxOutside(block)];
    let mut sys = ParticleSystem::new(ParticleConfig::default(), &[b], &statics).unwrap();
    let mut worst: Real = 0.0;
    for _ in 0..600 {
        sys.step(H).unwrap();
        let x = sys.positions()[0];
        let d = block.distance_squared(x).sqrt();
        worst = worst.max(r - d);
    }
    let x = sys.positions()[0];
    assert!(worst < 1e-9, "penetrated the box by {worst}");
    assert!((x.y - r).abs() < 1e-9 && x.x > 1.0, "{x}");
}

#[test]
fn two_runs_are_bit_identical() {
    let scene = sphere_pit(300, 0.1, 0.3, 1.5, 5);
    let run = || {
        let mut sys = scene.build().unwrap();
        for _ in 0..240 {
            sys.step(H).unwrap();
        }
        (sys.positions().to_vec(), sys.velocities().to_vec())
    };
    let (xa, va) = run();
    let (xb, vb) = run();
    let bits = |v: &[Vec3]| {
        v.iter()
            .flat_map(|p| p.to_array().map(Real::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&xa), bits(&xb));
    assert_eq!(bits(&va), bits(&vb));
}

/// Largest penetration ratio (depth / smaller radius) by brute force over all pairs and walls.
fn brute_force_penetration(sys: &ParticleSystem, bounds: &Aabb) -> (Real, Real, usize) {
    let (x, r) = (sys.positions(), sys.radii());
    let mut depth: Real = 0.0;
    let mut ratio: Real = 0.0;
    let mut outside = 0;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let p = r[i] + r[j] - x[i].distance(x[j]);
            depth = depth.max(p);
            ratio = ratio.max(p / r[i].min(r[j]));
        }
        let lo = x[i] - r[i] - bounds.min;
        let hi = bounds.max - (x[i] + r[i]);
        let p = -lo.min(hi).min_element();
        depth = depth.max(p);
        ratio = ratio.max(p / r[i]);
        if !bounds.contains_point(x[i]) {
            outside += 1;
        }
    }
    (depth, ratio, outside)
}

#[test]
fn sphere_pit_settles_without_escape() {
    let scene = sphere_pit(300, 0.1, 0.3, 1.5, 7);
    let StaticShape::BoxInside(bounds) = scene.statics[0] else {
        unreachable!()
    };
    let mut sys = scene.build().unwrap();
    let mut last = Default::default();
    for _ in 0..600 {
        last = sys.step(H).unwrap();
    }
    let (depth, ratio, outside) = brute_force_penetration(&sys, &bounds);
    let mean_v = sys.velocities().iter().map(|v| v.length()).sum::<Real>() / 300.0;
    println!(
        "pit after 10 s: max penetration {depth:.3e} m ({:.3} % of radius), {outside} outside, \
         mean speed {mean_v:.3e} m/s, stats {last:?}",
        ratio * 100.0
    );
    assert_eq!(outside, 0);
    assert!(sys.positions().iter().all(|p| p.is_finite()));
    // Measured: about 7 % of the smaller radius (see the README); the step's own figure covers
    // the contacts it gathered, the brute force every pair.
    assert!(last.max_penetration <= depth + 1e-12);
    assert!(
        ratio < 0.15,
        "largest penetration {:.3} % of the radius",
        ratio * 100.0
    );
    assert!(mean_v < 0.02, "not settled: mean speed {mean_v}");
}

#[test]
fn invalid_input_is_rejected_with_index_and_field() {
    let ok = ball(Vec3::ZERO, Vec3::ZERO, 0.1, 1.0, 0.5, 0.3);
    let cfg = ParticleConfig::default();
    let cases: [(SphereDesc, &str); 6] = [
        (SphereDesc { mass: 0.0, ..ok }, "mass"),
        (SphereDesc { radius: -1.0, ..ok }, "radius"),
        (
            SphereDesc {
                restitution: 1.5,
                ..ok
            },
            "restitution",
        ),
        (
            SphereDesc {
                friction: -0.1,
                ..ok
            },
            "friction",
        ),
        (
            SphereDesc {
                position: Vec3::NAN,
                ..ok
            },
            "position",
        ),
        (
            SphereDesc {
                velocity: Vec3::INFINITY,
                ..ok
            },
            "velocity",
        ),
    ];
    for (bad, name) in cases {
        match ParticleSystem::new(cfg, &[ok, bad], &[]) {
            Err(RigidError::InvalidSphere {
                index: 1, field, ..
            }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    let bad_box = StaticShape::BoxOutside(Aabb::new(Vec3::ONE, Vec3::ZERO));
    assert!(matches!(
        ParticleSystem::new(cfg, &[ok], &[floor(), bad_box]),
        Err(RigidError::InvalidStatic {
            index: 1,
            field: "aabb",
            ..
        })
    ));
    let bad_cfg = ParticleConfig {
        max_events_per_body: 0,
        ..cfg
    };
    assert!(matches!(
        ParticleSystem::new(bad_cfg, &[ok], &[]),
        Err(RigidError::InvalidConfig {
            field: "max_events_per_body",
            ..
        })
    ));
    let mut sys = ParticleSystem::new(cfg, &[ok], &[]).unwrap();
    assert!(matches!(sys.step(0.0), Err(RigidError::InvalidStep { .. })));
    assert!(matches!(
        sys.step(Real::NAN),
        Err(RigidError::InvalidStep { .. })
    ));
    assert!(sys.set_velocity(1, Vec3::ZERO).is_err());
    assert!(sys.set_position(0, Vec3::NAN).is_err());
}

#[test]
fn overflow_is_reported_as_divergence() {
    let fast = ball(Vec3::ZERO, Vec3::new(1e308, 0.0, 0.0), 0.1, 1.0, 0.5, 0.3);
    let still = ball(Vec3::new(0.0, 5.0, 0.0), Vec3::ZERO, 0.1, 1.0, 0.5, 0.3);
    let mut sys =
        ParticleSystem::new(ParticleConfig::default(), &[still, fast], &[floor()]).unwrap();
    match sys.step(1e3) {
        Err(RigidError::Diverged(vsim_math::Divergence {
            step: 1,
            quantity: "position",
            body: Some(1),
            value,
            ..
        })) => assert!(!value.is_finite()),
        other => panic!("{other:?}"),
    }
}
