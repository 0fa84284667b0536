//! `[[couple]]` at both ends of a rope (`scenes/chain_two_balls.toml`): two 1000 kg rigid
//! balls joined by a 50-link chain (48 links and a joint to each ball's centre), thrown
//! spinning, the rope's BDF2 step with the balls' centres in its Newton solve. Oracle: the
//! constraint itself, every link and both joints measured from the world's positions (issue
//! 11's bound, 0.1 %); the same scene with the plain SPOOK velocity step tears (so the bound
//! can fail here).

use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

fn world(text: &str) -> World {
    World::new(&Scene::from_bytes(Path::new("chain_two_balls.toml"), text.as_bytes()).unwrap())
        .unwrap()
}

fn stretch(w: &World) -> Real {
    let b = w.rigid().unwrap().positions();
    let mut p: Vec<Vec3> = vec![b[0]];
    p.extend_from_slice(w.ropes()[0].positions());
    p.push(b[1]);
    assert_eq!(p.len(), 51);
    p.windows(2)
        .map(|s| (((s[0] - s[1]).length() - 0.1) / 0.1).abs())
        .fold(0.0, Real::max)
}

const SCENE: &str = include_str!("../../../scenes/chain_two_balls.toml");

#[test]
fn a_chain_between_two_heavy_balls_holds_every_link_and_joint() {
    let mut w = world(SCENE);
    let mut worst: Real = 0.0;
    for _ in 0..180 {
        let r = w.step().unwrap();
        let s = stretch(&w);
        // The run's own figure (links and joints, against their exact rest lengths) agrees
        // to rounding.
        assert!(
            (r.max_rel_violation - s).abs() <= 1e-12,
            "{} vs {s}",
            r.max_rel_violation
        );
        worst = worst.max(s);
    }
    assert!(worst <= 1e-3, "largest stretch {worst:e}");
    // The balls flew: 3 s at 2 m/s sideways.
    let c = w.rigid().unwrap().positions()[0];
    assert!(c.x > 2.0, "ball 0 at {c}");
}

#[test]
fn the_plain_spook_step_tears_the_same_chain() {
    let mut w = world(&SCENE.replace("implicit_bdf2 = 20", ""));
    let mut worst: Real = 0.0;
    for _ in 0..180 {
        if w.step().is_err() {
            worst = Real::INFINITY;
            break;
        }
        worst = worst.max(stretch(&w));
    }
    assert!(worst > 1e-3, "plain SPOOK {worst:e}");
}
