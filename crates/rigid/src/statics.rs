use vsim_math::{Aabb, Real, Vec3};

use crate::RigidError;

/// A static (immovable, infinitely heavy) obstacle of either sphere system.
///
/// Sphere–static contacts use the sphere's own restitution and friction.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum StaticShape {
    /// Half-space wall: the free side is `normal · x >= offset`. The normal need not be unit
    /// length (it is normalised, and the offset scaled with it) but must be finite and nonzero.
    Plane {
        /// Normal pointing into the free side.
        normal: Vec3,
        /// Offset \[m\] along the normal.
        offset: Real,
    },
    /// The inside of a box as walls: spheres stay inside (six inward-facing planes).
    BoxInside(Aabb),
    /// A solid box obstacle: spheres stay outside.
    BoxOutside(Aabb),
}

/// Validates every shape and returns them normalised (unit plane normals) together with their
/// internal walls (a `BoxInside` becomes six planes), in input order. Both systems build their
/// geometry here, so they see the same walls.
///
/// # Errors
/// [`RigidError::InvalidStatic`] naming the first bad shape and field.
pub(crate) fn build(statics: &[StaticShape]) -> Result<(Vec<StaticShape>, Vec<Wall>), RigidError> {
    let mut shapes = Vec::with_capacity(statics.len());
    let mut walls = Vec::with_capacity(statics.len() * 6);
    for (i, s) in statics.iter().enumerate() {
        let s = s.validated(i)?;
        s.push_walls(&mut walls);
        shapes.push(s);
    }
    Ok((shapes, walls))
}

/// Internal form of the statics: every `BoxInside` becomes six planes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Wall {
    /// Unit normal `n`, free side `n·x >= offset`.
    Plane { n: Vec3, offset: Real },
    /// Solid box.
    Solid(Aabb),
}

impl StaticShape {
    /// Validates the shape and returns it normalised (unit plane normal).
    pub(crate) fn validated(&self, index: usize) -> Result<Self, RigidError> {
        let bad = |field, reason| {
            Err(RigidError::InvalidStatic {
                index,
                field,
                reason,
            })
        };
        match *self {
            Self::Plane { normal, offset } => {
                if !vsim_math::is_finite_vec(normal) {
                    return bad("normal", "must be finite");
                }
                let len = normal.length();
                if !(len > 0.0 && len.is_finite()) {
                    return bad("normal", "must be nonzero");
                }
                if !offset.is_finite() {
                    return bad("offset", "must be finite");
                }
                Ok(Self::Plane {
                    normal: normal / len,
                    offset: offset / len,
                })
            }
            Self::BoxInside(b) | Self::BoxOutside(b) => {
                if !(vsim_math::is_finite_vec(b.min) && vsim_math::is_finite_vec(b.max)) {
                    return bad("aabb", "corners must be finite");
                }
                if !b.min.cmplt(b.max).all() {
                    return bad("aabb", "min must be < max on every axis");
                }
                Ok(*self)
            }
        }
    }

    /// The signed gaps `distance - r` of a sphere of radius `r` centred at `x` to this shape's
    /// walls, bit for bit as both steppers compute them: one for a plane or a solid box (the
    /// closest point; negative inside), six for the inside of a box (one per face plane, in
    /// the order `-x, +x, -y, +y, -z, +z`). For a shape as the systems' `statics()` return
    /// it (plane normals of unit length). Allocates: a measurement, not a step's work.
    #[must_use]
    pub fn gaps(&self, x: Vec3, r: Real) -> Vec<Real> {
        let mut walls = Vec::with_capacity(6);
        self.push_walls(&mut walls);
        walls.iter().map(|w| wall_contact(w, x, r).1).collect()
    }

    /// Appends the internal walls of this (validated) shape.
    pub(crate) fn push_walls(&self, walls: &mut Vec<Wall>) {
        match *self {
            Self::Plane { normal, offset } => walls.push(Wall::Plane { n: normal, offset }),
            Self::BoxInside(b) => {
                for axis in 0..3 {
                    let e = Vec3::AXES[axis];
                    walls.push(Wall::Plane {
                        n: e,
                        offset: b.min[axis],
                    });
                    walls.push(Wall::Plane {
                        n: -e,
                        offset: -b.max[axis],
                    });
                }
            }
            Self::BoxOutside(b) => walls.push(Wall::Solid(b)),
        }
    }
}

/// Contact normal (pointing from the wall into the free side) and signed gap
/// `distance - r` of a sphere of radius `r` centred at `x`.
#[inline]
pub(crate) fn wall_contact(wall: &Wall, x: Vec3, r: Real) -> (Vec3, Real) {
    match *wall {
        Wall::Plane { n, offset } => (n, n.dot(x) - offset - r),
        Wall::Solid(b) => box_outside_contact(&b, x, r),
    }
}

/// Normal and gap of a sphere against a solid box. Outside: the normal is `(x - p)/|x - p|`
/// with `p` the closest box point, the gap `|x - p| - r`. Centre inside: the face of least
/// depth gives the normal and the gap is `-(depth + r)`.
pub(crate) fn box_outside_contact(b: &Aabb, x: Vec3, r: Real) -> (Vec3, Real) {
    let p = b.closest_point(x);
    let d = x - p;
    let dist2 = d.length_squared();
    if dist2 > 0.0 {
        let dist = dist2.sqrt();
        return (d / dist, dist - r);
    }
    // Centre inside (or on the surface): least-depth face, lowest axis first on ties.
    let mut best = Real::INFINITY;
    let mut n = Vec3::Y;
    for axis in 0..3 {
        let e = Vec3::AXES[axis];
        let lo = x[axis] - b.min[axis];
        let hi = b.max[axis] - x[axis];
        if lo < best {
            best = lo;
            n = -e;
        }
        if hi < best {
            best = hi;
            n = e;
        }
    }
    (n, -best - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_outside_normals() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let (n, gap) = box_outside_contact(&b, Vec3::new(0.5, 2.0, 0.5), 0.5);
        assert_eq!(n, Vec3::Y);
        assert_eq!(gap, 0.5);
        let (n, gap) = box_outside_contact(&b, Vec3::new(2.0, 2.0, 0.5), 0.0);
        assert!((n - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-15);
        assert!((gap - 2f64.sqrt()).abs() < 1e-15);
        let (n, gap) = box_outside_contact(&b, Vec3::new(0.5, 0.9, 0.5), 0.1);
        assert_eq!(n, Vec3::Y);
        assert!((gap + 0.2).abs() < 1e-15);
    }

    #[test]
    fn validation_names_the_field() {
        let p = StaticShape::Plane {
            normal: Vec3::ZERO,
            offset: 0.0,
        };
        assert!(matches!(
            p.validated(3),
            Err(RigidError::InvalidStatic {
                index: 3,
                field: "normal",
                ..
            })
        ));
        let p = StaticShape::Plane {
            normal: Vec3::new(0.0, 2.0, 0.0),
            offset: 1.0,
        };
        assert_eq!(
            p.validated(0).unwrap(),
            StaticShape::Plane {
                normal: Vec3::Y,
                offset: 0.5
            }
        );
        let b = StaticShape::BoxInside(Aabb::new(Vec3::ONE, Vec3::ONE));
        assert!(b.validated(1).is_err());
    }
}
