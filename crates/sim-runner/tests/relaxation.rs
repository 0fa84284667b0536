//! The scene's SPOOK softness fields reach the systems: `relaxation` in steps of `dt`
//! (whatever the substeps: the time `d dt`), `relaxation_time` in seconds, the defaults (2
//! steps of `dt` for `[rigid]`, 4 for `[[ropes]]`, as times). The oracle is the field as written; the physics of the
//! conversion is tested in `vsim-rigid`'s and `vsim-spook-solver`'s `tests/softness.rs`.

use std::path::Path;
use vsim_sim_runner::Scene;
use vsim_spook_solver::Relaxation;

fn scene(rigid: &str, rope: &str) -> Scene {
    let text = format!(
        "[world]\ndt = 0.01\nsteps = 1\n[rigid]\nsubsteps = 4\n{rigid}\n\
         [[rigid.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n\
         [[ropes]]\nparticles = 3\nstart = [1.0, 1.0, 0.0]\nend = [2.0, 1.0, 0.0]\nmass = 0.5\n{rope}\n"
    );
    Scene::from_bytes(Path::new("relaxation.toml"), text.as_bytes()).expect("valid scene")
}

fn relaxations(s: &Scene) -> (Relaxation, Relaxation) {
    let rigid = s.rigid.as_ref().expect("rigid").config.relaxation;
    (rigid, s.ropes[0].relaxation)
}

#[test]
fn relaxation_fields_reach_the_systems() {
    assert_eq!(
        relaxations(&scene("", "")),
        (Relaxation::Time(2.0 * 0.01), Relaxation::Time(4.0 * 0.01))
    );
    assert_eq!(
        relaxations(&scene("relaxation = 3.0", "relaxation = 5.0")),
        (Relaxation::Time(3.0 * 0.01), Relaxation::Time(5.0 * 0.01))
    );
    assert_eq!(
        relaxations(&scene("relaxation_time = 0.05", "relaxation_time = 0.2")),
        (Relaxation::Time(0.05), Relaxation::Time(0.2))
    );
}
