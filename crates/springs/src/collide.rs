//! Static obstacles and the particle contact response.
//!
//! After each integration step every free particle that lies inside an obstacle is projected
//! to the nearest point of its surface, the inward normal velocity `v_n = v . n < 0` is
//! removed (a perfectly inelastic contact, `v_n' = 0`), and the tangential velocity is reduced
//! by the Coulomb bound `mu |v_n|`: `v_t' = v_t max(0, 1 - mu |v_n| / |v_t|)`; it stops when
//! `|v_t| <= mu |v_n|` (sticking) and slides otherwise.

use crate::{SpringError, SpringSystem};
use vsim_math::{Aabb, Real, Sphere, Vec3, is_finite_vec};

/// An axis-aligned box, tested the report's way: first against its bounding sphere (a particle
/// farther than `|half extents|` from the centre cannot touch it), then exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Cuboid {
    /// The box.
    pub aabb: Aabb,
    /// Coulomb friction coefficient `mu >= 0`.
    pub friction: Real,
}

impl Cuboid {
    /// A box with the given centre and half extents.
    #[must_use]
    pub fn new(centre: Vec3, half_extents: Vec3, friction: Real) -> Self {
        Self {
            aabb: Aabb::new(centre - half_extents, centre + half_extents),
            friction,
        }
    }

    /// The bounding sphere used as the first test (docs/physics.md#cloth-collisions; the
    /// report's "the cuboid is bounded by a sphere").
    #[must_use]
    pub fn bounding_sphere(&self) -> Sphere {
        Sphere::new(self.aabb.centre(), self.aabb.half_extents().length())
    }

    /// How deep `p` lies inside the box: the distance to the nearest face for a point strictly
    /// inside, 0 on or outside the surface.
    #[must_use]
    pub fn depth(&self, p: Vec3) -> Real {
        let lo = p - self.aabb.min;
        let hi = self.aabb.max - p;
        let d = lo.min(hi).min_element();
        d.max(0.0)
    }

    /// For a point strictly inside: the surface point on the nearest face and its outward
    /// normal (ties go to the first of -x, +x, -y, +y, -z, +z).
    #[must_use]
    pub fn nearest_face(&self, p: Vec3) -> Option<(Vec3, Vec3)> {
        let lo = p - self.aabb.min;
        let hi = self.aabb.max - p;
        if !(lo.min_element() > 0.0 && hi.min_element() > 0.0) {
            return None;
        }
        let cand = [
            (lo.x, Vec3::NEG_X),
            (hi.x, Vec3::X),
            (lo.y, Vec3::NEG_Y),
            (hi.y, Vec3::Y),
            (lo.z, Vec3::NEG_Z),
            (hi.z, Vec3::Z),
        ];
        let mut best = cand[0];
        for c in &cand[1..] {
            if c.0 < best.0 {
                best = *c;
            }
        }
        let (d, n) = best;
        let mut s = p + d * n;
        // Land exactly on the face plane.
        if n.x != 0.0 {
            s.x = if n.x > 0.0 {
                self.aabb.max.x
            } else {
                self.aabb.min.x
            };
        } else if n.y != 0.0 {
            s.y = if n.y > 0.0 {
                self.aabb.max.y
            } else {
                self.aabb.min.y
            };
        } else {
            s.z = if n.z > 0.0 {
                self.aabb.max.z
            } else {
                self.aabb.min.z
            };
        }
        Some((s, n))
    }
}

/// A static obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Obstacle {
    /// An axis-aligned cuboid (the report's obstacle).
    Cuboid(Cuboid),
    /// A solid sphere with Coulomb friction `friction`.
    Sphere {
        /// The sphere.
        sphere: Sphere,
        /// Coulomb friction coefficient.
        friction: Real,
    },
    /// The half-space `normal . x < offset` is solid (the ground plane is `normal = +y`,
    /// `offset = height`).
    Plane {
        /// Unit outward normal.
        normal: Vec3,
        /// Plane offset along the normal.
        offset: Real,
        /// Coulomb friction coefficient.
        friction: Real,
    },
}

impl Obstacle {
    /// The ground plane `y = height`.
    #[must_use]
    pub fn ground(height: Real, friction: Real) -> Self {
        Self::Plane {
            normal: Vec3::Y,
            offset: height,
            friction,
        }
    }

    /// Checks that the obstacle is usable.
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] for non-finite values, a box with `min > max`, a sphere
    /// radius `<= 0`, a plane normal that is not unit length (within 1e-9), or a negative
    /// friction coefficient.
    pub fn validate(&self) -> Result<(), SpringError> {
        let bad = |reason| {
            Err(SpringError::InvalidConfig {
                field: "obstacle",
                reason,
            })
        };
        let mu = match *self {
            Self::Cuboid(c) => {
                if !(is_finite_vec(c.aabb.min) && is_finite_vec(c.aabb.max)) {
                    return bad("cuboid corners must be finite");
                }
                if !c.aabb.is_valid() {
                    return bad("cuboid min must not exceed max");
                }
                c.friction
            }
            Self::Sphere { sphere, friction } => {
                if !(is_finite_vec(sphere.centre) && sphere.radius.is_finite()) {
                    return bad("sphere must be finite");
                }
                if !(sphere.radius > 0.0) {
                    return bad("sphere radius must be positive");
                }
                friction
            }
            Self::Plane {
                normal,
                offset,
                friction,
            } => {
                if !(is_finite_vec(normal) && offset.is_finite()) {
                    return bad("plane must be finite");
                }
                if !((normal.length() - 1.0).abs() <= 1e-9) {
                    return bad("plane normal must be unit length");
                }
                friction
            }
        };
        if !(mu.is_finite() && mu >= 0.0) {
            return bad("friction must be finite and >= 0");
        }
        Ok(())
    }

    /// How deep `p` lies inside the obstacle (0 on or outside its surface).
    #[must_use]
    pub fn depth(&self, p: Vec3) -> Real {
        match *self {
            Self::Cuboid(c) => c.depth(p),
            Self::Sphere { sphere, .. } => (sphere.radius - (p - sphere.centre).length()).max(0.0),
            Self::Plane { normal, offset, .. } => (offset - normal.dot(p)).max(0.0),
        }
    }

    /// Projects `p` out and applies the velocity response; the depth `p` had inside (the
    /// distance it was moved) when there was a contact, `None` otherwise.
    #[inline]
    pub(crate) fn resolve(&self, p: &mut Vec3, v: &mut Vec3) -> Option<Real> {
        let (surface, n, mu) = match *self {
            Self::Cuboid(c) => {
                let bs = c.bounding_sphere();
                if (*p - bs.centre).length_squared() > bs.radius * bs.radius {
                    return None;
                }
                match c.nearest_face(*p) {
                    // Mutant `cuboid_projection_off`: the velocity response without moving the
                    // particle out of the box.
                    #[cfg(feature = "mutation")]
                    Some((_, n)) if vsim_math::mutation::is("cuboid_projection_off") => {
                        (*p, n, c.friction)
                    }
                    Some((s, n)) => (s, n, c.friction),
                    None => return None,
                }
            }
            Self::Sphere { sphere, friction } => {
                let d = *p - sphere.centre;
                let l2 = d.length_squared();
                if !(l2 < sphere.radius * sphere.radius) {
                    return None;
                }
                let l = l2.sqrt();
                let n = if l > 0.0 { d / l } else { Vec3::Y };
                let surface = sphere.centre + sphere.radius * n;
                // Mutant `sphere_projection_off`: the velocity response without moving the
                // particle out of the sphere.
                #[cfg(feature = "mutation")]
                let surface = if vsim_math::mutation::is("sphere_projection_off") {
                    *p
                } else {
                    surface
                };
                (surface, n, friction)
            }
            Self::Plane {
                normal,
                offset,
                friction,
            } => {
                let d = normal.dot(*p) - offset;
                if !(d < 0.0) {
                    return None;
                }
                (*p - d * normal, normal, friction)
            }
        };
        let depth = (surface - *p).length();
        *p = surface;
        let vn = v.dot(n);
        if vn < 0.0 {
            let vt = *v - vn * n;
            let t = vt.length();
            let cut = mu * (-vn);
            *v = if t <= cut {
                Vec3::ZERO
            } else {
                vt * (1.0 - cut / t)
            };
            // Mutant `friction_box`: each tangential component cut by `cut` on its own (a box,
            // the pyramid model) instead of the tangential velocity as a vector (a disc).
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("friction_box") {
                let (t1, t2) = n.any_orthonormal_pair();
                let cut1 = |x: Real| x.signum() * (x.abs() - cut).max(0.0);
                *v = t1 * cut1(vt.dot(t1)) + t2 * cut1(vt.dot(t2));
            }
        }
        Some(depth)
    }
}

/// Resolves every free particle against every obstacle (in obstacle order); returns the
/// contact count and the largest depth a particle had inside an obstacle before it was moved
/// out.
///
/// With more than [`crate::SystemConfig::obstacle_octree_threshold`] bounded obstacles the
/// candidates come from the octree (see the rule in `obstacle_index.rs`, which gives results
/// bit-identical to this plain loop); otherwise every obstacle is tested against every particle.
pub(crate) fn resolve_all(sys: &mut SpringSystem) -> (u32, Real) {
    let mut contacts = 0u32;
    let mut depth: Real = 0.0;
    if sys.obstacle_index.active {
        let SpringSystem {
            pos,
            vel,
            inv_mass,
            obstacles,
            obstacle_index,
            ..
        } = sys;
        for ((p, v), &w) in pos.iter_mut().zip(vel.iter_mut()).zip(inv_mass.iter()) {
            if w > 0.0 {
                contacts += obstacle_index.resolve_particle(obstacles, p, v, &mut depth);
            }
        }
        return (contacts, depth);
    }
    plain_loop(sys)
}

/// The plain loop: every obstacle against every free particle.
fn plain_loop(sys: &mut SpringSystem) -> (u32, Real) {
    let mut contacts = 0u32;
    let mut depth: Real = 0.0;
    for o in &sys.obstacles {
        for i in 0..sys.pos.len() {
            if sys.inv_mass[i] > 0.0 {
                if let Some(d) = o.resolve(&mut sys.pos[i], &mut sys.vel[i]) {
                    contacts += 1;
                    depth = depth.max(d);
                }
            }
        }
    }
    (contacts, depth)
}

/// Largest inside-depth of any particle in any obstacle of `sys` (0 when none is inside).
#[must_use]
pub fn max_penetration(sys: &SpringSystem) -> Real {
    let mut worst: Real = 0.0;
    for o in &sys.obstacles {
        for p in &sys.pos {
            worst = worst.max(o.depth(*p));
        }
    }
    worst
}
