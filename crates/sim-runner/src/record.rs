//! Records of per-step state hashes (`vsim run --record FILE`) and their replay (`vsim replay
//! SCENE FILE`): the determinism check a user can run on their own machine.
//!
//! A record is text, one item a line:
//!
//! ```text
//! vsim-record 1
//! scene 1f0c4e2b9a7d3c51
//! method cloth symplectic_euler 1
//! 0 8c2d41f0e6a9b7d3
//! 1 0e9a77c1d2b4f865
//! ```
//!
//! the format and its version; the scene's [`fingerprint`](crate::Scene); the integrator and
//! substeps of each spring system as the run used them (a planned scene's choice, so the
//! replay runs the same method without planning again); then `step hash` for the start state
//! and after every step ([`World::state_hash`], 16 hexadecimal digits).

use crate::error::RunError;
use crate::output::OutputFile;
use crate::{Scene, World};
use std::io::{BufWriter, Write};
use std::path::Path;
use vsim_springs::Integrator;

/// The record format version written and read.
pub const RECORD_VERSION: u32 = 1;

/// What a record file's first line starts with.
pub const RECORD_FORMAT: &str = "vsim-record";

/// A parsed record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Record {
    /// The scene's fingerprint.
    pub scene: u64,
    /// `(system, integrator, substeps)` of each spring system of the recorded run.
    pub methods: Vec<(String, Integrator, u32)>,
    /// `(step, state hash)`, steps increasing.
    pub hashes: Vec<(u64, u64)>,
}

/// Writes a record while a run goes (checked and opened before the first step, completed by
/// [`RecordWriter::finish`]).
pub struct RecordWriter {
    out: BufWriter<OutputFile>,
}

impl RecordWriter {
    /// Writes the header for `world` into `file`.
    ///
    /// # Errors
    /// The I/O error of writing.
    pub fn new(file: OutputFile, world: &World) -> std::io::Result<Self> {
        let mut out = BufWriter::new(file);
        writeln!(out, "{RECORD_FORMAT} {RECORD_VERSION}")?;
        writeln!(out, "scene {:016x}", world.fingerprint)?;
        for name in ["cloth", "springs"] {
            if let Some((integrator, substeps)) = world.spring_method(name) {
                writeln!(out, "method {name} {} {substeps}", integrator.name())?;
            }
        }
        Ok(Self { out })
    }

    /// Appends `world`'s current step and state hash.
    ///
    /// # Errors
    /// The I/O error of writing.
    pub fn write(&mut self, world: &World) -> std::io::Result<()> {
        writeln!(
            self.out,
            "{} {:016x}",
            world.step_count(),
            world.state_hash()
        )
    }

    /// Flushes and completes the file (renamed over its target).
    ///
    /// # Errors
    /// The I/O error of flushing or renaming.
    pub fn finish(self) -> std::io::Result<()> {
        self.out.into_inner().map_err(|e| e.into_error())?.commit()
    }

    /// The path written.
    #[must_use]
    pub fn target(&self) -> &Path {
        self.out.get_ref().path()
    }
}

impl Record {
    /// Parses a record's text.
    ///
    /// # Errors
    /// [`RunError::Usage`] naming the line and what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let bad = |line: usize, m: &str| Err(RunError::Usage(format!("record line {line}: {m}")));
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
        match lines.next() {
            Some((_, l)) if l == format!("{RECORD_FORMAT} {RECORD_VERSION}") => {}
            Some((_, l)) if l.starts_with(RECORD_FORMAT) => {
                return bad(
                    1,
                    &format!("`{l}`: this vsim reads record version {RECORD_VERSION}"),
                );
            }
            _ => {
                return bad(
                    1,
                    &format!("not a vsim record (expected `{RECORD_FORMAT} {RECORD_VERSION}`)"),
                );
            }
        }
        let scene = match lines.next() {
            Some((n, l)) => match l.strip_prefix("scene ").map(|h| u64::from_str_radix(h, 16)) {
                Some(Ok(h)) => h,
                _ => return bad(n, "expected `scene` and 16 hexadecimal digits"),
            },
            None => return bad(2, "the record ends before its `scene` line"),
        };
        let mut methods = Vec::new();
        let mut hashes: Vec<(u64, u64)> = Vec::new();
        for (n, l) in lines {
            if l.is_empty() {
                continue;
            }
            if let Some(rest) = l.strip_prefix("method ") {
                if !hashes.is_empty() {
                    return bad(n, "a `method` line after the first step");
                }
                let f: Vec<&str> = rest.split_whitespace().collect();
                let (Some(&sys), Some(integ), Some(Ok(sub))) = (
                    f.first(),
                    f.get(1).and_then(|s| Integrator::from_name(s)),
                    f.get(2).map(|s| s.parse::<u32>()),
                ) else {
                    return bad(n, "expected `method SYSTEM INTEGRATOR SUBSTEPS`");
                };
                if f.len() != 3 || !matches!(sys, "cloth" | "springs") || sub == 0 {
                    return bad(
                        n,
                        "expected `method cloth|springs INTEGRATOR SUBSTEPS` (substeps >= 1)",
                    );
                }
                methods.push((sys.to_string(), integ, sub));
                continue;
            }
            let mut f = l.split_whitespace();
            let (Some(Ok(step)), Some(Ok(hash)), None) = (
                f.next().map(str::parse::<u64>),
                f.next().map(|h| u64::from_str_radix(h, 16)),
                f.next(),
            ) else {
                return bad(
                    n,
                    "expected `STEP HASH` (a step number and 16 hexadecimal digits)",
                );
            };
            if hashes.last().is_some_and(|&(s, _)| s >= step) {
                return bad(n, "steps must increase");
            }
            hashes.push((step, hash));
        }
        if hashes.is_empty() {
            return bad(text.lines().count().max(1), "the record holds no step");
        }
        Ok(Self {
            scene,
            methods,
            hashes,
        })
    }

    /// Reads and parses the record at `path` (a regular file of at most 1 GiB).
    ///
    /// # Errors
    /// [`RunError::Usage`] for a file that cannot be read, is too large or does not parse.
    pub fn read(path: &Path) -> Result<Self, RunError> {
        const LIMIT: u64 = 1 << 30;
        let shown = path.display();
        let io = |e: std::io::Error| RunError::Usage(format!("{shown}: cannot read: {e}"));
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(RunError::Usage(format!(
                "{shown}: not a regular file; records are read from regular files only"
            )));
        }
        if meta.len() > LIMIT {
            return Err(RunError::Usage(format!(
                "{shown}: {} bytes is larger than any record ({LIMIT} bytes)",
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::parse(&text).map_err(|e| RunError::Usage(format!("{shown}: {e}")))
    }
}

/// What a replay that matched its record compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReplayOutcome {
    /// Recorded steps compared (each matched).
    pub compared: usize,
    /// The last step compared.
    pub last_step: u64,
}

/// Runs `scene` again as `record` says (its spring methods; from the snapshot `resume` when
/// the recorded run was resumed from one) and compares the state hash at every recorded step
/// (a record that starts later than the replay is stepped up to its first step unchecked).
///
/// # Errors
/// [`RunError::ReplayMismatch`] naming the first step whose hash differs (exit code
/// [`crate::EXIT_MISMATCH`]); [`RunError::Usage`] for a record of another scene or one that
/// starts before the replay's start; [`RunError::Snapshot`] for a
/// `resume` snapshot that does not fit; [`RunError::Diverged`] if the replay diverges.
pub fn replay(
    scene: &Scene,
    record: &Record,
    resume: Option<&crate::Snapshot>,
) -> Result<ReplayOutcome, RunError> {
    if record.scene != scene.fingerprint {
        return Err(RunError::Usage(format!(
            "the record belongs to another scene (fingerprint {:016x}, this scene's is {:016x}): replay it with the scene file it was recorded from, unchanged",
            record.scene, scene.fingerprint
        )));
    }
    let mut world = World::new(scene)?;
    for (name, integrator, substeps) in &record.methods {
        world.set_spring_method(name, *integrator, *substeps)?;
    }
    if let Some(s) = resume {
        world.restore(s)?;
    }
    let first = record.hashes[0].0;
    if first < world.step_count() {
        return Err(RunError::Usage(format!(
            "the record starts at step {first}, before the replay's start (step {})",
            world.step_count()
        )));
    }
    let mut compared = 0;
    for &(step, hash) in &record.hashes {
        while world.step_count() < step {
            world.step()?;
        }
        let got = world.state_hash();
        if got != hash {
            return Err(RunError::ReplayMismatch {
                step,
                detail: format!("state hash {got:016x} replayed, {hash:016x} recorded"),
            });
        }
        compared += 1;
    }
    Ok(ReplayOutcome {
        compared,
        last_step: record.hashes.last().map_or(0, |h| h.0),
    })
}
