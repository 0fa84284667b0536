//! The shipped sphere pits (`scenes/rigid_pit_1k.toml`, `scenes/rigid_pit_10k.toml`), read
//! through the runner's own scene loader, in vsim and in Rapier, like for like.
//!
//! Every run gets the same spheres (position, radius, mass, restitution 0, friction 0.5), the
//! same walls, the same `h = 1/60` and the scene's step count (600 steps, 10 s). Rotation is
//! either on in both engines (vsim `rotation = true`, Rapier's default rotating bodies) or off
//! in both (vsim's default, Rapier's `lock_rotations`). Rapier runs at its defaults and over a
//! small grid (solver iterations 1, 2, 4, 8; `length_unit` 1 and 0.1; five of those points at
//! 10k), single thread; the
//! fastest *settled* grid point is "Rapier best". With `--parallel-from FILE` (the binary built
//! with the `parallel` feature) only the best points named in FILE run, on a 2-thread pool.
//!
//! Quality: penetration depth of every sphere pair and sphere–wall contact, as p99 and max
//! relative to the smallest radius, at the end and over the run (the largest p99 and the
//! largest depth seen at any sampled step: every 10th step and the last). Settled: every sphere
//! below 0.1 m/s at the end. Only settled runs count as "best". Step time is the mean time of
//! the steps alone (sampling is outside the timed region): the stepping thread's CPU time for a
//! one-thread run ([`crate::thread_cpu`], read around each stretch of steps between samples;
//! on the shared machine the wall clock also counts the waits for a core), the wall time for a
//! run on more threads. All configurations of a pit
//! are built at once and stepped interleaved, in rounds of 20 steps each in turn, so that a
//! drift of the shared machine's load reaches every configuration alike.

use crate::{pct, penetrations, v32, v64};
use rapier3d::prelude::*;
use std::path::Path;
use std::time::Instant;
use vsim_math::{Aabb, PhaseTimes, Vec3 as DV};
use vsim_rigid::{ParticleConfig, ParticleSystem, RigidConfig, RigidSpheres, SphereDesc};

/// Settled threshold: every sphere slower than this at the end [m/s].
pub const SETTLED_SPEED: f64 = 0.1;
/// The quality bar of today's 20 sweeps: p99 at the end at most this fraction of the smallest
/// radius.
pub const P99_BAR: f64 = 0.0025;
/// Penetration is sampled every this many steps (and at the last).
const SAMPLE_EVERY: usize = 10;

/// One pit scene as loaded.
pub struct PitScene {
    /// Scene file name.
    pub file: String,
    pub spheres: Vec<SphereDesc>,
    pub walls: Aabb,
    pub gravity: DV,
    pub h: f64,
    pub steps: usize,
    pub config: RigidConfig,
    pub min_r: f64,
}

impl PitScene {
    /// Loads `scenes/<file>` with the runner's loader (the same validation as `vsim run`).
    pub fn load(scenes: &Path, file: &str) -> Self {
        let scene = vsim_sim_runner::Scene::load(&scenes.join(file))
            .unwrap_or_else(|e| panic!("loading {file}: {e}"));
        let rigid = scene.rigid.as_ref().expect("a [rigid] scene");
        let walls = scene
            .obstacles
            .boxes
            .first()
            .map(|b| b.0)
            .expect("one walls box");
        let min_r = rigid
            .spheres
            .iter()
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min);
        Self {
            file: file.into(),
            spheres: rigid.spheres.clone(),
            walls,
            gravity: scene.gravity,
            h: scene.dt,
            steps: scene.steps as usize,
            config: RigidConfig {
                gravity: scene.gravity,
                ..rigid.config
            },
            min_r,
        }
    }

    fn radii(&self) -> Vec<f64> {
        self.spheres.iter().map(|s| s.radius).collect()
    }
}

/// One engine configuration's result on a pit.
#[derive(Clone, Debug)]
pub struct PitRun {
    pub engine: String,
    /// `true` when the bodies rotate.
    pub rotation: bool,
    /// Settings in words (sweeps, iterations, length unit).
    pub settings: String,
    pub threads: usize,
    /// Mean time per step [s]: thread CPU time for one thread, wall time for more.
    pub step_s: f64,
    /// Mean wall time per step [s].
    pub wall_s: f64,
    /// Penetration relative to the smallest radius.
    pub p99_end: f64,
    pub max_end: f64,
    pub p99_run: f64,
    pub max_run: f64,
    /// Spheres at or above [`SETTLED_SPEED`] at the end.
    pub moving: usize,
    /// Rapier grid parameters (iterations, length unit), for `--parallel-from`.
    pub rapier: Option<(usize, f32)>,
    /// vsim's phase times summed over the run (zero unless [`Config::timed`]).
    pub phases: PhaseTimes,
}

impl PitRun {
    pub fn settled(&self) -> bool {
        self.moving == 0
    }
}

/// Penetration sampler: p99 and max over the run.
struct Track {
    p99: f64,
    max: f64,
}

impl Track {
    fn new() -> Self {
        Self { p99: 0.0, max: 0.0 }
    }
    fn sample(&mut self, p: &[DV], r: &[f64], walls: Aabb, min_r: f64) -> (f64, f64) {
        let d = penetrations(p, r, Some((walls.min, walls.max)));
        let (a, b) = (pct(&d, 0.99) / min_r, pct(&d, 1.0) / min_r);
        self.p99 = self.p99.max(a);
        self.max = self.max.max(b);
        (a, b)
    }
}

fn moving(v: impl Iterator<Item = DV>) -> usize {
    v.filter(|v| v.length() >= SETTLED_SPEED).count()
}

/// One engine configuration, built and ready to step.
enum Sim {
    Rigid(Box<RigidSpheres>),
    Particles(Box<ParticleSystem>),
    Rapier(Box<PhysicsWorld>, Vec<RigidBodyHandle>),
}

impl Sim {
    /// One step; vsim's SPOOK contacts also return their phase times (zero unless
    /// [`Config::timed`]).
    fn step(&mut self, h: f64) -> Option<PhaseTimes> {
        match self {
            Sim::Rigid(sys) => {
                return Some(sys.step(h).expect("no divergence").phases);
            }
            Sim::Particles(sys) => {
                sys.step(h).expect("no divergence");
            }
            Sim::Rapier(w, _) => w.step(),
        }
        None
    }
    fn positions(&self) -> Vec<DV> {
        match self {
            Sim::Rigid(sys) => sys.positions().to_vec(),
            Sim::Particles(sys) => sys.positions().to_vec(),
            Sim::Rapier(w, hs) => hs.iter().map(|h| v64(w.bodies[*h].translation())).collect(),
        }
    }
    fn moving(&self) -> usize {
        match self {
            Sim::Rigid(sys) => moving(sys.velocities().iter().copied()),
            Sim::Particles(sys) => moving(sys.velocities().iter().copied()),
            Sim::Rapier(w, hs) => moving(hs.iter().map(|h| v64(w.bodies[*h].linvel()))),
        }
    }
}

/// A configuration to run: the engine and its row's labels.
pub struct Config {
    sim: Sim,
    run: PitRun,
}

impl Config {
    /// With vsim's SPOOK contacts: their phase times on (`RigidSpheres::set_timings`, the
    /// same bits), summed into [`PitRun::phases`].
    pub fn timed(mut self) -> Self {
        if let Sim::Rigid(sys) = &mut self.sim {
            sys.set_timings(true);
        }
        self
    }
}

fn row(engine: &str, rotation: bool, settings: String, threads: usize) -> PitRun {
    PitRun {
        engine: engine.into(),
        rotation,
        settings,
        threads,
        step_s: 0.0,
        wall_s: 0.0,
        p99_end: 0.0,
        max_end: 0.0,
        p99_run: 0.0,
        max_run: 0.0,
        moving: 0,
        rapier: None,
        phases: PhaseTimes::default(),
    }
}

/// vsim's SPOOK contacts at the scene's settings, rotation on or off.
pub fn vsim_rigid(s: &PitScene, rotation: bool) -> Config {
    let config = RigidConfig {
        rotation,
        ..s.config
    };
    let walls = [vsim_rigid::StaticShape::BoxInside(s.walls)];
    let sys = RigidSpheres::new(config, &s.spheres, &walls).expect("valid scene");
    Config {
        sim: Sim::Rigid(Box::new(sys)),
        run: row(
            "vsim SPOOK contacts",
            rotation,
            format!("{} sweeps + warm start", config.iterations),
            1,
        ),
    }
}

/// [`vsim_rigid`] with its threads on (`RigidSpheres::set_parallel`: the broad phase's pair
/// loop and the contact kernel's colours on rayon's pool; the same bits as one thread).
#[cfg(feature = "parallel")]
pub fn vsim_rigid_threads(s: &PitScene, rotation: bool, threads: usize) -> Config {
    let mut c = vsim_rigid(s, rotation);
    if let Sim::Rigid(sys) = &mut c.sim {
        sys.set_parallel(true);
    }
    c.run.threads = threads;
    c
}

/// vsim's particle system (Newton–Coulomb impulses, no rotation) on the same spheres.
pub fn vsim_particles(s: &PitScene) -> Config {
    let config = ParticleConfig {
        gravity: s.gravity,
        ..ParticleConfig::default()
    };
    let walls = [vsim_rigid::StaticShape::BoxInside(s.walls)];
    let sys = ParticleSystem::new(config, &s.spheres, &walls).expect("valid scene");
    Config {
        sim: Sim::Particles(Box::new(sys)),
        run: row("vsim [particles] impulses", false, "defaults".into(), 1),
    }
}

/// Rapier on the same spheres in a box of six thick fixed cuboids.
pub fn rapier(
    s: &PitScene,
    rotation: bool,
    iterations: usize,
    length_unit: f32,
    threads: usize,
) -> Config {
    let mut w = PhysicsWorld::default();
    w.integration_parameters.dt = s.h as f32;
    w.integration_parameters.num_solver_iterations = iterations;
    w.integration_parameters.length_unit = length_unit;
    w.gravity = v32(s.gravity);
    let (lo, hi) = (s.walls.min, s.walls.max);
    let c = (lo + hi) * 0.5;
    let e = (hi - lo) * 0.5;
    let t = 1.0;
    let e0 = s.spheres[0].restitution as f32;
    let mu0 = s.spheres[0].friction as f32;
    for k in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut he = e + DV::splat(t);
            he[k] = t * 0.5;
            let mut pos = c;
            pos[k] += sign * (e[k] + t * 0.5);
            w.insert(
                RigidBodyBuilder::fixed().translation(v32(pos)),
                ColliderBuilder::cuboid(he.x as f32, he.y as f32, he.z as f32)
                    .restitution(e0)
                    .friction(mu0),
            );
        }
    }
    let handles: Vec<RigidBodyHandle> = s
        .spheres
        .iter()
        .map(|b| {
            let mut body = RigidBodyBuilder::dynamic()
                .translation(v32(b.position))
                .linvel(v32(b.velocity));
            if !rotation {
                body = body.lock_rotations();
            }
            w.insert(
                body,
                ColliderBuilder::ball(b.radius as f32)
                    .mass(b.mass as f32)
                    .restitution(b.restitution as f32)
                    .friction(b.friction as f32),
            )
            .0
        })
        .collect();
    let mut run = row(
        "Rapier 0.36",
        rotation,
        format!(
            "{iterations} iterations; length_unit {length_unit}{}",
            if iterations == 4 && length_unit == 1.0 {
                " (defaults)"
            } else {
                ""
            }
        ),
        threads,
    );
    run.rapier = Some((iterations, length_unit));
    Config {
        sim: Sim::Rapier(Box::new(w), handles),
        run,
    }
}

/// Steps every configuration through the scene, interleaved: rounds of [`ROUND`] steps, each
/// configuration in turn, so that a drift in the machine's load reaches them all alike.
/// Penetration is sampled every [`SAMPLE_EVERY`] steps outside the timed calls.
pub fn run_interleaved(s: &PitScene, mut configs: Vec<Config>) -> Vec<PitRun> {
    let r = s.radii();
    let mut tracks: Vec<Track> = configs.iter().map(|_| Track::new()).collect();
    let mut times = vec![0.0f64; configs.len()];
    let mut cpu = vec![0.0f64; configs.len()];
    let mut phases = vec![PhaseTimes::default(); configs.len()];
    let mut k0 = 0;
    while k0 < s.steps {
        let k1 = (k0 + ROUND).min(s.steps);
        for ((((c, t), tr), ph), cp) in configs
            .iter_mut()
            .zip(&mut times)
            .zip(&mut tracks)
            .zip(&mut phases)
            .zip(&mut cpu)
        {
            let mut c0 = crate::thread_cpu();
            for k in k0..k1 {
                let t0 = Instant::now();
                let p = c.sim.step(s.h);
                *t += t0.elapsed().as_secs_f64();
                if let Some(p) = p {
                    ph.broad += p.broad;
                    ph.narrow += p.narrow;
                    ph.solve += p.solve;
                    ph.integrate += p.integrate;
                }
                if k % SAMPLE_EVERY == 0 && k + 1 < s.steps {
                    *cp += crate::thread_cpu() - c0;
                    tr.sample(&c.sim.positions(), &r, s.walls, s.min_r);
                    c0 = crate::thread_cpu();
                }
            }
            *cp += crate::thread_cpu() - c0;
        }
        k0 = k1;
        eprint!("\r  {}: {k0}/{} steps", s.file, s.steps);
    }
    eprintln!();
    configs
        .into_iter()
        .zip(tracks)
        .zip(times)
        .zip(phases)
        .zip(cpu)
        .map(|((((c, mut tr), t), ph), cp)| {
            let (p99_end, max_end) = tr.sample(&c.sim.positions(), &r, s.walls, s.min_r);
            let mut run = c.run;
            run.wall_s = t / s.steps as f64;
            run.step_s = if run.threads == 1 {
                cp / s.steps as f64
            } else {
                run.wall_s
            };
            run.p99_end = p99_end;
            run.max_end = max_end;
            run.p99_run = tr.p99;
            run.max_run = tr.max;
            run.moving = c.sim.moving();
            run.phases = ph;
            log(&s.file, &run);
            run
        })
        .collect()
}

/// Steps per configuration per round of [`run_interleaved`].
const ROUND: usize = 20;

/// The Rapier search grid: (solver iterations, length unit).
pub const RAPIER_GRID: [(usize, f32); 8] = [
    (4, 1.0),
    (1, 1.0),
    (2, 1.0),
    (8, 1.0),
    (1, 0.1),
    (2, 0.1),
    (4, 0.1),
    (8, 0.1),
];

/// The 10k pit's grid: the defaults and the four points nearest the 1k pit's best (a 10k run
/// costs ten 1k runs).
pub const RAPIER_GRID_10K: [(usize, f32); 5] = [(4, 1.0), (1, 1.0), (2, 1.0), (1, 0.1), (2, 0.1)];

/// One line per finished run, on stderr (a long run shows its progress and keeps its figures
/// if stopped).
fn log(file: &str, r: &PitRun) {
    eprintln!(
        "    {file} | {} | rotation {} | {} | {:.3} ms/step | p99 end {:.3} % | max run {:.3} % | moving {}",
        r.engine,
        r.rotation,
        r.settings,
        r.step_s * 1e3,
        r.p99_end * 100.0,
        r.max_run * 100.0,
        r.moving
    );
}

/// Every run on one pit (single thread), in a fixed order.
pub fn all_runs(s: &PitScene, grid: &[(usize, f32)]) -> Vec<PitRun> {
    let mut configs = Vec::new();
    for rotation in [true, false] {
        configs.push(vsim_rigid(s, rotation));
        for &(it, lu) in grid {
            configs.push(rapier(s, rotation, it, lu, 1));
        }
    }
    configs.push(vsim_particles(s));
    run_interleaved(s, configs)
}

/// The fastest settled single-thread Rapier run with the given rotation.
pub fn rapier_best(runs: &[PitRun], rotation: bool) -> Option<&PitRun> {
    runs.iter()
        .filter(|r| r.rapier.is_some() && r.threads == 1 && r.rotation == rotation && r.settled())
        .min_by(|a, b| a.step_s.total_cmp(&b.step_s))
}

/// Rapier at its defaults with the given rotation.
pub fn rapier_default(runs: &[PitRun], rotation: bool) -> Option<&PitRun> {
    runs.iter()
        .find(|r| r.rapier == Some((4, 1.0)) && r.threads == 1 && r.rotation == rotation)
}
