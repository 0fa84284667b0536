//! Ropes against closed forms, the report's claims and each other.
#![allow(clippy::needless_range_loop, clippy::type_complexity, missing_docs)]

use vsim_math::{Real, Vec3};
use vsim_spook_solver::{
    GraphShape, GsSettings, RopeDesc, RopeMethod, SolverKind, SpookError, SweepOrder,
};
use vsim_testkit::scenes::rope::{discrete_catenary, heavy_end_rope, hold_test, report_rope};

/// K(k) by the arithmetic-geometric mean.
fn elliptic_k(k: Real) -> Real {
    let (mut a, mut b) = (1.0 as Real, (1.0 - k * k).sqrt());
    for _ in 0..40 {
        let an = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = an;
    }
    std::f64::consts::PI / (2.0 * a)
}

fn period_ratio(theta0: Real, h: Real, periods: usize) -> Real {
    let (l, g) = (1.0, 9.81);
    let mut r = RopeDesc::straight(
        2,
        Vec3::ZERO,
        Vec3::new(l * theta0.sin(), -l * theta0.cos(), 0.0),
        1.0,
    )
    .build()
    .unwrap();
    assert_eq!(r.shape(), GraphShape::Chain);
    let (mut prev, mut t, mut c) = (r.positions()[1].x, 0.0, Vec::new());
    while c.len() <= periods {
        r.step(h).unwrap();
        t += h;
        let x = r.positions()[1].x;
        if prev < 0.0 && x >= 0.0 {
            c.push(t - h * x / (x - prev));
        }
        prev = x;
    }
    (c[periods] - c[0]) / periods as Real / (2.0 * std::f64::consts::PI * (l / g).sqrt())
}

#[test]
fn pendulum_period_matches_the_elliptic_integral() {
    let th = (30.0 as Real).to_radians();
    let exact = 2.0 * elliptic_k((th / 2.0).sin()) / std::f64::consts::PI;
    assert!((exact - 1.017409).abs() < 1e-6, "{exact}");
    // The period error is second order in h (measured 5.4e-4 at 1/60, 8e-6 at 1/600). At
    // h = 1/600 the O(h^2) scaling of the 1/60 error gives ~5e-6; allow 5e-5.
    let r600 = period_ratio(th, 1.0 / 600.0, 5);
    assert!(
        (r600 / exact - 1.0).abs() < 5e-5,
        "h=1/600: {r600} vs {exact}"
    );
    let r60 = period_ratio(th, 1.0 / 60.0, 5);
    assert!((r60 / exact - 1.0).abs() < 5e-3, "h=1/60: {r60} vs {exact}");
    // and the error shrinks by more than 10x for a 10x smaller step (better than first order)
    assert!((r600 - exact).abs() * 10.0 < (r60 - exact).abs());
}

#[test]
fn chain_pinned_at_both_ends_settles_onto_the_discrete_catenary() {
    let (links, l, span, m, g) = (30usize, 0.1, 2.2, 0.3, 9.81);
    let reference = discrete_catenary(links, l, span, m, g);
    assert!((reference[links] - Vec3::new(span, 0.0, 0.0)).length() < 1e-9);
    let ca = span / (links as Real * l);
    let sa = (1.0 - ca * ca).sqrt();
    let mut desc = RopeDesc::straight(links + 1, Vec3::ZERO, Vec3::X, m);
    desc.positions = (0..=links)
        .map(|i| {
            Vec3::new(
                i as Real * l * ca,
                -(i.min(links - i) as Real) * l * sa,
                0.0,
            )
        })
        .collect();
    desc.pinned = vec![0, links];
    desc.damping = 2.0;
    for solver in [SolverKind::Direct, SolverKind::GaussSeidel] {
        desc.solver = solver;
        desc.gauss_seidel = GsSettings {
            max_iterations: 5000,
            tolerance: 1e-12,
            ..GsSettings::default()
        };
        let mut rope = desc.build().unwrap();
        for _ in 0..1500 {
            rope.step(1.0 / 60.0).unwrap();
        }
        let err = rope
            .positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max);
        assert!(err < 1e-4 * span, "{solver:?}: max deviation {err:.3e}");
        // Tension: the horizontal component is the same in every link.
        let t: Vec<Vec3> = rope
            .lambdas()
            .zip(rope.positions().windows(2))
            .map(|(lam, w)| (w[1] - w[0]).normalize() * lam)
            .collect();
        let hx = t[0].x;
        assert!(
            t.iter().all(|v| (v.x - hx).abs() < 1e-6 * hx.abs()),
            "constant horizontal tension"
        );
        // Vertical tension steps by one link weight m g h (impulses over one step).
        for k in 1..links {
            let dv = (t[k].y - t[k - 1].y).abs();
            assert!(
                (dv - m * g / 60.0).abs() < 1e-6 * m * g / 60.0,
                "link {k}: step {dv}"
            );
        }
    }
}

#[test]
fn report_claims_hold_at_d_075() {
    let d = 0.75;
    let run = |heavy, it, order| hold_test(&report_rope(heavy, it, d, order), 0.02, 1000).unwrap();
    for order in [SweepOrder::Forward, SweepOrder::Backward] {
        let equal = run(1.0, 10, order);
        assert!(equal.holds(), "{order:?} equal 10: {equal:?}");
        assert!(equal.max_violation < 1e-3);
        let shaky = run(30.0, 10, order);
        assert!(
            !shaky.holds() && shaky.max_violation > 0.1,
            "{order:?} 30x 10: {shaky:?}"
        );
        let held = run(30.0, 65, order);
        assert!(held.holds(), "{order:?} 30x 65: {held:?}");
    }
}

#[test]
fn direct_and_converged_gauss_seidel_give_the_same_motion() {
    let mut desc = heavy_end_rope(10, 3.0);
    desc.method.geometric_stiffness = 0.0;
    // The same step for both solvers (the substep rule is the direct solver's).
    desc.method.max_auto_substeps = 0;
    let mut a = desc.build().unwrap();
    desc.solver = SolverKind::GaussSeidel;
    desc.gauss_seidel = GsSettings {
        max_iterations: 100_000,
        tolerance: 1e-13,
        order: SweepOrder::Symmetric,
        warm_start: true,
    };
    let mut b = desc.build().unwrap();
    assert_eq!(
        (a.solver_kind(), b.solver_kind()),
        (SolverKind::Direct, SolverKind::GaussSeidel)
    );
    for _ in 0..30 {
        a.step(1.0 / 60.0).unwrap();
        b.step(1.0 / 60.0).unwrap();
    }
    let diff = a
        .positions()
        .iter()
        .zip(b.positions())
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, Real::max);
    assert!(diff < 1e-9, "{diff:.3e}");
}

#[test]
fn stepping_is_deterministic() {
    let mut desc = heavy_end_rope(20, 1000.0);
    desc.method = RopeMethod {
        geometric_stiffness: 1.0,
        projection_iterations: 2,
        ..RopeMethod::default()
    };
    let run = || {
        let mut r = desc.build().unwrap();
        for _ in 0..200 {
            r.step(1.0 / 60.0).unwrap();
        }
        r.positions()
            .iter()
            .flat_map(|p| p.to_array())
            .map(Real::to_bits)
            .collect::<Vec<u64>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn heavy_end_plain_spook_diverges_with_an_error_naming_the_step() {
    let mut desc = heavy_end_rope(20, 1000.0);
    desc.method.max_auto_substeps = 0; // plain SPOOK, one substep
    let mut r = desc.build().unwrap();
    let err = (0..1000)
        .find_map(|_| r.step(1.0 / 60.0).err())
        .expect("plain SPOOK diverges");
    match err {
        SpookError::Diverged(d) => {
            assert!(d.step < 200, "step {}", d.step);
            assert!(!d.quantity.is_empty() && (d.value > 10.0 || !d.value.is_finite()));
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn geometric_stiffness_with_projection_meets_the_heavy_end_targets() {
    let mut desc = heavy_end_rope(20, 1000.0);
    desc.method = RopeMethod {
        geometric_stiffness: 1.0,
        projection_iterations: 3,
        newton_tolerance: 1e-9,
        ..RopeMethod::default()
    };
    let mut r = desc.build().unwrap();
    for _ in 0..600 {
        let s = r.step(1.0 / 60.0).unwrap();
        assert!(s.max_rel_violation < 0.01);
    }
    desc.positions = (0..20)
        .map(|i| Vec3::new(0.0, -0.1 * i as Real, 0.0))
        .collect();
    let mut rest = desc.build().unwrap();
    for _ in 0..300 {
        assert!(rest.step(1.0 / 60.0).unwrap().max_rel_violation < 1e-6);
    }
}

#[test]
fn energy_accessors_agree_with_definitions() {
    let mut desc = RopeDesc::straight(3, Vec3::ZERO, Vec3::new(0.0, -2.0, 0.0), 2.0);
    desc.velocities = vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, 0.0, 2.0)];
    let r = desc.build().unwrap();
    assert_eq!(r.kinetic_energy(), 0.5 * 2.0 * 1.0 + 0.5 * 2.0 * 4.0);
    // pinned particle 0 excluded; y = -1, -2
    assert!((r.potential_energy() - (-2.0 * 9.81 - 2.0 * 2.0 * 9.81)).abs() < 1e-12);
}

#[test]
fn bad_descriptions_are_errors_not_panics() {
    let good = RopeDesc::straight(4, Vec3::ZERO, Vec3::X, 1.0);
    assert!(good.build().is_ok());
    let cases: Vec<(&str, Box<dyn Fn(&mut RopeDesc)>)> = vec![
        ("one particle", Box::new(|d| d.positions.truncate(1))),
        (
            "masses",
            Box::new(|d| d.masses.pop().map(|_| ()).unwrap_or(())),
        ),
        ("zero mass", Box::new(|d| d.masses[2] = 0.0)),
        ("nan position", Box::new(|d| d.positions[1].x = Real::NAN)),
        ("pin", Box::new(|d| d.pinned = vec![9])),
        ("rest", Box::new(|d| d.rest_lengths = vec![0.1; 2])),
        ("coincide", Box::new(|d| d.positions[2] = d.positions[1])),
        ("substeps", Box::new(|d| d.method.substeps = 0)),
        ("compliance", Box::new(|d| d.compliance = -1.0)),
        ("two pinned", Box::new(|d| d.pinned = vec![0, 1])),
    ];
    for (name, f) in cases {
        let mut d = good.clone();
        f(&mut d);
        assert!(
            matches!(d.build(), Err(SpookError::InvalidInput { .. })),
            "{name}"
        );
    }
    let mut r = good.build().unwrap();
    assert!(r.step(0.0).is_err() && r.step(Real::NAN).is_err());
}

#[test]
fn implicit_steps_of_one_link_are_the_radial_projection_of_the_free_prediction() {
    // For a single particle on a pinned link the implicit step's constraint force is radial at
    // the new position, so x_{n+1} = L x~ / |x~| with x~ = x_n + h v_n + h^2 g exactly.
    let (l, h) = (0.7, 0.05);
    let x0 = Vec3::new(0.3, -0.5, 0.1).normalize() * l;
    let v0 = Vec3::new(1.0, 0.4, -0.3);
    for method in [
        RopeMethod {
            implicit_newton: 20,
            newton_tolerance: 1e-13,
            ..RopeMethod::default()
        },
        RopeMethod {
            implicit_iterations: 50,
            newton_tolerance: 1e-13,
            ..RopeMethod::default()
        },
    ] {
        let mut d = RopeDesc::straight(2, Vec3::ZERO, x0, 2.0);
        d.velocities = vec![Vec3::ZERO, v0];
        d.method = method;
        let mut r = d.build().unwrap();
        let xt = x0 + (v0 + d.gravity * h) * h;
        let expect = xt * (l / xt.length());
        r.step(h).unwrap();
        assert!(
            (r.positions()[1] - expect).length() < 1e-12,
            "{method:?}: {:?} vs {expect:?}",
            r.positions()[1]
        );
        assert!((r.velocities()[1] - (expect - x0) / h).length() < 1e-10);
    }
}

#[test]
fn implicit_newton_meets_the_heavy_end_accuracy_targets_in_few_iterations() {
    let mut desc = heavy_end_rope(20, 1000.0);
    desc.method = RopeMethod {
        implicit_newton: 5,
        newton_tolerance: 1e-9,
        ..RopeMethod::default()
    };
    let mut r = desc.build().unwrap();
    let mut iters = 0;
    for _ in 0..600 {
        let s = r.step(1.0 / 60.0).unwrap();
        assert!(s.max_rel_violation < 1e-6, "{s:?}");
        iters += s.newton_iterations;
    }
    // Newton converges quadratically: a few iterations per step on average.
    assert!(iters < 4 * 600, "{iters}");
}

/// Issue 11: a chain laid straight between two pins with links 25 % longer than the spacing.
/// Its `D` is singular at the start; the direct solve keeps the minimum-norm multipliers and
/// the stabilisation limiter keeps the first steps from jumping, so it settles on the
/// independent discrete catenary.
#[test]
fn slack_chain_between_pins_settles_on_the_discrete_catenary_with_the_direct_solve() {
    use vsim_testkit::scenes::rope::slack_chain;
    let (links, l, span, m, g) = (50usize, 0.1, 4.0, 0.1, 9.81);
    let desc = slack_chain(links, l, span, m, 2.0);
    let mut rope = desc.build().unwrap();
    assert_eq!(rope.solver_kind(), SolverKind::Direct);
    rope.step(1.0 / 60.0).unwrap();
    assert_eq!(
        rope.solver_mut().dependent_rows(),
        1,
        "straight: one dependent row"
    );
    for _ in 1..1800 {
        rope.step(1.0 / 60.0).unwrap();
    }
    let reference = discrete_catenary(links, l, span, m, g);
    let err = rope
        .positions()
        .iter()
        .zip(&reference)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, Real::max);
    assert!(err / span < 1e-4, "{:.3e}", err / span);
    assert!(rope.kinetic_energy() < 1e-8);
    // Without the limiter the second step jumps (the linearised solve asks for a correction
    // ~ 1/theta along the nearly straight chain).
    let mut off = desc.clone();
    off.method.stabilisation_trust = Real::INFINITY;
    let mut rope = off.build().unwrap();
    let first = rope.step(1.0 / 60.0).unwrap();
    assert!(first.max_rel_violation < 0.21, "{first:?}");
    let second = rope.step(1.0 / 60.0);
    assert!(
        matches!(&second, Err(SpookError::Diverged(d)) if d.step == 2),
        "{second:?}"
    );
}

/// Potential of the heavy-end rope hanging straight down (links of 0.1 m from the pin).
fn hanging_potential(desc: &RopeDesc) -> Real {
    (1..desc.positions.len())
        .map(|i| -desc.masses[i] * desc.gravity.dot(Vec3::new(0.0, -0.1 * i as Real, 0.0)))
        .sum()
}

/// Issue 11: 50 links, end mass 1e5 times a link's, released horizontal at h = 1/60. The
/// physics conserves energy; BDF2 (L-stable, second order) holds the links to 0.1 % and loses
/// under 1 % of the swing energy in 10 s (the geometric-stiffness remedy loses over 40 %).
#[test]
fn bdf2_holds_the_1e5_chain_and_keeps_its_swing_energy() {
    let swing = |method: RopeMethod| {
        let mut desc = heavy_end_rope(51, 1e5);
        desc.method = method;
        let mut rope = desc.build().unwrap();
        let e0 = rope.potential_energy();
        let scale = e0 - hanging_potential(&desc);
        let mut worst: Real = 0.0;
        for _ in 0..600 {
            worst = worst.max(rope.step(1.0 / 60.0).unwrap().max_rel_violation);
        }
        (
            worst,
            (rope.kinetic_energy() + rope.potential_energy() - e0) / scale,
        )
    };
    let base = RopeMethod {
        newton_tolerance: 1e-9,
        ..RopeMethod::default()
    };
    let (stretch, de) = swing(RopeMethod {
        implicit_bdf2: 20,
        ..base
    });
    assert!(stretch < 1e-3, "{stretch:.3e}");
    assert!(de < 0.0 && de > -0.01, "{de:.3e}");
    let (_, de_gs) = swing(RopeMethod {
        geometric_stiffness: 1.0,
        projection_iterations: 1,
        ..base
    });
    assert!(de_gs < -0.4, "{de_gs:.3e}");
}

/// The implicit midpoint step with discrete-gradient constraints conserves the energy of a
/// rigid pendulum to the Newton tolerance at any step, and its period converges to the
/// elliptic-integral closed form at second order.
#[test]
fn implicit_midpoint_conserves_the_pendulum_energy_and_converges_at_second_order() {
    let th = (60.0 as Real).to_radians();
    let exact = 2.0 * elliptic_k((th / 2.0).sin()) / std::f64::consts::PI;
    let run = |h: Real| {
        let mut desc = RopeDesc::straight(2, Vec3::ZERO, Vec3::new(th.sin(), -th.cos(), 0.0), 1.0);
        desc.method.implicit_midpoint = 50;
        desc.method.newton_tolerance = 1e-12;
        let mut r = desc.build().unwrap();
        let e0 = r.kinetic_energy() + r.potential_energy();
        let (mut prev, mut t, mut drift, mut cross) =
            (r.positions()[1].x, 0.0, 0.0 as Real, vec![]);
        while cross.len() < 6 {
            r.step(h).unwrap();
            t += h;
            let x = r.positions()[1].x;
            if prev < 0.0 && x >= 0.0 {
                cross.push(t - h * x / (x - prev));
            }
            prev = x;
            drift = drift.max((r.kinetic_energy() + r.potential_energy() - e0).abs());
        }
        let period = (cross[5] - cross[0])
            / 5.0
            / (2.0 * std::f64::consts::PI * (1.0 / 9.81 as Real).sqrt());
        (period / exact - 1.0, drift / (9.81 * (1.0 - th.cos())))
    };
    let (e1, d1) = run(1.0 / 30.0);
    let (e2, d2) = run(1.0 / 60.0);
    assert!(d1 < 1e-9 && d2 < 1e-9, "{d1:.3e} {d2:.3e}");
    let order = (e1 / e2).abs().log2();
    assert!(
        (order - 2.0).abs() < 0.3,
        "period errors {e1:.3e} {e2:.3e}: order {order:.2}"
    );
}

/// Issue 11: two balls 1000 times a link's mass joined by 50 links, thrown spinning at
/// 10 rad/s: no link over 0.1 % in 3 s with BDF2; plain SPOOK tears.
#[test]
fn thrown_two_ball_chain_holds_with_bdf2() {
    use vsim_testkit::scenes::rope::two_ball_chain;
    let run = |method: RopeMethod| {
        let mut desc = two_ball_chain(50, 1000.0, Vec3::new(2.0, 8.0, 0.0), 10.0);
        desc.velocities[25] += Vec3::new(0.0, 0.0, 1.0);
        desc.method = method;
        let mut rope = desc.build().unwrap();
        let mut worst: Real = 0.0;
        for _ in 0..180 {
            match rope.step(1.0 / 60.0) {
                Ok(s) => worst = worst.max(s.max_rel_violation),
                Err(_) => return Real::INFINITY,
            }
        }
        worst
    };
    let bdf2 = run(RopeMethod {
        implicit_bdf2: 20,
        newton_tolerance: 1e-9,
        ..RopeMethod::default()
    });
    assert!(bdf2 < 1e-3, "{bdf2:.3e}");
    assert!(run(RopeMethod::default()) > 0.1);
}

/// The substep rule (docs/physics.md#rope-substep-rule) settles the slack chain at compliance
/// 1e-9 with one shipped substep, which without it lands in the period-4 limit cycle; it
/// chooses 2 substeps there from the tensions (h omega_G = 1.80 at the pins: ceil(1.80 / sqrt 2)).
#[test]
fn substep_rule_settles_the_slack_chain_that_one_substep_leaves_cycling() {
    use vsim_testkit::scenes::rope::{discrete_catenary, slack_chain};
    let reference = discrete_catenary(50, 0.1, 4.0, 0.1, 9.81);
    let run = |rule: bool| {
        let mut desc = slack_chain(50, 0.1, 4.0, 0.1, 2.0);
        desc.compliance = 1e-9;
        if !rule {
            desc.method.max_auto_substeps = 0;
        }
        let mut r = desc.build().unwrap();
        let mut last = 0;
        for _ in 0..1800 {
            last = r.step(1.0 / 60.0).unwrap().substeps;
        }
        let err = r
            .positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max)
            / 4.0;
        (err, r.kinetic_energy(), last)
    };
    let (err, ke, subs) = run(true);
    assert!(err < 1e-4 && ke < 1e-8, "rule: err {err:.3e}, ke {ke:.3e}");
    assert_eq!(subs, 2);
    let (err, ke, subs) = run(false);
    assert!(
        err > 1e-4 && ke > 1e-4,
        "no rule: err {err:.3e}, ke {ke:.3e}"
    );
    assert_eq!(subs, 1);
}
