//! The simulation thread: owns the [`World`], steps it in real time, applies the page's
//! commands, and hands every client the encoded frames.
//!
//! Real time: each tick (60 per second) adds `wall time × speed` to a budget of simulated time
//! and takes steps of `dt` while the budget lasts, for at most 12 ms of wall time per tick (a
//! scene too heavy for real time then runs slower instead of falling ever further behind). The
//! viewer only decides *when* `World::step` is called; the steps themselves are the same as in
//! `vsim run`, so the simulation's results do not depend on the viewer.
//!
//! The simulation waits for its first page: it starts running when the first client connects
//! (or on Play), so a page opened late still sees the scene from step 0. When the last page
//! leaves a running simulation, it pauses until the next page connects (nobody watches it). Reset rebuilds the
//! world from the scene, parameters included (the speed, a viewer setting, is kept), with the
//! accuracy planner's choice the scene was loaded with (a scene stating an accuracy is planned
//! once when loaded; the plan goes to the page in the scene message). Loading
//! another scene of the catalog does the same with that scene, and starts it.

use super::catalog::Catalog;
use super::mailbox::{Kind, Mailbox};
use super::params;
use super::protocol::{
    BoxInfo, CatalogMsg, Command, FrameMsg, MeshInfo, ParamInfo, PolylineInfo,
    QUANTITY_PENETRATION, QUANTITY_ROPE_VIOLATION, SceneMsg, encode_notice, v3,
};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use vsim_sim_runner::plan::Plan;
use vsim_sim_runner::scene::BoxKind;
use vsim_sim_runner::{Scene, StepReport, World};

/// One tick of the real-time loop.
const TICK: Duration = Duration::from_micros(16_667);
/// Wall time a tick may spend stepping.
const STEP_BUDGET: Duration = Duration::from_millis(12);
/// A frame is sent at least this often even when nothing changed.
const HEARTBEAT: Duration = Duration::from_millis(500);
/// Speeds the page may ask for.
pub const SPEED_RANGE: (f64, f64) = (1.0 / 64.0, 16.0);

/// What the connections tell the simulation thread.
pub enum ToSim {
    /// A client connected; its messages go to the mailbox.
    Join(u64, Arc<Mailbox>),
    /// A client left.
    Leave(u64),
    /// A command of client `id`.
    Command(u64, Command),
    /// A refusal to tell client `id` about (sent through the sim thread to keep order).
    Refused(u64, String),
    /// Stop the thread.
    Shutdown,
}

struct Sim {
    catalog: Catalog,
    current: usize,
    scene: Scene,
    world: World,
    /// The accuracy planner's choice for the current scene (when it states an accuracy), kept
    /// so that Reset restores the very method the page was shown, without planning again.
    plan: Option<Plan>,
    /// Whether a page has connected (or Play was pressed) once: the simulation waits for it.
    started: bool,
    /// Paused because the last page left while it ran (the next page resumes it).
    idle: bool,
    /// The body being dragged and its target: pulled before every step until released.
    held: Option<(u32, [f64; 3])>,
    /// Wall time of the last step, s.
    step_seconds: f64,
    params: Vec<ParamInfo>,
    running: bool,
    diverged: bool,
    speed: f64,
    budget: f64,
    last: StepReport,
    clients: Vec<(u64, Arc<Mailbox>)>,
    frame: FrameMsg,
    dirty: bool,
}

impl Sim {
    fn scene_msg(&self) -> Arc<Vec<u8>> {
        let o = self.world.obstacles();
        let mut msg = SceneMsg {
            planes: o.planes.iter().map(|&(n, d)| (v3(n), d as f32)).collect(),
            boxes: o
                .boxes
                .iter()
                .map(|&(b, k)| BoxInfo {
                    min: v3(b.min),
                    max: v3(b.max),
                    solid: k == BoxKind::Solid,
                })
                .collect(),
            spheres: o
                .spheres
                .iter()
                .map(|s| (v3(s.centre), s.radius as f32))
                .collect(),
            params: self.params.clone(),
            name: self
                .catalog
                .get(self.current)
                .map_or_else(String::new, |e| e.name.clone()),
            plan: self.plan.as_ref().map_or_else(String::new, Plan::describe),
            ..SceneMsg::default()
        };
        for (p, v) in msg.params.iter_mut().zip(self.current_params()) {
            p.value = v;
        }
        self.world
            .for_each_body(|_, _, _, r| msg.body_radii.push(r as f32));
        let id32 = |i: usize| u32::try_from(i).unwrap_or(u32::MAX);
        self.world.for_each_mesh(|m| {
            msg.meshes.push(MeshInfo {
                first_body: id32(m.first_body),
                vertices: id32(m.positions.len()),
                triangles: m.triangles.to_vec(),
            });
        });
        // Masses are kept only from the first rope particle on (the page needs them there).
        let mut rope_from = usize::MAX;
        self.world
            .for_each_polyline(|l| rope_from = rope_from.min(l.first_body));
        let mut masses = Vec::new();
        self.world.for_each_body_mass(|id, m, pinned| {
            if id >= rope_from {
                masses.push(m as f32);
            }
            if pinned {
                msg.pinned.push(id32(id));
            }
        });
        self.world.for_each_polyline(|l| {
            let from = l.first_body - rope_from;
            let ids = from..from + l.positions.len();
            msg.polylines.push(PolylineInfo {
                first_body: id32(l.first_body),
                masses: masses.get(ids).map_or_else(Vec::new, <[f32]>::to_vec),
            });
        });
        if msg.body_radii.iter().any(|&r| r > 0.0) {
            msg.quantities |= QUANTITY_PENETRATION;
        }
        if !msg.polylines.is_empty() {
            msg.quantities |= QUANTITY_ROPE_VIOLATION;
        }
        let mut out = Vec::new();
        msg.encode(&mut out);
        Arc::new(out)
    }

    fn catalog_msg(&self) -> Arc<Vec<u8>> {
        let msg = CatalogMsg {
            current: u16::try_from(self.current).unwrap_or(u16::MAX),
            names: self
                .catalog
                .entries()
                .iter()
                .map(|e| e.name.clone())
                .collect(),
        };
        let mut out = Vec::new();
        msg.encode(&mut out);
        Arc::new(out)
    }

    /// Replaces the world by a fresh one of scene `index` (parameters from the scene) and
    /// tells every client.
    fn load(&mut self, index: usize) -> Result<(), String> {
        let entry = self
            .catalog
            .get(index)
            .ok_or_else(|| format!("no scene {index} (there are {})", self.catalog.len()))?;
        let changed = index != self.current;
        let (world, plan) = if changed {
            vsim_sim_runner::plan::planned_world(&entry.scene, entry.scene.steps)
                .map_err(|e| e.to_string())?
        } else {
            // Reset: the scene's world with the plan it was shown (planning again could pick
            // another of two near-equal options, its costs being timed).
            let mut world = World::new(&entry.scene).map_err(|e| e.to_string())?;
            if let Some(p) = &self.plan {
                p.apply(&mut world).map_err(|e| e.to_string())?;
            }
            (world, self.plan.take())
        };
        self.plan = plan;
        self.scene = entry.scene.clone();
        self.params = params::describe(&self.scene, &world);
        self.world = world;
        // The page shows each system's phase times live (a clock read per phase and step).
        self.world.set_timings(true);
        self.current = index;
        self.diverged = false;
        self.held = None;
        self.last = StepReport::default();
        self.budget = 0.0;
        if changed {
            let catalog = self.catalog_msg();
            self.send(None, Kind::Catalog, &catalog);
        }
        let msg = self.scene_msg();
        self.send(None, Kind::Scene, &msg);
        Ok(())
    }

    fn current_params(&self) -> Vec<f64> {
        let mut v = Vec::new();
        params::values(&self.world, &mut v);
        v
    }

    fn frame_msg(&mut self) -> Arc<Vec<u8>> {
        let f = &mut self.frame;
        f.step = self.world.step_count();
        f.time = self.world.time();
        f.kinetic = self.world.kinetic_energy();
        f.potential = self.world.potential_energy();
        f.contacts = u32::try_from(self.last.contacts).unwrap_or(u32::MAX);
        f.max_penetration = self.last.max_penetration;
        f.max_penetration_ratio = self.last.max_penetration_ratio;
        f.max_rel_violation = self.last.max_rel_violation;
        f.step_seconds = self.step_seconds;
        f.running = self.running;
        f.speed = self.speed;
        f.phases.clear();
        self.world.for_each_phase_times(|name, t| {
            let s = |d: std::time::Duration| d.as_secs_f64();
            f.phases.push((
                name.to_string(),
                [s(t.broad), s(t.narrow), s(t.solve), s(t.integrate)],
            ));
        });
        params::values(&self.world, &mut f.params);
        f.bodies.clear();
        self.world.for_each_body(|_, x, _, _| f.bodies.push(v3(x)));
        f.meshes.clear();
        self.world
            .for_each_mesh(|m| f.meshes.push(m.positions.iter().map(|&p| v3(p)).collect()));
        f.polylines.clear();
        self.world.for_each_polyline(|l| {
            f.polylines
                .push(l.positions.iter().map(|&p| v3(p)).collect())
        });
        let mut out = Vec::new();
        f.encode(&mut out);
        Arc::new(out)
    }

    /// Posts `msg` to client `to` (or every client): never blocks, whatever the client does.
    fn send(&mut self, to: Option<u64>, kind: Kind, msg: &Arc<Vec<u8>>) {
        // A client whose connection has ended is forgotten.
        self.clients.retain(|(_, m)| !m.is_closed());
        for (id, m) in &self.clients {
            if to.is_none_or(|t| t == *id) {
                m.post(kind, Arc::clone(msg));
            }
        }
    }

    fn notice(&mut self, to: Option<u64>, level: u8, text: &str) {
        self.send(to, Kind::Notice, &Arc::new(encode_notice(level, text)));
    }

    fn step_once(&mut self) -> bool {
        if let Some((id, target)) = self.held
            && self
                .world
                .drag(id as usize, vsim_math::Vec3::from_array(target))
                .is_err()
        {
            self.held = None;
        }
        let t0 = Instant::now();
        let stepped = self.world.step();
        self.step_seconds = t0.elapsed().as_secs_f64();
        match stepped {
            Ok(r) => {
                self.last = r;
                self.dirty = true;
                true
            }
            Err(e) => {
                self.running = false;
                self.diverged = true;
                self.dirty = true;
                let text = format!("{e}; press reset to start again");
                self.notice(None, 2, &text);
                false
            }
        }
    }

    fn command(&mut self, from: u64, c: Command) {
        self.dirty = true;
        match c {
            Command::Play | Command::Step if self.diverged => {
                self.notice(
                    Some(from),
                    1,
                    "refused: the simulation diverged; reset first",
                );
            }
            Command::Play => {
                self.running = true;
                self.started = true;
                self.budget = 0.0;
            }
            Command::Pause => self.running = false,
            Command::Step => {
                self.running = false;
                self.step_once();
            }
            Command::Reset => {
                if let Err(e) = self.load(self.current) {
                    self.notice(None, 2, &e);
                }
            }
            Command::Load(i) => match self.load(usize::from(i)) {
                Ok(()) => {
                    self.running = true;
                    self.started = true;
                }
                Err(e) => self.notice(Some(from), 1, &format!("refused: {e}")),
            },
            Command::Speed(s) => {
                if (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&s) {
                    self.speed = s;
                } else {
                    let text = format!(
                        "refused: speed {s} is outside [{}, {}]",
                        SPEED_RANGE.0, SPEED_RANGE.1
                    );
                    self.notice(Some(from), 1, &text);
                }
            }
            Command::SetParam(i, v) => {
                if let Err(why) = params::set(&mut self.world, &self.params, i, v) {
                    self.notice(Some(from), 1, &format!("refused: {why}"));
                }
            }
            Command::Drag(id, target) => {
                // Checked now (a refusal is answered at once), then held: the body is pulled
                // before every step, also while the pointer rests, until Release.
                match self
                    .world
                    .drag(id as usize, vsim_math::Vec3::from_array(target))
                {
                    Ok(()) => self.held = Some((id, target)),
                    Err(e) => {
                        self.held = None;
                        self.notice(Some(from), 1, &format!("refused: {e}"));
                    }
                }
            }
            Command::Release => self.held = None,
            // Flow control between the page and its connection; never reaches here.
            Command::Ack => {}
        }
    }

    fn tick(&mut self, wall: Duration) {
        if !self.running {
            return;
        }
        let dt = self.world.dt();
        // At most a quarter of a second of catching up.
        self.budget =
            (self.budget + wall.as_secs_f64() * self.speed).min(0.25 * self.speed.max(1.0));
        let start = Instant::now();
        while self.budget >= dt && self.running {
            if !self.step_once() {
                break;
            }
            self.budget -= dt;
            if start.elapsed() > STEP_BUDGET {
                self.budget = 0.0;
                break;
            }
        }
    }
}

/// Runs the simulation thread until [`ToSim::Shutdown`] or until every sender is gone.
///
/// # Errors
/// [`vsim_sim_runner::RunError`] when the world cannot be built.
pub fn run(catalog: Catalog, rx: &Receiver<ToSim>) -> Result<(), vsim_sim_runner::RunError> {
    let scene = catalog
        .get(0)
        .ok_or_else(|| vsim_sim_runner::RunError::Usage("no scene to view".into()))?
        .scene
        .clone();
    let (mut world, plan) = vsim_sim_runner::plan::planned_world(&scene, scene.steps)?;
    world.set_timings(true);
    let params = params::describe(&scene, &world);
    let mut sim = Sim {
        catalog,
        current: 0,
        scene,
        world,
        plan,
        started: false,
        idle: false,
        held: None,
        step_seconds: 0.0,
        params,
        running: false,
        diverged: false,
        speed: 1.0,
        budget: 0.0,
        last: StepReport::default(),
        clients: Vec::new(),
        frame: FrameMsg::default(),
        dirty: true,
    };
    let mut last_tick = Instant::now();
    let mut next = last_tick + TICK;
    let mut last_sent = last_tick;
    loop {
        let timeout = next.saturating_duration_since(Instant::now());
        match rx.recv_timeout(timeout) {
            Ok(ToSim::Join(id, mailbox)) => {
                if !sim.started || sim.idle {
                    // The first page starts the simulation, from step 0; a page arriving after
                    // all had left resumes it where it stopped.
                    sim.started = true;
                    sim.idle = false;
                    sim.running = true;
                    sim.budget = 0.0;
                    last_tick = Instant::now();
                }
                mailbox.post(Kind::Catalog, sim.catalog_msg());
                mailbox.post(Kind::Scene, sim.scene_msg());
                mailbox.post(Kind::Frame, sim.frame_msg());
                sim.clients.push((id, mailbox));
            }
            Ok(ToSim::Leave(id)) => {
                sim.clients.retain(|(c, m)| *c != id && !m.is_closed());
                if sim.clients.is_empty() && sim.running {
                    // Nobody watches: wait (without spending the machine) for the next page.
                    sim.running = false;
                    sim.idle = true;
                }
            }
            Ok(ToSim::Command(id, c)) => sim.command(id, c),
            Ok(ToSim::Refused(id, why)) => sim.notice(Some(id), 1, &format!("refused: {why}")),
            Ok(ToSim::Shutdown) | Err(RecvTimeoutError::Disconnected) => return Ok(()),
            Err(RecvTimeoutError::Timeout) => {}
        }
        let now = Instant::now();
        if now < next {
            continue;
        }
        sim.tick(now - last_tick);
        last_tick = now;
        next = now + TICK;
        if (sim.dirty || now - last_sent >= HEARTBEAT) && !sim.clients.is_empty() {
            let frame = sim.frame_msg();
            sim.send(None, Kind::Frame, &frame);
            sim.dirty = false;
            last_sent = now;
        }
    }
}
