//! `[springs]`: a general mass–spring system (`vsim-springs`), particles and springs by index.

use super::cloth::integrator;
use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use std::collections::BTreeMap;
use vsim_math::Real;
use vsim_springs::{Particle, Spring, SystemConfig};

/// Largest number of particles or springs in `[springs]`; checked before anything is allocated.
pub const MAX_SPRING_ITEMS: usize = 4_000_000;

/// `[springs]` as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringsSection {
    /// An [`vsim_springs::Integrator`] name: `"explicit_euler"`, `"symplectic_euler"` (default),
    /// `"implicit_euler"`, `"verlet"` or `"bdf2"`.
    #[serde(default = "d_integrator")]
    pub integrator: String,
    /// Per-particle damping `c` of the force `-c v`, N·s/m; default 0.
    #[serde(default)]
    pub damping: Real,
    /// `[[springs.particles]]`.
    #[serde(default)]
    pub particles: Vec<SpringParticle>,
    /// `[[springs.links]]`.
    #[serde(default)]
    pub links: Vec<SpringLink>,
    /// `[springs.accuracy]`: overrides `[accuracy]` field by field for this system.
    pub accuracy: Option<super::AccuracySection>,
}

fn d_integrator() -> String {
    "symplectic_euler".into()
}

/// One particle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringParticle {
    /// Position at t = 0, m.
    pub position: Fixed<3>,
    /// Velocity at t = 0, m/s; default 0.
    #[serde(default)]
    pub velocity: Fixed<3>,
    /// Mass, kg.
    pub mass: Real,
    /// A pinned particle never moves; default false.
    #[serde(default)]
    pub pinned: bool,
}

/// One spring between particles `a` and `b` (indices into `[[springs.particles]]`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringLink {
    /// First particle's index.
    pub a: u64,
    /// Second particle's index.
    pub b: u64,
    /// Stiffness `k`, N/m.
    pub stiffness: Real,
    /// Rest length, m; default: the initial distance.
    pub rest_length: Option<Real>,
    /// Damping along the spring, N·s/m; default 0.
    #[serde(default)]
    pub damping: Real,
}

/// Validated input of a general spring system.
#[derive(Clone, Debug)]
pub struct Springs {
    /// The particles.
    pub particles: Vec<Particle>,
    /// The springs.
    pub springs: Vec<Spring>,
    /// Integrator and damping (gravity set by the world).
    pub config: SystemConfig,
    /// `[springs.accuracy]` (empty when absent), before merging with `[accuracy]`.
    pub accuracy: super::Accuracy,
}

impl SpringsSection {
    pub(super) fn validate(self) -> Check<Springs> {
        if self.particles.len() > MAX_SPRING_ITEMS {
            return invalid(
                "springs.particles",
                format!(
                    "{} particles exceed the limit of {MAX_SPRING_ITEMS}",
                    self.particles.len()
                ),
            );
        }
        if self.links.len() > MAX_SPRING_ITEMS {
            return invalid(
                "springs.links",
                format!(
                    "{} springs exceed the limit of {MAX_SPRING_ITEMS}",
                    self.links.len()
                ),
            );
        }
        if self.particles.is_empty() {
            return invalid("springs", "holds no particle: add [[springs.particles]]");
        }
        let mut config = SystemConfig {
            integrator: integrator("springs.integrator", &self.integrator)?,
            ..SystemConfig::default()
        };
        config.damping = validate::non_negative("springs.damping", self.damping)?;
        let mut particles = Vec::with_capacity(self.particles.len());
        for (i, p) in self.particles.iter().enumerate() {
            let f = format!("springs.particles[{i}]");
            particles.push(Particle {
                position: validate::finite_vec(&format!("{f}.position"), p.position.0)?,
                velocity: validate::finite_vec(&format!("{f}.velocity"), p.velocity.0)?,
                mass: validate::positive(&format!("{f}.mass"), p.mass)?,
                pinned: p.pinned,
            });
        }
        let n = particles.len() as u64;
        let mut seen: BTreeMap<(u64, u64), usize> = BTreeMap::new();
        let mut springs = Vec::with_capacity(self.links.len());
        for (i, s) in self.links.iter().enumerate() {
            let f = format!("springs.links[{i}]");
            for (name, idx) in [("a", s.a), ("b", s.b)] {
                if idx >= n {
                    return invalid(
                        format!("{f}.{name}"),
                        format!("particle {idx} is out of range (there are {n} particles)"),
                    );
                }
            }
            if s.a == s.b {
                return invalid(
                    format!("{f}.b"),
                    format!("joins particle {} to itself", s.a),
                );
            }
            let key = (s.a.min(s.b), s.a.max(s.b));
            if let Some(first) = seen.insert(key, i) {
                return invalid(
                    format!("{f}.b"),
                    format!(
                        "duplicates springs.links[{first}] (particles {} and {})",
                        key.0, key.1
                    ),
                );
            }
            let (pa, pb) = (
                particles[s.a as usize].position,
                particles[s.b as usize].position,
            );
            let rest_length = match s.rest_length {
                Some(l) => validate::positive(&format!("{f}.rest_length"), l)?,
                None => {
                    let l = pa.distance(pb);
                    if !l.is_finite() {
                        return invalid(
                            format!("{f}.b"),
                            format!(
                                "the distance between particles {} and {} overflows (positions {} and {}); give rest_length or bring them closer",
                                s.a,
                                s.b,
                                validate::vec(pa),
                                validate::vec(pb)
                            ),
                        );
                    }
                    if l <= 0.0 {
                        return invalid(
                            format!("{f}.b"),
                            "the two particles start at the same point; give rest_length",
                        );
                    }
                    l
                }
            };
            springs.push(Spring {
                a: s.a as u32,
                b: s.b as u32,
                rest_length,
                stiffness: validate::non_negative(&format!("{f}.stiffness"), s.stiffness)?,
                damping: validate::non_negative(&format!("{f}.damping"), s.damping)?,
            });
        }
        let accuracy = self
            .accuracy
            .map(|a| a.validate("springs.accuracy"))
            .transpose()?
            .unwrap_or_default();
        Ok(Springs {
            particles,
            springs,
            config,
            accuracy,
        })
    }
}
