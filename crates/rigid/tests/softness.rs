//! SPOOK softness as a time: a penetrating contact relaxes at the same rate whatever the
//! substeps (docs/physics.md#spook-parameters).
//!
//! With compliance 0 the SPOOK row's constraint obeys `(h^2/4) g'' + tau g' = -g` as `h -> 0`
//! at fixed `tau`, so a penetration `p0` of a sphere resting on a plane decays as
//! `p0 exp(-t/tau)` (while the contact pushes: the decay's deceleration `p0/tau^2 = 1 m/s^2`
//! stays below gravity's 9.81, so the impulse is never clamped). The step is first order in `h`.
//!
//! Stated before the run: the error against the closed form halves with each halving of the
//! substep, the ratio of successive errors 2 within 0.45 (2 for first order, the O(h)
//! remainder at `h/tau <= 1/6` moving it by less than 25 %), and the 4-substep answer within
//! `h/tau` of `p0` of the closed form. With the relaxation counted in substeps (the report's
//! form, still the default) the runs at 1, 2 and 4 substeps have relaxation times `tau`,
//! `tau/2` and `tau/4`: answers `e^-2.5`, `e^-5` and `e^-10` of `p0`.

use vsim_math::{Real, Vec3};
use vsim_rigid::{Relaxation, RigidConfig, RigidSpheres, SphereDesc, StaticShape};

const P0: Real = 0.01;
const TAU: Real = 0.1;
const DT: Real = 1.0 / 60.0;
const STEPS: usize = 15; // T = 0.25 s

fn penetration(substeps: u32, relaxation: Relaxation) -> Real {
    let r = 0.5;
    let sphere = SphereDesc {
        position: Vec3::new(0.0, r - P0, 0.0),
        velocity: Vec3::ZERO,
        mass: 1.0,
        radius: r,
        restitution: 0.0,
        friction: 0.0,
    };
    let ground = StaticShape::Plane {
        normal: Vec3::Y,
        offset: 0.0,
    };
    let config = RigidConfig {
        substeps,
        relaxation,
        ..RigidConfig::default()
    };
    let mut sys = RigidSpheres::new(config, &[sphere], &[ground]).expect("scene builds");
    for _ in 0..STEPS {
        sys.step(DT).expect("steps");
    }
    r - sys.positions()[0].y
}

fn check_first_order(name: &str, relaxation: Relaxation) {
    let exact = P0 * (-(STEPS as Real) * DT / TAU).exp();
    let e: Vec<Real> = [1, 2, 4]
        .iter()
        .map(|&k| (penetration(k, relaxation) - exact).abs())
        .collect();
    println!("{name}: |error| at 1, 2, 4 substeps {e:?} against the closed form {exact:e}");
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (ratio - 2.0).abs() <= 0.45,
            "{name}: errors {e:?} against {exact:e}: ratio {ratio} is not first order"
        );
    }
    let h4 = DT / 4.0;
    assert!(
        e[2] <= h4 / TAU * P0,
        "{name}: 4 substeps {:e} from the closed form {exact:e}",
        e[2]
    );
}

#[test]
fn contact_relaxation_time_converges_over_substeps() {
    check_first_order("Time(0.1 s)", Relaxation::Time(TAU));
    // The report's form, `d` counted in substeps (the default): three answers, each at its
    // own relaxation time `tau / k`. Stated before the run: 1 and 4 substeps differ by more
    // than ten times the time form's 4-substep error (predicted `p0(e^-2.5 - e^-10)`
    // = 8.2e-4 against 4.3e-5).
    let d = Relaxation::Substeps(TAU / DT);
    let spread = (penetration(1, d) - penetration(4, d)).abs();
    let exact = P0 * (-(STEPS as Real) * DT / TAU).exp();
    let e4 = (penetration(4, Relaxation::Time(TAU)) - exact).abs();
    assert!(
        spread > 10.0 * e4,
        "substep form: spread {spread:e}, time form's error {e4:e}"
    );
}
