//! The report's scene (300 spheres of random radius in a box) run through the runner, checked
//! across crates: the octree's pairs against brute force on the live pile, containment in the
//! box, and settling.

use std::path::Path;
use vsim::math::{Real, Sphere};
use vsim::octree::{Octree, OctreeConfig, reference};
use vsim::runner::{Scene, World};

fn spheres(world: &World) -> Vec<Sphere> {
    let mut out = Vec::new();
    world.for_each_body(|_, x, _, r| out.push(Sphere::new(x, r)));
    out
}

#[test]
fn pit_300_pairs_match_brute_force_and_the_pile_settles_inside_the_box() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pit_300.toml");
    let scene = Scene::load(&path).expect("shipped scene");
    let (walls, _) = scene.obstacles.boxes[0];
    let mut world = World::new(&scene).expect("builds");
    let mut tree = Octree::new(OctreeConfig::default());
    let (mut got, mut want) = (Vec::new(), Vec::new());
    let mut checked_pairs = 0;
    let potential_drop_scale = {
        let p = world.particles().expect("particles");
        let g = scene.gravity.length();
        p.masses()
            .iter()
            .zip(p.positions())
            .map(|(m, x)| m * g * (x.y - walls.min.y))
            .sum::<Real>()
    };
    for step in 1..=600 {
        world.step().expect("no divergence");
        if step % 50 == 0 {
            let s = spheres(&world);
            tree.build(&s);
            tree.pairs(&mut got);
            reference::brute_force_pairs(&s, &mut want);
            got.sort_unstable();
            want.sort_unstable();
            assert_eq!(
                got, want,
                "octree pairs differ from brute force at step {step}"
            );
            checked_pairs += want.len();
        }
    }
    assert!(
        checked_pairs > 100,
        "the pile is in contact, so pairs exist ({checked_pairs})"
    );
    // Every sphere inside the walls, to within 5 % of its radius.
    world.for_each_body(|id, x, _, r| {
        let lo = x - walls.min - vsim::math::Vec3::splat(r * 0.95);
        let hi = walls.max - x - vsim::math::Vec3::splat(r * 0.95);
        assert!(
            lo.min_element() >= 0.0 && hi.min_element() >= 0.0,
            "sphere {id} at {x} left the box"
        );
    });
    // Settled: kinetic energy after 10 s is a small fraction of the potential energy released.
    let ke = world.kinetic_energy();
    assert!(
        ke < 1e-3 * potential_drop_scale,
        "kinetic {ke} vs potential scale {potential_drop_scale}"
    );
}
