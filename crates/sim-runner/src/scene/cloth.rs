//! `[cloth]`: a rectangular mass–spring grid (`vsim-springs`), its integrator and pins.

use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Real;
use vsim_springs::{ClothBuilder, Integrator, PinSet};

/// Largest number of cloth particles a scene may hold; checked before anything is allocated.
pub const MAX_CLOTH_PARTICLES: u64 = 4_000_000;

/// `[cloth]` as written. Defaults are the report's cloth (§2).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSection {
    /// Particles along the first grid direction; default 21.
    #[serde(default = "d21")]
    pub nu: u64,
    /// Particles along the second grid direction; default 21.
    #[serde(default = "d21")]
    pub nv: u64,
    /// Position of particle (0, 0), m; default `[0, 5, 0]`.
    #[serde(default = "d_origin")]
    pub origin: Fixed<3>,
    /// The grid's first side, from particle (0, 0) to (nu-1, 0), m; default `[2, 0, 0]`.
    #[serde(default = "d_u")]
    pub u_extent: Fixed<3>,
    /// The grid's second side, from particle (0, 0) to (0, nv-1), m; default `[0, 0, 4]`.
    #[serde(default = "d_v")]
    pub v_extent: Fixed<3>,
    /// Mass of each particle, kg; default 0.5.
    #[serde(default = "d_mass")]
    pub mass: Real,
    /// Structural spring stiffness `k`, N/m; default 0.5.
    #[serde(default = "d_k")]
    pub stiffness: Real,
    /// Shear spring stiffness, N/m; default: equal to `stiffness`; 0 leaves shear springs out.
    pub shear_stiffness: Option<Real>,
    /// Bend spring stiffness (springs skipping one particle), N/m; default: none.
    pub bend_stiffness: Option<Real>,
    /// Multiplies every stiffness (the report's "k × 30"); default 1.
    #[serde(default = "d_one")]
    pub stiffness_factor: Real,
    /// Damping along each spring, N·s/m; default 0.
    #[serde(default)]
    pub spring_damping: Real,
    /// Per-particle damping `c` of the force `-c v`, N·s/m; default 0.0125 (the report's
    /// "damping -0.0125").
    #[serde(default = "d_damping")]
    pub damping: Real,
    /// An [`Integrator`] name: `"explicit_euler"` (the report's), `"symplectic_euler"`,
    /// `"implicit_euler"`, `"verlet"` or `"bdf2"`; default `"explicit_euler"`.
    #[serde(default = "d_integrator")]
    pub integrator: String,
    /// `"none"`, `"two_corners"` or `"edge"`; default `"none"`.
    #[serde(default = "d_pins")]
    pub pins: String,
    /// Extra pinned particles by index `j * nu + i`.
    #[serde(default)]
    pub pin_indices: Vec<u64>,
    /// Friction coefficient of cloth–obstacle contacts; default 0.5.
    #[serde(default = "d_friction")]
    pub friction: Real,
    /// `[cloth.accuracy]`: the cloth's own budgets, overriding `[accuracy]` field by field.
    pub accuracy: Option<super::AccuracySection>,
}

fn d21() -> u64 {
    21
}
fn d_origin() -> Fixed<3> {
    Fixed([0.0, 5.0, 0.0])
}
fn d_u() -> Fixed<3> {
    Fixed([2.0, 0.0, 0.0])
}
fn d_v() -> Fixed<3> {
    Fixed([0.0, 0.0, 4.0])
}
fn d_mass() -> Real {
    0.5
}
fn d_k() -> Real {
    0.5
}
fn d_one() -> Real {
    1.0
}
fn d_damping() -> Real {
    0.0125
}
fn d_integrator() -> String {
    "explicit_euler".into()
}
fn d_pins() -> String {
    "none".into()
}
fn d_friction() -> Real {
    0.5
}

/// Validated cloth input: the builder (obstacles are added by the world).
#[derive(Clone, Debug)]
pub struct Cloth {
    /// The grid builder, gravity and obstacles not yet set.
    pub builder: ClothBuilder,
    /// Friction of cloth–obstacle contacts.
    pub friction: Real,
    /// `[cloth.accuracy]` (empty when absent), before merging with `[accuracy]`.
    pub accuracy: super::Accuracy,
}

/// The integrator named `name`, or the error listing the names.
pub fn integrator(field: &str, name: &str) -> Check<Integrator> {
    Integrator::ALL
        .into_iter()
        .find(|i| i.name() == name)
        .map_or_else(
            || {
                let names: Vec<_> = Integrator::ALL
                    .iter()
                    .map(|i| format!("`{}`", i.name()))
                    .collect();
                invalid(
                    field,
                    format!(
                        "unknown integrator `{name}`, expected one of {}",
                        names.join(", ")
                    ),
                )
            },
            Ok,
        )
}

impl ClothSection {
    pub(super) fn validate(self) -> Check<Cloth> {
        for (f, n) in [("cloth.nu", self.nu), ("cloth.nv", self.nv)] {
            if n < 2 {
                return invalid(f, format!("must be at least 2 (got {n})"));
            }
            if n > MAX_CLOTH_PARTICLES {
                return invalid(f, format!("{n} exceeds the limit of {MAX_CLOTH_PARTICLES}"));
            }
        }
        let count = self.nu.saturating_mul(self.nv);
        if count > MAX_CLOTH_PARTICLES {
            return invalid(
                "cloth.nv",
                format!(
                    "a {} × {} grid has {count} particles; the limit is {MAX_CLOTH_PARTICLES}",
                    self.nu, self.nv
                ),
            );
        }
        let origin = validate::finite_vec("cloth.origin", self.origin.0)?;
        let u = validate::finite_vec("cloth.u_extent", self.u_extent.0)?;
        let v = validate::finite_vec("cloth.v_extent", self.v_extent.0)?;
        for (field, e) in [("cloth.u_extent", u), ("cloth.v_extent", v)] {
            if !e.length().is_finite() {
                return invalid(
                    field,
                    format!(
                        "the length of {} overflows; the grid must be smaller than about 1e154 m",
                        validate::vec(e)
                    ),
                );
            }
        }
        if !vsim_math::is_finite_vec(origin + u + v) {
            return invalid(
                "cloth.origin",
                format!(
                    "origin + u_extent + v_extent overflows (origin {})",
                    validate::vec(origin)
                ),
            );
        }
        if u.cross(v).length() <= 1e-12 * (u.length() * v.length()).max(1e-300) {
            return invalid(
                "cloth.v_extent",
                "must not be parallel to u_extent (nor either be zero)",
            );
        }
        let mut b = ClothBuilder::grid(self.nu as u32, self.nv as u32, origin, u, v);
        b.particle_mass = validate::positive("cloth.mass", self.mass)?;
        let factor = validate::positive("cloth.stiffness_factor", self.stiffness_factor)?;
        b.structural_stiffness = validate::positive("cloth.stiffness", self.stiffness)? * factor;
        b.shear_stiffness = match self.shear_stiffness {
            None => Some(b.structural_stiffness),
            Some(k) if validate::non_negative("cloth.shear_stiffness", k)? == 0.0 => None,
            Some(k) => Some(k * factor),
        };
        b.bend_stiffness = match self.bend_stiffness {
            None => None,
            Some(k) if validate::non_negative("cloth.bend_stiffness", k)? == 0.0 => None,
            Some(k) => Some(k * factor),
        };
        b.spring_damping = validate::non_negative("cloth.spring_damping", self.spring_damping)?;
        b.config.damping = validate::non_negative("cloth.damping", self.damping)?;
        b.config.integrator = integrator("cloth.integrator", &self.integrator)?;
        let mut pins = match self.pins.as_str() {
            "none" => Vec::new(),
            "two_corners" => vec![0, self.nu - 1],
            "edge" => (0..self.nu).collect(),
            other => {
                return invalid(
                    "cloth.pins",
                    format!(
                        "unknown pin set `{other}`, expected one of `none`, `two_corners`, `edge`"
                    ),
                );
            }
        };
        for (i, &p) in self.pin_indices.iter().enumerate() {
            if p >= count {
                return invalid(
                    format!("cloth.pin_indices[{i}]"),
                    format!("particle {p} is out of range (the grid has {count} particles)"),
                );
            }
            pins.push(p);
        }
        b.pins = if pins.is_empty() {
            PinSet::None
        } else {
            PinSet::Indices(pins.into_iter().map(|p| p as u32).collect())
        };
        let friction = validate::non_negative("cloth.friction", self.friction)?;
        let accuracy = self
            .accuracy
            .map(|a| a.validate("cloth.accuracy"))
            .transpose()?
            .unwrap_or_default();
        Ok(Cloth {
            builder: b,
            friction,
            accuracy,
        })
    }
}
