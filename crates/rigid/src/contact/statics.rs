//! Static shapes as walls (a copy of the small conversion in `particles/statics.rs`, whose
//! internal types are private to that module).

use vsim_math::{Aabb, Real, Vec3};

use crate::{RigidError, StaticShape};

/// Internal form of the statics: every `BoxInside` becomes six planes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Wall {
    /// Unit normal `n`, free side `n·x >= offset`.
    Plane { n: Vec3, offset: Real },
    /// Solid box (spheres stay outside).
    Solid(Aabb),
}

/// Validates `shape` (unit plane normal, `min < max` boxes) and appends its walls.
pub(crate) fn push_walls(
    shape: &StaticShape,
    index: usize,
    walls: &mut Vec<Wall>,
) -> Result<StaticShape, RigidError> {
    let bad = |field, reason| {
        Err(RigidError::InvalidStatic {
            index,
            field,
            reason,
        })
    };
    match *shape {
        StaticShape::Plane { normal, offset } => {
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
            let (n, offset) = (normal / len, offset / len);
            walls.push(Wall::Plane { n, offset });
            Ok(StaticShape::Plane { normal: n, offset })
        }
        StaticShape::BoxInside(b) | StaticShape::BoxOutside(b) => {
            if !(vsim_math::is_finite_vec(b.min) && vsim_math::is_finite_vec(b.max)) {
                return bad("aabb", "corners must be finite");
            }
            if !b.min.cmplt(b.max).all() {
                return bad("aabb", "min must be < max on every axis");
            }
            if matches!(shape, StaticShape::BoxInside(_)) {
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
            } else {
                walls.push(Wall::Solid(b));
            }
            Ok(*shape)
        }
    }
}

/// Unit normal (from the wall into the free side) and signed gap `distance - r` of a sphere of
/// radius `r` centred at `x`.
///
/// Plane: `(n, n·x - offset - r)`. Solid box: outside, `n = (x - p)/|x - p|` with `p` the
/// closest box point and gap `|x - p| - r`; centre inside, the face of least depth gives `n`
/// and the gap is `-(depth + r)`.
#[inline]
pub(crate) fn wall_contact(wall: &Wall, x: Vec3, r: Real) -> (Vec3, Real) {
    match *wall {
        Wall::Plane { n, offset } => (n, n.dot(x) - offset - r),
        Wall::Solid(b) => {
            let p = b.closest_point(x);
            let d = x - p;
            let dist2 = d.length_squared();
            if dist2 > 0.0 {
                let dist = dist2.sqrt();
                return (d / dist, dist - r);
            }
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
    }
}
