//! Whole scenes through the runner: the cost a user of `vsim run` sees per step.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use vsim::runner::{Scene, World};

fn scene(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    Scene::load(&path).expect("shipped scene loads")
}

fn pit_300(c: &mut Criterion) {
    let scene = scene("pit_300.toml");
    let mut world = World::new(&scene).expect("scene builds");
    // Let the spheres fall and pile up first: the settled pile is the expensive case.
    for _ in 0..300 {
        world.step().expect("settles");
    }
    c.bench_function("scene/pit_300 step (settling pile)", |b| {
        b.iter(|| black_box(world.step().expect("steps")));
    });
}

criterion_group!(benches, pit_300);
criterion_main!(benches);
