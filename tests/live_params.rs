//! Live tuning through `World::params`/`set_param`/`drag` (the viewer's controls): each change
//! reaches the simulation and matches a world built with that setting from the start.

use std::path::Path;
use vsim::math::Vec3;
use vsim::runner::{Scene, World};

fn load(name: &str) -> Scene {
    Scene::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(name),
    )
    .unwrap()
}

fn positions(w: &World) -> Vec<Vec3> {
    let mut v = Vec::new();
    w.for_each_body(|_, x, _, _| v.push(x));
    v
}

#[test]
fn integrator_switch_equals_a_scene_built_with_it() {
    // Switching the cloth to implicit Euler before the first step gives the same trajectory as
    // the scene written with implicit Euler.
    let scene = load("cloth_cuboid.toml");
    let mut a = World::new(&scene).unwrap();
    a.set_param("cloth.integrator", 2.0).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cloth_cuboid.toml"),
    )
    .unwrap()
    .replace(
        "integrator = \"symplectic_euler\"",
        "integrator = \"implicit_euler\"",
    );
    let mut b =
        World::new(&Scene::from_bytes("x.toml".as_ref(), text.as_bytes()).unwrap()).unwrap();
    for _ in 0..50 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(positions(&a), positions(&b));
}

#[test]
fn stiffness_factor_equals_a_scene_built_with_it() {
    let scene = load("cloth_hanging.toml");
    let mut a = World::new(&scene).unwrap();
    assert!(
        a.params()
            .iter()
            .any(|p| p.name == "cloth.stiffness_factor")
    );
    a.set_param("cloth.stiffness_factor", 0.5).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cloth_hanging.toml"),
    )
    .unwrap()
    .replace("stiffness_factor = 1000.0", "stiffness_factor = 500.0");
    let mut b =
        World::new(&Scene::from_bytes("x.toml".as_ref(), text.as_bytes()).unwrap()).unwrap();
    for _ in 0..50 {
        a.step().unwrap();
        b.step().unwrap();
    }
    let (pa, pb) = (positions(&a), positions(&b));
    let worst = pa
        .iter()
        .zip(&pb)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max);
    // The same stiffness reached by a different product of factors: equal to rounding.
    assert!(worst < 1e-9, "{worst}");
    assert!(a.set_param("cloth.stiffness_factor", 1e9).is_err());
    assert!(a.set_param("no.such", 1.0).is_err());
}

#[test]
fn rope_iterations_reach_the_solver() {
    let scene = load("rope_report.toml");
    let mut few = World::new(&scene).unwrap();
    let mut many = World::new(&scene).unwrap();
    many.set_param("rope.iterations", 200.0).unwrap();
    let (mut sweeps_few, mut sweeps_many) = (0, 0);
    let (mut worst_few, mut worst_many) = (0.0_f64, 0.0_f64);
    for _ in 0..100 {
        let r = few.step().unwrap();
        sweeps_few += r.iterations;
        worst_few = worst_few.max(r.max_rel_violation);
        let r = many.step().unwrap();
        sweeps_many += r.iterations;
        worst_many = worst_many.max(r.max_rel_violation);
    }
    assert!(sweeps_many > sweeps_few, "{sweeps_many} vs {sweeps_few}");
    assert!(worst_few.is_finite() && worst_many.is_finite());
    // The same trajectory as the scene written with 200 iterations.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/rope_report.toml"),
    )
    .unwrap()
    .replace("iterations = 10", "iterations = 200");
    let mut b =
        World::new(&Scene::from_bytes("x.toml".as_ref(), text.as_bytes()).unwrap()).unwrap();
    for _ in 0..100 {
        b.step().unwrap();
    }
    assert_eq!(positions(&many), positions(&b));
    assert_ne!(positions(&many), positions(&few));
}

#[test]
fn drag_pulls_a_sphere_toward_the_target() {
    let scene = load("bounce.toml");
    let mut w = World::new(&scene).unwrap();
    let before = positions(&w)[0];
    let target = before + Vec3::new(1.0, 0.0, 0.0);
    w.drag(0, target).unwrap();
    w.step().unwrap();
    let after = positions(&w)[0];
    assert!(after.x > before.x + 0.05, "{before} -> {after}");
    assert!(w.drag(5, target).is_err());
    assert!(w.drag(0, Vec3::new(f64::NAN, 0.0, 0.0)).is_err());
}

#[test]
fn rigid_solver_and_sweeps_equal_a_scene_built_with_them() {
    // The report's stack (auto contact method: its column is solved exactly), switched live to
    // projected Gauss–Seidel alone at 20 sweeps, follows the scene written with those settings
    // (and sinks, unlike the exact solve).
    let scene = load("rigid_stack.toml");
    let mut plain = World::new(&scene).unwrap();
    let mut a = World::new(&scene).unwrap();
    let solver = a
        .params()
        .into_iter()
        .find(|p| p.name == "rigid.solver")
        .unwrap();
    assert_eq!(
        solver.choices,
        ["auto", "pgs", "pgs+direct_chains", "direct"]
    );
    assert_eq!(solver.value, 0.0, "the scene leaves solver at auto");
    a.set_param("rigid.solver", 1.0).unwrap();
    a.set_param("rigid.iterations", 20.0).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/rigid_stack.toml"),
    )
    .unwrap()
    .replace(
        "direct_chains = false",
        "direct_chains = false\nsolver = \"pgs\"",
    )
    .replace("iterations = 100", "iterations = 20");
    let mut b =
        World::new(&Scene::from_bytes("x.toml".as_ref(), text.as_bytes()).unwrap()).unwrap();
    for _ in 0..100 {
        plain.step().unwrap();
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(positions(&a), positions(&b));
    assert_ne!(positions(&a), positions(&plain));
    let now = a
        .params()
        .into_iter()
        .find(|p| p.name == "rigid.solver")
        .unwrap();
    assert_eq!(now.value, 1.0);
    // Chains exact under PGS: the scene spelling `solver = "pgs"`, `direct_chains = true`.
    a.set_param("rigid.solver", 2.0).unwrap();
    let now = a
        .params()
        .into_iter()
        .find(|p| p.name == "rigid.solver")
        .unwrap();
    assert_eq!(now.value, 2.0);
    assert!(a.set_param("rigid.iterations", 0.0).is_err());
    assert!(a.set_param("rigid.solver", 4.0).is_err());
}
