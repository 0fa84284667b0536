//! A single spring–mass oscillator against its closed form, per integrator.
//!
//! Particle 0 is pinned at the origin, particle 1 starts at rest at `x = l0 + A` on the x
//! axis; no gravity, no damping. The motion stays on the axis, where the spring is exactly
//! linear: `x(t) = l0 + A cos(w t)`, `w = sqrt(k/m)`.

use std::f64::consts::PI;
use vsim_math::Vec3;
use vsim_springs::{Integrator, Particle, Spring, SpringSystem, SystemConfig};

const K: f64 = 2.0;
const M: f64 = 0.5;
const L0: f64 = 1.0;
const A: f64 = 0.1;

fn oscillator(integrator: Integrator, damping: f64, amplitude: f64) -> SpringSystem {
    let particles = [
        Particle::pinned(Vec3::ZERO, 1.0),
        Particle::new(Vec3::new(L0 + amplitude, 0.0, 0.0), M),
    ];
    let springs = [Spring {
        a: 0,
        b: 1,
        rest_length: L0,
        stiffness: K,
        damping: 0.0,
    }];
    let mut config = SystemConfig {
        gravity: Vec3::ZERO,
        damping,
        integrator,
        ..SystemConfig::default()
    };
    config.cg.tolerance = 1e-14;
    SpringSystem::new(&particles, &springs, config).unwrap()
}

fn omega() -> f64 {
    (K / M).sqrt()
}

/// Energy of the oscillator about its rest state: 1/2 m v^2 + 1/2 k (x - l0)^2.
fn energy(s: &SpringSystem) -> f64 {
    s.kinetic_energy() + s.spring_energy()
}

/// Largest position error over one period with `n` steps.
fn error_over_period(integrator: Integrator, n: usize) -> f64 {
    let mut s = oscillator(integrator, 0.0, A);
    let t = 2.0 * PI / omega();
    let h = t / n as f64;
    let mut worst: f64 = 0.0;
    for i in 1..=n {
        s.step(h).unwrap();
        let exact = L0 + A * (omega() * i as f64 * h).cos();
        worst = worst.max((s.positions()[1].x - exact).abs());
    }
    worst
}

#[test]
fn every_integrator_has_its_order() {
    for integrator in Integrator::ALL {
        let e1 = error_over_period(integrator, 400);
        let e2 = error_over_period(integrator, 800);
        let ratio = e1 / e2;
        // h -> h/2 divides the error by 2^order.
        let expected = f64::from(2u32.pow(integrator.order()));
        assert!(
            (ratio / expected - 1.0).abs() < 0.1,
            "{}: error ratio for h -> h/2 is {ratio}, expected {expected} ({e1} -> {e2})",
            integrator.name()
        );
        // And the error is of the size the order predicts, ~ A * pi * (h w)^order (amplitude
        // or phase error over one period), not accidentally tiny.
        let hw: f64 = 2.0 * PI / 400.0;
        let scale = A * PI * hw.powi(integrator.order() as i32);
        assert!(e1 > 0.01 * scale && e1 < 5.0 * scale, "{e1} vs {scale}");
    }
}

#[test]
fn verlet_energy_stays_bounded_and_period_matches_closed_form() {
    let mut s = oscillator(Integrator::Verlet, 0.0, A);
    let h = 0.05;
    let hw = h * omega();
    let e0 = energy(&s);
    let (mut worst, mut worst_early): (f64, f64) = (0.0, 0.0);
    let mut crossings = Vec::new();
    let mut prev = s.positions()[1].x - L0;
    let n = 20_000;
    for step in 1..=n {
        s.step(h).unwrap();
        let x = s.positions()[1].x - L0;
        if prev < 0.0 && x >= 0.0 {
            crossings.push((step as f64 - x / (x - prev)) * h);
        }
        prev = x;
        let dev = (energy(&s) / e0 - 1.0).abs();
        worst = worst.max(dev);
        if step <= n / 10 {
            worst_early = worst_early.max(dev);
        }
    }
    // Bounded: velocity Verlet conserves 1/2 m v^2 + 1/2 k x^2 (1 - h^2 w^2/4) exactly, so the
    // energy deviates by at most (h w)^2 / 4 (relative), and does not grow.
    assert!(
        worst <= 0.25 * hw * hw * 1.001,
        "{worst} vs {}",
        0.25 * hw * hw
    );
    assert!(worst > 0.2 * hw * hw, "the deviation is visible: {worst}");
    assert!(worst <= worst_early * 1.01, "{worst} vs {worst_early}");
    // Verlet's step matrix has symplectic Euler's trace, so the same rotation
    // cos theta = 1 - h^2 w^2 / 2.
    let theta = (1.0 - 0.5 * hw * hw).acos();
    let period_h = 2.0 * PI * h / theta;
    let measured = (crossings.last().unwrap() - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        (measured / period_h - 1.0).abs() < 1e-5,
        "{measured} vs {period_h}"
    );
}

#[test]
fn verlet_is_stable_exactly_while_h_w_below_2_damped_or_not() {
    use vsim_springs::stability::verlet_max_omega;
    // w = 2 here; the limit h w = 2 is h = 1. Just below it the amplitude stays bounded, just
    // above it grows, with or without per-particle damping (c/m = 0.1 and 0).
    for c in [0.0, 0.05] {
        let limit = verlet_max_omega(1.0, c / M);
        assert_eq!(limit, 2.0);
        for (h, stable) in [(0.98 * 2.0 / limit, true), (1.02 * 2.0 / limit, false)] {
            let mut s = oscillator(Integrator::Verlet, c, 1e-4);
            let mut grew = false;
            for _ in 0..2000 {
                // Growing without bound ends in a divergence error (strain above 100).
                grew |= s.step(h).is_err() || (s.positions()[1].x - L0).abs() > 1e-2;
                if grew {
                    break;
                }
            }
            assert_eq!(!grew, stable, "c = {c}, h = {h}");
        }
    }
}

#[test]
fn verlet_per_particle_damping_decays_energy_by_the_trapezoidal_factor() {
    // Per mode the step matrix has determinant D = (1 - h r/2)/(1 + h r/2), so the
    // amplitude (in the step's conserved quadratic form) falls by sqrt(D) per step.
    let (c, h) = (0.05, 0.05);
    let r = c / M;
    let mut s = oscillator(Integrator::Verlet, c, A);
    let hw = h * omega();
    // The quadratic form conserved undamped: 1/2 m v^2 + 1/2 k x^2 (1 - h^2 w^2 / 4), taken
    // at whole steps it is D^n times its start exactly for this linear mode.
    let q = |s: &SpringSystem| {
        let x = s.positions()[1].x - L0;
        let v = s.velocities()[1].x;
        0.5 * M * v * v + 0.5 * K * x * x * (1.0 - 0.25 * hw * hw)
    };
    let q0 = q(&s);
    let n = 2000;
    for _ in 0..n {
        s.step(h).unwrap();
    }
    let d = (1.0 - 0.5 * h * r) / (1.0 + 0.5 * h * r);
    let measured = (q(&s) / q0).ln() / f64::from(n);
    // Not exactly D: with damping the invariant quadratic form changes slightly (O(h r)).
    assert!(
        (measured / d.ln() - 1.0).abs() < 0.02,
        "{measured} vs {}",
        d.ln()
    );
}

#[test]
fn bdf2_energy_decays_by_its_closed_form_factor() {
    use vsim_springs::stability::{bdf2_energy_factor, implicit_euler_energy_factor};
    let mut s = oscillator(Integrator::Bdf2, 0.0, A);
    let h = 0.05;
    let e0 = energy(&s);
    let n = 4000;
    let mut e_half = 0.0;
    for k in 1..=n {
        s.step(h).unwrap();
        if k == n / 2 {
            e_half = energy(&s);
        }
    }
    // Over the second half (far from the start), the energy falls by the principal root's
    // |xi|^2 per step (the parasitic root, -> 1/3 per step, is long gone). Measured over many
    // periods so where in the period the run stops hardly matters.
    let measured = (energy(&s) / e_half).ln() / f64::from(n / 2);
    let predicted = bdf2_energy_factor(h, omega()).ln();
    assert!(
        (measured / predicted - 1.0).abs() < 0.05,
        "{measured} vs {predicted}"
    );
    // And far less than implicit Euler loses at the same step.
    let be = implicit_euler_energy_factor(h, omega()).ln();
    assert!(measured > 0.01 * be, "{measured} vs {be}");
    assert!(energy(&s) < e0);
}

#[test]
fn explicit_euler_energy_grows_by_one_plus_h2w2_per_step() {
    let mut s = oscillator(Integrator::ExplicitEuler, 0.0, A);
    let h = 0.05;
    let e0 = energy(&s);
    // 300 steps: the amplitude grows to ~0.45 < l0, so the spring never folds through.
    let n = 300;
    for _ in 0..n {
        s.step(h).unwrap();
    }
    let hw = h * omega();
    let predicted = (1.0 + hw * hw).powi(n);
    let measured = energy(&s) / e0;
    assert!(
        (measured / predicted - 1.0).abs() < 1e-9,
        "{measured} vs {predicted}"
    );
    assert!(measured > 2.0, "the growth is visible: {measured}");
}

#[test]
fn implicit_euler_energy_decays_by_one_plus_h2w2_per_step() {
    let mut s = oscillator(Integrator::ImplicitEuler, 0.0, A);
    let h = 0.05;
    let e0 = energy(&s);
    let n = 500;
    for _ in 0..n {
        s.step(h).unwrap();
    }
    let hw = h * omega();
    let predicted = (1.0 + hw * hw).powi(-n);
    let measured = energy(&s) / e0;
    assert!(
        (measured / predicted - 1.0).abs() < 1e-8,
        "{measured} vs {predicted}"
    );
}

#[test]
fn symplectic_euler_energy_stays_bounded_and_period_matches_closed_form() {
    let mut s = oscillator(Integrator::SymplecticEuler, 0.0, A);
    let h = 0.05;
    let hw = h * omega();
    let e0 = energy(&s);
    let mut worst: f64 = 0.0;
    let mut worst_early: f64 = 0.0;
    // Upward zero crossings of x - l0, linearly interpolated.
    let mut crossings = Vec::new();
    let mut prev = s.positions()[1].x - L0;
    let n = 20_000; // ~ 320 periods
    for step in 1..=n {
        s.step(h).unwrap();
        let x = s.positions()[1].x - L0;
        if prev < 0.0 && x >= 0.0 {
            crossings.push((step as f64 - x / (x - prev)) * h);
        }
        prev = x;
        let dev = (energy(&s) / e0 - 1.0).abs();
        worst = worst.max(dev);
        if step <= n / 10 {
            worst_early = worst_early.max(dev);
        }
    }
    // Bounded: the deviation is O(h w) and does not grow over the run.
    assert!(worst < hw, "energy deviation {worst} vs h w = {hw}");
    assert!(worst <= worst_early * 1.01, "{worst} vs {worst_early}");
    // Discrete period: the step matrix rotates by theta with cos theta = 1 - h^2 w^2 / 2.
    let theta = (1.0 - 0.5 * hw * hw).acos();
    let period_h = 2.0 * PI * h / theta;
    let measured = (crossings.last().unwrap() - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        (measured / period_h - 1.0).abs() < 1e-5,
        "{measured} vs {period_h}"
    );
    // ... which differs from the exact period by O(h^2): theta = h w (1 + h^2 w^2 / 24 + ...).
    let exact = 2.0 * PI / omega();
    let rel = (exact - measured) / exact;
    assert!((rel / (hw * hw / 24.0) - 1.0).abs() < 0.01, "{rel}");
}

#[test]
fn damped_explicit_euler_is_stable_exactly_while_h_w2_below_c_over_m() {
    use vsim_springs::stability::explicit_euler_amplification;
    // c/m = 0.05/0.5 = 0.1; the limit h w^2 = 0.1 at h = 0.05 means w^2 = 2, while this
    // oscillator has w^2 = 4: unstable at h = 0.05, stable at h = 0.02 (h w^2 = 0.08).
    // Amplitudes and lengths keep the unstable run's amplitude below l0; many periods make
    // the measured rate insensitive to where in the period the run stops.
    for (h, stable, amplitude, n, tol) in [
        (0.05, false, 1e-4, 3000, 0.03),
        (0.02, true, A, 20_000, 0.03),
    ] {
        let mut s = oscillator(Integrator::ExplicitEuler, 0.05, amplitude);
        let amp = |s: &SpringSystem| {
            let x = s.positions()[1].x - L0;
            let v = s.velocities()[1].x;
            (x * x + v * v / (omega() * omega())).sqrt()
        };
        let a0 = amp(&s);
        for _ in 0..n {
            s.step(h).unwrap();
        }
        let rate = (amp(&s) / a0).ln() / n as f64;
        let predicted = explicit_euler_amplification(h, omega(), 0.05 / M).ln();
        assert_eq!(rate < 0.0, stable, "h = {h}: rate {rate}");
        assert!(
            (rate / predicted - 1.0).abs() < tol,
            "h = {h}: {rate} vs {predicted}"
        );
    }
}
