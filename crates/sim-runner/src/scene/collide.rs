//! `[[collide]]`: particles of a cloth or a rope colliding with the rigid spheres, two-way
//! (docs/physics.md#particle-sphere-contact).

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
    /// The sphere system they collide with: `"rigid"` (the only one today; default).
    pub spheres: Option<String>,
    /// The particles' collision radius (half the cloth's or rope's thickness), m; default 0.
    pub radius: Option<Real>,
    /// Coulomb friction coefficient of the particle–sphere contacts; default 0.5.
    pub friction: Option<Real>,
}

/// Whose particles a [`Collision`] moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollidingParticles {
    /// The `[cloth]`'s particles.
    Cloth,
    /// The particles of rope `i` (index into [`crate::Scene::ropes`]).
    Rope(usize),
}

/// A validated `[[collide]]` entry: the particles of one cloth or rope against every rigid
/// sphere, contact rows with normal and friction solved through the contact solver, the
/// impulse applied to both sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Whose particles.
    pub particles: CollidingParticles,
    /// The particles' collision radius, m.
    pub radius: Real,
    /// Coulomb friction coefficient.
    pub friction: Real,
}

impl CollideSection {
    /// Checks the entry against the scene's systems: a cloth, `ropes` ropes, rigid spheres.
    pub(super) fn validate(
        &self,
        i: usize,
        cloth: bool,
        ropes: usize,
        rigid: bool,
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
        match self.spheres.as_deref() {
            None | Some("rigid") => {}
            Some(other) => {
                return invalid(
                    f("spheres"),
                    format!("unknown `{other}`: only \"rigid\" (the [rigid] spheres) today"),
                );
            }
        }
        if !rigid {
            return invalid(
                f("spheres"),
                "the scene has no [rigid] spheres to collide with",
            );
        }
        let radius = validate::non_negative(&f("radius"), self.radius.unwrap_or(0.0))?;
        if radius > 1e6 {
            return invalid(f("radius"), format!("{radius} m exceeds the 1e6 m limit"));
        }
        let friction = validate::in_range(&f("friction"), self.friction.unwrap_or(0.5), 0.0, 1e3)?;
        Ok(Collision {
            particles,
            radius,
            friction,
        })
    }
}
