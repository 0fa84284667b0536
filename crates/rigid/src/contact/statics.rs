//! Static shapes as walls: the particle system's validation and wall form
//! (`particles/statics.rs`), shared so both systems see the same geometry.

pub(crate) use crate::particles::statics::{Wall, wall_contact};

use crate::{ParticleError, RigidError, StaticShape};

/// Validates `shape` (unit plane normal, `min < max` boxes), appends its walls (a `BoxInside`
/// becomes six planes) and returns it normalised.
pub(crate) fn push_walls(
    shape: &StaticShape,
    index: usize,
    walls: &mut Vec<Wall>,
) -> Result<StaticShape, RigidError> {
    let v = shape.validated(index).map_err(|e| match e {
        ParticleError::InvalidStatic {
            index,
            field,
            reason,
        } => RigidError::InvalidStatic {
            index,
            field,
            reason,
        },
        // `StaticShape::validated` returns only `InvalidStatic`.
        _ => RigidError::InvalidStatic {
            index,
            field: "shape",
            reason: "is invalid",
        },
    })?;
    v.push_walls(walls);
    Ok(v)
}
