//! The runner's errors and the exit codes they map to.

use std::path::PathBuf;

/// Exit code of a successful run.
pub const EXIT_OK: u8 = 0;
/// Exit code of a run that could not write its output.
pub const EXIT_IO: u8 = 1;
/// Exit code of invalid input: the message names the file, line, column and field.
pub const EXIT_INVALID: u8 = 2;
/// Exit code of a simulation that diverged: the message names the step, subsystem and reason.
pub const EXIT_DIVERGED: u8 = 3;
/// Exit code: a replay's state differs from its record (`vsim replay`).
pub const EXIT_MISMATCH: u8 = 4;

/// A scene file that cannot be used, located in its file.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The scene file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error(
        "{path}:{line}:{col}: field `(file)`: not UTF-8 text (invalid byte at offset {offset})"
    )]
    NotText {
        /// The scene file.
        path: PathBuf,
        /// 1-based line of the first invalid byte.
        line: usize,
        /// 1-based column of the first invalid byte.
        col: usize,
        /// Byte offset of the first invalid byte.
        offset: usize,
    },
    /// The TOML is malformed, or a field is unknown, misspelt, missing or of the wrong type, or
    /// holds a value outside its range.
    #[error("{path}:{line}:{col}: field `{field}`: {message}")]
    Invalid {
        /// The scene file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// The field's path, `particles.spheres[3].mass` (`(document)` for syntax errors that
        /// stand outside any field).
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// A run that stopped: bad input, divergence, or an output that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The simulation diverged.
    #[error("diverged at step {step} (t = {time:.6} s) in {subsystem}: {reason}")]
    Diverged {
        /// The step at which divergence was detected (1-based: the step that produced it).
        step: u64,
        /// Simulated time at the start of that step.
        time: f64,
        /// The subsystem (`particles`, `cloth`, `rope`, …).
        subsystem: &'static str,
        /// The quantity and body that went wrong.
        reason: String,
    },
    /// An output file could not be written.
    #[error("{path}: cannot write: {source}")]
    Output {
        /// The output file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Invalid command-line arguments that clap's parser cannot catch.
    #[error("{0}")]
    Usage(String),
    /// A snapshot that cannot be read or restored (another scene, another format version, a
    /// malformed file): invalid input.
    #[error("snapshot: {0}")]
    Snapshot(String),
    /// A replay whose state differs from its record at `step` (`vsim replay`).
    #[error("replay differs from the record at step {step}: {detail}")]
    ReplayMismatch {
        /// The first step whose state hash differs.
        step: u64,
        /// The hashes, or what else differs.
        detail: String,
    },
}

impl RunError {
    /// The process exit code for this error.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Output { .. } => EXIT_IO,
            Self::Scene(_) | Self::Usage(_) | Self::Snapshot(_) => EXIT_INVALID,
            Self::ReplayMismatch { .. } => EXIT_MISMATCH,
            Self::Diverged { .. } => EXIT_DIVERGED,
        }
    }
}
