//! `cargo xtask compare [ARGS]`: builds and runs `peer/rapier-compare`, which runs the same
//! scenes in vsim and in Rapier 0.36 in one process and writes `target/compare/compare.md` and
//! `compare.csv`. The peer crate is outside the workspace members (the root `Cargo.toml`
//! excludes `peer/`), so `cargo test` and CI never build Rapier.

use std::process::ExitCode;

/// Runs the peer in release mode with `args`, output under `<target>/compare/`.
pub fn main(args: &[String]) -> ExitCode {
    let root = crate::report::workspace_root();
    let target = crate::report::target_dir();
    let out = target.join("compare");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.args(["run", "--release", "--manifest-path"])
        .arg(root.join("peer/rapier-compare/Cargo.toml"))
        // The peer is its own workspace; give it its own target folder inside ours.
        .env("CARGO_TARGET_DIR", target.join("peer"))
        .arg("--")
        .arg("--out")
        .arg(&out)
        .args(args);
    match cmd.status() {
        Ok(s) if s.success() => {
            println!("compare: {}", out.join("compare.md").display());
            ExitCode::SUCCESS
        }
        Ok(s) => {
            eprintln!("xtask compare: peer/rapier-compare failed ({s})");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("xtask compare: could not run cargo: {e}");
            ExitCode::FAILURE
        }
    }
}
