//! `[[collide]]`: particles of a cloth or a rope colliding with the rigid spheres or the
//! particle system's spheres, two-way (docs/physics.md#particle-sphere-contact).

use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Real;

/// One `[[collide]]` entry as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollideSection {
    /// Whose particles collide: `"cloth"` or `"rope"`.
    pub particles: String,
    /// With `particles = "rope"`: the index of the `[[ropes]]` entry, from 0.
    pub rope: Option<u64>,
    /// The sphere system they collide with: `"rigid"` (the `[rigid]` spheres; default) or
    /// `"particles"` (the `[particles]` spheres).
    pub spheres: Option<String>,
    /// The particles' collision radius (half the cloth's or rope's thickness), m; default 0.
    pub radius: Option<Real>,
    /// Coulomb friction coefficient of the particle–sphere contacts; default 0.5.
    pub friction: Option<Real>,
    /// Whether the cloth's triangles or the rope's links collide too (a sheet or tube of
    /// half-thickness `radius`), not only its particles; default true.
    pub surface: Option<bool>,
}

/// Whose particles a [`Collision`] moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollidingParticles {
    /// The `[cloth]`'s particles.
    Cloth,
    /// The particles of rope `i` (index into [`crate::Scene::ropes`]).
    Rope(usize),
}

/// Which sphere system a [`Collision`]'s particles meet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SphereSet {
    /// The `[rigid]` spheres (SPOOK contacts, optional rotation).
    Rigid,
    /// The `[particles]` spheres (impulses with exact free flight, no rotation).
    Particles,
}

/// A validated `[[collide]]` entry: the particles of one cloth or rope against every sphere of
/// one sphere system, contact rows with normal and friction solved through the contact
/// solver, the impulse applied to both sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Whose particles.
    pub particles: CollidingParticles,
    /// Which spheres.
    pub spheres: SphereSet,
    /// The particles' collision radius, m.
    pub radius: Real,
    /// Coulomb friction coefficient.
    pub friction: Real,
    /// Whether the triangles (cloth) or links (rope) between the particles collide too.
    pub surface: bool,
}

impl CollideSection {
    /// Checks the entry against the scene's systems: a cloth, `ropes` ropes, rigid spheres,
    /// particle-system spheres.
    pub(super) fn validate(
        &self,
        i: usize,
        cloth: bool,
        ropes: usize,
        rigid: bool,
        particle_spheres: bool,
    ) -> Check<Collision> {
        let f = |name: &str| format!("collide[{i}].{name}");
        let particles = match (self.particles.as_str(), self.rope) {
            ("cloth", None) if cloth => CollidingParticles::Cloth,
            ("cloth", None) => return invalid(f("particles"), "the scene has no [cloth]"),
            ("cloth", Some(_)) => {
                return invalid(f("rope"), "only with particles = \"rope\"");
            }
            ("rope", None) => {
                return invalid(
                    f("rope"),
                    "required with particles = \"rope\": the index of the [[ropes]] entry",
                );
            }
            ("rope", Some(r)) if r < ropes as u64 => CollidingParticles::Rope(r as usize),
            ("rope", Some(r)) => {
                return invalid(
                    f("rope"),
                    format!("no rope {r} (the scene has {ropes} [[ropes]] entries)"),
                );
            }
            (other, _) => {
                return invalid(
                    f("particles"),
                    format!("unknown `{other}`: \"cloth\" or \"rope\""),
                );
            }
        };
        let spheres = match self.spheres.as_deref() {
            None | Some("rigid") => SphereSet::Rigid,
            Some("particles") => SphereSet::Particles,
            Some(other) => {
                return invalid(
                    f("spheres"),
                    format!(
                        "unknown `{other}`: \"rigid\" (the [rigid] spheres) or \"particles\" (the [particles] spheres)"
                    ),
                );
            }
        };
        match spheres {
            SphereSet::Rigid if !rigid => {
                return invalid(
                    f("spheres"),
                    "the scene has no [rigid] spheres to collide with",
                );
            }
            SphereSet::Particles if !particle_spheres => {
                return invalid(
                    f("spheres"),
                    "the scene has no [particles] spheres to collide with",
                );
            }
            _ => {}
        }
        let radius = validate::non_negative(&f("radius"), self.radius.unwrap_or(0.0))?;
        if radius > 1e6 {
            return invalid(f("radius"), format!("{radius} m exceeds the 1e6 m limit"));
        }
        let friction = validate::in_range(&f("friction"), self.friction.unwrap_or(0.5), 0.0, 1e3)?;
        Ok(Collision {
            particles,
            spheres,
            radius,
            friction,
            surface: self.surface.unwrap_or(true),
        })
    }
}
