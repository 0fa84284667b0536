//! The same scene gives bit-identical output: every shipped scene run twice through the
//! runner, the full state of every body hashed at every step.

use std::hash::{DefaultHasher, Hasher};
use std::path::Path;
use vsim::runner::{Scene, World};

fn run_hash(path: &Path, steps: u32) -> u64 {
    let scene = Scene::load(path).expect("shipped scene");
    let mut world = World::new(&scene).expect("builds");
    let mut h = DefaultHasher::new();
    for _ in 0..steps {
        world.step().expect("no divergence in a shipped scene");
        world.for_each_body(|id, x, v, r| {
            h.write_usize(id);
            for c in [x.x, x.y, x.z, v.x, v.y, v.z, r] {
                h.write_u64(c.to_bits());
            }
        });
    }
    h.finish()
}

#[test]
fn every_shipped_scene_is_bit_identical_across_runs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let (a, b) = (run_hash(&path, 200), run_hash(&path, 200));
        assert_eq!(a, b, "{} differs between two runs", path.display());
        n += 1;
    }
    assert!(n >= 4);
}

#[test]
fn different_seeds_give_different_hashes() {
    // The hash sees the state: changing the scene changes it.
    let dir = std::env::temp_dir().join(format!("vsim-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pit_300.toml"))
            .unwrap();
    let other = dir.join("pit_seed.toml");
    std::fs::write(&other, src.replace("seed = 300", "seed = 301")).unwrap();
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pit_300.toml");
    assert_ne!(run_hash(&base, 20), run_hash(&other, 20));
}
