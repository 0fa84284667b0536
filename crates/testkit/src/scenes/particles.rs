//! Particle-system scene builders shared by the tests, the benchmarks and `cargo xtask verify`, so each scene
//! is written once.

use vsim_math::{Aabb, Real, SplitMix64, Vec3};

use vsim_rigid::{ParticleConfig, ParticleSystem, RigidError, SphereDesc, StaticShape};

/// A particle scene: configuration, spheres and statics.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleScene {
    /// System parameters.
    pub config: ParticleConfig,
    /// The spheres.
    pub spheres: Vec<SphereDesc>,
    /// The static shapes.
    pub statics: Vec<StaticShape>,
}

impl ParticleScene {
    /// Builds the system.
    ///
    /// # Errors
    /// See [`ParticleSystem::new`].
    pub fn build(&self) -> Result<ParticleSystem, RigidError> {
        ParticleSystem::new(self.config, &self.spheres, &self.statics)
    }
}

/// The report's scene, generalised: `n` spheres of radius uniform in `[r_lo, r_hi)` and mass
/// proportional to volume (density `1000 kg/m^3 / 1000`, i.e. `m = 4/3 pi r^3`), placed on a
/// jittered lattice (no initial overlap) inside a `BoxInside` whose floor is
/// `[-half, half]^2` at `y = 0`, with small random velocities, falling under `g = 9.81`.
/// Restitution 0.5, friction 0.3. Deterministic for a given `seed`.
#[must_use]
pub fn sphere_pit(n: usize, r_lo: Real, r_hi: Real, half: Real, seed: u64) -> ParticleScene {
    let mut rng = SplitMix64::new(seed);
    let pitch = 2.0 * r_hi * 1.1;
    let per_row = ((2.0 * half / pitch).floor() as usize).max(1);
    let per_layer = per_row * per_row;
    let layers = n.div_ceil(per_layer);
    let top = r_hi + pitch * layers as Real;
    let bounds = Aabb::new(
        Vec3::new(-half, 0.0, -half),
        Vec3::new(half, 1.5 * top + 1.0, half),
    );
    let slack = 0.5 * (2.0 * half - pitch * per_row as Real);
    let mut spheres = Vec::with_capacity(n);
    for k in 0..n {
        let layer = k / per_layer;
        let ix = k % per_row;
        let iz = (k / per_row) % per_row;
        let radius = rng.uniform(r_lo, r_hi);
        let room = 0.5 * pitch - radius;
        let jitter = rng.uniform_vec(Vec3::splat(-room), Vec3::splat(room)) * 0.9;
        let centre = Vec3::new(
            -half + slack + pitch * (ix as Real + 0.5),
            r_hi + 0.05 + pitch * (layer as Real + 0.5),
            -half + slack + pitch * (iz as Real + 0.5),
        ) + jitter;
        spheres.push(SphereDesc {
            position: centre,
            velocity: rng.uniform_vec(Vec3::splat(-0.5), Vec3::splat(0.5)),
            mass: 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            radius,
            restitution: 0.5,
            friction: 0.3,
        });
    }
    ParticleScene {
        config: ParticleConfig::default(),
        spheres,
        statics: vec![StaticShape::BoxInside(bounds)],
    }
}

/// `n` spheres (radius uniform in `[0.05, 0.15)`, mass uniform in `[0.5, 2)`) on a jittered
/// lattice inside a ball, no gravity and no statics, each moving toward the centre at a speed
/// uniform in `[0.5, 1.5)` plus a random part of up to 0.3 per axis, so that many collide.
/// Restitution `e` for all, friction `mu`. Deterministic for a given `seed`.
#[must_use]
pub fn converging_cloud(n: usize, e: Real, mu: Real, seed: u64) -> ParticleScene {
    let mut rng = SplitMix64::new(seed);
    let pitch = 0.4;
    // Enough lattice points inside the ball of radius `side * pitch / 2`.
    let side = ((n as Real * 6.0 / std::f64::consts::PI).cbrt().ceil() as i64 + 1).max(2);
    let radius_ball = 0.5 * side as Real * pitch;
    let mut spheres = Vec::with_capacity(n);
    'fill: for ix in 0..side {
        for iy in 0..side {
            for iz in 0..side {
                if spheres.len() == n {
                    break 'fill;
                }
                let p = (Vec3::new(ix as Real, iy as Real, iz as Real) + 0.5 - 0.5 * side as Real)
                    * pitch;
                if p.length() > radius_ball {
                    continue;
                }
                let radius = rng.uniform(0.05, 0.15);
                let room = 0.5 * pitch - radius;
                let x = p + rng.uniform_vec(Vec3::splat(-room), Vec3::splat(room)) * 0.9;
                let inward = -x.normalize_or_zero() * rng.uniform(0.5, 1.5);
                let v = inward + rng.uniform_vec(Vec3::splat(-0.3), Vec3::splat(0.3));
                spheres.push(SphereDesc {
                    position: x,
                    velocity: v,
                    mass: rng.uniform(0.5, 2.0),
                    radius,
                    restitution: e,
                    friction: mu,
                });
            }
        }
    }
    ParticleScene {
        config: ParticleConfig {
            gravity: Vec3::ZERO,
            ..ParticleConfig::default()
        },
        spheres,
        statics: Vec::new(),
    }
}

/// One oblique impact on the floor plane `y = 0` without gravity: a ball of radius 0.1 and
/// mass 2 at height 0.3 moving with `u = (3, -2, 0)`, `e = 0.5`, friction `mu`. The closed
/// form: `J_n = (1 + e) m |u_n| = 6`; sticking (`u'_t = 0`) iff `m |u_t| <= mu J_n`, i.e.
/// `mu >= 1`; sliding `u'_t = 3 - mu J_n / m`; `u'_n = e |u_n| = 1`. The impact happens within
/// the first 12 steps of 1/60 s.
#[must_use]
pub fn oblique_impact(mu: Real) -> ParticleScene {
    ParticleScene {
        config: ParticleConfig {
            gravity: Vec3::ZERO,
            ..ParticleConfig::default()
        },
        spheres: vec![SphereDesc {
            position: Vec3::new(0.0, 0.3, 0.0),
            velocity: Vec3::new(3.0, -2.0, 0.0),
            mass: 2.0,
            radius: 0.1,
            restitution: 0.5,
            friction: mu,
        }],
        statics: vec![StaticShape::Plane {
            normal: Vec3::Y,
            offset: 0.0,
        }],
    }
}

/// A ball dropped on the floor plane `y = 0`: radius 0.1, mass 1, restitution `e`, friction
/// 0.3, at rest with its bottom `h0` above the floor, under `g = 9.81` (the report's bounce:
/// each apex is `e^2` times the one before, docs/physics.md#impulse-law).
#[must_use]
pub fn ball_drop(e: Real, h0: Real) -> ParticleScene {
    let r = 0.1;
    ParticleScene {
        config: ParticleConfig::default(),
        spheres: vec![SphereDesc {
            restitution: e,
            friction: 0.3,
            ..SphereDesc::new(Vec3::new(0.0, r + h0, 0.0), r, 1.0)
        }],
        statics: vec![StaticShape::Plane {
            normal: Vec3::Y,
            offset: 0.0,
        }],
    }
}

/// The floor plane `y = 0` (free side above).
#[must_use]
pub fn floor() -> StaticShape {
    StaticShape::Plane {
        normal: Vec3::Y,
        offset: 0.0,
    }
}

/// A sphere at `x` with velocity `v`, radius `r`, mass `m`, restitution `e` and friction `mu`.
#[must_use]
pub fn ball(x: Vec3, v: Vec3, r: Real, m: Real, e: Real, mu: Real) -> SphereDesc {
    SphereDesc {
        position: x,
        velocity: v,
        mass: m,
        radius: r,
        restitution: e,
        friction: mu,
    }
}
