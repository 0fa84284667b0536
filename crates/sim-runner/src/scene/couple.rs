//! `[[couple]]`: joints between systems. Today: a rope's end particle (its last, or its first
//! with `end = "first"`) attached to a rigid sphere or a particle-system sphere by one more
//! SPOOK distance row (a ball on a rope; both ends: a chain between two balls), solved with the
//! rope's links in one solve.

use super::SphereSet;
use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Vec3;
use vsim_spook_solver::RopeEnd;

/// `end` as written: which end of the rope is attached.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum EndName {
    /// The rope's first particle (`start`).
    First,
    /// The rope's last particle (`end`), the default.
    Last,
}

/// One `[[couple]]` entry as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupleSection {
    /// Index of the `[[ropes]]` entry (from 0) whose end particle is attached.
    pub rope: u64,
    /// Which end: `"last"` (default) or `"first"`.
    pub end: Option<EndName>,
    /// Index of the rigid sphere (from 0, in `[rigid]`'s order: listed spheres, then each
    /// `random` block's) it is attached to; exactly one of `rigid` and `particles`.
    pub rigid: Option<u64>,
    /// Index of the `[particles]` sphere (from 0, in `[particles]`' order) it is attached to.
    pub particles: Option<u64>,
    /// The attachment point in the sphere's own frame, relative to its centre, m; default the
    /// centre. At most the radius from the centre.
    pub point: Option<Fixed<3>>,
}

/// A validated coupling: rope `rope`'s particle at `end` joined to the point `point` (body frame)
/// of sphere `sphere` of the sphere system `spheres`; the link's rest length is their
/// distance at load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupling {
    /// Index into [`crate::Scene::ropes`].
    pub rope: usize,
    /// Which end of the rope.
    pub end: RopeEnd,
    /// The sphere system: `[rigid]` or `[particles]`.
    pub spheres: SphereSet,
    /// Index of the sphere in its system.
    pub sphere: usize,
    /// Attachment point in the sphere's frame, relative to its centre, m.
    pub point: Vec3,
}

impl CoupleSection {
    /// Checks the indices against the scene's ropes, rigid spheres (radii `rigid`) and
    /// particle-system spheres (radii `particles`).
    pub(super) fn validate(
        &self,
        i: usize,
        ropes: usize,
        rigid: Option<&[f64]>,
        particles: Option<&[f64]>,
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
        let (spheres, field, index, radii, section) = match (self.rigid, self.particles) {
            (Some(k), None) => (SphereSet::Rigid, "rigid", k, rigid, "[rigid]"),
            (None, Some(k)) => (
                SphereSet::Particles,
                "particles",
                k,
                particles,
                "[particles]",
            ),
            (Some(_), Some(_)) => {
                return invalid(
                    f("particles"),
                    "give either `rigid` or `particles`, not both (one sphere per rope end)",
                );
            }
            (None, None) => {
                return invalid(
                    f("rigid"),
                    "required: the index of the sphere (`rigid = i` or `particles = i`)",
                );
            }
        };
        let Some(radii) = radii else {
            return invalid(
                f(field),
                format!("the scene has no {section} spheres to attach to"),
            );
        };
        if index >= radii.len() as u64 {
            return invalid(
                f(field),
                format!("no {field} sphere {index} (the scene has {})", radii.len()),
            );
        }
        let point = match &self.point {
            Some(p) => validate::finite_vec(&f("point"), p.0)?,
            None => Vec3::ZERO,
        };
        if spheres == SphereSet::Particles && point != Vec3::ZERO {
            return invalid(
                f("point"),
                "a [particles] sphere does not rotate (the particle system has no angular state), so a joint holds it only at its centre: leave `point` out, or hang the rope on a [rigid] sphere",
            );
        }
        let r = radii[index as usize];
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
            end: match self.end {
                Some(EndName::First) => RopeEnd::First,
                Some(EndName::Last) | None => RopeEnd::Last,
            },
            spheres,
            sphere: index as usize,
            point,
        })
    }
}
