//! No heap allocation inside a step once a scene is built: every shipped scene from its first
//! step, through the runner, counted by a counting global allocator.
//!
//! One test in this binary, so no other test's allocations are counted with it.

use std::path::Path;
use vsim::runner::{Scene, World};

/// Steps of each shipped scene counted from the first (the former warm-up of 240 and 900
/// steps plus the 60 measured).
const STEPS: usize = 300;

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
    // From the first step on: every system reserved its buffers from the scene's size when
    // it was built, so a step allocates nothing, with one stated exception: a step in which
    // the rigid spheres' contact solver analyses a directly solved island's new contact
    // pattern (`StepReport::analyses`; the factor's fill depends on the pattern) may grow
    // that island's factor. Such steps are counted apart and every other step must allocate
    // nothing. No scene gets a warm-up.
    for path in &names {
        let scene = Scene::load(path).expect("shipped scene");
        let mut world = World::new(&scene).expect("builds");
        let (mut other, mut other_bytes, mut first) = (0, 0, None);
        let (mut analysing, mut analysing_allocs) = (0, 0);
        // Chain islands solved exactly (the elastic gas forms new ones every step: its pairs
        // and short chains of touching spheres, solved with one factor reserved from the scene
        // size, `ContactSolver::reserve`).
        let mut chains = 0;
        for step in 0..STEPS {
            let mut analyses = 0;
            let info = allocation_counter::measure(|| {
                let r = world.step().expect("no divergence in a shipped scene");
                analyses = r.analyses;
                chains += r.rigid_solve.map_or(0, |c| c.auto_chains);
            });
            if analyses > 0 {
                analysing += 1;
                analysing_allocs += info.count_total;
            } else if info.count_total > 0 {
                other += info.count_total;
                other_bytes += info.bytes_total;
                first.get_or_insert(step + 1);
            }
        }
        report.push(format!(
            "{}: {other} allocations, {other_bytes} bytes over {STEPS} steps from the first \
             (first at step {first:?}); {analysing_allocs} allocations in the {analysing} \
             steps that analysed a new direct-island pattern",
            path.file_name().unwrap().to_string_lossy(),
        ));
        if path.ends_with("rigid_gas.toml") {
            assert!(
                chains >= 60,
                "rigid_gas.toml: {chains} chain islands solved exactly in {STEPS} steps (the case \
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
        let info = allocation_counter::measure(|| {
            for _ in 0..STEPS {
                world.step().expect("no divergence");
            }
        });
        report.push(format!(
            "cloth_cuboid.toml planned: {} allocations, {} bytes over {STEPS} steps from the first",
            info.count_total, info.bytes_total
        ));
    }
    eprintln!("{}", report.join("\n"));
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
