//! `[obstacles]`: static planes, boxes and spheres, shared by every system of a scene.

use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::{Aabb, Real, Vec3};

/// `[obstacles]` as written.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstaclesSection {
    /// `[[obstacles.planes]]`.
    #[serde(default)]
    pub planes: Vec<PlaneDesc>,
    /// `[[obstacles.boxes]]`.
    #[serde(default)]
    pub boxes: Vec<BoxDesc>,
    /// `[[obstacles.spheres]]`.
    #[serde(default)]
    pub spheres: Vec<SphereObstacleDesc>,
}

/// A static plane `normal · x = offset`; the free side is `normal · x >= offset`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneDesc {
    /// Normal (any nonzero length; normalised), pointing to the free side.
    pub normal: Fixed<3>,
    /// Offset along the normal, in metres.
    #[serde(default)]
    pub offset: Real,
}

/// Whether bodies are kept inside a box or outside it.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum BoxKind {
    /// The box's inside is the free space: its faces are walls.
    Walls,
    /// The box is a solid obstacle.
    Solid,
}

/// A static axis-aligned box.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxDesc {
    /// Smallest corner, m.
    pub min: Fixed<3>,
    /// Largest corner, m.
    pub max: Fixed<3>,
    /// `"walls"` or `"solid"`.
    pub kind: BoxKind,
}

/// A static solid sphere.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereObstacleDesc {
    /// Centre, m.
    pub centre: Fixed<3>,
    /// Radius, m.
    pub radius: Real,
}

/// Validated static geometry.
#[derive(Clone, Debug, Default)]
pub struct Obstacles {
    /// Planes as (unit normal, offset).
    pub planes: Vec<(Vec3, Real)>,
    /// Boxes and their kind.
    pub boxes: Vec<(Aabb, BoxKind)>,
    /// Solid spheres.
    pub spheres: Vec<vsim_math::Sphere>,
}

impl ObstaclesSection {
    pub(super) fn validate(self) -> Check<Obstacles> {
        let mut out = Obstacles::default();
        for (i, p) in self.planes.iter().enumerate() {
            let f = format!("obstacles.planes[{i}]");
            let n = validate::finite_vec(&format!("{f}.normal"), p.normal.0)?;
            // Normalise without overflow or underflow: scale by the largest component first,
            // so a normal of 1e200 (whose squared length overflows) is still a direction.
            let scale = n.abs().max_element();
            if scale == 0.0 {
                return invalid(format!("{f}.normal"), "must be a nonzero vector");
            }
            let len = scale * (n / scale).length();
            let offset = validate::finite(&format!("{f}.offset"), p.offset)?;
            let unit_offset = offset / scale / (n / scale).length();
            if !unit_offset.is_finite() {
                return invalid(
                    format!("{f}.offset"),
                    format!(
                        "offset / |normal| = {} / {} overflows; the plane's distance from the origin must be a finite number",
                        validate::num(offset),
                        validate::num(len)
                    ),
                );
            }
            out.planes.push(((n / scale).normalize(), unit_offset));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            let f = format!("obstacles.boxes[{i}]");
            let min = validate::finite_vec(&format!("{f}.min"), b.min.0)?;
            let max = validate::finite_vec(&format!("{f}.max"), b.max.0)?;
            for axis in 0..3 {
                if min[axis] >= max[axis] {
                    return invalid(
                        format!("{f}.max[{axis}]"),
                        format!(
                            "must be greater than min[{axis}] = {} (got {})",
                            min[axis], max[axis]
                        ),
                    );
                }
            }
            if !vsim_math::is_finite_vec(max - min) {
                return invalid(
                    format!("{f}.max"),
                    format!(
                        "the box's size max - min overflows (min {}, max {}); corners must be closer than the float range",
                        validate::vec(min),
                        validate::vec(max)
                    ),
                );
            }
            out.boxes.push((Aabb::new(min, max), b.kind));
        }
        for (i, s) in self.spheres.iter().enumerate() {
            let f = format!("obstacles.spheres[{i}]");
            let c = validate::finite_vec(&format!("{f}.centre"), s.centre.0)?;
            let r = validate::positive(&format!("{f}.radius"), s.radius)?;
            out.spheres.push(vsim_math::Sphere::new(c, r));
        }
        Ok(out)
    }
}
