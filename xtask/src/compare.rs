//! `cargo xtask compare [--quick] [--no-parallel]`: builds and runs `peer/rapier-compare`, which
//! runs the same scenes in vsim and in Rapier 0.36 in one process and writes
//! `target/compare/compare.md`, `compare.csv` (every scene but the pits), `pits.csv` (every pit
//! run: rotation, settings, threads, penetration at the end and over the run, settled) and
//! `rapier_best.csv` (Rapier's fastest settled settings per pit and rotation mode).
//!
//! Then, unless `--no-parallel`, a second build of the peer with Rapier's `parallel` feature (in
//! its own target folder, so neither build invalidates the other) reruns those best settings on
//! a 2-thread pool and appends its table to `compare.md` and its rows to `pits.csv`.
//!
//! Two partial runs through the pass-through arguments: `cargo xtask compare --quick
//! --no-parallel -- --profile` steps the 1k pit (without `--quick` also the 10k) in vsim with
//! its phase timings on beside Rapier's defaults and writes `profile.md` (vsim's phases and
//! their shares beside Rapier's step); `-- --only broad` writes the broad-phase table alone
//! (`broad.md`, 100k spheres; 10k with `--quick`).
//!
//! The peer crate is outside the workspace members (the root `Cargo.toml` excludes `peer/`), so
//! `cargo test` and CI never build Rapier.

use crate::util::Outcome;
use std::path::Path;

/// Runs the peer in release mode (optionally with `features`) with `args`.
fn run_peer(root: &Path, target: &Path, features: Option<&str>, args: &[String]) -> bool {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.args(["run", "--release", "--locked", "--manifest-path"])
        .arg(root.join("peer/rapier-compare/Cargo.toml"))
        // The peer is its own workspace; give each build its own target folder inside ours.
        .env("CARGO_TARGET_DIR", target);
    if let Some(f) = features {
        cmd.args(["--features", f]);
    }
    cmd.arg("--").args(args);
    match cmd.status() {
        Ok(s) if s.success() => true,
        Ok(s) => {
            eprintln!("xtask compare: peer/rapier-compare failed ({s})");
            false
        }
        Err(e) => {
            eprintln!("xtask compare: could not run cargo: {e}");
            false
        }
    }
}

/// Runs the comparison; `extra` goes to the peer as is.
pub fn main(quick: bool, parallel: bool, extra: &[String]) -> Outcome {
    let root = crate::util::workspace_root();
    let target = crate::util::target_dir();
    let out = target.join("compare");
    let mut args = vec!["--out".to_string(), out.display().to_string()];
    if quick {
        args.push("--quick".into());
    }
    args.extend(extra.iter().cloned());
    if !run_peer(&root, &target.join("peer"), None, &args) {
        return Err("the peer run failed".into());
    }
    if parallel {
        let mut pargs = args.clone();
        pargs.push("--parallel-from".into());
        pargs.push(out.join("rapier_best.csv").display().to_string());
        pargs.push("--threads".into());
        pargs.push("2".into());
        if !run_peer(
            &root,
            &target.join("peer-parallel"),
            Some("parallel"),
            &pargs,
        ) {
            return Err("the peer's parallel run failed".into());
        }
    }
    println!("compare: {}", out.join("compare.md").display());
    Ok(())
}
