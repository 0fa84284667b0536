//! What every subcommand shares: the workspace's paths, the one atomic file write, and the
//! result type of a subcommand.

use std::path::{Path, PathBuf};

/// Writes a file whole or not at all (temporary file beside it, synced, renamed): the
/// runner's [`vsim_sim_runner::output::write_atomic`], so there is one implementation.
pub use vsim_sim_runner::output::write_atomic;

/// What a subcommand returns: `Err(message)` when it failed; `main` prints
/// `xtask <subcommand>: <message>` on stderr and exits with status 1.
pub type Outcome = Result<(), String>;

/// The workspace root (the folder above `xtask/`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The target folder (`CARGO_TARGET_DIR` or `<workspace>/target`).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| workspace_root().join("target"), PathBuf::from)
}

/// The folder verification output goes to: `<target>/verify`.
pub fn verify_dir() -> PathBuf {
    target_dir().join("verify")
}
