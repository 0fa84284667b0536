//! The `vsim` command line: `vsim run`, `vsim check`, `vsim render`, `vsim view`.
//!
//! Standard output and standard error are written without `println!`: a write that fails never
//! panics. A closed pipe on stdout (`vsim run … | head`) is the reader's choice: the command
//! goes on (its files are still written) and exits with its own status. Any other write error
//! on stdout (`> /dev/full`) is reported on stderr with exit code 1. Messages to stderr that
//! cannot be written are dropped.
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use vsim_sim_runner::scene::MemoryLimit;
use vsim_sim_runner::{EXIT_INVALID, EXIT_IO, RunError, RunOptions, Scene, run_observed};

#[derive(Parser)]
#[command(name = "vsim", version, about = "Run and check vsim scenes", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Memory a scene may be estimated to need (8G, 512M, bytes); default: the machine's
    /// available memory. A scene over it is refused before anything is allocated.
    #[arg(long, global = true, value_name = "SIZE", value_parser = vsim_sim_runner::scene::MemoryLimit::parse)]
    memory_limit: Option<u64>,
}

const EXIT_CODES: &str = "Exit codes: 0 success, 1 output could not be written, 2 invalid input \
                          (the message names file, line, column and field), 3 the simulation diverged \
                          (the message names the step, subsystem and reason), 4 a replay differs from its record (the \
                          message names the first step), 128+n stopped by signal n (temporary files \
                          removed).";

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
        /// Save the whole world state to FILE (TOML) at the start, every --snapshot-every
        /// steps and at the end; each save replaces the last, whole or not at all.
        #[arg(long, value_name = "FILE")]
        snapshot: Option<PathBuf>,
        /// Save the snapshot at every N-th step (needs --snapshot).
        #[arg(long, value_name = "N")]
        snapshot_every: Option<u64>,
        /// Continue from a snapshot of this scene (to --steps steps in all): bit-identical to
        /// the run that was never stopped.
        #[arg(long, value_name = "FILE")]
        resume: Option<PathBuf>,
        /// Write the state hash of the start and of every step to FILE, for `vsim replay`.
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// Print the summary as one JSON object on stdout (for scripts; no progress bar).
        /// Errors stay a one-line message on stderr with the exit code.
        #[arg(long, conflicts_with = "quiet")]
        json: bool,
        /// Print nothing on success (no summary, no progress bar); errors and warnings still
        /// go to stderr and the exit code tells the outcome.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Run a scene again and compare its state hash at every step with a record written by
    /// `vsim run --record`: names the first step that differs (exit code 4).
    Replay {
        /// The scene file the record was made from.
        scene: PathBuf,
        /// The record.
        record: PathBuf,
        /// The snapshot the recorded run was resumed from, if it was.
        #[arg(long, value_name = "FILE")]
        resume: Option<PathBuf>,
    },
    /// Plan a scene's accuracy: the method chosen per system, its predicted error and cost, and
    /// why each other option was rejected (see `[accuracy]` in docs/scenes.md).
    Plan {
        /// The scene file.
        scene: PathBuf,
        /// Output steps to plan for (default: the scene's world.steps).
        #[arg(long)]
        steps: Option<u64>,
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

/// Writes `text` to stdout: `Ok` when written or when the reader closed the pipe (its choice);
/// otherwise the message is on stderr and the error is exit code 1.
fn print_out(text: &str) -> Result<(), ExitCode> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => {
            print_err(&format!("error: cannot write to standard output: {e}"));
            Err(ExitCode::from(EXIT_IO))
        }
    }
}

/// Writes one line to stderr; a stderr that cannot be written is ignored (nowhere to say it).
fn print_err(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
}

/// `code`, unless writing `text` to stdout failed for a reason other than a closed pipe.
fn finish(text: &str, code: ExitCode) -> ExitCode {
    match print_out(text) {
        Ok(()) => code,
        Err(io) if code == ExitCode::SUCCESS => io,
        Err(_) => code,
    }
}

/// Loads the scene and prints its warnings on stderr.
fn load(scene: &std::path::Path, limit: MemoryLimit) -> Result<Scene, ExitCode> {
    let loaded = Scene::load_with(scene, limit).map_err(|e| {
        print_err(&format!("error: {e}"));
        ExitCode::from(EXIT_INVALID)
    })?;
    for w in &loaded.warnings {
        print_err(&format!("warning: {}: {w}", scene.display()));
    }
    Ok(loaded)
}

fn view_command(
    scene: &std::path::Path,
    port: u16,
    host: std::net::IpAddr,
    limit: MemoryLimit,
) -> ExitCode {
    use vsim_view::{Catalog, Server, ViewOptions};
    let catalog = if scene.is_dir() {
        match Catalog::from_dir(scene, limit) {
            Ok((catalog, refused)) => {
                for e in refused {
                    print_err(&format!("warning: left out: {e}"));
                }
                for entry in catalog.entries() {
                    for w in &entry.scene.warnings {
                        print_err(&format!("warning: {}: {w}", entry.name));
                    }
                }
                catalog
            }
            Err(e) => return report(&e),
        }
    } else {
        match load(scene, limit) {
            Ok(s) => {
                let name = scene
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                Catalog::single(name, s)
            }
            Err(code) => return code,
        }
    };
    let options = ViewOptions {
        host,
        port,
        ..ViewOptions::default()
    };
    match Server::start_catalog(catalog, options) {
        Ok(server) => {
            let banner = format!(
                "vsim view: {} — open {} (Ctrl-C to stop)\n",
                scene.display(),
                server.url()
            );
            if let Err(code) = print_out(&banner) {
                return code;
            }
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

fn render_command(a: &RenderArgs, limit: MemoryLimit) -> ExitCode {
    use vsim_render::{Camera, RenderOptions, parse_size, render};
    let loaded = match load(&a.scene, limit) {
        Ok(s) => s,
        Err(code) => return code,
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
            let text = format!(
                "wrote {} ({} frame(s), {} steps, {} bytes; camera {},{},{}:{},{},{})\n",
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
            finish(&text, ExitCode::SUCCESS)
        }
        Err(e) => report(&e),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = install_signal_handler() {
        print_err(&format!(
            "warning: no signal handler, temporary files may be left: {e}"
        ));
    }
    let limit = cli
        .memory_limit
        .map_or_else(MemoryLimit::available, MemoryLimit::given);
    match cli.command {
        Command::Render(a) => render_command(&a, limit),
        Command::View { scene, port, host } => view_command(&scene, port, host, limit),
        Command::Plan { scene, steps } => {
            let loaded = match load(&scene, limit) {
                Ok(s) => s,
                Err(code) => return code,
            };
            match vsim_sim_runner::plan_scene(&loaded, steps) {
                Ok(_) if !vsim_sim_runner::plan::has_accuracy(&loaded) => finish(
                    &format!(
                        "{}: no accuracy stated; every system runs as configured\n",
                        scene.display()
                    ),
                    ExitCode::SUCCESS,
                ),
                Ok(p) => finish(&p.describe(), ExitCode::SUCCESS),
                Err(e) => report(&e),
            }
        }
        Command::Check { scene } => {
            let loaded = match load(&scene, limit) {
                Ok(s) => s,
                Err(code) => return code,
            };
            // Every check `run` makes: the systems are built too (and dropped).
            if let Err(e) = vsim_sim_runner::World::new(&loaded) {
                return report(&e);
            }
            let n = loaded.particles.as_ref().map_or(0, |p| p.spheres.len());
            let text = format!(
                "{}: ok ({n} spheres, dt = {} s, {} steps)\nmemory: about {} ({}); the limit is {} ({})\n",
                scene.display(),
                loaded.dt,
                loaded.steps,
                vsim_sim_runner::scene::budget::bytes(loaded.memory.total()),
                loaded.memory,
                vsim_sim_runner::scene::budget::bytes(limit.bytes),
                limit.source
            );
            finish(&text, ExitCode::SUCCESS)
        }
        Command::Replay {
            scene,
            record,
            resume,
        } => {
            let loaded = match load(&scene, limit) {
                Ok(s) => s,
                Err(code) => return code,
            };
            match replay_command(&loaded, &record, resume.as_deref()) {
                Ok(o) => finish(
                    &format!(
                        "{}: replay matches {} ({} recorded steps compared, to step {})\n",
                        scene.display(),
                        record.display(),
                        o.compared,
                        o.last_step
                    ),
                    ExitCode::SUCCESS,
                ),
                Err(e) => report(&e),
            }
        }
        Command::Run {
            scene,
            steps,
            every,
            out,
            snapshot,
            snapshot_every,
            resume,
            record,
            json,
            quiet,
        } => {
            let loaded = match load(&scene, limit) {
                Ok(s) => s,
                Err(code) => return code,
            };
            let options = RunOptions {
                steps,
                every,
                out: out.clone(),
                snapshot,
                snapshot_every,
                resume,
                record,
            };
            let mut bar = None;
            let mut on_step = |done: u64, total: u64| {
                if !(json || quiet) {
                    progress(&mut bar, done, total);
                }
            };
            match run_observed(&loaded, &options, &mut on_step) {
                Ok(_) if quiet => ExitCode::SUCCESS,
                Ok(s) if json => finish(
                    &format!("{}\n", summary_json(&scene, &s, &options)),
                    ExitCode::SUCCESS,
                ),
                Ok(s) => {
                    let mut text = summary(&scene, &s, out.as_deref());
                    if let Some(path) = &options.snapshot {
                        let _ = writeln!(
                            text,
                            "snapshot     {} ({} saves, the last at step {})",
                            path.display(),
                            s.snapshots_written,
                            s.steps
                        );
                    }
                    if let Some(path) = &options.record {
                        let _ = writeln!(
                            text,
                            "record       {} ({} state hashes)",
                            path.display(),
                            s.hashes_recorded
                        );
                    }
                    finish(&text, ExitCode::SUCCESS)
                }
                Err(e) => report(&e),
            }
        }
    }
}

/// `vsim replay`: reads the record (and the snapshot it was resumed from) and replays.
fn replay_command(
    scene: &Scene,
    record: &std::path::Path,
    resume: Option<&std::path::Path>,
) -> Result<vsim_sim_runner::record::ReplayOutcome, RunError> {
    let record = vsim_sim_runner::record::Record::read(record)?;
    let snap = match resume {
        Some(path) => {
            let world = vsim_sim_runner::World::new(scene)?;
            let limit = vsim_sim_runner::snapshot::snapshot_byte_limit(&world);
            Some(vsim_sim_runner::Snapshot::read(path, limit)?)
        }
        None => None,
    };
    vsim_sim_runner::record::replay(scene, &record, snap.as_ref())
}

/// Starts the thread that, on SIGINT, SIGTERM or SIGHUP, removes every registered temporary
/// output file and exits with `128 + signal` (130 for Ctrl-C).
fn install_signal_handler() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("vsim-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                vsim_sim_runner::output::cleanup::remove_all_and_exit(128 + sig);
            }
        })?;
    Ok(())
}

/// The progress bar of `vsim run` on stderr (steps per second, time left), made on the first
/// call; hidden when stderr is not a terminal (indicatif draws nothing then). Cleared when the
/// run loop reports its end (`done == total`).
fn progress(bar: &mut Option<indicatif::ProgressBar>, done: u64, total: u64) {
    let bar = bar.get_or_insert_with(|| {
        use std::io::IsTerminal;
        if !std::io::stderr().is_terminal() {
            return indicatif::ProgressBar::hidden();
        }
        let bar =
            indicatif::ProgressBar::new(total).with_finish(indicatif::ProgressFinish::AndClear);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps  {per_sec}  {elapsed} elapsed, {eta} left",
        ) {
            bar.set_style(style);
        }
        bar
    });
    if done >= total {
        bar.finish_and_clear();
    } else {
        bar.set_position(done + 1);
    }
}

fn report(e: &RunError) -> ExitCode {
    print_err(&format!("error: {e}"));
    ExitCode::from(e.exit_code())
}

fn summary(
    scene: &std::path::Path,
    s: &vsim_sim_runner::Summary,
    out: Option<&std::path::Path>,
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "scene        {}", scene.display());
    let _ = writeln!(o, "bodies       {} ({})", s.bodies, s.systems.join(", "));
    let _ = writeln!(o, "steps        {} (t = {:.4} s)", s.steps, s.time);
    if let Some(k) = s.resumed_at {
        let _ = writeln!(o, "resumed      at step {k} from the snapshot");
    }
    let _ = writeln!(
        o,
        "wall time    {:.3} s ({:.3} ms/step)",
        s.wall_seconds,
        1e3 * s.wall_seconds / s.steps.max(1) as f64
    );
    let _ = writeln!(
        o,
        "energy       {:.6e} J -> {:.6e} J (kinetic {:.6e} J -> {:.6e} J)",
        s.energy_start, s.energy_end, s.kinetic_start, s.kinetic_end
    );
    let has = |name| s.systems.contains(&name);
    if has("particles") || has("rigid") || has("cloth") || has("springs") {
        let _ = writeln!(
            o,
            "contacts     {} in the last step, {} at most; {} impacts",
            s.contacts_last, s.contacts_max, s.impacts
        );
    }
    if has("particles") || has("rigid") {
        let _ = writeln!(
            o,
            "penetration  {:.3e} m at most ({:.3} % of the smaller radius)",
            s.max_penetration,
            100.0 * s.max_penetration_ratio
        );
    }
    if let Some(r) = &s.rigid_solver {
        let _ = writeln!(
            o,
            "solver       {}: {} of {} islands direct ({} rows), {} rows Gauss-Seidel in the last step; \
             {} analyses, {} projected-Newton rounds (at most {} per island solve), {} fallbacks over the run",
            r.method,
            r.last.direct_islands,
            r.last.islands,
            r.last.direct_rows,
            r.last.pgs_rows,
            r.analyses,
            r.rounds,
            r.max_island_rounds,
            r.fallbacks
        );
        if r.method == "auto" {
            let c = &r.last;
            let _ = writeln!(
                o,
                "auto         last step: {} chain islands direct, {} priced direct, {} priced \
                 Gauss-Seidel (direct dearer than Gauss-Seidel converged), {} Gauss-Seidel \
                 exact at its sweeps or in an impact",
                c.auto_chains, c.auto_priced_direct, c.auto_priced_pgs, c.auto_pgs_exact
            );
        }
    }
    if has("rope") {
        let _ = writeln!(
            o,
            "rope stretch {:.3e} at most (|g| / l); {} Gauss-Seidel sweeps",
            s.max_rel_violation, s.iterations
        );
    }
    if let Some(p) = &s.plan {
        o.push_str(&p.describe());
        let _ = writeln!(
            o,
            "  planning was {:.2} % of the stepping loop's wall time",
            100.0 * p.seconds() / s.wall_seconds.max(1e-12)
        );
        for line in vsim_sim_runner::plan::measured(p, s) {
            let _ = writeln!(o, "  measured: {line}");
        }
    }
    if let Some(path) = out {
        let _ = writeln!(
            o,
            "wrote        {} ({} frames)",
            path.display(),
            s.frames_written
        );
    }
    o
}

/// `vsim run --json`: the summary as one JSON object. Every field is always present (`null`
/// where a run has no such quantity: no rigid spheres, no plan, no output file); numbers are
/// SI units, floats in their shortest round-trip form (parsed back, the exact `f64`).
fn summary_json(
    scene: &std::path::Path,
    s: &vsim_sim_runner::Summary,
    options: &RunOptions,
) -> serde_json::Value {
    use serde_json::json;
    let path = |p: &Option<PathBuf>| p.as_ref().map(|p| p.display().to_string());
    let rigid = s.rigid_solver.as_ref().map(|r| {
        json!({
            "method": r.method,
            "islands_last": r.last.islands,
            "direct_islands_last": r.last.direct_islands,
            "direct_rows_last": r.last.direct_rows,
            "pgs_rows_last": r.last.pgs_rows,
            "max_direct_islands": r.max_direct_islands,
            "analyses": r.analyses,
            "fallbacks": r.fallbacks,
            "rounds": r.rounds,
            "max_island_rounds": r.max_island_rounds,
            "auto_chains_last": r.last.auto_chains,
            "auto_priced_direct_last": r.last.auto_priced_direct,
            "auto_priced_pgs_last": r.last.auto_priced_pgs,
            "auto_pgs_exact_last": r.last.auto_pgs_exact,
        })
    });
    let plan = s.plan.as_ref().map(|p| {
        json!({
            "text": p.describe(),
            "seconds": p.seconds(),
            "measured": vsim_sim_runner::plan::measured(p, s),
        })
    });
    json!({
        "scene": scene.display().to_string(),
        "bodies": s.bodies,
        "systems": s.systems,
        "steps": s.steps,
        "time": s.time,
        "wall_seconds": s.wall_seconds,
        "energy_start": s.energy_start,
        "energy_end": s.energy_end,
        "kinetic_start": s.kinetic_start,
        "kinetic_end": s.kinetic_end,
        "contacts_last": s.contacts_last,
        "contacts_max": s.contacts_max,
        "impacts": s.impacts,
        "max_penetration": s.max_penetration,
        "max_penetration_ratio": s.max_penetration_ratio,
        "max_rel_violation": s.max_rel_violation,
        "iterations": s.iterations,
        "rigid_solver": rigid,
        "plan": plan,
        "resumed_at": s.resumed_at,
        "out": path(&options.out),
        "frames_written": s.frames_written,
        "snapshot": path(&options.snapshot),
        "snapshots_written": s.snapshots_written,
        "record": path(&options.record),
        "hashes_recorded": s.hashes_recorded,
    })
}
