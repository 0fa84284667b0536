//! A `[springs]` scene through the runner against closed forms: one mass on a vertical spring
//! oscillates about the static stretch `m g / k` with period `2 pi sqrt(m / k)`.

use vsim::runner::{Scene, World};

fn oscillator(integrator: &str, dt: f64) -> Vec<(f64, f64)> {
    let text = format!(
        "[world]\ndt = {dt}\ngravity = [0.0, -9.81, 0.0]\n[springs]\nintegrator = \"{integrator}\"\n\
         [[springs.particles]]\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\npinned = true\n\
         [[springs.particles]]\nposition = [0.0, -1.0, 0.0]\nmass = 2.0\n\
         [[springs.links]]\na = 0\nb = 1\nstiffness = 50.0\n"
    );
    let scene = Scene::from_bytes("osc.toml".as_ref(), text.as_bytes()).expect("valid");
    let mut world = World::new(&scene).expect("builds");
    let mut out = Vec::new();
    for _ in 0..(4.0 / dt) as usize {
        world.step().expect("stable");
        let mut y = 0.0;
        world.for_each_body(|id, x, _, _| {
            if id == 1 {
                y = x.y;
            }
        });
        out.push((world.time(), y));
    }
    out
}

#[test]
fn spring_oscillator_matches_the_closed_form() {
    let (m, k, g): (f64, f64, f64) = (2.0, 50.0, 9.81);
    let omega = (k / m).sqrt();
    let stretch = m * g / k;
    // Released at rest from the rest length: y(t) = -1 - stretch (1 - cos w t).
    for (integrator, dt, tol) in [
        ("symplectic_euler", 1e-3, 2e-3),
        ("implicit_euler", 1e-4, 5e-3),
    ] {
        let traj = oscillator(integrator, dt);
        let worst = traj
            .iter()
            .map(|&(t, y)| (y - (-1.0 - stretch * (1.0 - (omega * t).cos()))).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < tol * (2.0 * stretch),
            "{integrator}: worst error {worst}"
        );
    }
}
