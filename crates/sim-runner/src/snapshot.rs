//! Save, restore and hash a world: [`World::snapshot`], [`World::restore`],
//! [`World::state_hash`].
//!
//! A [`Snapshot`] holds every system's state between steps (positions, velocities, rotations,
//! warm-start caches, histories of multi-step methods, the broad phase's cache, step counters,
//! live settings): a world built from the same scene and restored from it steps on
//! bit-identically to the world it was taken from (tested for every shipped scene in
//! `tests/snapshot.rs`). What the scene fixes (masses, radii, rest lengths, pins, obstacles)
//! is not saved; the snapshot names its scene by [`Scene::fingerprint`](crate::Scene) and
//! [`World::restore`] refuses another scene's snapshot or another format version. None of the
//! systems draws random numbers, so there is no generator state to keep.
//!
//! On disk a snapshot is TOML ([`Snapshot::to_toml`]): numbers in Rust's shortest round-trip
//! form, so the file holds the exact `f64` state.

use crate::error::RunError;
use crate::world::World;
use serde::{Deserialize, Serialize};
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_rigid::{ParticleState, RigidState};
use vsim_spook_solver::RopeState;
use vsim_springs::SpringState;

/// The format version [`World::snapshot`] writes and [`World::restore`] accepts.
pub const SNAPSHOT_VERSION: u32 = 1;

/// What the first field of a snapshot file says it is.
pub const SNAPSHOT_FORMAT: &str = "vsim-snapshot";

/// A world's whole state between two steps (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// [`SNAPSHOT_FORMAT`].
    pub format: String,
    /// [`SNAPSHOT_VERSION`] of the writer.
    pub version: u32,
    /// The scene's fingerprint, 16 hexadecimal digits (TOML integers stop at `i64::MAX`).
    pub scene: String,
    /// The world's clock and live settings.
    pub world: WorldState,
    /// The particle system, when the scene has `[particles]`.
    pub particles: Option<ParticleState>,
    /// The rigid spheres, when the scene has `[rigid]`.
    pub rigid: Option<RigidState>,
    /// The cloth, when the scene has `[cloth]`.
    pub cloth: Option<SpringState>,
    /// The general spring system, when the scene has `[springs]`.
    pub springs: Option<SpringState>,
    /// One per `[[ropes]]` entry.
    pub ropes: Vec<RopeState>,
    /// One per `[[ropes]]` entry: the method it runs (a plan's or a viewer's may differ from
    /// the scene's); restored by rebuilding the rope with it. Empty in a snapshot written
    /// before it was saved: the scene's.
    #[serde(default)]
    pub rope_methods: Vec<RopeMethodState>,
    /// The particle–sphere contacts' solver memory (its floored islands), when the scene has
    /// `[[collide]]`.
    #[serde(default)]
    pub collide: Option<vsim_spook_solver::SolverMemory>,
}

/// The method a rope runs: what a plan sets ([`crate::World::set_rope_method`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RopeMethodState {
    /// The linear solver.
    pub solver: vsim_spook_solver::SolverKind,
    /// Substeps per step.
    pub substeps: u32,
    /// The substep rule's cap (docs/physics.md#rope-substep-rule; 0: off, as a plan sets it).
    pub max_auto_substeps: u32,
}

/// The world's own state: its clock and the settings a viewer or a plan may have changed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    /// Steps taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: Real,
    /// Time step, s.
    pub dt: Real,
    /// Time and step at the last change of `dt`.
    pub time_base: Real,
    /// See `time_base`.
    pub step_base: u64,
    /// The cloth's stiffness relative to the scene's (its springs' stiffnesses are in the
    /// cloth's state).
    pub cloth_factor: Real,
    /// The ropes' Gauss–Seidel iteration cap shown as the `rope.iterations` parameter.
    pub rope_iterations: u32,
    /// Substeps of the cloth per world step.
    pub cloth_substeps: u32,
    /// Substeps of the general spring system per world step.
    pub springs_substeps: u32,
}

/// FNV-1a, 64 bits, of `bytes`: the scene fingerprint.
#[must_use]
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = StateHasher::new();
    h.bytes(bytes);
    h.finish()
}

/// FNV-1a over the little-endian bytes of the values fed to it (the bits of each `f64`, so
/// `0.0` and `-0.0` differ and every NaN payload counts).
#[derive(Clone, Copy, Debug)]
pub struct StateHasher(u64);

impl Default for StateHasher {
    fn default() -> Self {
        Self::new()
    }
}

impl StateHasher {
    /// The FNV-1a offset basis.
    #[must_use]
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    /// Feeds bytes.
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// Feeds a `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    /// Feeds the bits of an `f64`.
    pub fn real(&mut self, v: Real) {
        self.u64(v.to_bits());
    }

    /// Feeds a slice's length, then each vector's three components.
    pub fn vecs(&mut self, v: &[Vec3]) {
        self.u64(v.len() as u64);
        for x in v {
            self.real(x.x);
            self.real(x.y);
            self.real(x.z);
        }
    }

    /// The hash.
    #[must_use]
    pub const fn finish(&self) -> u64 {
        self.0
    }
}

impl World {
    /// The whole state between steps, to write with [`Snapshot::to_toml`] and bring back with
    /// [`World::restore`] (see the [module docs](crate::snapshot)).
    #[must_use]
    pub fn snapshot(&self) -> Snapshot {
        let mut s = Snapshot {
            format: SNAPSHOT_FORMAT.into(),
            version: SNAPSHOT_VERSION,
            scene: format!("{:016x}", self.fingerprint),
            // The settings of systems the world does not hold keep their built values.
            world: WorldState {
                step: self.step,
                time: self.time,
                dt: self.dt,
                time_base: self.time_base,
                step_base: self.step_base,
                cloth_factor: 1.0,
                rope_iterations: 0,
                cloth_substeps: 1,
                springs_substeps: 1,
            },
            particles: None,
            rigid: None,
            cloth: None,
            springs: None,
            ropes: Vec::new(),
            rope_methods: Vec::new(),
            collide: self
                .collide
                .as_ref()
                .map(crate::couple::SphereContacts::memory),
        };
        for sys in &self.systems {
            sys.save(&mut s);
        }
        s
    }

    /// Sets the world to `s`, a snapshot of a world built from the same scene: from here on
    /// every step is bit-identical to the steps the saved world would have taken.
    ///
    /// # Errors
    /// [`RunError::Snapshot`] when `s` is of another format or version, belongs to another
    /// scene, names other systems than this world holds, or a system refuses its state (a
    /// count that differs, a value that is not finite). The format, version, scene and the
    /// systems' presence are checked before anything changes; after a system's refusal the
    /// world may be partly restored and should be built anew.
    pub fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        let refuse = |m: String| Err(RunError::Snapshot(m));
        if s.format != SNAPSHOT_FORMAT {
            return refuse(format!(
                "not a vsim snapshot (format `{}`, expected `{SNAPSHOT_FORMAT}`)",
                s.format
            ));
        }
        if s.version != SNAPSHOT_VERSION {
            return refuse(format!(
                "snapshot format version {} is not supported (this vsim reads version {SNAPSHOT_VERSION})",
                s.version
            ));
        }
        let mine = format!("{:016x}", self.fingerprint);
        if s.scene != mine {
            return refuse(format!(
                "the snapshot belongs to another scene (fingerprint {}, this scene's is {mine}): resume with the scene file it was taken from, unchanged",
                s.scene
            ));
        }
        let here = self.systems();
        for (name, saved) in s.saved_systems() {
            let here = here.contains(&name);
            if saved != here {
                return refuse(format!(
                    "the snapshot {} `{name}`, the world {}",
                    if saved { "has" } else { "has no" },
                    if here { "does" } else { "does not" }
                ));
            }
        }
        if s.collide.is_some() != self.collide.is_some() {
            return refuse(format!(
                "the snapshot {} `collide`, the world {}",
                if s.collide.is_some() { "has" } else { "has no" },
                if self.collide.is_some() {
                    "does"
                } else {
                    "does not"
                }
            ));
        }
        if s.ropes.len() != self.ropes().len() {
            return refuse(format!(
                "the snapshot has {} ropes, the world {}",
                s.ropes.len(),
                self.ropes().len()
            ));
        }
        let w = &s.world;
        let clock_ok = w.time.is_finite()
            && w.time_base.is_finite()
            && w.dt.is_finite()
            && w.dt > 0.0
            && w.step_base <= w.step
            && w.cloth_factor.is_finite()
            && w.cloth_factor >= 0.0
            && w.cloth_substeps > 0
            && w.springs_substeps > 0;
        if !clock_ok {
            return refuse("the world's clock or settings are out of range".into());
        }
        for sys in &mut self.systems {
            sys.restore(s)?;
        }
        if let (Some(c), Some(m)) = (&mut self.collide, &s.collide) {
            c.restore_memory(m);
        }
        self.step = w.step;
        self.time = w.time;
        self.dt = w.dt;
        self.time_base = w.time_base;
        self.step_base = w.step_base;
        Ok(())
    }

    /// A 64-bit hash of the state every output shows: the step count, the time, and every
    /// body's position and velocity (and the rigid spheres' angular velocities and
    /// orientations), bit for bit ([`StateHasher`]). Two runs whose hashes agree at a step
    /// hold the same bodies there; `vsim run --record` writes it per step and `vsim replay`
    /// compares. It reads no cache, so it costs one pass over the bodies.
    #[must_use]
    pub fn state_hash(&self) -> u64 {
        let mut h = StateHasher::new();
        h.u64(self.step);
        h.real(self.time);
        for sys in &self.systems {
            sys.hash(&mut h);
        }
        h.finish()
    }
}

impl Snapshot {
    /// Whether the snapshot holds each system with a single state (the ropes are counted
    /// apart), named as [`World::systems`] names them.
    fn saved_systems(&self) -> [(&'static str, bool); 4] {
        [
            ("particles", self.particles.is_some()),
            ("rigid", self.rigid.is_some()),
            ("cloth", self.cloth.is_some()),
            ("springs", self.springs.is_some()),
        ]
    }

    /// The snapshot as TOML text (exact: every `f64` in shortest round-trip form).
    ///
    /// # Errors
    /// [`RunError::Snapshot`] if the serialiser refuses a value (none is known to).
    pub fn to_toml(&self) -> Result<String, RunError> {
        toml::to_string(self).map_err(|e| RunError::Snapshot(format!("cannot encode: {e}")))
    }

    /// Parses [`Snapshot::to_toml`]'s text.
    ///
    /// # Errors
    /// [`RunError::Snapshot`] with the parser's message (line and column) for text that is
    /// not a snapshot; a snapshot of another version names both versions.
    pub fn from_toml(text: &str) -> Result<Self, RunError> {
        match toml::from_str::<Self>(text) {
            Ok(s) if s.version != SNAPSHOT_VERSION => Err(RunError::Snapshot(format!(
                "snapshot format version {} is not supported (this vsim reads version {SNAPSHOT_VERSION})",
                s.version
            ))),
            Ok(s) => Ok(s),
            Err(e) => {
                // Name the version when the layout is another version's.
                #[derive(Deserialize)]
                struct Head {
                    format: Option<String>,
                    version: Option<u32>,
                }
                if let Ok(Head {
                    format: Some(f),
                    version: Some(v),
                }) = toml::from_str::<Head>(text)
                    && f == SNAPSHOT_FORMAT
                    && v != SNAPSHOT_VERSION
                {
                    return Err(RunError::Snapshot(format!(
                        "snapshot format version {v} is not supported (this vsim reads version {SNAPSHOT_VERSION})"
                    )));
                }
                Err(RunError::Snapshot(format!("not a readable snapshot: {e}")))
            }
        }
    }

    /// Writes the snapshot to `path` whole or not at all ([`crate::output::write_atomic`]).
    ///
    /// # Errors
    /// [`RunError::Output`] with the I/O error.
    pub fn write(&self, path: &Path) -> Result<(), RunError> {
        let text = self.to_toml()?;
        crate::output::write_atomic(path, text.as_bytes()).map_err(|source| RunError::Output {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a snapshot from the regular file `path`, refusing one larger than `max_bytes`
    /// (see [`snapshot_byte_limit`]) before reading it.
    ///
    /// # Errors
    /// [`RunError::Snapshot`] for a file that is not regular, too large, not UTF-8 or not a
    /// snapshot; [`RunError::Usage`] wrapping the I/O error when it cannot be read.
    pub fn read(path: &Path, max_bytes: u64) -> Result<Self, RunError> {
        let shown = path.display();
        let io = |e: std::io::Error| RunError::Snapshot(format!("{shown}: cannot read: {e}"));
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(RunError::Snapshot(format!(
                "{shown}: not a regular file; snapshots are read from regular files only"
            )));
        }
        if meta.len() > max_bytes {
            return Err(RunError::Snapshot(format!(
                "{shown}: {} bytes is more than a snapshot of this scene can hold ({max_bytes}); is it this scene's snapshot?",
                meta.len()
            )));
        }
        use std::io::Read;
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(max_bytes + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > max_bytes {
            return Err(RunError::Snapshot(format!(
                "{shown}: grew past {max_bytes} bytes while read"
            )));
        }
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| RunError::Snapshot(format!("{shown}: not text: {e}")))?;
        Self::from_toml(text).map_err(|e| match e {
            RunError::Snapshot(m) => RunError::Snapshot(format!("{shown}: {m}")),
            other => other,
        })
    }
}

/// The most bytes a snapshot of `world` can take on disk: 16 KiB per body (a body's state is at
/// most a few dozen numbers of at most 25 characters, plus its warm-start entries; TOML writes no exponents, so tiny values are long) plus 16 MiB;
/// [`Snapshot::read`] refuses larger files before reading them.
#[must_use]
pub fn snapshot_byte_limit(world: &World) -> u64 {
    (world.body_count() as u64).saturating_mul(16 << 10) + (16 << 20)
}
