//! The `vsim` command line: `vsim run`, `vsim check`.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use vsim_sim_runner::{EXIT_INVALID, RunError, RunOptions, Scene, run};

#[derive(Parser)]
#[command(name = "vsim", version, about = "Run and check vsim scenes", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

const EXIT_CODES: &str = "Exit codes: 0 success, 1 output could not be written, 2 invalid input \
                          (the message names file, line, column and field), 3 the simulation diverged \
                          (the message names the step, subsystem and reason).";

#[derive(Subcommand)]
enum Command {
    /// Run a scene, print a summary, optionally write its trajectory as CSV.
    Run {
        /// The scene file (TOML; see docs/scenes.md).
        scene: PathBuf,
        /// Steps to run (default: the scene's world.steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Write every K-th step (and step 0).
        #[arg(long, value_name = "K")]
        every: Option<u64>,
        /// CSV file to write: header step,t,id,x,y,z,vx,vy,vz, one row per body per written step.
        #[arg(long, value_name = "FILE.csv")]
        out: Option<PathBuf>,
    },
    /// Validate a scene and exit.
    Check {
        /// The scene file.
        scene: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { scene } => match Scene::load(&scene) {
            Ok(s) => {
                let n = s.particles.as_ref().map_or(0, |p| p.spheres.len());
                println!(
                    "{}: ok ({n} spheres, dt = {} s, {} steps)",
                    scene.display(),
                    s.dt,
                    s.steps
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_INVALID)
            }
        },
        Command::Run {
            scene,
            steps,
            every,
            out,
        } => {
            let loaded = match Scene::load(&scene) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(EXIT_INVALID);
                }
            };
            let options = RunOptions {
                steps,
                every,
                out: out.clone(),
            };
            match run(&loaded, &options) {
                Ok(s) => {
                    println!("scene        {}", scene.display());
                    println!("bodies       {}", s.bodies);
                    println!("steps        {} (t = {:.4} s)", s.steps, s.time);
                    println!(
                        "wall time    {:.3} s ({:.3} ms/step)",
                        s.wall_seconds,
                        1e3 * s.wall_seconds / s.steps.max(1) as f64
                    );
                    println!(
                        "energy       {:.6e} J -> {:.6e} J (kinetic {:.6e} J -> {:.6e} J)",
                        s.energy_start, s.energy_end, s.kinetic_start, s.kinetic_end
                    );
                    println!(
                        "contacts     {} in the last step, {} at most; {} impacts",
                        s.contacts_last, s.contacts_max, s.impacts
                    );
                    println!(
                        "penetration  {:.3e} m at most ({:.3} % of the smaller radius)",
                        s.max_penetration,
                        100.0 * s.max_penetration_ratio
                    );
                    if let Some(path) = out {
                        println!(
                            "wrote        {} ({} frames)",
                            path.display(),
                            s.frames_written
                        );
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => report(&e),
            }
        }
    }
}

fn report(e: &RunError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(e.exit_code())
}
