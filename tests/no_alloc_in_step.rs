//! No heap allocation inside a step once a scene is built and warmed up: every shipped scene,
//! through the runner, counted by a counting global allocator.
//!
//! One test in this binary, so no other test's allocations are counted with it.

use std::path::Path;
use vsim::runner::{Scene, World};

#[test]
fn shipped_scenes_step_without_allocating() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 4);
    // The counter is live: an allocation is seen.
    let probe = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 64]);
    });
    assert_eq!(probe.count_total, 1);
    let mut report = Vec::new();
    for path in &names {
        let scene = Scene::load(path).expect("shipped scene");
        let mut world = World::new(&scene).expect("builds");
        // Warm-up: buffers grow to the scene's working size (a pile's contact count rises while
        // it forms), then stay. The ball-on-rope pile is still forming at 240 steps (at steps
        // 240..300 its rigid spheres allocate first-use contact buffers: 4 times coupled, 28
        // times with the `[[couple]]` removed; both 0 at 900..960): it warms up for 900.
        // The coupled `ball_into_cloth` and `rope_swing_pile` still meet first contacts at
        // 240..300 (the ball lands, the draped rope finds new spheres): 900 too. `cloth_on_pile`'s
        // pile still forms at 240..300 since restitution's time-of-impact rows (2 allocations,
        // 6 656 bytes: contact buffers reaching a new size); 0 at 900..960.
        let warm_up = if [
            "rope_ball_pile.toml",
            "rope_swing_pile.toml",
            "ball_into_cloth.toml",
            "cloth_on_pile.toml",
        ]
        .iter()
        .any(|n| path.ends_with(n))
        {
            900
        } else {
            240
        };
        for _ in 0..warm_up {
            world.step().expect("no divergence in a shipped scene");
        }
        // Chain islands solved exactly in the window (the elastic gas forms new ones every
        // step: its pairs and short chains of touching spheres, solved with one factor
        // reserved from the scene size, `ContactSolver::with_capacity`).
        let mut chains = 0;
        let info = allocation_counter::measure(|| {
            for _ in 0..60 {
                let r = world.step().expect("no divergence in a shipped scene");
                chains += r.rigid_solve.map_or(0, |c| c.auto_chains);
            }
        });
        report.push(format!(
            "{}: {} allocations, {} bytes over 60 steps",
            path.file_name().unwrap().to_string_lossy(),
            info.count_total,
            info.bytes_total
        ));
        if path.ends_with("rigid_gas.toml") {
            assert!(
                chains >= 60,
                "rigid_gas.toml: {chains} chain islands solved exactly in 60 steps (the case \
                 this scene covers: new chain islands under the shipped defaults)"
            );
        }
    }
    // A planned scene: the cloth substeps inside each step (the planner allocates while it
    // plans, before the first step; the steps do not).
    {
        let path = dir.join("cloth_cuboid.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let text = format!("{text}\n[accuracy]\nposition = 3e-4\n");
        let scene = Scene::from_bytes(&path, text.as_bytes()).expect("planned scene");
        let mut world = World::new(&scene).expect("builds");
        let plan = vsim::runner::plan::plan(&scene, &world, 300);
        plan.apply(&mut world).expect("its own plan");
        assert!(world.spring_method("cloth").is_some_and(|(_, s)| s > 1));
        for _ in 0..240 {
            world.step().expect("no divergence");
        }
        let info = allocation_counter::measure(|| {
            for _ in 0..60 {
                world.step().expect("no divergence");
            }
        });
        report.push(format!(
            "cloth_cuboid.toml planned: {} allocations, {} bytes over 60 steps",
            info.count_total, info.bytes_total
        ));
    }
    let bad: Vec<_> = report
        .iter()
        .filter(|r| !r.contains(": 0 allocations"))
        .collect();
    assert!(
        bad.is_empty(),
        "allocations inside steps:\n{}",
        report.join("\n")
    );
}
