//! Rigid-sphere scene builders shared by the tests, the benchmarks and `cargo xtask verify`,
//! so each scene is written once.

use vsim_math::{Aabb, Real, SplitMix64, Vec3};

use vsim_rigid::{RigidConfig, RigidError, RigidSpheres, SphereDesc, StaticShape};

/// A rigid-sphere scene: configuration, spheres, statics and the time step it is meant for.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidScene {
    /// System parameters.
    pub config: RigidConfig,
    /// The spheres.
    pub spheres: Vec<SphereDesc>,
    /// The static shapes.
    pub statics: Vec<StaticShape>,
    /// Time step \[s\].
    pub h: Real,
}

impl RigidScene {
    /// Builds the system.
    ///
    /// # Errors
    /// See [`RigidSpheres::new`].
    pub fn build(&self) -> Result<RigidSpheres, RigidError> {
        RigidSpheres::new(self.config, &self.spheres, &self.statics)
    }

    /// Potential-energy scale `sum m_i |g| y_i` above the lowest point of any sphere \[J\]:
    /// the reference of "kinetic energy after settling".
    #[must_use]
    pub fn potential_scale(&self) -> Real {
        let g = self.config.gravity.length();
        let low = self
            .spheres
            .iter()
            .map(|s| s.position.y - s.radius)
            .fold(Real::INFINITY, Real::min);
        self.spheres
            .iter()
            .map(|s| s.mass * g * (s.position.y - low))
            .sum()
    }
}

/// A vertical stack (column) of `n` spheres touching one another, radius uniform in
/// `[0.1, 0.3)`, every mass `mass` except sphere `heavy.0` whose mass is `heavy.1 * mass`
/// (index 0 is the bottom), resting at `t = 0` on the floor of a 4 m wide `BoxInside`
/// (the report's random-radius stack, docs/physics.md#report-contact-claims). Restitution 0,
/// friction 0.5, `h = 0.02` (the report's rope step, docs/physics.md#report-rope-claims).
/// Deterministic for a given `seed`.
#[must_use]
pub fn random_stack(
    n: usize,
    mass: Real,
    heavy: Option<(usize, Real)>,
    config: RigidConfig,
    seed: u64,
) -> RigidScene {
    let mut rng = SplitMix64::new(seed);
    let mut y = 0.0;
    let mut spheres = Vec::with_capacity(n);
    for i in 0..n {
        let r = rng.uniform(0.1, 0.3);
        let m = match heavy {
            Some((k, f)) if k == i => f * mass,
            _ => mass,
        };
        spheres.push(SphereDesc {
            restitution: 0.0,
            friction: 0.5,
            ..SphereDesc::new(Vec3::new(0.0, y + r, 0.0), r, m)
        });
        y += 2.0 * r;
    }
    RigidScene {
        config,
        spheres,
        statics: vec![StaticShape::BoxInside(Aabb::new(
            Vec3::new(-2.0, 0.0, -2.0),
            Vec3::new(2.0, y + 10.0, 2.0),
        ))],
        h: 0.02,
    }
}

/// A column of `n` unit-radius spheres of mass 1 touching one another on a floor plane, the
/// top one `top_ratio` times heavier; `h = 1/60`. Restitution 0, friction 0.5.
#[must_use]
pub fn column(n: usize, top_ratio: Real, config: RigidConfig) -> RigidScene {
    let spheres = (0..n)
        .map(|i| SphereDesc {
            restitution: 0.0,
            friction: 0.5,
            ..SphereDesc::new(
                Vec3::new(0.0, 1.0 + 2.0 * i as Real, 0.0),
                1.0,
                if i + 1 == n { top_ratio } else { 1.0 },
            )
        })
        .collect();
    RigidScene {
        config,
        spheres,
        statics: vec![StaticShape::Plane {
            normal: Vec3::Y,
            offset: 0.0,
        }],
        h: 1.0 / 60.0,
    }
}

/// A pit: `n` spheres of radius uniform in `[r_lo, r_hi)`, mass `4/3 pi r^3` (density 1),
/// friction `mu`, restitution 0, on a jittered lattice with small random velocities above the
/// floor of a `BoxInside` of half-width `half` (the particle system's
/// [`sphere_pit`](super::particles::sphere_pit) layout), falling under `g = 9.81`; `h = 1/60`.
#[must_use]
pub fn pit(
    n: usize,
    r_lo: Real,
    r_hi: Real,
    half: Real,
    mu: Real,
    config: RigidConfig,
    seed: u64,
) -> RigidScene {
    let p = super::particles::sphere_pit(n, r_lo, r_hi, half, seed);
    RigidScene {
        config,
        spheres: p
            .spheres
            .iter()
            .map(|s| SphereDesc {
                restitution: 0.0,
                friction: mu,
                ..*s
            })
            .collect(),
        statics: p.statics,
        h: 1.0 / 60.0,
    }
}

/// A gas: `n` spheres (radius uniform in `[0.05, 0.15)`, mass uniform in `[0.5, 2)`) on a
/// jittered lattice filling a cubic `BoxInside` at about 5 % volume fraction, velocities
/// uniform in `[-1, 1)^3`, no gravity, restitution `e`, friction 0, restitution for every
/// approach (`restitution_threshold = 0`); `h = 1/60`. Deterministic for a given `seed`.
#[must_use]
pub fn gas(n: usize, e: Real, config: RigidConfig, seed: u64) -> RigidScene {
    let mut rng = SplitMix64::new(seed);
    let pitch = 0.6;
    let side = ((n as Real).cbrt().ceil() as usize).max(1);
    let half = 0.5 * pitch * side as Real;
    let mut spheres = Vec::with_capacity(n);
    for k in 0..n {
        let (ix, iy, iz) = (k % side, (k / side) % side, k / (side * side));
        let c = Vec3::new(ix as Real + 0.5, iy as Real + 0.5, iz as Real + 0.5) * pitch
            - Vec3::splat(half);
        let r = rng.uniform(0.05, 0.15);
        let room = 0.5 * pitch - r;
        spheres.push(SphereDesc {
            position: c + rng.uniform_vec(Vec3::splat(-room), Vec3::splat(room)) * 0.9,
            velocity: rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)),
            mass: rng.uniform(0.5, 2.0),
            radius: r,
            restitution: e,
            friction: 0.0,
        });
    }
    RigidScene {
        config: RigidConfig {
            gravity: Vec3::ZERO,
            restitution_threshold: 0.0,
            ..config
        },
        spheres,
        statics: vec![StaticShape::BoxInside(Aabb::new(
            Vec3::splat(-half),
            Vec3::splat(half),
        ))],
        h: 1.0 / 60.0,
    }
}

/// The 3-2-1 pyramid: six frictionless spheres of radius 0.5 and mass 1 in a `BoxInside` whose
/// floor is exactly three diameters wide (`x` in `[0, 3]`): three on the floor touching one
/// another and the side walls, two on them touching each other, one on top, `top_ratio` times
/// heavier. Statically determinate: it must stand. Restitution 0, `h = 1/60`.
#[must_use]
pub fn pyramid_321(top_ratio: Real, config: RigidConfig) -> RigidScene {
    pyramid_2d(3, top_ratio, config)
}

/// A plane triangular pyramid of `layers` layers of frictionless spheres (radius 0.5, mass 1,
/// restitution 0): `layers` touching spheres on the floor of a `BoxInside` exactly `layers`
/// diameters wide in `x` (the side walls touch the end spheres), each layer above one sphere
/// shorter and in the hollows of the one below (`√3 r` higher), the top sphere `top_ratio`
/// times heavier; `h = 1/60`. Three layers are the 3-2-1 pyramid.
#[must_use]
pub fn pyramid_2d(layers: usize, top_ratio: Real, config: RigidConfig) -> RigidScene {
    let r = 0.5;
    let dy = 3.0_f64.sqrt() * r;
    let mut spheres = Vec::with_capacity(layers * (layers + 1) / 2);
    for k in 0..layers {
        let count = layers - k;
        for i in 0..count {
            let x = r * (k as Real + 1.0) + 2.0 * r * i as Real;
            spheres.push(SphereDesc {
                restitution: 0.0,
                friction: 0.0,
                ..SphereDesc::new(
                    Vec3::new(x, r + dy * k as Real, 0.0),
                    r,
                    if count == 1 { top_ratio } else { 1.0 },
                )
            });
        }
    }
    let w = 2.0 * r * layers as Real;
    RigidScene {
        config,
        spheres,
        statics: vec![StaticShape::BoxInside(Aabb::new(
            Vec3::new(0.0, 0.0, -1.5),
            Vec3::new(w, 2.0 * w + 10.0, 1.5),
        ))],
        h: 1.0 / 60.0,
    }
}

/// A square pyramid of `layers` layers of spheres (radius 0.5, mass 1, friction `mu`,
/// restitution 0): the bottom layer a `layers × layers` touching grid on the floor of a
/// `BoxInside` exactly `layers` diameters wide in `x` and `z` (the side walls touch it), each
/// layer above in the hollows of the one below (`√2 r` higher), the single top sphere
/// `top_ratio` times heavier. `h = 1/60`.
#[must_use]
pub fn pyramid_3d(layers: usize, mu: Real, top_ratio: Real, config: RigidConfig) -> RigidScene {
    let r = 0.5;
    let dy = 2.0_f64.sqrt() * r;
    let mut spheres = Vec::new();
    for k in 0..layers {
        let side = layers - k;
        for i in 0..side {
            for j in 0..side {
                let off = r * (k as Real + 1.0);
                let c = Vec3::new(
                    off + 2.0 * r * i as Real,
                    r + dy * k as Real,
                    off + 2.0 * r * j as Real,
                );
                spheres.push(SphereDesc {
                    restitution: 0.0,
                    friction: mu,
                    ..SphereDesc::new(c, r, if side == 1 { top_ratio } else { 1.0 })
                });
            }
        }
    }
    let w = 2.0 * r * layers as Real;
    RigidScene {
        config,
        spheres,
        statics: vec![StaticShape::BoxInside(Aabb::new(
            Vec3::ZERO,
            Vec3::new(w, 4.0 * w, w),
        ))],
        h: 1.0 / 60.0,
    }
}

/// One sphere `ratio` times the mean mass of a pile, of the pile's largest radius, put on
/// that pile: `positions` is a settled state of the pile scene `pile` (say, [`pit`] after a few
/// seconds), whose spheres keep those positions at rest; the heavy sphere is placed above the
/// centre of the box (`x = z = 0`) at the lowest height at which it overlaps no pile sphere, so
/// it touches the pile from above. The pile's statics and step are kept, with `config`.
#[must_use]
pub fn heavy_on_pile(
    pile: &RigidScene,
    positions: &[Vec3],
    ratio: Real,
    config: RigidConfig,
) -> RigidScene {
    let mut spheres: Vec<SphereDesc> = pile
        .spheres
        .iter()
        .zip(positions)
        .map(|(s, &x)| SphereDesc {
            position: x,
            velocity: Vec3::ZERO,
            ..*s
        })
        .collect();
    let n = spheres.len().max(1) as Real;
    let mean = spheres.iter().map(|s| s.mass).sum::<Real>() / n;
    let r = spheres.iter().map(|s| s.radius).fold(0.0, Real::max);
    let mut y: Real = r;
    for s in &spheres {
        let d2 = s.position.x * s.position.x + s.position.z * s.position.z;
        let reach = r + s.radius;
        if d2 < reach * reach {
            y = y.max(s.position.y + (reach * reach - d2).sqrt());
        }
    }
    let friction = spheres.first().map_or(0.5, |s| s.friction);
    spheres.push(SphereDesc {
        position: Vec3::new(0.0, y, 0.0),
        velocity: Vec3::ZERO,
        mass: ratio * mean,
        radius: r,
        restitution: 0.0,
        friction,
    });
    RigidScene {
        config,
        spheres,
        statics: pile.statics.clone(),
        h: pile.h,
    }
}

/// One sphere `ratio` times the pile's mean mass **resting** on a settled pile: the pile scene
/// `pile` is run for `pile_seconds` (shipped defaults and `pile.config`), the largest-radius
/// sphere of [`heavy_on_pile`] is put on it at the pile's mean mass and the whole is run for
/// `rest_seconds` more, so the new sphere has rolled into a hollow and come to rest; then its
/// mass is multiplied by `ratio` and every velocity set to 0. The returned scene starts from
/// that rest state with `config` (the last sphere is the heavy one).
///
/// # Errors
/// A build or step error of the settling runs.
pub fn heavy_on_settled_pile(
    pile: &RigidScene,
    pile_seconds: Real,
    rest_seconds: Real,
    ratio: Real,
    config: RigidConfig,
) -> Result<RigidScene, RigidError> {
    let steps = |s: Real| (s / pile.h).round().max(0.0) as usize;
    let mut sys = pile.build()?;
    for _ in 0..steps(pile_seconds) {
        sys.step(pile.h)?;
    }
    let mut scene = heavy_on_pile(pile, sys.positions(), 1.0, pile.config);
    let mut sys = scene.build()?;
    for _ in 0..steps(rest_seconds) {
        sys.step(scene.h)?;
    }
    for (d, &x) in scene.spheres.iter_mut().zip(sys.positions()) {
        d.position = x;
        d.velocity = Vec3::ZERO;
    }
    if let Some(heavy) = scene.spheres.last_mut() {
        heavy.mass *= ratio;
    }
    scene.config = config;
    Ok(scene)
}
