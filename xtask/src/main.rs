//! `cargo xtask`: vsim's verification scenarios, benchmarks and reports.
//!
//! - `cargo xtask verify [--only PATTERN]` runs every verification scenario, prints a table and
//!   writes `target/verify/results.json`; exits 1 when any scenario fails.
//! - `cargo xtask fuzz [--cases N] [--seed S]` fuzzes scene parsing and the first steps.
//! - `cargo xtask soak [--steps N]` runs a rope, a cloth and a pit for 10^6 steps each.
//! - `cargo xtask bench [CRITERION ARGS]` runs the criterion benchmarks in release mode.

mod fuzz;
mod soak;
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
    /// Long runs of a rope, a cloth and a pit, reporting memory and drift (not part of CI).
    Soak {
        /// Steps per scene.
        #[arg(long, default_value_t = 1_000_000)]
        steps: u64,
    },
    /// Run the criterion benchmarks (`cargo bench --workspace`); extra arguments go to criterion.
    Bench {
        /// Arguments passed to criterion after `--` (for example a benchmark name filter).
        #[arg(trailing_var_arg = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify { only, list } => verify::main(only.as_deref(), list),
        Command::Bench { args } => bench(&args),
        Command::Soak { steps } => soak::main(steps),
        Command::Fuzz {
            cases,
            seed,
            steps,
            limit_ms,
        } => fuzz::main(&fuzz::FuzzOptions {
            cases,
            seed,
            steps,
            case_limit: std::time::Duration::from_millis(limit_ms),
        }),
    }
}

fn bench(args: &[String]) -> ExitCode {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.args(["bench", "--workspace", "--benches"]);
    if !args.is_empty() {
        cmd.arg("--").args(args);
    }
    match cmd.status() {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        Ok(_) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("xtask bench: could not run cargo: {e}");
            ExitCode::FAILURE
        }
    }
}
