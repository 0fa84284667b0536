//! `cargo xtask`: vsim's verification scenarios, benchmarks and reports.
//!
//! - `cargo xtask verify [--only PATTERN]` runs every verification scenario, prints a table and
//!   writes `target/verify/results.json` (with `--only`, merged: the other scenarios' rows of
//!   the last run are kept); exits 1 when any scenario fails.
//! - `cargo xtask fuzz [--cases N] [--seed S]` fuzzes scene parsing and the first steps.
//! - `cargo xtask-mutation mutants` (the `mutation` feature) breaks each physics on purpose and
//!   fails unless a verify check catches it (also `cargo test -p xtask --features mutation`).
//! - `cargo xtask soak [--steps N]` runs a rope, a cloth and a pit for 10^6 steps each.
//! - `cargo xtask report [--publish]` redraws `target/verify/report.md` (which `verify` also
//!   writes) from the CSVs without physics; `--publish` copies the key charts to `docs/charts/`.
//! - `cargo xtask bench [--quick]` runs the scaling benchmarks (fitted exponents, CSV and charts
//!   under `target/bench/`); `cargo bench` keeps the criterion micro benchmarks.
//! - `cargo xtask compare [--quick] [--no-parallel]` builds and runs `peer/rapier-compare`
//!   (vsim against Rapier 0.36, like for like; Rapier's `parallel` build on 2 threads).
#![forbid(unsafe_code)]

mod bench;
mod compare;
mod fuzz;
mod pictures;
mod report;
mod soak;
mod util;
mod verify;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "vsim's verification scenarios and benchmarks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the verification scenarios; print a table and write target/verify/results.json.
    Verify {
        /// Run only scenarios whose name contains this text.
        #[arg(long)]
        only: Option<String>,
        /// List the scenario names and exit.
        #[arg(long)]
        list: bool,
    },
    /// Fuzz scene parsing and the first steps of simulation (no panic, no hang).
    Fuzz {
        /// Cases to try.
        #[arg(long, default_value_t = 5000)]
        cases: u64,
        /// Seed of the mutation generator (a seed reproduces a run).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Steps simulated for every accepted scene.
        #[arg(long, default_value_t = 5)]
        steps: u32,
        /// Per-case time limit in milliseconds.
        #[arg(long, default_value_t = 5000)]
        limit_ms: u64,
    },
    /// Break each physics on purpose; fail unless a verify check catches every mutant (built
    /// with the `mutation` feature: `cargo xtask-mutation mutants`).
    #[cfg(feature = "mutation")]
    Mutants,
    /// Render every shipped scene to docs/img/ (PNG; with --gif also an animation).
    Pictures {
        /// Also write an animated GIF per scene.
        #[arg(long)]
        gif: bool,
    },
    /// Long runs of a rope, a cloth and a pit, reporting memory and drift (not part of CI).
    Soak {
        /// Steps per scene.
        #[arg(long, default_value_t = 1_000_000)]
        steps: u64,
    },
    /// Redraw target/verify/report.md and its charts from the CSVs (no physics).
    Report {
        /// Also copy the key charts to docs/charts/.
        #[arg(long)]
        publish: bool,
    },
    /// Scaling benchmarks with fitted exponents; CSV, charts and bench.md under target/bench/.
    Bench {
        /// Smaller sizes and fewer repetitions (about a minute).
        #[arg(long)]
        quick: bool,
        /// Run only the benchmarks whose name contains this text (octree, cloth, rope, pit).
        #[arg(long)]
        only: Option<String>,
    },
    /// Run the same scenes in vsim and in Rapier 0.36 (builds peer/rapier-compare).
    Compare {
        /// Only the 1k pit and a 10k-sphere broad phase (a few minutes once built).
        #[arg(long)]
        quick: bool,
        /// Skip the second build with Rapier's `parallel` feature (2 threads).
        #[arg(long)]
        no_parallel: bool,
        /// Further arguments passed to the peer as they are.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (name, outcome) = match cli.command {
        Command::Verify { only, list } => ("verify", verify::main(only.as_deref(), list)),
        #[cfg(feature = "mutation")]
        Command::Mutants => ("mutants", verify::mutation::main()),
        Command::Report { publish } => ("report", report::main(publish)),
        Command::Bench { quick, only } => ("bench", bench::main(quick, only.as_deref())),
        Command::Compare {
            quick,
            no_parallel,
            args,
        } => ("compare", compare::main(quick, !no_parallel, &args)),
        Command::Soak { steps } => ("soak", soak::main(steps)),
        Command::Pictures { gif } => ("pictures", pictures::main(gif)),
        Command::Fuzz {
            cases,
            seed,
            steps,
            limit_ms,
        } => (
            "fuzz",
            fuzz::main(&fuzz::FuzzOptions {
                cases,
                seed,
                steps,
                case_limit: std::time::Duration::from_millis(limit_ms),
            }),
        ),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask {name}: {e}");
            ExitCode::FAILURE
        }
    }
}
