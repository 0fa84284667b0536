//! `[particles]`: spheres listed one by one and spheres generated from a seed.

use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::{Real, SplitMix64, Vec3};
use vsim_octree::OctreeConfig;
use vsim_rigid::SphereDesc;

/// Largest number of spheres a scene may hold; checked before anything is allocated.
pub const MAX_SPHERES: u64 = 10_000_000;

/// `[particles]` as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    /// `[[particles.spheres]]`: spheres given one by one.
    #[serde(default)]
    pub spheres: Vec<SphereEntry>,
    /// `[[particles.random]]`: blocks of spheres generated from a seed.
    #[serde(default)]
    pub random: Vec<RandomSpheres>,
    /// `[particles.octree]`: broad-phase settings.
    pub octree: Option<OctreeSection>,
}

/// One sphere.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereEntry {
    /// Centre at t = 0, m.
    pub position: Fixed<3>,
    /// Velocity at t = 0, m/s; default 0.
    #[serde(default)]
    pub velocity: Fixed<3>,
    /// Mass, kg, > 0.
    pub mass: Real,
    /// Radius, m, > 0.
    pub radius: Real,
    /// Coefficient of restitution in [0, 1]; default 0.5.
    #[serde(default = "default_restitution")]
    pub restitution: Real,
    /// Coulomb friction coefficient, >= 0; default 0.3.
    #[serde(default = "default_friction")]
    pub friction: Real,
}

/// A block of `count` spheres with radii uniform in `radius = [lo, hi]`, placed without overlap
/// on a jittered lattice inside the box `min..max` (lowest layer first), from `seed`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSpheres {
    /// Number of spheres.
    pub count: u64,
    /// Seed of the SplitMix64 generator.
    #[serde(default)]
    pub seed: u64,
    /// Smallest corner of the region the spheres are placed in, m.
    pub min: Fixed<3>,
    /// Largest corner of that region, m.
    pub max: Fixed<3>,
    /// Radius range `[lo, hi]`, m, `0 < lo <= hi`.
    pub radius: Fixed<2>,
    /// Mass of every sphere, kg.
    pub mass: Real,
    /// Speed of each sphere in a random direction, m/s; default 0.
    #[serde(default)]
    pub speed: Real,
    /// Velocity added to every sphere, m/s; default 0.
    #[serde(default)]
    pub velocity: Fixed<3>,
    /// Coefficient of restitution in [0, 1]; default 0.5.
    #[serde(default = "default_restitution")]
    pub restitution: Real,
    /// Coulomb friction coefficient, >= 0; default 0.3.
    #[serde(default = "default_friction")]
    pub friction: Real,
}

/// `[particles.octree]`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OctreeSection {
    /// A node splits into eight when it holds more than this many spheres.
    pub split_threshold: Option<u64>,
    /// Depth limit of the tree.
    pub max_depth: Option<u32>,
}

fn default_restitution() -> Real {
    0.5
}

fn default_friction() -> Real {
    0.3
}

/// Validated particle-system input.
#[derive(Clone, Debug)]
pub struct Particles {
    /// Every sphere, listed ones first, then each random block in order.
    pub spheres: Vec<SphereDesc>,
    /// Broad-phase settings.
    pub octree: OctreeConfig,
    /// Index of the first sphere of each `random` block (the listed ones come before).
    pub block_starts: Vec<usize>,
}

impl Particles {
    /// The field that sphere `i` comes from, under `section` (`particles.spheres[3]`,
    /// `rigid.random[1]`).
    #[must_use]
    pub fn field_of(&self, section: &str, i: usize) -> String {
        field_of(section, &self.block_starts, i)
    }
}

/// The field that sphere `i` comes from, given the first index of each random block.
#[must_use]
pub fn field_of(section: &str, block_starts: &[usize], i: usize) -> String {
    match block_starts.iter().rposition(|&start| start <= i) {
        Some(k) => format!("{section}.random[{k}]"),
        None => format!("{section}.spheres[{i}]"),
    }
}

impl ParticlesSection {
    pub(super) fn validate(self) -> Check<Particles> {
        self.validate_as("particles")
    }

    /// Validates the section as if it stood under `[section]` (field paths name that section).
    pub(super) fn validate_as(self, section: &str) -> Check<Particles> {
        let mut total = self.spheres.len() as u64;
        for (i, b) in self.random.iter().enumerate() {
            validate::count(
                &format!("{section}.random[{i}].count"),
                b.count,
                MAX_SPHERES,
            )?;
            total = total.saturating_add(b.count);
            if total > MAX_SPHERES {
                return invalid(
                    format!("{section}.random[{i}].count"),
                    format!("the scene would hold {total} spheres; the limit is {MAX_SPHERES}"),
                );
            }
        }
        if total == 0 {
            return invalid(
                section,
                format!("holds no sphere: add [[{section}.spheres]] or [[{section}.random]]"),
            );
        }
        let mut spheres = Vec::with_capacity(usize::try_from(total).unwrap_or(0));
        for (i, s) in self.spheres.iter().enumerate() {
            let f = format!("{section}.spheres[{i}]");
            spheres.push(SphereDesc {
                position: validate::finite_vec(&format!("{f}.position"), s.position.0)?,
                velocity: validate::finite_vec(&format!("{f}.velocity"), s.velocity.0)?,
                mass: validate::positive(&format!("{f}.mass"), s.mass)?,
                radius: validate::radius(&format!("{f}.radius"), s.radius)?,
                restitution: validate::in_range(
                    &format!("{f}.restitution"),
                    s.restitution,
                    0.0,
                    1.0,
                )?,
                friction: validate::non_negative(&format!("{f}.friction"), s.friction)?,
            });
        }
        let mut block_starts = Vec::with_capacity(self.random.len());
        for (i, b) in self.random.iter().enumerate() {
            block_starts.push(spheres.len());
            b.generate(&format!("{section}.random[{i}]"), &mut spheres)?;
        }
        let mut octree = OctreeConfig::default();
        if let Some(o) = self.octree {
            if let Some(t) = o.split_threshold {
                octree.split_threshold =
                    validate::count(&format!("{section}.octree.split_threshold"), t, 1 << 20)?;
            }
            if let Some(d) = o.max_depth {
                if d == 0 || d > 32 {
                    return invalid(
                        format!("{section}.octree.max_depth"),
                        format!("must be in 1..=32 (got {d})"),
                    );
                }
                octree.max_depth = d;
            }
        }
        Ok(Particles {
            spheres,
            octree,
            block_starts,
        })
    }
}

impl RandomSpheres {
    fn generate(&self, f: &str, out: &mut Vec<SphereDesc>) -> Check {
        let min = validate::finite_vec(&format!("{f}.min"), self.min.0)?;
        let max = validate::finite_vec(&format!("{f}.max"), self.max.0)?;
        let lo = validate::radius(&format!("{f}.radius[0]"), self.radius.0[0])?;
        let hi = validate::radius(&format!("{f}.radius[1]"), self.radius.0[1])?;
        if hi < lo {
            return invalid(
                format!("{f}.radius[1]"),
                format!("must be >= radius[0] = {lo} (got {hi})"),
            );
        }
        let mass = validate::positive(&format!("{f}.mass"), self.mass)?;
        let speed = validate::non_negative(&format!("{f}.speed"), self.speed)?;
        let velocity = validate::finite_vec(&format!("{f}.velocity"), self.velocity.0)?;
        let restitution =
            validate::in_range(&format!("{f}.restitution"), self.restitution, 0.0, 1.0)?;
        let friction = validate::non_negative(&format!("{f}.friction"), self.friction)?;
        // Jittered lattice: cells of side 2 hi, one sphere per cell, so no two overlap.
        let cell = 2.0 * hi;
        let extent = max - min;
        let cells = |axis: usize, name: &str| -> Check<u64> {
            let n = (extent[axis] / cell).floor();
            if n < 1.0 {
                return invalid(
                    format!("{f}.max[{axis}]"),
                    format!(
                        "the region is {:.6} m wide along {name}, less than one sphere of radius {hi}",
                        extent[axis]
                    ),
                );
            }
            Ok(n.min(1e7) as u64)
        };
        let (nx, ny, nz) = (cells(0, "x")?, cells(1, "y")?, cells(2, "z")?);
        let capacity = nx.saturating_mul(ny).saturating_mul(nz);
        if self.count > capacity {
            return invalid(
                format!("{f}.count"),
                format!(
                    "{} spheres of radius up to {hi} m do not fit in the region (room for {capacity})",
                    self.count
                ),
            );
        }
        let mut rng = SplitMix64::new(self.seed);
        let slack = |r: Real| (cell * 0.5 - r).max(0.0);
        for k in 0..self.count {
            let (ix, iz, iy) = (k % nx, (k / nx) % nz, k / (nx * nz));
            let radius = if hi > lo { rng.uniform(lo, hi) } else { lo };
            let s = slack(radius);
            let centre = min
                + Vec3::new(ix as Real + 0.5, iy as Real + 0.5, iz as Real + 0.5) * cell
                + rng.uniform_vec(Vec3::splat(-s), Vec3::splat(s));
            let dir = random_unit(&mut rng);
            out.push(SphereDesc {
                position: centre,
                velocity: velocity + dir * speed,
                mass,
                radius,
                restitution,
                friction,
            });
        }
        Ok(())
    }
}

/// A direction uniform on the unit sphere (Marsaglia's rejection method).
fn random_unit(rng: &mut SplitMix64) -> Vec3 {
    loop {
        let v = rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0));
        let l2 = v.length_squared();
        if l2 > 1e-6 && l2 <= 1.0 {
            return v / l2.sqrt();
        }
    }
}
