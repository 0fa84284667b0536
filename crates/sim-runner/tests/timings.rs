//! Phase timings through the world: measured only when asked, per system and summed in the
//! step report, and never a bit of the physics. The oracle is the same world stepped with
//! timings off (bit identity of the state hash, no tolerance).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;
use vsim_math::PhaseTimes;
use vsim_sim_runner::{Scene, World};

/// Steps `scene` with timings off and on side by side; returns each system's phase times
/// summed over the steps (timings on).
fn timed(scene: &str, steps: usize) -> (Vec<&'static str>, BTreeMap<&'static str, PhaseTimes>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(scene);
    let scene = Scene::load(&path).unwrap();
    let mut off = World::new(&scene).unwrap();
    let mut on = World::new(&scene).unwrap();
    on.set_timings(true);
    let mut sums: BTreeMap<&'static str, PhaseTimes> = BTreeMap::new();
    for _ in 0..steps {
        let a = off.step().unwrap();
        let b = on.step().unwrap();
        assert_eq!(
            off.state_hash(),
            on.state_hash(),
            "{}: timings changed the physics",
            path.display()
        );
        assert_eq!(a.phases, PhaseTimes::default(), "timings off read a clock");
        let mut step_sum = PhaseTimes::default();
        on.for_each_phase_times(|name, t| {
            *sums.entry(name).or_default() += t;
            step_sum += t;
        });
        assert_eq!(
            b.phases, step_sum,
            "the report's phases are the systems' sum"
        );
    }
    on.set_timings(false);
    assert_eq!(on.step().unwrap().phases, PhaseTimes::default());
    (on.systems(), sums)
}

/// The phases a system measures (`StepStats::phases` of its crate): the others stay zero.
fn phases_of(system: &str, attached_rope: bool) -> &'static [&'static str] {
    match system {
        "particles" => &["broad", "narrow", "integrate", "solve"],
        "rigid" => &["broad", "narrow", "solve"],
        "cloth" | "springs" => &["solve", "narrow"],
        "rope" if attached_rope => &["solve"],
        "rope" => &["solve", "integrate"],
        other => panic!("unknown system {other}"),
    }
}

#[test]
fn timings_on_change_no_bit_and_are_reported_per_system() {
    for (scene, attached_rope, expected) in [
        // rigid spheres and a rope hanging on one (the attached step)
        ("rope_ball_pile.toml", true, &["rigid", "rope"][..]),
        ("bounce.toml", false, &["particles"]),
        ("cloth_hanging.toml", false, &["cloth"]),
        ("spring_pendulum.toml", false, &["springs"]),
        ("pendulum.toml", false, &["rope"]),
    ] {
        let (systems, sums) = timed(scene, 30);
        assert_eq!(systems, expected, "{scene}");
        assert_eq!(
            sums.keys().copied().collect::<Vec<_>>().len(),
            systems.len(),
            "{scene}: every system times its phases"
        );
        for name in systems {
            let t = sums[name];
            for phase in phases_of(name, attached_rope) {
                let d = match *phase {
                    "broad" => t.broad,
                    "narrow" => t.narrow,
                    "solve" => t.solve,
                    _ => t.integrate,
                };
                assert!(
                    d > Duration::ZERO,
                    "{scene}: {name} measured no {phase} time in 30 steps: {t:?}"
                );
            }
        }
    }
}
