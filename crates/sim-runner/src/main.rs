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
    /// Draw a scene headless: a PNG of the last frame or a GIF of the animation.
    Render(RenderArgs),
    /// Watch and play with a scene in the browser: serves a page and streams the simulation.
    View {
        /// The scene file, or a folder: every *.toml scene in it, picked from the page.
        scene: PathBuf,
        /// Port to listen on (0 picks a free one).
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Address to bind (loopback by default; anything else exposes the simulation).
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
    },
}

fn view_command(scene: &std::path::Path, port: u16, host: std::net::IpAddr) -> ExitCode {
    use vsim_sim_runner::view::{Catalog, Server, ViewOptions};
    let catalog = if scene.is_dir() {
        match Catalog::from_dir(scene) {
            Ok((catalog, refused)) => {
                for e in refused {
                    eprintln!("warning: left out: {e}");
                }
                catalog
            }
            Err(e) => return report(&e),
        }
    } else {
        match Scene::load(scene) {
            Ok(s) => {
                let name = scene
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                Catalog::single(name, s)
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(EXIT_INVALID);
            }
        }
    };
    let options = ViewOptions {
        host,
        port,
        ..ViewOptions::default()
    };
    match Server::start_catalog(catalog, options) {
        Ok(server) => {
            println!(
                "vsim view: {} — open {} (Ctrl-C to stop)",
                scene.display(),
                server.url()
            );
            match server.wait() {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => report(&e),
            }
        }
        Err(e) => report(&e),
    }
}

/// `vsim render`'s arguments.
#[derive(clap::Args)]
struct RenderArgs {
    /// The scene file.
    scene: PathBuf,
    /// The image to write: .png (the last frame) or .gif (the animation).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Frames to draw, step 0 first (default: the scene's whole run in at most 150 frames).
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// Steps between frames (default: about 30 frames per simulated second, or more steps
    /// per frame so that the default frames span the whole run).
    #[arg(long, value_name = "K")]
    every: Option<u64>,
    /// Image size.
    #[arg(long, value_name = "WxH", default_value = "640x480")]
    size: String,
    /// Camera as eye_x,eye_y,eye_z:target_x,target_y,target_z (default: fitted to the scene).
    #[arg(long, value_name = "EYE:TARGET", allow_hyphen_values = true)]
    camera: Option<String>,
}

fn render_command(a: &RenderArgs) -> ExitCode {
    use vsim_sim_runner::render::{Camera, RenderOptions, parse_size, render};
    let loaded = match Scene::load(&a.scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_INVALID);
        }
    };
    let options = (|| -> Result<RenderOptions, RunError> {
        let (width, height) = parse_size(&a.size)?;
        let camera = a.camera.as_deref().map(Camera::parse).transpose()?;
        Ok(RenderOptions {
            frames: a.frames,
            every: a.every,
            width,
            height,
            camera,
        })
    })();
    match options.and_then(|o| render(&loaded, &o, &a.out)) {
        Ok(s) => {
            let (e, t) = (s.camera.eye, s.camera.target);
            println!(
                "wrote {} ({} frame(s), {} steps, {} bytes; camera {},{},{}:{},{},{})",
                a.out.display(),
                s.frames,
                s.steps,
                s.bytes,
                e.x,
                e.y,
                e.z,
                t.x,
                t.y,
                t.z
            );
            ExitCode::SUCCESS
        }
        Err(e) => report(&e),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Render(a) => render_command(&a),
        Command::View { scene, port, host } => view_command(&scene, port, host),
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
                    print_summary(&scene, &s, out.as_deref());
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

fn print_summary(
    scene: &std::path::Path,
    s: &vsim_sim_runner::Summary,
    out: Option<&std::path::Path>,
) {
    println!("scene        {}", scene.display());
    println!("bodies       {} ({})", s.bodies, s.systems.join(", "));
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
    let has = |name| s.systems.contains(&name);
    if has("particles") || has("rigid") || has("cloth") || has("springs") {
        println!(
            "contacts     {} in the last step, {} at most; {} impacts",
            s.contacts_last, s.contacts_max, s.impacts
        );
    }
    if has("particles") || has("rigid") {
        println!(
            "penetration  {:.3e} m at most ({:.3} % of the smaller radius)",
            s.max_penetration,
            100.0 * s.max_penetration_ratio
        );
    }
    if has("rope") {
        println!(
            "rope stretch {:.3e} at most (|g| / l); {} Gauss-Seidel sweeps",
            s.max_rel_violation, s.iterations
        );
    }
    if let Some(path) = out {
        println!(
            "wrote        {} ({} frames)",
            path.display(),
            s.frames_written
        );
    }
}
