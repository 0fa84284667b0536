//! The SPOOK softness scenes (docs/physics.md#spook-parameters): a violation `g0` that the
//! stabilisation relaxes with `exp(-t/tau)` at compliance 0, in a rope and in a contact,
//! written once for `tests/softness.rs` and `cargo xtask verify`'s `spook/relaxation_time`.
//!
//! - a rope link: a particle hanging from a pin on a link stretched by `g0` (the link stays
//!   vertical, so the row is linear);
//! - a contact: a sphere of radius 0.5 resting on a plane `g0` deep (the decay's deceleration
//!   `g0/tau^2` stays below gravity for `g0 <= 9.81 tau^2`, so the contact keeps pushing and
//!   its impulse is never clamped).

use vsim_math::{Real, Vec3};
use vsim_rigid::{RigidConfig, RigidSpheres, SphereDesc, StaticShape};
use vsim_spook_solver::{Relaxation, RopeDesc, SolverKind};

/// Which constraint relaxes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relaxing {
    /// A stretched rope link.
    RopeLink,
    /// A sphere resting in a plane.
    Contact,
}

/// The violation left after `steps` steps of `dt` at `substeps` substeps, from `g0`.
///
/// # Panics
/// If the scene does not build or a step fails (a test's failure).
#[must_use]
pub fn violation(
    what: Relaxing,
    substeps: u32,
    relaxation: Relaxation,
    dt: Real,
    steps: usize,
    g0: Real,
) -> Real {
    match what {
        Relaxing::RopeLink => {
            let mut d = RopeDesc::straight(2, Vec3::ZERO, Vec3::new(0.0, -1.0, 0.0), 1.0);
            d.rest_lengths = vec![1.0 - g0];
            d.relaxation = relaxation;
            d.solver = SolverKind::Direct;
            d.method.substeps = substeps;
            d.method.max_auto_substeps = 0;
            let mut rope = d.build().expect("valid rope");
            for _ in 0..steps {
                rope.step(dt).expect("no divergence");
            }
            let x = rope.positions();
            (x[0] - x[1]).length() - (1.0 - g0)
        }
        Relaxing::Contact => {
            let radius = 0.5;
            let sphere = SphereDesc {
                position: Vec3::new(0.0, radius - g0, 0.0),
                velocity: Vec3::ZERO,
                mass: 1.0,
                radius,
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
            let mut sys = RigidSpheres::new(config, &[sphere], &[ground]).expect("valid spheres");
            for _ in 0..steps {
                sys.step(dt).expect("no divergence");
            }
            radius - sys.positions()[0].y
        }
    }
}

/// The study both the test and verify run: `g0 = 0.01`, `tau = 0.1 s`, `dt = 1/60`, 15 steps
/// (`t = 0.25 s`). Returns the closed form `g0 exp(-t/tau)` and the errors against it at 1, 2
/// and 4 substeps with `relaxation`.
#[must_use]
pub fn errors_over_substeps(what: Relaxing, relaxation: Relaxation) -> (Real, [Real; 3]) {
    let exact = STUDY.g0 * (-(STUDY.steps as Real) * STUDY.dt / STUDY.tau).exp();
    let e = [1, 2, 4]
        .map(|k| (violation(what, k, relaxation, STUDY.dt, STUDY.steps, STUDY.g0) - exact).abs());
    (exact, e)
}

/// The study's parameters.
#[derive(Clone, Copy, Debug)]
pub struct Study {
    /// Initial violation, m.
    pub g0: Real,
    /// Relaxation time, s.
    pub tau: Real,
    /// Step, s.
    pub dt: Real,
    /// Steps.
    pub steps: usize,
}

/// `g0 = 0.01 m`, `tau = 0.1 s`, `dt = 1/60 s`, 15 steps.
pub const STUDY: Study = Study {
    g0: 0.01,
    tau: 0.1,
    dt: 1.0 / 60.0,
    steps: 15,
};
