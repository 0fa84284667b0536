//! `[rigid]`: rigid spheres with SPOOK contact constraints solved by projected Gauss–Seidel
//! (`vsim-rigid`'s contact module). Spheres are given as in `[particles]`.

use super::particles::{OctreeSection, ParticlesSection, RandomSpheres, SphereEntry};
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Real;
use vsim_rigid::SphereDesc;
use vsim_rigid::contact::RigidConfig;

/// `[rigid]` as written. Solver defaults are the best method measured (warm start, the exact
/// chain solve on chain islands, 20 sweeps); `iterations = 100, warm_start = false,
/// direct_chains = false` is the report's plain projected Gauss–Seidel.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidSection {
    /// `[rigid.accuracy]`: the rigid spheres' budgets, overriding `[accuracy]` field by field.
    #[serde(default)]
    pub accuracy: Option<super::AccuracySection>,
    /// `[[rigid.spheres]]`: spheres given one by one (fields as `[[particles.spheres]]`).
    #[serde(default)]
    pub spheres: Vec<SphereEntry>,
    /// `[[rigid.random]]`: generated blocks (fields as `[[particles.random]]`).
    #[serde(default)]
    pub random: Vec<RandomSpheres>,
    /// `[rigid.octree]`: broad-phase settings.
    pub octree: Option<OctreeSection>,
    /// Integrate rotation (inertia 2/5 m r^2; friction makes spheres roll); default false.
    #[serde(default)]
    pub rotation: bool,
    /// Gauss–Seidel sweeps per solve; default 20.
    pub iterations: Option<u32>,
    /// Substeps per step; default 1.
    pub substeps: Option<u32>,
    /// Warm-start the impulses from the previous step's contacts; default true.
    pub warm_start: Option<bool>,
    /// How each contact island is solved: `"auto"` (default: per island by shape, size and
    /// mass ratio), `"pgs"` (projected Gauss–Seidel; chains exactly with `direct_chains`),
    /// `"direct"` (every island's normal rows exactly, friction by Gauss–Seidel around them).
    pub solver: Option<String>,
    /// With `solver = "pgs"`: solve the normal rows of chain-shaped islands exactly; default
    /// true.
    pub direct_chains: Option<bool>,
    /// SPOOK relaxation in steps of `dt` (a time, `tau = d dt`, whatever `substeps`); default
    /// 2 (`DEFAULT_RELAXATION`).
    pub relaxation: Option<Real>,
    /// SPOOK relaxation time, s (instead of `relaxation`).
    pub relaxation_time: Option<Real>,
    /// Contact compliance, m/N; default 0.
    pub compliance: Option<Real>,
    /// Approach speed above which restitution applies, m/s; default 1.
    pub restitution_threshold: Option<Real>,
}

/// Validated rigid input.
#[derive(Clone, Debug)]
pub struct Rigid {
    /// Every sphere, listed ones first.
    pub spheres: Vec<SphereDesc>,
    /// Index of the first sphere of each `random` block.
    pub block_starts: Vec<usize>,
    /// Solver settings (gravity set by the world).
    pub config: RigidConfig,
    /// `[rigid.accuracy]` (empty when absent).
    pub accuracy: super::Accuracy,
}

/// The contacts' SPOOK relaxation when the scene gives none, steps of `dt` (`tau = 2 dt`).
pub const DEFAULT_RELAXATION: Real = 2.0;

impl RigidSection {
    pub(super) fn validate(self, dt: Real) -> Check<Rigid> {
        let accuracy = self
            .accuracy
            .map(|a| a.validate("rigid.accuracy"))
            .transpose()?
            .unwrap_or_default();
        let mut config = RigidConfig {
            rotation: self.rotation,
            ..RigidConfig::default()
        };
        if let Some(n) = self.iterations {
            if n == 0 || n > 100_000 {
                return invalid(
                    "rigid.iterations",
                    format!("must be in 1..=100000 (got {n})"),
                );
            }
            config.iterations = n;
        }
        if let Some(n) = self.substeps {
            if n == 0 || n > 1000 {
                return invalid("rigid.substeps", format!("must be in 1..=1000 (got {n})"));
            }
            config.substeps = n;
        }
        if let Some(b) = self.warm_start {
            config.warm_start = b;
        }
        if let Some(m) = &self.solver {
            config.solver = match m.as_str() {
                "auto" => vsim_rigid::ContactMethod::Auto,
                "pgs" => vsim_rigid::ContactMethod::Pgs,
                "direct" => vsim_rigid::ContactMethod::Direct,
                other => {
                    return invalid(
                        "rigid.solver",
                        format!(
                            "unknown solver `{other}`, expected one of `auto`, `pgs`, `direct`"
                        ),
                    );
                }
            };
        }
        if let Some(b) = self.direct_chains {
            config.direct_chains = b;
        }
        config.relaxation = validate::relaxation(
            "rigid",
            self.relaxation,
            self.relaxation_time,
            dt,
            DEFAULT_RELAXATION,
        )?;
        if let Some(c) = self.compliance {
            config.compliance = validate::non_negative("rigid.compliance", c)?;
        }
        if let Some(t) = self.restitution_threshold {
            config.restitution_threshold =
                validate::non_negative("rigid.restitution_threshold", t)?;
        }
        let p = ParticlesSection {
            spheres: self.spheres,
            random: self.random,
            octree: self.octree,
        }
        .validate_as("rigid")?;
        config.octree = p.octree;
        Ok(Rigid {
            spheres: p.spheres,
            block_starts: p.block_starts,
            config,
            accuracy,
        })
    }
}
