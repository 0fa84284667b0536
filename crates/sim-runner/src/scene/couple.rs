//! `[[couple]]`: joints between systems. Today: a rope's last particle attached to a rigid
//! sphere by one more SPOOK distance row (a ball on a rope), solved with the rope's links.

use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Vec3;

/// One `[[couple]]` entry as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupleSection {
    /// Index of the `[[ropes]]` entry (from 0) whose last particle is attached.
    pub rope: u64,
    /// Index of the rigid sphere (from 0, in `[rigid]`'s order: listed spheres, then each
    /// `random` block's) it is attached to.
    pub rigid: u64,
    /// The attachment point in the sphere's own frame, relative to its centre, m; default the
    /// centre. At most the radius from the centre.
    pub point: Option<Fixed<3>>,
}

/// A validated coupling: rope `rope`'s last particle joined to the point `point` (body frame)
/// of rigid sphere `rigid`; the link's rest length is their distance at load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupling {
    /// Index into [`crate::Scene::ropes`].
    pub rope: usize,
    /// Index of the rigid sphere.
    pub rigid: usize,
    /// Attachment point in the sphere's frame, relative to its centre, m.
    pub point: Vec3,
}

impl CoupleSection {
    /// Checks the indices against the scene's ropes and rigid spheres (radii `radii`).
    pub(super) fn validate(
        &self,
        i: usize,
        ropes: usize,
        radii: Option<&[f64]>,
    ) -> Check<Coupling> {
        let f = |name: &str| format!("couple[{i}].{name}");
        if self.rope >= ropes as u64 {
            return invalid(
                f("rope"),
                format!(
                    "no rope {} (the scene has {ropes} [[ropes]] entries)",
                    self.rope
                ),
            );
        }
        let Some(radii) = radii else {
            return invalid(f("rigid"), "the scene has no [rigid] spheres to attach to");
        };
        if self.rigid >= radii.len() as u64 {
            return invalid(
                f("rigid"),
                format!(
                    "no rigid sphere {} (the scene has {})",
                    self.rigid,
                    radii.len()
                ),
            );
        }
        let point = match &self.point {
            Some(p) => validate::finite_vec(&f("point"), p.0)?,
            None => Vec3::ZERO,
        };
        let r = radii[self.rigid as usize];
        if point.length() > r * (1.0 + 1e-12) {
            return invalid(
                f("point"),
                format!(
                    "{} m from the centre is outside the sphere (radius {r} m)",
                    point.length()
                ),
            );
        }
        Ok(Coupling {
            rope: self.rope as usize,
            rigid: self.rigid as usize,
            point,
        })
    }
}
