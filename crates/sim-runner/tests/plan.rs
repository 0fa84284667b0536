//! The accuracy planner through the library: scenes without an accuracy are not planned, a
//! planned system's substeps are exactly the plain loop, budgets merge and scale as documented.

use std::path::Path;
use vsim_sim_runner::plan::{self, Rejection};
use vsim_sim_runner::scene::PositionBudget;
use vsim_sim_runner::{Scene, World};
use vsim_springs::Integrator;

fn shipped(name: &str, extra: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    Scene::from_bytes(&path, format!("{text}\n{extra}").as_bytes()).unwrap()
}

#[test]
fn a_scene_without_accuracy_is_not_planned() {
    let scene = shipped("cloth_cuboid.toml", "");
    assert!(!plan::has_accuracy(&scene));
    let p = vsim_sim_runner::plan_scene(&scene, Some(10)).unwrap();
    assert!(p.springs.is_empty() && p.unplanned.is_empty());
    let world = World::new(&scene).unwrap();
    assert_eq!(
        world.spring_method("cloth"),
        Some((Integrator::SymplecticEuler, 1))
    );
}

#[test]
fn substeps_are_the_plain_loop_bit_for_bit() {
    let scene = shipped("cloth_cuboid.toml", "");
    let mut world = World::new(&scene).unwrap();
    let mut sys = world.spring_system("cloth").unwrap().clone();
    world
        .set_spring_method("cloth", Integrator::ExplicitEuler, 3)
        .unwrap();
    sys.set_integrator(Integrator::ExplicitEuler);
    for _ in 0..50 {
        world.step().unwrap();
        for _ in 0..3 {
            sys.step(scene.dt / 3.0).unwrap();
        }
    }
    assert_eq!(
        world.spring_system("cloth").unwrap().positions(),
        sys.positions()
    );
    assert!(
        world
            .set_spring_method("cloth", Integrator::ExplicitEuler, 0)
            .is_err()
    );
    assert!(
        world
            .set_spring_method("springs", Integrator::ExplicitEuler, 1)
            .is_err()
    );
}

#[test]
fn a_system_override_beats_the_scene_budget_and_relative_scales_with_size() {
    let scene = shipped(
        "cloth_cuboid.toml",
        "[accuracy]\nposition = 1.0\nenergy_drift = 0.1\n[cloth.accuracy]\nposition_relative = 1e-3\n",
    );
    let p = vsim_sim_runner::plan_scene(&scene, Some(100)).unwrap();
    let c = &p.springs[0];
    assert_eq!(c.accuracy.position, Some(PositionBudget::Relative(1e-3)));
    assert_eq!(c.accuracy.energy_drift, Some(0.1));
    // The cloth spans 2 m x 4 m: its diagonal is sqrt(20) m.
    let size = 20f64.sqrt();
    assert!((c.size - size).abs() < 1e-12, "{}", c.size);
    assert!((c.budget.unwrap() - 1e-3 * size).abs() < 1e-15);
    assert!(c.notes.iter().any(|n| n.contains("energy_drift")));
}

#[test]
fn the_plan_names_a_choice_and_a_reason_for_every_other_candidate() {
    let scene = shipped("cloth_hanging.toml", "[accuracy]\nposition = 1e-3\n");
    let p = vsim_sim_runner::plan_scene(&scene, None).unwrap();
    let c = &p.springs[0];
    // Explicit Euler at 1000x the stiffness: over the scene's 1200 steps its fastest mode
    // grows more than 10 % even at the grid's most substeps.
    let explicit = c
        .candidates
        .iter()
        .find(|k| k.integrator == Integrator::ExplicitEuler)
        .unwrap();
    assert!(matches!(
        explicit.rejection,
        Some(Rejection::Unstable { .. })
    ));
    let chosen: Vec<_> = c
        .candidates
        .iter()
        .filter(|k| k.rejection.is_none())
        .collect();
    assert_eq!(chosen.len(), 1);
    assert_eq!(
        (chosen[0].integrator, chosen[0].substeps),
        (c.chosen.0, Some(c.chosen.1))
    );
    assert!(c.predicted_error.unwrap() <= 1e-3);
    let text = p.describe();
    assert!(
        text.contains("chosen") && text.contains("rejected"),
        "{text}"
    );
    // Applying the plan sets the world's method.
    let mut world = World::new(&scene).unwrap();
    p.apply(&mut world).unwrap();
    assert_eq!(world.spring_method("cloth"), Some(c.chosen));
}

#[test]
fn a_planned_run_is_deterministic_for_its_plan() {
    let scene = shipped("cloth_cuboid.toml", "");
    let run = || {
        let mut w = World::new(&scene).unwrap();
        w.set_spring_method("cloth", Integrator::ImplicitEuler, 2)
            .unwrap();
        for _ in 0..30 {
            w.step().unwrap();
        }
        w.spring_system("cloth").unwrap().positions().to_vec()
    };
    assert_eq!(run(), run());
}
