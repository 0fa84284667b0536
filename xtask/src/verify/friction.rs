//! Verification scenarios of Coulomb friction and rolling, for both sphere systems and for the
//! cloth's obstacle contacts (see `mod.rs` for the contract).
//!
//! - `friction/incline_*`: a sphere released at rest on a plane inclined by `theta` with
//!   friction `mu` sticks when `tan theta < mu` and slides with `a = g (sin theta - mu cos
//!   theta)` above; the particle system (impulses) and the rigid spheres (SPOOK contacts,
//!   rotation off) each.
//! - `friction/diagonal_slip`: a sphere sliding on a floor in a direction 30° off the axes
//!   keeps its direction while it decelerates at `mu g` (a friction box, the pyramid model,
//!   turns it toward the diagonal), for the particle system, the rigid spheres and a cloth
//!   particle on the ground.
//! - `friction/rolling_incline`: a rotating rigid sphere on an incline with `tan theta < 7/2 mu`
//!   rolls without slipping at `a = 5/7 g sin theta`, its spin `w = v / r`.

use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_rigid::{
    ParticleConfig, ParticleSystem, RigidConfig, RigidSpheres, SphereDesc, StaticShape,
};
use vsim_springs::{Integrator, Obstacle, Particle, SpringSystem, SystemConfig};

use super::{Check, Rows, Scenario};

const G: Real = 9.81;
const H: Real = 1.0 / 60.0;

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "friction/incline_particles",
            run: |_| incline(System::Particles),
        },
        Scenario {
            name: "friction/incline_rigid",
            run: |_| incline(System::Rigid),
        },
        Scenario {
            name: "friction/diagonal_slip",
            run: diagonal_slip,
        },
        Scenario {
            name: "friction/rolling_incline",
            run: rolling_incline,
        },
    ]
}

#[derive(Clone, Copy, PartialEq)]
enum System {
    Particles,
    Rigid,
}

fn sphere(x: Vec3, v: Vec3, r: Real, mu: Real) -> SphereDesc {
    SphereDesc {
        position: x,
        velocity: v,
        mass: 1.0,
        radius: r,
        restitution: 0.0,
        friction: mu,
    }
}

/// A sphere of either system; positions and velocities after each step.
enum Body {
    P(Box<ParticleSystem>),
    R(Box<RigidSpheres>),
}

impl Body {
    fn new(sys: System, rotation: bool, s: SphereDesc, statics: &[StaticShape]) -> Self {
        match sys {
            System::Particles => Self::P(Box::new(
                ParticleSystem::new(ParticleConfig::default(), &[s], statics).expect("valid"),
            )),
            System::Rigid => Self::R(Box::new(
                RigidSpheres::new(
                    RigidConfig {
                        rotation,
                        ..RigidConfig::default()
                    },
                    &[s],
                    statics,
                )
                .expect("valid"),
            )),
        }
    }
    fn step(&mut self) {
        self.step_h(H);
    }
    fn step_h(&mut self, h: Real) {
        match self {
            Self::P(p) => {
                p.step(h).expect("no divergence");
            }
            Self::R(r) => {
                r.step(h).expect("no divergence");
            }
        }
    }
    fn x(&self) -> Vec3 {
        match self {
            Self::P(p) => p.positions()[0],
            Self::R(r) => r.positions()[0],
        }
    }
    fn v(&self) -> Vec3 {
        match self {
            Self::P(p) => p.velocities()[0],
            Self::R(r) => r.velocities()[0],
        }
    }
}

/// Plane through the origin inclined by `theta` about z: downhill is `d = (cos, -sin, 0)`.
fn incline_plane(theta: Real) -> (StaticShape, Vec3, Vec3) {
    let n = Vec3::new(theta.sin(), theta.cos(), 0.0);
    let down = Vec3::new(theta.cos(), -theta.sin(), 0.0);
    (
        StaticShape::Plane {
            normal: n,
            offset: 0.0,
        },
        n,
        down,
    )
}

fn incline(sys: System) -> Rows {
    let mut rows = Rows::default();
    let (mu, r, steps) = (0.5, 0.1, 120);
    for deg in [20.0, 40.0] {
        let theta = Real::to_radians(deg);
        let (plane, n, down) = incline_plane(theta);
        let mut b = Body::new(sys, false, sphere(n * r, Vec3::ZERO, r, mu), &[plane]);
        let x0 = b.x();
        for _ in 0..steps {
            b.step();
        }
        let t = steps as Real * H;
        let s = (b.x() - x0).dot(down);
        let v = b.v().dot(down);
        let a = G * (theta.sin() - mu * theta.cos());
        if deg < 30.0 {
            rows.check(
                format!("tan {deg}° < mu: speed along the slope after 2 s [m/s]"),
                v,
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
            // The particle system once crept here by g sin(theta) h^2/2 per step (0.0559 m
            // in 2 s): its resting impulse stopped the velocity but not the free flight's
            // displacement along the slope.
            rows.check(
                format!("tan {deg}° < mu: distance slid in 2 s [m]"),
                s,
                0.0,
                Check::Abs(1e-12),
            )
            .closed_form();
        } else {
            rows.check(
                format!("tan {deg}° > mu: speed after 2 s [m/s] (a t)"),
                v,
                a * t,
                Check::Rel(1e-12),
            )
            .closed_form();
            if sys == System::Particles {
                // Exact free flight with the resting impulse as a constant force over the step.
                rows.check(
                    format!("tan {deg}° > mu: distance after 2 s [m] (a t²/2)"),
                    s,
                    0.5 * a * t * t,
                    Check::Rel(1e-12),
                )
                .closed_form();
            }
            if sys == System::Rigid {
                // Convergence order of the contact step on this closed-form case: the distance
                // error against a t^2 / 2 at t = 2 s, at h and h/2 (symplectic Euler: a h t / 2,
                // first order).
                let err = |h: Real| {
                    let mut b = Body::new(sys, false, sphere(n * r, Vec3::ZERO, r, mu), &[plane]);
                    let x0 = b.x();
                    let k = (2.0 / h).round() as usize;
                    for _ in 0..k {
                        b.step_h(h);
                    }
                    ((b.x() - x0).dot(down) - 0.5 * a * 4.0).abs()
                };
                rows.check(
                    format!(
                        "tan {deg}° > mu: observed order of the distance error (h = 1/60, 1/120)"
                    ),
                    (err(H) / err(H / 2.0)).log2(),
                    1.0,
                    Check::Abs(0.05),
                )
                .closed_form();
                // Symplectic Euler: x_n = a h^2 n (n + 1) / 2.
                let n = steps as Real;
                rows.check(
                    format!("tan {deg}° > mu: distance after 2 s [m] (a h² n(n+1)/2)"),
                    s,
                    a * H * H * n * (n + 1.0) / 2.0,
                    Check::Rel(1e-12),
                )
                .closed_form();
            }
        }
    }
    rows
}

fn diagonal_slip(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (mu, r, v0, steps) = (0.4, 0.1, 2.0, 20);
    let dir = Vec3::new(
        Real::to_radians(30.0).cos(),
        0.0,
        Real::to_radians(30.0).sin(),
    );
    let floor = StaticShape::Plane {
        normal: Vec3::Y,
        offset: 0.0,
    };
    for (sys, name) in [(System::Particles, "particles"), (System::Rigid, "rigid")] {
        let mut b = Body::new(sys, false, sphere(Vec3::Y * r, dir * v0, r, mu), &[floor]);
        for _ in 0..steps {
            b.step();
        }
        let v = b.v();
        let angle = v.z.atan2(v.x).to_degrees();
        rows.check(
            format!("{name}: slip direction [deg]"),
            angle,
            30.0,
            Check::Abs(1e-9),
        )
        .closed_form();
        rows.check(
            format!("{name}: speed after {steps} steps [m/s]"),
            v.length(),
            v0 - mu * G * steps as Real * H,
            Check::Rel(1e-12),
        )
        .closed_form();
    }
    // A cloth particle on the ground (springs' obstacle contact).
    let config = SystemConfig {
        gravity: Vec3::new(0.0, -G, 0.0),
        damping: 0.0,
        integrator: Integrator::SymplecticEuler,
        ..SystemConfig::default()
    };
    let p = Particle::new(Vec3::ZERO, 1.0);
    let mut s = SpringSystem::new(
        &[Particle {
            velocity: dir * v0,
            ..p
        }],
        &[],
        config,
    )
    .expect("valid");
    s.add_obstacle(Obstacle::ground(0.0, mu)).expect("valid");
    for _ in 0..steps {
        s.step(H).expect("no divergence");
    }
    let v = s.velocities()[0];
    rows.check(
        "cloth particle: slip direction [deg]",
        v.z.atan2(v.x).to_degrees(),
        30.0,
        Check::Abs(1e-9),
    )
    .closed_form();
    rows.check(
        format!("cloth particle: speed after {steps} steps [m/s]"),
        v.length(),
        v0 - mu * G * steps as Real * H,
        Check::Rel(1e-12),
    )
    .closed_form();
    rows
}

fn rolling_incline(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (mu, r, steps) = (0.5, 0.1, 120);
    let theta = Real::to_radians(30.0);
    let (plane, n, down) = incline_plane(theta);
    let mut b = Body::new(
        System::Rigid,
        true,
        sphere(n * r, Vec3::ZERO, r, mu),
        &[plane],
    );
    for _ in 0..steps {
        b.step();
    }
    let t = steps as Real * H;
    let v = b.v().dot(down);
    let Body::R(sys) = &b else { unreachable!() };
    let w = sys.angular_velocities()[0];
    rows.check(
        "speed after 2 s [m/s]",
        v,
        5.0 / 7.0 * G * theta.sin() * t,
        Check::Rel(1e-12),
    )
    .closed_form();
    rows.check("spin |w| r / v", w.length() * r / v, 1.0, Check::Rel(1e-12))
        .closed_form();
    rows
}
