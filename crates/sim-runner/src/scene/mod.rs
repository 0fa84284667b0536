//! Scene files: TOML read with serde, unknown fields rejected, every value range-checked, every
//! error located by file, line, column and field. See `docs/scenes.md` for the format.
//!
//! A scene names only the parts it uses (`[particles]`, `[[obstacles.planes]]`, …); the
//! [`crate::World`] built from it holds those systems and nothing else.

pub mod accuracy;
pub mod budget;
mod cloth;
mod collide;
mod couple;
mod fixed;
pub mod inspect;
pub mod location;
pub mod obstacles;
mod particles;
mod rigid;
mod rope;
mod springs;
pub mod validate;

pub use accuracy::{Accuracy, AccuracySection, PositionBudget};
pub use budget::{MemoryEstimate, MemoryLimit};
pub use cloth::{ClothSection, MAX_CLOTH_PARTICLES};
pub use collide::{CollideSection, CollidingParticles, Collision, SphereSet};
pub use couple::{CoupleSection, Coupling};
pub use obstacles::{BoxDesc, BoxKind, ObstaclesSection, PlaneDesc, SphereObstacleDesc};
pub use particles::{MAX_SPHERES, OctreeSection, ParticlesSection, RandomSpheres, SphereEntry};
pub use rigid::RigidSection;
pub use rope::{MAX_ROPE_PARTICLES, RopeSection};
pub use springs::{MAX_SPRING_ITEMS, SpringsSection};

use crate::error::SceneError;
use fixed::Fixed;
use location::{Document, format_path, line_col, parse_path};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use validate::{Check, Invalid, invalid, positive};
use vsim_math::{Real, Vec3};

/// Largest number of steps a scene or the command line may ask for.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// Largest scene file read, in bytes.
pub const MAX_FILE_BYTES: u64 = 64 * 1024 * 1024;

/// A scene file as written, before validation.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Time step, duration, gravity.
    pub world: WorldSection,
    /// Static geometry shared by every system.
    #[serde(default)]
    pub obstacles: ObstaclesSection,
    /// Spheres moved by Newton–Coulomb impulses (`vsim-rigid`'s particle system).
    pub particles: Option<ParticlesSection>,
    /// A mass–spring cloth (`vsim-springs`).
    pub cloth: Option<ClothSection>,
    /// Ropes held by SPOOK distance constraints (`vsim-spook-solver`).
    #[serde(default)]
    pub ropes: Vec<RopeSection>,
    /// A general mass–spring system given particle by particle (`vsim-springs`).
    pub springs: Option<SpringsSection>,
    /// Rigid spheres with SPOOK contacts (`vsim-rigid`'s contact module).
    pub rigid: Option<RigidSection>,
    /// What the scene asks of its results ([`crate::plan`] picks the methods); absent: every
    /// system runs as configured.
    pub accuracy: Option<AccuracySection>,
    /// Joints between systems (a rope's end on a rigid sphere); absent: nothing is coupled.
    #[serde(default)]
    pub couple: Vec<CoupleSection>,
    /// Cloth or rope particles colliding with the rigid spheres, two-way; absent: they pass
    /// through each other.
    #[serde(default)]
    pub collide: Vec<CollideSection>,
}

/// `[world]`: the clock and gravity.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// Time step `h`, in seconds.
    pub dt: Real,
    /// Steps run by `vsim run` when `--steps` is not given.
    #[serde(default = "default_steps")]
    pub steps: u64,
    /// Gravity, in m/s²; default `[0, -9.81, 0]`.
    #[serde(default = "default_gravity")]
    pub gravity: Fixed<3>,
}

fn default_steps() -> u64 {
    600
}

fn default_gravity() -> Fixed<3> {
    Fixed([0.0, -9.81, 0.0])
}

/// A validated scene, ready to build a [`crate::World`].
#[derive(Clone, Debug)]
pub struct Scene {
    /// Where it was read from (for messages).
    pub path: PathBuf,
    /// Time step, s.
    pub dt: Real,
    /// Default step count.
    pub steps: u64,
    /// Gravity, m/s².
    pub gravity: Vec3,
    /// Static shapes.
    pub obstacles: obstacles::Obstacles,
    /// The particle system's spheres and settings, when the scene has `[particles]`.
    pub particles: Option<particles::Particles>,
    /// The cloth grid and its settings, when the scene has `[cloth]`.
    pub cloth: Option<cloth::Cloth>,
    /// Rope descriptions (gravity set by the world), one per `[[ropes]]` entry.
    pub ropes: Vec<vsim_spook_solver::RopeDesc>,
    /// Each rope's own `[ropes.accuracy]` (empty when absent), one per `[[ropes]]` entry.
    pub rope_accuracy: Vec<Accuracy>,
    /// The general spring system, when the scene has `[springs]`.
    pub springs: Option<springs::Springs>,
    /// Rigid spheres and their solver settings, when the scene has `[rigid]`.
    pub rigid: Option<rigid::Rigid>,
    /// Joints between systems, one per `[[couple]]` entry (empty: nothing is coupled, and the
    /// world pays nothing for coupling).
    pub couple: Vec<Coupling>,
    /// Particle–sphere collisions, one per `[[collide]]` entry (empty: none, and the world
    /// pays nothing for them).
    pub collide: Vec<Collision>,
    /// The scene-wide `[accuracy]` (empty when absent); a system's own override is in its
    /// section (`cloth.accuracy`).
    pub accuracy: Accuracy,
    /// The line of each section's header (`particles`, `ropes[2]`, …), so that an error found
    /// while building the world points at the section it came from.
    pub sections: Vec<(String, usize)>,
    /// The memory the scene was estimated to need before anything was allocated
    /// ([`budget`]).
    pub memory: MemoryEstimate,
    /// What will run, but badly: spheres outside their walls, heavy overlaps, boxes too thin
    /// ([`inspect`]); one line each, for stderr.
    pub warnings: Vec<String>,
    /// FNV-1a 64-bit hash of the scene file's bytes: a saved world
    /// ([`crate::Snapshot`]) or a record of step hashes names the scene it belongs to by it.
    pub fingerprint: u64,
}

impl Scene {
    /// The line of `section`'s header (`particles`, `ropes[2]`, `obstacles`), or 1.
    #[must_use]
    pub fn section_line(&self, section: &str) -> usize {
        self.sections
            .iter()
            .find(|(name, _)| name == section)
            .map_or(1, |&(_, line)| line)
    }
}

/// The first header line of every top-level section (`[particles]`, `[[particles.spheres]]`
/// count as `particles`), and of each `[[ropes]]` entry as `ropes[i]`: a scan of the lines,
/// cheap even on a 64 MiB file.
fn section_lines(src: &str) -> Vec<(String, usize)> {
    let mut out: Vec<(String, usize)> = Vec::new();
    let mut ropes = 0;
    let mut couples = 0;
    let mut collides = 0;
    for (i, line) in src.lines().enumerate() {
        let t = line.trim_start();
        let Some(header) = t.strip_prefix('[') else {
            continue;
        };
        let array = header.starts_with('[');
        let name: String = header
            .trim_start_matches('[')
            .trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if name.is_empty() {
            continue;
        }
        let key = if name == "ropes" && array {
            ropes += 1;
            format!("ropes[{}]", ropes - 1)
        } else if name == "couple" && array {
            couples += 1;
            format!("couple[{}]", couples - 1)
        } else if name == "collide" && array {
            collides += 1;
            format!("collide[{}]", collides - 1)
        } else {
            name
        };
        if !out.iter().any(|(k, _)| *k == key) {
            out.push((key, i + 1));
        }
    }
    out
}

impl Scene {
    /// Reads, parses and validates the scene at `path`.
    ///
    /// Only a regular file (or a symbolic link to one) is read, and at most [`MAX_FILE_BYTES`]
    /// of it: a FIFO, a device or a socket is refused before it is opened (so `/dev/zero` is not
    /// read forever and a FIFO without a writer does not block), and a file that grows past the
    /// limit while it is read is refused when the limit is reached.
    ///
    /// # Errors
    /// [`SceneError`] naming the file, line, column and field of the first problem found.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::load_with(path, MemoryLimit::available())
    }

    /// As [`Scene::load`], with the memory estimate held to `limit` instead of the machine's
    /// available memory.
    ///
    /// # Errors
    /// [`SceneError`] naming the file, line, column and field of the first problem found.
    pub fn load_with(path: &Path, limit: MemoryLimit) -> Result<Self, SceneError> {
        let bytes = read_bounded(path)?;
        Self::from_bytes_with(path, &bytes, limit)
    }

    /// Parses and validates scene text; `path` is used only in messages.
    ///
    /// # Errors
    /// [`SceneError`] naming the file, line, column and field of the first problem found.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, SceneError> {
        Self::from_bytes_with(path, bytes, MemoryLimit::available())
    }

    /// As [`Scene::from_bytes`], with the memory estimate held to `limit`: the parse's share is
    /// checked before parsing, the world's (from the scene's counts) before anything of it is
    /// allocated; a scene over the limit is refused with the estimate.
    ///
    /// # Errors
    /// [`SceneError`] naming the file, line, column and field of the first problem found.
    pub fn from_bytes_with(
        path: &Path,
        bytes: &[u8],
        limit: MemoryLimit,
    ) -> Result<Self, SceneError> {
        let parse = (bytes.len() as u64).saturating_mul(budget::PARSE_BYTES_PER_BYTE);
        if parse > limit.bytes {
            return Err(SceneError::Invalid {
                path: path.to_path_buf(),
                line: 1,
                col: 1,
                field: "(file)".into(),
                message: format!(
                    "parsing {} bytes of scene needs about {}; the limit is {} ({}); raise it with --memory-limit",
                    bytes.len(),
                    budget::bytes(parse),
                    budget::bytes(limit.bytes),
                    limit.source
                ),
            });
        }
        let src = match std::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => {
                let offset = e.valid_up_to();
                let valid = std::str::from_utf8(&bytes[..offset]).unwrap_or_default();
                let lc = line_col(valid, offset);
                return Err(SceneError::NotText {
                    path: path.to_path_buf(),
                    line: lc.line,
                    col: lc.col,
                    offset,
                });
            }
        };
        if src.contains('\0') {
            let offset = src.find('\0').unwrap_or(0);
            let lc = line_col(src, offset);
            return Err(SceneError::Invalid {
                path: path.to_path_buf(),
                line: lc.line,
                col: lc.col,
                field: "(file)".into(),
                message: "not a text file (contains a NUL byte)".into(),
            });
        }
        let file: SceneFile = toml::from_str(src).map_err(|e| locate_toml_error(path, src, &e))?;
        let mut scene = file
            .validate(path, parse, limit)
            .map_err(|inv| locate_invalid(path, src, &inv))?;
        scene.sections = section_lines(src);
        scene.fingerprint = crate::snapshot::fnv1a(bytes);
        scene.warnings = inspect::inspect(&scene).map_err(|inv| locate_invalid(path, src, &inv))?;
        Ok(scene)
    }
}

impl SceneFile {
    /// The memory estimate from the counts as written, and whether every count is within its
    /// cap (a count over its cap is refused by validation with its own message).
    fn estimate(&self, parse: u64) -> (MemoryEstimate, bool) {
        let mut e = MemoryEstimate {
            parse,
            parts: Vec::new(),
        };
        let mut capped = true;
        let spheres =
            |e: &mut MemoryEstimate, sec: &str, listed: usize, random: &[RandomSpheres], each| {
                e.add(format!("{sec}.spheres"), listed as u64, each);
                let mut total = listed as u64;
                for (i, b) in random.iter().enumerate() {
                    e.add(format!("{sec}.random[{i}].count"), b.count, each);
                    total = total.saturating_add(b.count);
                }
                total <= MAX_SPHERES
            };
        if let Some(p) = &self.particles {
            capped &= spheres(
                &mut e,
                "particles",
                p.spheres.len(),
                &p.random,
                budget::PARTICLE_BYTES,
            );
        }
        if let Some(r) = &self.rigid {
            // A directly solved island's factor (fill depends on its pattern) is paid only
            // where the solver may factor a non-chain island: `solver = "direct"`, or `auto`
            // when some contact's mass ratio can make Gauss–Seidel need more sweeps than it
            // has (`2 (mu_c + 1) > iterations`, `mu_c` at most the scene's mass ratio).
            let masses = r
                .spheres
                .iter()
                .map(|s| s.mass)
                .chain(r.random.iter().map(|b| b.mass));
            let (lo, hi) = masses.fold((Real::INFINITY, 0.0 as Real), |(lo, hi), m| {
                (lo.min(m), hi.max(m))
            });
            let ratio = if lo > 0.0 && lo.is_finite() {
                hi / lo
            } else {
                1.0
            };
            let iterations = Real::from(r.iterations.unwrap_or(20));
            let rule = vsim_spook_solver::AutoRule::default();
            let direct = match r.solver.as_deref() {
                Some("pgs") => false,
                Some("direct") => true,
                _ => rule.sweeps_per_ratio * (ratio + 1.0) > iterations,
            };
            let each = if direct {
                budget::RIGID_BYTES + budget::RIGID_DIRECT_BYTES
            } else {
                budget::RIGID_BYTES
            };
            capped &= spheres(&mut e, "rigid", r.spheres.len(), &r.random, each);
        }
        if let Some(c) = &self.cloth {
            let n = c.nu.saturating_mul(c.nv);
            let implicit = vsim_springs::Integrator::from_name(&c.integrator)
                .is_some_and(vsim_springs::Integrator::is_implicit);
            let each = if implicit {
                budget::CLOTH_IMPLICIT_BYTES
            } else {
                budget::CLOTH_EXPLICIT_BYTES
            };
            e.add("cloth.nv", n, each);
            capped &= n <= MAX_CLOTH_PARTICLES;
        }
        for (i, r) in self.ropes.iter().enumerate() {
            e.add(
                format!("ropes[{i}].particles"),
                r.particles,
                budget::ROPE_BYTES,
            );
            capped &= r.particles <= MAX_ROPE_PARTICLES;
        }
        if let Some(s) = &self.springs {
            e.add(
                "springs.particles",
                s.particles.len() as u64,
                budget::SPRING_ITEM_BYTES,
            );
            e.add(
                "springs.links",
                s.links.len() as u64,
                budget::SPRING_ITEM_BYTES,
            );
        }
        for (i, c) in self.collide.iter().enumerate() {
            let n = match (c.particles.as_str(), c.rope) {
                ("cloth", _) => self.cloth.as_ref().map_or(0, |c| c.nu.saturating_mul(c.nv)),
                (_, Some(r)) => usize::try_from(r)
                    .ok()
                    .and_then(|r| self.ropes.get(r))
                    .map_or(0, |r| r.particles),
                _ => 0,
            };
            e.add(format!("collide[{i}]"), n, budget::COLLIDE_BYTES);
        }
        (e, capped)
    }

    fn validate(self, path: &Path, parse: u64, limit: MemoryLimit) -> Check<Scene> {
        let (memory, capped) = self.estimate(parse);
        if capped {
            memory.check(limit)?;
        }
        let dt = positive("world.dt", self.world.dt)?;
        if dt > 10.0 {
            return invalid("world.dt", format!("{dt} s is longer than the 10 s limit"));
        }
        if self.world.steps > MAX_STEPS {
            return invalid(
                "world.steps",
                format!("{} exceeds the limit of {MAX_STEPS}", self.world.steps),
            );
        }
        let gravity = validate::finite_vec("world.gravity", self.world.gravity.0)?;
        let obstacles = self.obstacles.validate()?;
        let particles = self.particles.map(|p| p.validate()).transpose()?;
        let cloth = self.cloth.map(|c| c.validate()).transpose()?;
        let ropes = self
            .ropes
            .iter()
            .enumerate()
            .map(|(i, r)| r.validate(i, dt))
            .collect::<Check<Vec<_>>>()?;
        let rope_accuracy = self
            .ropes
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.accuracy
                    .map(|a| a.validate(&format!("ropes[{i}].accuracy")))
                    .transpose()
                    .map(Option::unwrap_or_default)
            })
            .collect::<Check<Vec<_>>>()?;
        let springs = self.springs.map(|s| s.validate()).transpose()?;
        let rigid = self.rigid.map(|r| r.validate(dt)).transpose()?;
        let radii: Option<Vec<Real>> = rigid
            .as_ref()
            .map(|r| r.spheres.iter().map(|s| s.radius).collect());
        let particle_radii: Option<Vec<Real>> = particles
            .as_ref()
            .map(|p| p.spheres.iter().map(|s| s.radius).collect());
        let mut couple = Vec::with_capacity(self.couple.len());
        for (i, c) in self.couple.iter().enumerate() {
            let c = c.validate(i, ropes.len(), radii.as_deref(), particle_radii.as_deref())?;
            let (d, m) = (&ropes[c.rope], ropes[c.rope].method);
            let implicit = m.implicit_newton + m.implicit_bdf2 + m.implicit_midpoint > 0;
            if m.substeps != 1
                || m.projection_iterations != 0
                || m.implicit_iterations != 0
                || (implicit && m.geometric_stiffness != 0.0)
            {
                return invalid(
                    format!("couple[{i}].rope"),
                    format!(
                        "rope {} must take the SPOOK velocity step or a Newton implicit step (implicit_newton, implicit_bdf2, implicit_midpoint) to be attached (substeps = 1, no projection_iterations or implicit_iterations)",
                        c.rope
                    ),
                );
            }
            if implicit && c.point != Vec3::ZERO {
                return invalid(
                    format!("couple[{i}].point"),
                    format!(
                        "rope {} takes an implicit step, which joins a sphere at its centre: leave `point` out (an off-centre point needs the SPOOK velocity step)",
                        c.rope
                    ),
                );
            }
            let (end, index) = match c.end {
                vsim_spook_solver::RopeEnd::First => ("first", 0),
                vsim_spook_solver::RopeEnd::Last => ("last", d.positions.len() - 1),
            };
            if d.pinned.contains(&index) {
                return invalid(
                    format!("couple[{i}].rope"),
                    format!(
                        "rope {}'s {end} particle is pinned; it cannot also hang on a sphere",
                        c.rope
                    ),
                );
            }
            if couple
                .iter()
                .any(|o: &Coupling| o.rope == c.rope && o.end == c.end)
            {
                return invalid(
                    format!("couple[{i}].rope"),
                    format!(
                        "rope {}'s {end} end is already attached (one body per rope end)",
                        c.rope
                    ),
                );
            }
            couple.push(c);
        }
        let mut collide = Vec::with_capacity(self.collide.len());
        for (i, c) in self.collide.iter().enumerate() {
            let c = c.validate(
                i,
                cloth.is_some(),
                ropes.len(),
                rigid.is_some(),
                particles.is_some(),
            )?;
            if collide
                .iter()
                .any(|o: &Collision| o.particles == c.particles && o.spheres == c.spheres)
            {
                return invalid(
                    format!("collide[{i}].particles"),
                    "these particles already collide with these spheres (one entry per pair)",
                );
            }
            collide.push(c);
        }
        let accuracy = self
            .accuracy
            .map(|a| a.validate("accuracy"))
            .transpose()?
            .unwrap_or_default();
        if particles.is_none()
            && cloth.is_none()
            && ropes.is_empty()
            && springs.is_none()
            && rigid.is_none()
        {
            return invalid(
                "(document)",
                "the scene has no system: add a [particles], [rigid], [cloth], [[ropes]] or [springs] section",
            );
        }
        Ok(Scene {
            path: path.to_path_buf(),
            dt,
            steps: self.world.steps,
            gravity,
            obstacles,
            particles,
            cloth,
            ropes,
            rope_accuracy,
            springs,
            rigid,
            couple,
            collide,
            accuracy,
            sections: Vec::new(),
            memory,
            warnings: Vec::new(),
            fingerprint: 0,
        })
    }
}

/// Reads at most [`MAX_FILE_BYTES`] of the regular file at `path`.
fn read_bounded(path: &Path) -> Result<Vec<u8>, SceneError> {
    use std::io::Read;
    use std::os::unix::fs::FileTypeExt;
    let read = |source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    };
    let refuse = |message: String| SceneError::Invalid {
        path: path.to_path_buf(),
        line: 1,
        col: 1,
        field: "(file)".into(),
        message,
    };
    let kind = |t: std::fs::FileType| {
        if t.is_dir() {
            "a directory"
        } else if t.is_fifo() {
            "a FIFO"
        } else if t.is_char_device() {
            "a character device"
        } else if t.is_block_device() {
            "a block device"
        } else if t.is_socket() {
            "a socket"
        } else {
            "not a regular file"
        }
    };
    let not_regular = |t| {
        refuse(format!(
            "is {}; scenes are read from regular files only",
            kind(t)
        ))
    };
    let meta = std::fs::metadata(path).map_err(read)?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    let file = std::fs::File::open(path).map_err(read)?;
    // The name may have been replaced between the two looks: check what was opened.
    let meta = file.metadata().map_err(read)?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    let mut bytes =
        Vec::with_capacity(usize::try_from(meta.len().min(MAX_FILE_BYTES)).unwrap_or(0));
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(read)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(refuse(format!(
            "file has more than {MAX_FILE_BYTES} bytes, the limit"
        )));
    }
    Ok(bytes)
}

fn locate_toml_error(path: &Path, src: &str, e: &toml::de::Error) -> SceneError {
    let span = e.span().unwrap_or(0..0);
    let lc = line_col(src, span.start);
    let field = format_path(&Document::parse(src).path_of_span(span));
    let field = if field.is_empty() {
        "(document)".into()
    } else {
        field
    };
    SceneError::Invalid {
        path: path.to_path_buf(),
        line: lc.line,
        col: lc.col,
        field,
        message: e.message().trim().replace('\n', " "),
    }
}

fn locate_invalid(path: &Path, src: &str, inv: &Invalid) -> SceneError {
    let offset = if inv.field.starts_with('(') {
        0
    } else {
        Document::parse(src).span_of(&parse_path(&inv.field)).start
    };
    let lc = line_col(src, offset);
    SceneError::Invalid {
        path: path.to_path_buf(),
        line: lc.line,
        col: lc.col,
        field: inv.field.clone(),
        message: inv.message.clone(),
    }
}
