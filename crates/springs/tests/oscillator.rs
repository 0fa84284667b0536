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
fn every_integrator_is_first_order() {
    for integrator in Integrator::ALL {
        let e1 = error_over_period(integrator, 400);
        let e2 = error_over_period(integrator, 800);
        let ratio = e1 / e2;
        assert!(
            (1.8..2.2).contains(&ratio),
            "{}: error ratio for h -> h/2 is {ratio} ({e1} -> {e2})",
            integrator.name()
        );
        // And the error is of the size first order predicts, ~ A * pi * h w (amplitude or
        // phase error over one period), not accidentally tiny.
        let hw = 2.0 * PI / 400.0;
        assert!(e1 > 0.05 * A * hw && e1 < 5.0 * A * PI * hw, "{e1}");
    }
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
