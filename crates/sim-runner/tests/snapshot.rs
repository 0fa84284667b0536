//! Snapshot and restore: for every shipped scene, a run saved after k steps (through the TOML
//! text), restored into a freshly built world and run m more steps has the state hash of the
//! straight run at every step, and the same whole snapshot at the end. The oracle is the
//! straight run itself (bit identity, no tolerance). Snapshots are taken once the scene's
//! contacts have begun where that comes within a few hundred steps, so warm-start caches and
//! reused broad phases are non-empty when saved.

use std::path::{Path, PathBuf};
use vsim_sim_runner::{RunError, Scene, Snapshot, World};

fn scenes() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(
        v.len() >= 20,
        "shipped scenes not found in {}",
        dir.display()
    );
    v
}

/// Saves `a` after its current step through the TOML text, restores into a world built anew
/// from `scene` and steps both `m` times, comparing hashes every step and the snapshots at the
/// end.
fn resume_matches(name: &str, scene: &Scene, a: &mut World, m: u64) {
    let text = a.snapshot().to_toml().unwrap();
    let snap = Snapshot::from_toml(&text).unwrap();
    assert_eq!(
        snap,
        a.snapshot(),
        "{name}: the TOML round trip changed the snapshot"
    );
    let mut b = World::new(scene).unwrap();
    b.restore(&snap).unwrap();
    assert_eq!(b.state_hash(), a.state_hash(), "{name}: restored hash");
    for i in 0..m {
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(
            a.state_hash(),
            b.state_hash(),
            "{name}: step {} after the restore (step {} of the run) differs",
            i + 1,
            a.step_count()
        );
    }
    assert_eq!(a.snapshot(), b.snapshot(), "{name}: final snapshots differ");
}

#[test]
fn every_shipped_scene_resumes_bit_identically() {
    for path in scenes() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let scene = Scene::load(&path).unwrap();
        let (mut a, _) = vsim_sim_runner::plan::planned_world(&scene, scene.steps).unwrap();
        let big = a.body_count() > 5_000;
        // Until contacts begin (small scenes, at most 300 steps), then a few more.
        let cap = if big { 0 } else { 300 };
        let mut k = 0;
        while k < cap {
            k += 1;
            if a.step().unwrap().contacts > 0 {
                break;
            }
        }
        for _ in 0..if big { 2 } else { 4 } {
            a.step().unwrap();
        }
        resume_matches(&name, &scene, &mut a, if big { 2 } else { 5 });
    }
}

/// Live settings a viewer changes are saved too: the cloth under each integrator with its
/// stiffness scaled (Verlet's stored force, BDF2's history), the rope's iteration cap, the
/// rigid solver and the time step.
#[test]
fn live_settings_and_multistep_histories_resume_bit_identically() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let cloth = Scene::load(&dir.join("cloth_cuboid.toml")).unwrap();
    for integrator in 0..vsim_springs::Integrator::ALL.len() {
        let mut a = World::new(&cloth).unwrap();
        for _ in 0..3 {
            a.step().unwrap();
        }
        a.set_param("cloth.integrator", integrator as f64).unwrap();
        a.set_param("cloth.stiffness_factor", 3.0).unwrap();
        a.set_param("dt", 0.01).unwrap();
        for _ in 0..4 {
            a.step().unwrap();
        }
        resume_matches(
            &format!("cloth_cuboid, integrator {integrator}"),
            &cloth,
            &mut a,
            5,
        );
    }
    let rope = Scene::load(&dir.join("rope_report.toml")).unwrap();
    let mut a = World::new(&rope).unwrap();
    a.set_param("rope.iterations", 7.0).unwrap();
    for _ in 0..5 {
        a.step().unwrap();
    }
    resume_matches("rope_report, 7 iterations", &rope, &mut a, 5);
    let rigid = Scene::load(&dir.join("rigid_stack.toml")).unwrap();
    for solver in 0..4 {
        let mut a = World::new(&rigid).unwrap();
        a.set_param("rigid.solver", f64::from(solver)).unwrap();
        for _ in 0..10 {
            a.step().unwrap();
        }
        resume_matches(&format!("rigid_stack, solver {solver}"), &rigid, &mut a, 5);
    }
}

/// Restoring what was not saved from this scene is a clear error, never a panic.
#[test]
fn another_scene_or_version_is_refused() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let a = Scene::load(&dir.join("rope_report.toml")).unwrap();
    let b = Scene::load(&dir.join("rope_long.toml")).unwrap();
    let snap = World::new(&a).unwrap().snapshot();
    let mut wb = World::new(&b).unwrap();
    let e = wb.restore(&snap).unwrap_err();
    assert!(
        matches!(&e, RunError::Snapshot(m) if m.contains("another scene")),
        "{e}"
    );
    assert_eq!(e.exit_code(), vsim_sim_runner::EXIT_INVALID);
    // Same scene text under another fingerprint check: a snapshot edited to claim this scene
    // but holding another's counts is refused by the system, not by a panic.
    let mut forged = snap.clone();
    forged.scene = wb.snapshot().scene;
    let e = wb.restore(&forged).unwrap_err();
    assert!(
        matches!(&e, RunError::Snapshot(m) if m.contains("ropes[0]")),
        "{e}"
    );
    let mut wa = World::new(&a).unwrap();
    let mut old = snap.clone();
    old.version = 99;
    let e = wa.restore(&old).unwrap_err();
    assert!(e.to_string().contains("version 99"), "{e}");
    let text = snap
        .to_toml()
        .unwrap()
        .replace("version = 1", "version = 99");
    let e = Snapshot::from_toml(&text).unwrap_err();
    assert!(e.to_string().contains("version 99"), "{e}");
    let e = Snapshot::from_toml("format = \"vsim-snapshot\"\nversion = 1\n").unwrap_err();
    assert!(e.to_string().contains("not a readable snapshot"), "{e}");
    // A non-finite value in an edited file.
    let mut nan = snap;
    nan.ropes[0].velocities[3].x = f64::NAN;
    let e = wa.restore(&nan).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
}

/// The TOML text keeps every `f64` exactly, the awkward ones included.
#[test]
fn toml_keeps_every_bit() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let scene = Scene::load(&dir.join("rope_report.toml")).unwrap();
    let mut snap = World::new(&scene).unwrap().snapshot();
    let awkward = [
        -0.0,
        f64::MIN_POSITIVE,
        5e-324,
        f64::MAX,
        0.1 + 0.2,
        1.0 / 3.0,
        -123_456.789e-300,
        2f64.powi(60),
    ];
    for (i, &x) in awkward.iter().enumerate() {
        snap.ropes[0].velocities[i % 4][i / 4] = x;
    }
    let back = Snapshot::from_toml(&snap.to_toml().unwrap()).unwrap();
    for (i, &x) in awkward.iter().enumerate() {
        let y = back.ropes[0].velocities[i % 4][i / 4];
        assert_eq!(y.to_bits(), x.to_bits(), "{x:e} came back as {y:e}");
    }
}
