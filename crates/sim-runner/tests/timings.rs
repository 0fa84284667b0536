//! Phase timings through the world: measured only when asked, per system and summed in the
//! step report, and never a bit of the physics. The oracle is the same world stepped with
//! timings off (bit identity of the state hash, no tolerance).

use std::path::Path;
use std::time::Duration;
use vsim_math::PhaseTimes;
use vsim_sim_runner::{Scene, World};

#[test]
fn timings_on_change_no_bit_and_are_reported_per_system() {
    // A coupled scene: rigid spheres (timed) and ropes (not timed) on one clock.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/rope_ball_pile.toml");
    let scene = Scene::load(&path).unwrap();
    let mut off = World::new(&scene).unwrap();
    let mut on = World::new(&scene).unwrap();
    on.set_timings(true);
    for _ in 0..30 {
        let a = off.step().unwrap();
        let b = on.step().unwrap();
        assert_eq!(
            off.state_hash(),
            on.state_hash(),
            "timings changed the physics"
        );
        assert_eq!(a.phases, PhaseTimes::default(), "timings off read a clock");
        assert!(
            b.phases.total() > Duration::ZERO,
            "timings on measured nothing"
        );
    }
    let mut timed = Vec::new();
    on.for_each_phase_times(|name, t| timed.push((name, t)));
    assert_eq!(
        timed.len(),
        1,
        "only the rigid spheres time their phases today"
    );
    assert_eq!(timed[0].0, "rigid");
    assert!(timed[0].1.narrow > Duration::ZERO && timed[0].1.solve > Duration::ZERO);
    on.set_timings(false);
    assert_eq!(on.step().unwrap().phases, PhaseTimes::default());
}
