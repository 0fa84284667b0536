//! `cargo xtask`: vsim's verification scenarios, benchmarks and reports.
//!
//! - `cargo xtask verify [--only PATTERN]` runs every verification scenario, prints a table and
//!   writes `target/verify/results.json`; exits 1 when any scenario fails.
//! - `cargo xtask bench [CRITERION ARGS]` runs the criterion benchmarks in release mode.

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
