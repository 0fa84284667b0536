//! Rope scenes through the runner against closed forms.

use std::path::Path;
use vsim::runner::{Scene, World};

fn load(name: &str) -> World {
    let scene = Scene::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(name),
    )
    .unwrap();
    World::new(&scene).unwrap()
}

fn body(w: &World, id: usize) -> vsim::math::Vec3 {
    let mut p = vsim::math::Vec3::ZERO;
    w.for_each_body(|i, x, _, _| {
        if i == id {
            p = x;
        }
    });
    p
}

#[test]
fn pendulum_period_matches_the_elliptic_integral() {
    // T = 4 sqrt(L/g) K(sin(theta0/2)); at 30 degrees T/T0 = 1.017409 (docs/physics.md#pendulum).
    let mut w = load("pendulum.toml");
    let t0 = 2.0 * std::f64::consts::PI * (1.0_f64 / 9.81).sqrt();
    let mut crossings = Vec::new();
    let mut prev = body(&w, 1).x;
    for _ in 0..12_000 {
        w.step().unwrap();
        let x = body(&w, 1).x;
        if prev > 0.0 && x <= 0.0 {
            // Linear interpolation of the crossing time inside the step.
            let dt = w.dt();
            crossings.push(w.time() - dt * x.abs() / (prev - x));
        }
        prev = x;
    }
    assert!(crossings.len() >= 8, "{crossings:?}");
    let periods = (crossings.last().unwrap() - crossings[0]) / (crossings.len() - 1) as f64;
    let ratio = periods / t0;
    // h = 1/600: the helper's crate test measured 1.017417; allow 5e-5 relative.
    assert!((ratio - 1.017409).abs() < 5e-5 * 1.017409, "T/T0 = {ratio}");
}

#[test]
fn catenary_settles_symmetric_with_constant_horizontal_tension() {
    let mut w = load("catenary.toml");
    for _ in 0..1200 {
        w.step().unwrap();
    }
    assert!(w.kinetic_energy() < 1e-6, "settled: {}", w.kinetic_energy());
    let pts: Vec<_> = (0..51).map(|i| body(&w, i)).collect();
    // Mirror symmetry about x = 0.
    for i in 0..51 {
        let (a, b) = (pts[i], pts[50 - i]);
        assert!(
            (a.x + b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6,
            "{i}: {a} vs {b}"
        );
    }
    // Static balance of a link chain: the horizontal force in link k is T cos(phi_k), the same
    // for every link; the vertical components step by one link weight (m g) per particle. So
    // the slopes tan(phi_k) step by a constant: tan(phi_{k+1}) - tan(phi_k) = m g / H.
    let slopes: Vec<f64> = pts
        .windows(2)
        .map(|p| (p[1].y - p[0].y) / (p[1].x - p[0].x))
        .collect();
    let steps: Vec<f64> = slopes.windows(2).map(|s| s[1] - s[0]).collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    let worst = steps.iter().map(|d| (d - mean).abs()).fold(0.0, f64::max);
    assert!(
        mean > 0.0 && worst < 1e-3 * mean,
        "slope steps vary by {worst} around {mean}"
    );
}

#[test]
fn slack_chain_scene_settles_on_the_discrete_catenary() {
    // scenes/rope_slack.toml: 50 links of 0.1 m laid straight between pins 4 m apart.
    let mut w = load("rope_slack.toml");
    for _ in 0..1800 {
        w.step().unwrap();
    }
    let reference = vsim_testkit::scenes::rope::discrete_catenary(50, 0.1, 4.0, 0.1, 9.81);
    let origin = vsim::math::Vec3::new(-2.0, 3.0, 0.0);
    let err = (0..51)
        .map(|i| (body(&w, i) - (reference[i] + origin)).length())
        .fold(0.0, f64::max);
    assert!(err / 4.0 < 1e-4, "{:.3e}", err / 4.0);
}

#[test]
fn heavy_1e5_and_two_ball_scenes_hold_their_links() {
    // Both run the BDF2 implicit step: no link over 0.1 % (issue 11).
    for (name, steps) in [("rope_heavy_1e5.toml", 600), ("rope_two_balls.toml", 180)] {
        let mut w = load(name);
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            worst = worst.max(w.step().unwrap().max_rel_violation);
        }
        assert!(worst < 1e-3, "{name}: {worst:.3e}");
    }
}
