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

/// Issue 14: a parameter changed mid-run through the world API (the cloth's stiffness raised
/// 100x, as from the viewer's slider) and `plan::replan` before the next step: the budget
/// still holds against a converged reference that makes the same change at the same step
/// (symplectic Euler at 128 substeps), while the plan made for the old stiffness does not.
#[test]
fn a_stiffness_raised_mid_run_is_replanned_and_the_budget_still_holds() {
    let text = "[world]\ndt = 0.0166\nsteps = 160\ngravity = [0.0, -0.00981, 0.0]\n\
                [cloth]\nnu = 9\nnv = 9\nstiffness = 0.5\nstiffness_factor = 10.0\n\
                pins = \"two_corners\"\n[cloth.accuracy]\nposition = 1e-3\n";
    let scene = Scene::from_bytes(Path::new("inline.toml"), text.as_bytes()).unwrap();
    let (change_at, total, budget) = (40u64, scene.steps, 1e-3);
    // The reference: converged before and after the change.
    let mut reference = World::new(&scene).unwrap();
    reference
        .set_spring_method("cloth", Integrator::SymplecticEuler, 128)
        .unwrap();
    let mut frames = Vec::new();
    for k in 0..total {
        if k == change_at {
            reference
                .set_param("cloth.stiffness_factor", 1000.0)
                .unwrap();
        }
        reference.step().unwrap();
        frames.push(
            reference
                .spring_system("cloth")
                .unwrap()
                .positions()
                .to_vec(),
        );
    }
    // Largest error over the run of a planned world, re-planned at the change or not.
    let run = |replan: bool| -> (Option<f64>, (Integrator, u32), (Integrator, u32)) {
        let (mut w, p) = plan::planned_world(&scene, total).unwrap();
        let before = p.unwrap().springs[0].chosen;
        let mut err: f64 = 0.0;
        for (k, frame) in frames.iter().enumerate() {
            if k as u64 == change_at {
                w.set_param("cloth.stiffness_factor", 1000.0).unwrap();
                if replan {
                    plan::replan(&scene, &mut w, total - change_at).unwrap();
                }
            }
            if w.step().is_err() {
                return (None, before, w.spring_method("cloth").unwrap());
            }
            for (a, b) in w
                .spring_system("cloth")
                .unwrap()
                .positions()
                .iter()
                .zip(frame)
            {
                err = err.max((*a - *b).length());
            }
        }
        (Some(err), before, w.spring_method("cloth").unwrap())
    };
    let (kept, before, after_kept) = run(false);
    let (replanned, _, after) = run(true);
    assert_eq!(after_kept, before);
    assert_ne!(after, before, "the re-plan changed the method");
    let replanned = replanned.expect("the re-planned run does not diverge");
    assert!(replanned <= budget, "re-planned error {replanned:e} m");
    assert!(
        kept.is_none_or(|e| e > budget),
        "the old plan should miss the budget after the change: {kept:?}"
    );
}

/// The rigid spheres and the ropes are planned from `penetration` and `stretch`: the plan is
/// applied to the world, says what it chose and why, and the planned run meets the budget
/// over the run (the stack of `rigid_stack_heavy.toml`, the rope of `rope_heavy_end.toml`).
#[test]
fn contacts_and_ropes_are_planned_from_their_budgets() {
    for (name, check) in [
        ("rigid_stack_heavy.toml", "rigid"),
        ("rope_heavy_end.toml", "rope 0"),
    ] {
        let scene = shipped(name, "[accuracy]\npenetration = 0.02\nstretch = 1e-3\n");
        let steps = 120;
        let (mut world, p) = plan::planned_world(&scene, steps).unwrap();
        let p = p.unwrap();
        let text = p.describe();
        assert!(text.contains(check) && text.contains("chosen"), "{text}");
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            let r = world.step().unwrap();
            worst = worst.max(r.max_penetration_ratio.max(r.max_rel_violation));
        }
        let budget = if check == "rigid" { 0.02 } else { 1e-3 };
        assert!(worst <= budget, "{name}: {worst:e}\n{text}");
        if let Some(c) = &p.contacts {
            let cfg = world.rigid().unwrap().config();
            assert_eq!((cfg.solver, cfg.substeps, cfg.iterations), c.chosen);
        }
        for r in &p.ropes {
            assert_eq!(world.ropes()[r.index].method().substeps, r.chosen.1);
            assert_eq!(world.ropes()[r.index].solver_kind(), r.chosen.0);
        }
    }
}

#[test]
fn rigid_and_rope_sections_override_the_scene_budget_field_by_field() {
    // `[rigid.accuracy]` alone plans the rigid spheres; `[accuracy]`'s penetration is beaten by
    // it and its energy drift carried over.
    let scene = shipped(
        "rigid_stack_heavy.toml",
        "[accuracy]\npenetration = 0.5\nenergy_drift = 0.1\n[rigid.accuracy]\npenetration = 0.02\n",
    );
    let p = vsim_sim_runner::plan_scene(&scene, Some(60)).unwrap();
    let c = p.contacts.as_ref().expect("planned");
    assert_eq!(c.budget, Some(0.02));
    assert_eq!(c.accuracy.energy_drift, Some(0.1));
    let only_own = shipped(
        "rigid_stack_heavy.toml",
        "[rigid.accuracy]\npenetration = 0.02\n",
    );
    assert!(plan::has_accuracy(&only_own));
    let p = vsim_sim_runner::plan_scene(&only_own, Some(60)).unwrap();
    assert_eq!(p.contacts.as_ref().and_then(|c| c.budget), Some(0.02));
    // A rope's own section: only that rope is planned.
    let rope = shipped("rope_heavy_end.toml", "[ropes.accuracy]\nstretch = 1e-3\n");
    let p = vsim_sim_runner::plan_scene(&rope, Some(60)).unwrap();
    assert_eq!(p.ropes.len(), 1);
    assert_eq!(p.ropes[0].budget, Some(1e-3));
    // Validated like `[accuracy]`.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/rope_heavy_end.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let bad = format!("{text}\n[ropes.accuracy]\nstretch = -1\n");
    let err = Scene::from_bytes(&path, bad.as_bytes())
        .unwrap_err()
        .to_string();
    assert!(err.contains("ropes[0].accuracy"), "{err}");
}

/// `set_rope_method` keeps a `[[couple]]` joint: the rope on a sphere rebuilt with the method
/// it already runs steps bit-identically to the untouched world, and stays attached; a
/// snapshot of a re-planned rope restores its method into a world built from the scene.
#[test]
fn a_rebuilt_coupled_rope_keeps_its_joint_and_a_snapshot_its_method() {
    let scene = shipped("rope_ball_pile.toml", "");
    let mut a = World::new(&scene).unwrap();
    for _ in 0..20 {
        a.step().unwrap();
    }
    let mut b = World::new(&scene).unwrap();
    b.restore(&a.snapshot()).unwrap();
    let (kind, subs, sweeps) = {
        let r = &b.ropes()[0];
        (
            r.solver_kind(),
            r.method().substeps,
            b.rope_desc(0).unwrap().gauss_seidel.max_iterations,
        )
    };
    assert!(b.ropes()[0].is_attached());
    b.set_rope_method(0, kind, subs, sweeps).unwrap();
    assert!(b.ropes()[0].is_attached(), "the joint was dropped");
    for i in 0..40 {
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(a.state_hash(), b.state_hash(), "step {i} after the rebuild");
    }
    // Another method (the direct solve of the chain): saved and rebuilt on restore.
    let other = if kind == vsim_spook_solver::SolverKind::Direct {
        vsim_spook_solver::SolverKind::GaussSeidel
    } else {
        vsim_spook_solver::SolverKind::Direct
    };
    b.set_rope_method(0, other, 1, sweeps).unwrap();
    assert!(b.ropes()[0].is_attached());
    b.step().unwrap();
    let snap = b.snapshot();
    assert_eq!(snap.rope_methods[0].solver, other);
    let mut c = World::new(&scene).unwrap();
    c.restore(&snap).unwrap();
    assert_eq!(c.ropes()[0].solver_kind(), other);
    assert!(c.ropes()[0].is_attached());
    for i in 0..20 {
        b.step().unwrap();
        c.step().unwrap();
        assert_eq!(b.state_hash(), c.state_hash(), "step {i} after the restore");
    }
}

/// The planner never picks a plan that fails: on the square pyramid of five layers under a
/// 1000x top, projected Gauss–Seidel does not hold the pile. Before the substep's impacts were
/// resolved in time order it pumped energy in and a run planned on penetration alone diverged
/// at step 912 (4 substeps x 5 sweeps: step 534), so the probes count an energy gain of 1 % of
/// the scale as divergence; since then 4 x 5 no longer diverges but collapses (penetration
/// 21 % of the radius against the 5 % budget). Either way the plan must not be Gauss–Seidel,
/// and it must run 600 steps without a divergence.
#[test]
fn the_pyramid_under_a_heavy_top_is_not_planned_onto_a_diverging_solver() {
    let scene = shipped("rigid_pyramid_3d.toml", "[accuracy]\npenetration = 5e-2\n");
    let world = World::new(&scene).unwrap();
    let sys = world.rigid().unwrap();
    // The divergence the planner must not pick, in the plain run.
    let mut c = plan::contacts::configured(sys, vsim_rigid::ContactMethod::Pgs, 4, 5).unwrap();
    let mut failed = false;
    for _ in 0..600 {
        if c.step(world.dt()).is_err() || c.stats().max_penetration > 5e-2 * 0.5 {
            failed = true;
            break;
        }
    }
    assert!(failed, "pgs 4x5 now holds the pyramid within 600 steps");
    // Planned for the scene's own run (its probes: 48 steps).
    let p = plan::contacts::plan(sys, scene.accuracy, world.dt(), scene.steps, None);
    let (m, s, k) = p.chosen;
    assert_ne!(m, vsim_rigid::ContactMethod::Pgs, "{:?}", p.candidates);
    let mut c = plan::contacts::configured(sys, m, s, k).unwrap();
    for i in 0..600 {
        assert!(
            c.step(world.dt()).is_ok(),
            "the plan {m:?} {s}x{k} diverged at step {i}"
        );
    }
}

/// The constraint planners' substep model with a relaxation time
/// (docs/physics.md#planner-relaxation): the report's rope (4 particles of 0.5 kg, links of
/// 0.1 m, the bottom nudged at 0.1 m/s, direct solve, `tau = 4 dt` at `dt = 0.02`) run at 1, 4
/// and 16 substeps. From the one-substep run the model predicts the other two within a factor
/// 1.5 either way (stated before the run); the `s^-2` model, which a relaxation counted in
/// substeps follows, predicts over 1.5 times too little at 4 and 16, so the check can tell them
/// apart.
#[test]
fn a_relaxation_time_makes_the_stretch_fall_as_the_substep_model_says() {
    use vsim_math::{Real, Vec3};
    use vsim_sim_runner::plan::grid::SubstepModel;
    use vsim_sim_runner::plan::ropes;
    use vsim_spook_solver::{Relaxation, RopeDesc, SolverKind};
    let dt = 0.02;
    let mut desc = RopeDesc::straight(4, Vec3::ZERO, Vec3::new(0.0, -0.3, 0.0), 0.5);
    desc.velocities = vec![Vec3::ZERO; 4];
    desc.velocities[3] = Vec3::new(0.1, 0.0, 0.0);
    desc.relaxation = Relaxation::Time(4.0 * dt);
    let rope = desc.build().unwrap();
    let stretch = |s: u32| {
        ropes::max_stretch(
            &ropes::desc_at(&rope, &desc, SolverKind::Direct, s, 5),
            dt,
            250,
            Real::INFINITY,
        )
        .unwrap()
    };
    let model = SubstepModel::new(desc.relaxation, dt);
    let p1 = stretch(1);
    for s in [4, 16] {
        let p = stretch(s);
        let ratio = p / (p1 * model.factor(s));
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio),
            "{s} substeps: measured / predicted {ratio}"
        );
        let s2 = p / (p1 / Real::from(s * s));
        assert!(s2 > 1.5, "{s} substeps: s^-2 is as good ({s2})");
    }
}
