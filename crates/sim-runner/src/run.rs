//! `vsim run`: step a scene, write its trajectory, summarise.

use crate::error::RunError;
use crate::output::{CsvSink, OutputFile};
use crate::{Scene, World};
use std::path::PathBuf;
use std::time::Instant;
use vsim_math::Real;

/// Options of one run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Steps to run; the scene's `world.steps` when `None`.
    pub steps: Option<u64>,
    /// Write every k-th step (and step 0); `1` when `None`.
    pub every: Option<u64>,
    /// CSV trajectory to write, if any.
    pub out: Option<PathBuf>,
    /// Snapshot file ([`crate::Snapshot`]) to write: at the start, every
    /// `snapshot_every` steps, and at the end of the run (each write replaces the last,
    /// whole or not at all). Not rewritten after a divergence: the last one written holds a
    /// finite state.
    pub snapshot: Option<PathBuf>,
    /// Write the snapshot at every step count divisible by this (needs `snapshot`).
    pub snapshot_every: Option<u64>,
    /// Start from this snapshot instead of the scene's initial state: the world is built from
    /// the scene, not planned (the snapshot holds the methods the saved run used), restored,
    /// and run on to `steps` steps in all (a resumed run ends where the run it continues
    /// would have, bit for bit).
    pub resume: Option<PathBuf>,
    /// Record file ([`crate::record`]) to write: the state hash of the start state and after
    /// every step.
    pub record: Option<PathBuf>,
}

/// What a finished run measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Steps run.
    pub steps: u64,
    /// Simulated time at the end, s.
    pub time: Real,
    /// Wall-clock time of the stepping loop, s (output included).
    pub wall_seconds: f64,
    /// Bodies in the world.
    pub bodies: usize,
    /// Kinetic energy at the start, J.
    pub kinetic_start: Real,
    /// Kinetic energy at the end, J.
    pub kinetic_end: Real,
    /// Total (kinetic + gravitational) energy at the start, J.
    pub energy_start: Real,
    /// Total energy at the end, J.
    pub energy_end: Real,
    /// Contacts in the last step.
    pub contacts_last: usize,
    /// Largest number of contacts in any step.
    pub contacts_max: usize,
    /// Impacts found inside steps, summed over the run.
    pub impacts: u64,
    /// Largest penetration at the end of any step, m.
    pub max_penetration: Real,
    /// Largest penetration relative to the smaller radius, over the run.
    pub max_penetration_ratio: Real,
    /// Frames written to the CSV file.
    pub frames_written: u64,
    /// Systems in the world, by name (`particles`, `cloth`, `rope`).
    pub systems: Vec<&'static str>,
    /// Largest relative constraint violation of the ropes over the run.
    pub max_rel_violation: Real,
    /// Gauss–Seidel sweeps of the ropes' solves, summed over the run.
    pub iterations: u64,
    /// The rigid spheres' contact solver, when the scene has `[rigid]`.
    pub rigid_solver: Option<RigidSolverSummary>,
    /// The accuracy planner's choices, when the scene states an accuracy (`[accuracy]`).
    pub plan: Option<crate::plan::Plan>,
    /// The step the run was resumed at (`--resume`).
    pub resumed_at: Option<u64>,
    /// Snapshots written (`--snapshot`).
    pub snapshots_written: u64,
    /// Steps whose state hash was recorded (`--record`), the start state included.
    pub hashes_recorded: u64,
}

/// What `solver` chose for the rigid spheres' contact islands.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RigidSolverSummary {
    /// The configured method (`auto`, `pgs`, `direct`).
    pub method: &'static str,
    /// The last step's solve: islands, direct islands and rows, Gauss–Seidel rows.
    pub last: vsim_spook_solver::ContactStats,
    /// Largest number of islands solved directly in one step.
    pub max_direct_islands: usize,
    /// Symbolic analyses over the run (a direct island whose contact pattern changed).
    pub analyses: u64,
    /// Direct islands handed to Gauss–Seidel because the active set had not settled.
    pub fallbacks: u64,
    /// Projected-Newton rounds of the direct islands over the run.
    pub rounds: u64,
    /// Most rounds one island's normal solve took in any step.
    pub max_island_rounds: u32,
}

/// Runs `scene` as `options` say.
///
/// On divergence the CSV file is completed with every frame written before the failing step
/// (none of which holds a non-finite value) and the divergence is returned.
///
/// The output is checked and opened before the world is built ([`OutputFile::open`]), so a
/// directory, a missing parent, a missing permission or the scene file itself as `--out` fail
/// before the first step.
///
/// # Errors
/// [`RunError::Diverged`], [`RunError::Output`], or [`RunError::Usage`] for `every = 0` and
/// an output that is the scene file.
pub fn run(scene: &Scene, options: &RunOptions) -> Result<Summary, RunError> {
    run_observed(scene, options, &mut |_, _| {})
}

/// [`run`], calling `on_step(done, total)` before each step (`done` steps taken so far, always
/// below `total`) and `on_step(total, total)` once when the stepping loop has ended, also
/// after a divergence (before the output is completed): what a progress bar needs (the `vsim`
/// binary draws one on a terminal).
///
/// # Errors
/// As [`run`].
pub fn run_observed(
    scene: &Scene,
    options: &RunOptions,
    on_step: &mut dyn FnMut(u64, u64),
) -> Result<Summary, RunError> {
    let steps = options.steps.unwrap_or(scene.steps);
    if steps > crate::scene::MAX_STEPS {
        return Err(RunError::Usage(format!(
            "--steps {steps} exceeds the limit of {}",
            crate::scene::MAX_STEPS
        )));
    }
    let every = options.every.unwrap_or(1);
    if every == 0 {
        return Err(RunError::Usage("--every must be at least 1".into()));
    }
    let snapshot_every = match (options.snapshot_every, &options.snapshot) {
        (Some(0), _) => {
            return Err(RunError::Usage(
                "--snapshot-every must be at least 1".into(),
            ));
        }
        (Some(_), None) => {
            return Err(RunError::Usage(
                "--snapshot-every needs --snapshot FILE".into(),
            ));
        }
        (n, _) => n,
    };
    let rigid_method = scene
        .rigid
        .as_ref()
        .map_or("auto", |r| match r.config.solver {
            vsim_rigid::ContactMethod::Auto => "auto",
            vsim_rigid::ContactMethod::Direct => "direct",
            _ => "pgs",
        });
    let out_err = |path: &std::path::Path| {
        let path = path.to_path_buf();
        move |source| RunError::Output { path, source }
    };
    let file = match &options.out {
        Some(path) => Some(OutputFile::open(path, Some(&scene.path))?),
        None => None,
    };
    let record_file = match &options.record {
        Some(path) => Some(OutputFile::open(path, Some(&scene.path))?),
        None => None,
    };
    if let Some(path) = &options.snapshot {
        // Checked like every output before the first step (the scene itself, a directory, a
        // missing parent); then written by `write_atomic` at each snapshot.
        drop(OutputFile::open(path, Some(&scene.path))?);
    }
    let (mut world, plan) = match &options.resume {
        Some(path) => {
            let mut world = World::new(scene)?;
            let snap = crate::Snapshot::read(path, crate::snapshot::snapshot_byte_limit(&world))?;
            world.restore(&snap)?;
            (world, None)
        }
        None => crate::plan::planned_world(scene, steps)?,
    };
    let resumed_at = options.resume.as_ref().map(|_| world.step_count());
    let mut snapshots_written = 0;
    let mut write_snapshot = |world: &World| match &options.snapshot {
        Some(path) => {
            snapshots_written += 1;
            world.snapshot().write(path)
        }
        None => Ok(()),
    };
    write_snapshot(&world)?;
    let mut hashes_recorded = 0;
    let mut record = match record_file {
        Some(f) => {
            let path = f.path().to_path_buf();
            let mut r = crate::record::RecordWriter::new(f, &world).map_err(out_err(&path))?;
            r.write(&world).map_err(out_err(&path))?;
            hashes_recorded += 1;
            Some(r)
        }
        None => None,
    };
    let mut sink = match file {
        Some(f) => {
            let path = f.path().to_path_buf();
            Some(CsvSink::new(f).map_err(out_err(&path))?)
        }
        None => None,
    };
    let mut summary = Summary {
        bodies: world.body_count(),
        systems: world.systems(),
        kinetic_start: world.kinetic_energy(),
        energy_start: world.kinetic_energy() + world.potential_energy(),
        plan,
        ..Summary::default()
    };
    let t0 = Instant::now();
    if let Some(s) = &mut sink {
        s.write_frame(&world).map_err(out_err(s.target()))?;
        summary.frames_written += 1;
    }
    let mut failure = None;
    let start = world.step_count().min(steps);
    for done in start..steps {
        on_step(done, steps);
        match world.step() {
            Ok(r) => {
                summary.contacts_last = r.contacts;
                summary.contacts_max = summary.contacts_max.max(r.contacts);
                summary.impacts += r.impacts as u64;
                summary.max_penetration = summary.max_penetration.max(r.max_penetration);
                summary.max_penetration_ratio =
                    summary.max_penetration_ratio.max(r.max_penetration_ratio);
                summary.max_rel_violation = summary.max_rel_violation.max(r.max_rel_violation);
                summary.iterations += u64::from(r.iterations);
                if let Some(c) = r.rigid_solve {
                    let rs = summary
                        .rigid_solver
                        .get_or_insert_with(|| RigidSolverSummary {
                            method: rigid_method,
                            ..RigidSolverSummary::default()
                        });
                    rs.last = c;
                    rs.max_direct_islands = rs.max_direct_islands.max(c.direct_islands);
                    rs.analyses += c.analyses as u64;
                    rs.fallbacks += c.fallbacks as u64;
                    rs.rounds += c.rounds as u64;
                    rs.max_island_rounds = rs.max_island_rounds.max(c.max_island_rounds);
                }
            }
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
        if world.step_count() % every == 0
            && let Some(s) = &mut sink
        {
            s.write_frame(&world).map_err(out_err(s.target()))?;
            summary.frames_written += 1;
        }
        if failure.is_none()
            && let Some(r) = &mut record
        {
            r.write(&world).map_err(out_err(r.target()))?;
            hashes_recorded += 1;
        }
        if snapshot_every.is_some_and(|n| world.step_count() % n == 0) {
            write_snapshot(&world)?;
        }
    }
    on_step(steps, steps);
    if failure.is_none() && snapshot_every.is_none_or(|n| world.step_count() % n != 0) {
        write_snapshot(&world)?;
    }
    if let Some(r) = record {
        let path = r.target().to_path_buf();
        r.finish().map_err(out_err(&path))?;
    }
    if let Some(s) = sink {
        let path = s.target().to_path_buf();
        s.finish().map_err(out_err(&path))?;
    }
    summary.wall_seconds = t0.elapsed().as_secs_f64();
    summary.resumed_at = resumed_at;
    summary.snapshots_written = snapshots_written;
    summary.hashes_recorded = hashes_recorded;
    summary.steps = world.step_count();
    summary.time = world.time();
    summary.kinetic_end = world.kinetic_energy();
    summary.energy_end = world.kinetic_energy() + world.potential_energy();
    match failure {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}

/// Builds `scene`'s world and plans it for `steps` output steps (the scene's `world.steps`
/// when `None`), without running it (`vsim plan`). A scene without an accuracy gets an empty
/// plan: every system as configured.
///
/// # Errors
/// [`RunError::Scene`] when a system rejects the scene, [`RunError::Usage`] for too many steps.
pub fn plan_scene(scene: &Scene, steps: Option<u64>) -> Result<crate::plan::Plan, RunError> {
    let steps = steps.unwrap_or(scene.steps);
    if steps > crate::scene::MAX_STEPS {
        return Err(RunError::Usage(format!(
            "--steps {steps} exceeds the limit of {}",
            crate::scene::MAX_STEPS
        )));
    }
    let world = World::new(scene)?;
    Ok(crate::plan::plan(scene, &world, steps))
}
