//! `vsim view`: the protocol over a real local WebSocket, refusals that leave the simulation
//! unharmed, the server under abuse (a client that stops reading, slow request heads, oversized
//! heads, too many viewers; loopback only, each test a few seconds), the catalog, parameters,
//! dragging, and the page end to end in headless Chromium (skipped, with a message, when
//! Chromium is not installed unless `VSIM_REQUIRE_BROWSER` is set).

use serde_json::{Value, json};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket};
use vsim_sim_runner::{Scene, World};
use vsim_view::protocol::{
    Command, FrameMsg, SceneMsg, ServerMsg, VERSION, decode_server, encode_command,
};
use vsim_view::{Server, ViewOptions};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn start(scene: &str) -> (Server, Scene) {
    let s = Scene::load(&repo(scene)).unwrap();
    let options = ViewOptions {
        port: 0,
        ..ViewOptions::default()
    };
    (Server::start(s.clone(), options).unwrap(), s)
}

struct Client {
    ws: WebSocket<TcpStream>,
    notices: Vec<(u8, String)>,
}

impl Client {
    fn connect(server: &Server) -> Self {
        let stream = TcpStream::connect(server.addr()).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let url = format!("ws://{}/ws", server.addr());
        let (ws, _) = tungstenite::client(url.as_str(), stream).unwrap();
        Self {
            ws,
            notices: Vec::new(),
        }
    }

    fn next(&mut self) -> ServerMsg {
        loop {
            match self.ws.read().unwrap() {
                Message::Binary(b) => {
                    let m = decode_server(&b).unwrap();
                    match &m {
                        ServerMsg::Notice(level, text) => self.notices.push((*level, text.clone())),
                        // Like the page: ack every frame taken, or the server stops sending.
                        ServerMsg::Frame(_) => self.send(&Command::Ack),
                        _ => {}
                    }
                    return m;
                }
                Message::Ping(_) | Message::Pong(_) => {}
                other => panic!("unexpected {other:?}"),
            }
        }
    }

    fn scene(&mut self) -> SceneMsg {
        loop {
            if let ServerMsg::Scene(s) = self.next() {
                return s;
            }
        }
    }

    /// The first frame for which `pred` holds (within 5 s).
    fn frame_where(&mut self, pred: impl Fn(&FrameMsg) -> bool) -> FrameMsg {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            if let ServerMsg::Frame(f) = self.next() {
                if pred(&f) {
                    return f;
                }
            }
        }
        panic!("no such frame within 5 s");
    }

    /// The next notice (within 5 s).
    fn notice(&mut self) -> (u8, String) {
        let n = self.notices.len();
        let t0 = Instant::now();
        while self.notices.len() == n {
            assert!(
                t0.elapsed() < Duration::from_secs(5),
                "no notice within 5 s"
            );
            self.next();
        }
        self.notices[n].clone()
    }

    fn send(&mut self, c: &Command) {
        self.ws.send(Message::binary(encode_command(c))).unwrap();
    }

    fn send_raw(&mut self, m: Message) {
        self.ws.send(m).unwrap();
    }
}

/// The body positions of `scene` after `steps` steps of `dt`, computed without the viewer,
/// rounded to the wire's `f32`.
fn reference(scene: &Scene, steps: u64, dt: Option<f64>) -> Vec<[f32; 3]> {
    let mut w = World::new(scene).unwrap();
    if let Some(dt) = dt {
        w.set_dt(dt).unwrap();
    }
    for _ in 0..steps {
        w.step().unwrap();
    }
    let mut out = Vec::new();
    w.for_each_body(|_, x, _, _| out.push([x.x as f32, x.y as f32, x.z as f32]));
    out
}

#[test]
fn a_client_round_trip_over_a_real_websocket() {
    let (server, scene) = start("scenes/bounce.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    assert_eq!(s.planes, vec![([0.0, 1.0, 0.0], 0.0)]);
    assert_eq!(s.body_radii, vec![0.1]);
    assert_eq!(s.params[0].name, "dt");
    assert_eq!(s.params[0].value, scene.dt);

    // It runs: the step count advances.
    let first = c.frame_where(|_| true);
    c.frame_where(|f| f.step > first.step + 3);

    // Pause: the frames stop advancing.
    c.send(&Command::Pause);
    let paused = c.frame_where(|f| !f.running);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(700) {
        if let ServerMsg::Frame(f) = c.next() {
            assert_eq!(f.step, paused.step, "stepped while paused");
        }
    }

    // Reset, then single steps: the state equals a run of the same scene without the viewer.
    c.send(&Command::Reset);
    c.scene();
    let f0 = c.frame_where(|f| f.step == 0);
    assert_eq!(f0.bodies, reference(&scene, 0, None));
    for _ in 0..5 {
        c.send(&Command::Step);
    }
    let f5 = c.frame_where(|f| f.step == 5);
    assert_eq!(f5.bodies, reference(&scene, 5, None));
    assert!(!f5.running);
    assert!(
        f5.step_seconds > 0.0 && f5.step_seconds < 1.0,
        "{}",
        f5.step_seconds
    );

    // A parameter change reaches the simulation: the frames report the new dt, and the
    // next steps use it.
    let half = scene.dt / 2.0;
    c.send(&Command::SetParam(0, half));
    c.frame_where(|f| f.params[0] == half);
    for _ in 0..4 {
        c.send(&Command::Step);
    }
    let f9 = c.frame_where(|f| f.step == 9);
    assert!((f9.time - (5.0 * scene.dt + 4.0 * half)).abs() < 1e-12);
    // Reset restores the scene's parameters too: dt is the scene's again, and the steps
    // after it equal a run of the scene without the viewer.
    c.send(&Command::Reset);
    let s = c.scene();
    assert_eq!(
        s.params[0].value, scene.dt,
        "the scene message after a reset"
    );
    let f0 = c.frame_where(|f| f.step == 0);
    assert_eq!(f0.params[0], scene.dt, "reset kept the changed dt");
    for _ in 0..4 {
        c.send(&Command::Step);
    }
    let f4 = c.frame_where(|f| f.step == 4);
    assert_eq!(f4.bodies, reference(&scene, 4, None));
    assert!((f4.time - 4.0 * scene.dt).abs() < 1e-15);

    // Speed is accepted and reported.
    c.send(&Command::Speed(0.25));
    c.frame_where(|f| f.speed == 0.25);
    server.shutdown();
}

#[test]
fn the_simulation_waits_for_the_first_page_then_runs() {
    let (server, _) = start("scenes/bounce.toml");
    // No page yet: nothing steps (a started simulation would be ~25 steps on by now).
    std::thread::sleep(Duration::from_millis(400));
    let mut c = Client::connect(&server);
    c.scene();
    let first = c.frame_where(|_| true);
    // Step 0, or a step or two on when the first ticks' frames replaced it before it was read.
    assert!(
        first.step <= 3,
        "the simulation ran before any page connected: step {}",
        first.step
    );
    // The page's arrival starts it.
    let f = c.frame_where(|f| f.step > 5);
    assert!(f.running);
    // The page leaves: the simulation waits (400 ms would be ~25 steps), and the next page
    // resumes it from where it stopped.
    let left_at = c.frame_where(|_| true).step;
    drop(c);
    std::thread::sleep(Duration::from_millis(400));
    let mut c = Client::connect(&server);
    c.scene();
    let back = c.frame_where(|_| true);
    assert!(
        back.step <= left_at + 6,
        "ran with nobody watching: left at {left_at}, back at {}",
        back.step
    );
    c.frame_where(|f| f.step > back.step + 5 && f.running);
    server.shutdown();
}

#[test]
fn choices_are_named_and_integers_are_flagged() {
    // Cloth: the integrator is a choice of the five named values, the stiffness a number.
    let (server, _) = start("scenes/cloth_hanging.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    let integrator = s
        .params
        .iter()
        .position(|p| p.name == "cloth.integrator")
        .unwrap();
    let p = &s.params[integrator];
    assert_eq!(
        p.choices,
        [
            "explicit_euler",
            "symplectic_euler",
            "implicit_euler",
            "verlet",
            "bdf2"
        ]
    );
    assert!(p.integer && p.min == 0.0 && p.max == 4.0);
    // The scene file says `integrator = "implicit_euler"`: the value names it.
    assert_eq!(p.choices[p.value as usize], "implicit_euler");
    let k = s
        .params
        .iter()
        .find(|p| p.name == "cloth.stiffness_factor")
        .unwrap();
    assert!(!k.integer && k.choices.is_empty());
    // Choosing symplectic Euler reaches the world.
    c.send(&Command::SetParam(integrator as u16, 1.0));
    c.frame_where(|f| f.params[integrator] == 1.0);
    // And so do the second-order ones.
    for k in [3.0, 4.0] {
        c.send(&Command::SetParam(integrator as u16, k));
        c.frame_where(|f| f.params[integrator] == k);
    }
    server.shutdown();

    // Rigid spheres: the sweeps are an integer, the solver a choice; a fraction is rounded.
    let (server, _) = start("scenes/rigid_stack.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    let names: Vec<&str> = s.params.iter().map(|p| p.name.as_str()).collect();
    let it = names.iter().position(|&n| n == "rigid.iterations").unwrap();
    let solver = names.iter().position(|&n| n == "rigid.solver").unwrap();
    assert!(s.params[it].integer && s.params[it].choices.is_empty());
    assert_eq!(
        s.params[solver].choices,
        ["auto", "pgs", "pgs+direct_chains", "direct"]
    );
    assert_eq!(
        s.quantities & 1,
        1,
        "penetration means something for spheres"
    );
    c.send(&Command::SetParam(it as u16, 7.4));
    c.frame_where(|f| f.params[it] == 7.0);
    c.send(&Command::SetParam(solver as u16, 0.0));
    c.frame_where(|f| f.params[solver] == 0.0);
    server.shutdown();
}

#[test]
fn the_planners_choice_is_shown_and_reset_keeps_it() {
    // The planned cloth with a budget of 0.3 mm: one symplectic step per output step misses it
    // (1.31e-3 m, verify's `plan/springs`), so the plan needs substeps.
    let text = std::fs::read_to_string(repo("scenes/cloth_planned.toml")).unwrap();
    assert!(text.contains("position = 1e-3"));
    let text = text.replace("position = 1e-3", "position = 3e-4");
    let scene = Scene::from_bytes("cloth_planned_tight.toml".as_ref(), text.as_bytes()).unwrap();
    let server = Server::start(
        scene.clone(),
        ViewOptions {
            port: 0,
            ..ViewOptions::default()
        },
    )
    .unwrap();
    let mut c = Client::connect(&server);
    let s = c.scene();
    c.send(&Command::Pause);
    // "  cloth: <integrator> x <substeps> substep(s), predicted error …"
    let line = s
        .plan
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("cloth: "))
        .unwrap_or_else(|| panic!("no cloth line in the plan: {:?}", s.plan));
    let mut words = line.split_whitespace();
    let name = words.next().unwrap().to_string();
    assert_eq!(words.next(), Some("x"), "{line}");
    let substeps: u32 = words.next().unwrap().parse().unwrap();
    assert!(substeps > 1, "a 0.3 mm budget met in one step? {line}");
    let at = s
        .params
        .iter()
        .position(|p| p.name == "cloth.integrator")
        .unwrap();
    let index = s.params[at]
        .choices
        .iter()
        .position(|c| *c == name)
        .unwrap();
    assert_eq!(
        s.params[at].value, index as f64,
        "the slider shows the plan"
    );

    // The scene without the viewer, run with the method the page was shown and without it.
    let run = |planned: bool, steps: u64| {
        let mut w = World::new(&scene).unwrap();
        if planned {
            w.set_param("cloth.integrator", index as f64).unwrap();
            let (integrator, _) = w.spring_method("cloth").unwrap();
            w.set_spring_method("cloth", integrator, substeps).unwrap();
        }
        for _ in 0..steps {
            w.step().unwrap();
        }
        let mut out = Vec::new();
        w.for_each_body(|_, x, _, _| out.push([x.x as f32, x.y as f32, x.z as f32]));
        out
    };
    // Reset restores the planned method, with the plan the page was shown (planning again
    // would time its candidates again and print other costs).
    c.send(&Command::Reset);
    let again = c.scene();
    assert_eq!(again.plan, s.plan);
    c.frame_where(|f| f.step == 0 && !f.running);
    for _ in 0..8 {
        c.send(&Command::Step);
    }
    let f = c.frame_where(|f| f.step == 8);
    assert_eq!(f.params[at], index as f64);
    assert_eq!(
        f.bodies,
        run(true, 8),
        "the viewer stepped the planned method"
    );
    assert_ne!(f.bodies, run(false, 8), "the plan changes nothing here?");
    server.shutdown();

    // A scene stating no accuracy has no plan.
    let (server, _) = start("scenes/bounce.toml");
    let mut c = Client::connect(&server);
    assert_eq!(c.scene().plan, "");
    server.shutdown();
}

#[test]
fn a_folder_is_served_as_a_catalog_and_the_page_picks_a_scene() {
    use vsim_sim_runner::scene::MemoryLimit;
    use vsim_view::Catalog;
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("catalog-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(repo("scenes/bounce.toml"), dir.join("a_bounce.toml")).unwrap();
    std::fs::copy(repo("scenes/rope_report.toml"), dir.join("b_rope.toml")).unwrap();
    std::fs::write(dir.join("c_bad.toml"), "[world]\ndt = -1.0\n").unwrap();
    std::fs::write(dir.join("notes.txt"), "not a scene").unwrap();
    // Each scene is held to the memory limit, as a single one is: at 1 byte none is left.
    assert!(Catalog::from_dir(&dir, MemoryLimit::given(1)).is_err());
    let (catalog, refused) = Catalog::from_dir(&dir, MemoryLimit::available()).unwrap();
    assert_eq!(catalog.len(), 2);
    assert_eq!(refused.len(), 1);
    assert!(
        refused[0].to_string().contains("c_bad.toml"),
        "{}",
        refused[0]
    );
    let options = ViewOptions {
        port: 0,
        ..ViewOptions::default()
    };
    let server = Server::start_catalog(catalog, options).unwrap();
    let mut c = Client::connect(&server);
    let ServerMsg::Catalog(cat) = c.next() else {
        panic!("the catalog comes first")
    };
    assert_eq!(
        (cat.current, cat.names.clone()),
        (
            0,
            vec!["a_bounce.toml".to_string(), "b_rope.toml".to_string()]
        )
    );
    let s = c.scene();
    assert_eq!(s.name, "a_bounce.toml");
    assert_eq!(s.quantities, 1, "a ball: penetration, no rope");

    // The page picks the rope: a new catalog (current 1), its scene and its frames.
    c.send(&Command::Load(1));
    loop {
        if let ServerMsg::Catalog(cat) = c.next() {
            assert_eq!(cat.current, 1);
            break;
        }
    }
    let s = c.scene();
    assert_eq!(s.name, "b_rope.toml");
    assert_eq!(s.quantities, 2, "a rope: its violation, no penetration");
    assert_eq!(s.polylines.len(), 1);
    let rope = Scene::load(&repo("scenes/rope_report.toml")).unwrap();
    let f = c.frame_where(|f| f.step > 2);
    assert_eq!(f.polylines.len(), 1);
    assert_eq!(f.params[0], rope.dt);
    assert!(f.max_rel_violation.is_finite());
    // Out of range: refused, the rope stays.
    c.send(&Command::Load(7));
    let (level, text) = c.notice();
    assert_eq!(level, 1);
    assert!(text.contains("no scene 7"), "{text}");
    c.frame_where(|f| f.polylines.len() == 1);
    server.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Drags body `id` towards `target` for `steps` single steps; returns its position before and
/// after, read from the frames.
fn drag_for(c: &mut Client, id: u32, target: [f64; 3], steps: u64) -> ([f32; 3], [f32; 3]) {
    c.send(&Command::Pause);
    let f = c.frame_where(|f| !f.running);
    let body = |f: &FrameMsg| f.bodies[id as usize];
    let before = body(&f);
    for _ in 0..steps {
        c.send(&Command::Drag(id, target));
        c.send(&Command::Step);
    }
    c.send(&Command::Release);
    let end = f.step + steps;
    let after = c.frame_where(|g| g.step == end);
    (before, body(&after))
}

fn dist(a: [f32; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, y)| (f64::from(x) - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn cloth_rope_and_rigid_bodies_can_be_dragged_and_pins_are_named() {
    // The cloth hung by two corners: its vertices are bodies 0.. (no spheres before it), the
    // two corners are pinned; the free far corner follows a drag, a pinned one refuses it.
    let (server, _) = start("scenes/cloth_hanging.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    assert_eq!(s.meshes[0].first_body, 0);
    assert_eq!(s.meshes[0].vertices, 441);
    assert_eq!(s.pinned, vec![0, 20], "particles 0 and nu-1 are pinned");
    let far = 440;
    let f = c.frame_where(|_| true);
    let p0 = f.bodies[far as usize];
    let target = [f64::from(p0[0]), f64::from(p0[1]) + 1.0, f64::from(p0[2])];
    let (before, after) = drag_for(&mut c, far, target, 10);
    // Halfway to a target 1 m away in 10 steps (0.17 s): without the drag the corner could
    // fall 0.14 mm under this scene's g = 0.00981 m/s^2.
    assert!(
        dist(after, target) < 0.5 * dist(before, target),
        "the dragged corner went from {before:?} to {after:?}, target {target:?}"
    );
    c.send(&Command::Drag(0, target));
    let (level, text) = c.notice();
    assert_eq!(level, 1);
    assert!(text.contains("pinned"), "{text}");
    server.shutdown();

    // The heavy-end rope: its points carry their masses (the end is 1000× the rest), the
    // first is pinned; the heavy end follows a drag. (A drag sets a velocity, so a light
    // particle between heavy ones barely moves: the links share its momentum out.)
    let (server, _) = start("scenes/rope_heavy_end.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    let rope = &s.polylines[0];
    assert_eq!(rope.masses.len(), 20);
    assert_eq!(rope.masses[19], 10.0);
    assert!(rope.masses[..19].iter().all(|&m| m == 0.01));
    assert_eq!(s.pinned, vec![rope.first_body]);
    let end = rope.first_body + 19;
    let f = c.frame_where(|_| true);
    let p = f.bodies[end as usize];
    let target = [
        f64::from(p[0]) - 0.5,
        f64::from(p[1]) + 0.5,
        f64::from(p[2]),
    ];
    // The pause lands wherever the swing is at that moment (timing-dependent), so the drag
    // gets 20 steps: enough to dominate any phase of the swing.
    let (before, after) = drag_for(&mut c, end, target, 20);
    assert!(
        dist(after, target) < 0.5 * dist(before, target),
        "rope particle from {before:?} to {after:?}, target {target:?}"
    );
    server.shutdown();

    // A rigid sphere (refused before issue 17): the top of the stack is pulled sideways.
    let (server, _) = start("scenes/rigid_stack.toml");
    let mut c = Client::connect(&server);
    c.scene();
    let f = c.frame_where(|_| true);
    let top = 9;
    let p = f.bodies[top];
    let target = [f64::from(p[0]) + 1.0, f64::from(p[1]), f64::from(p[2])];
    let (before, after) = drag_for(&mut c, top as u32, target, 10);
    assert!(
        dist(after, target) < 0.5 * dist(before, target),
        "rigid sphere from {before:?} to {after:?}, target {target:?}"
    );
    assert!(c.notices.is_empty(), "{:?}", c.notices);
    server.shutdown();
}

#[test]
fn a_dragged_coupled_body_pulls_the_bodies_joined_to_it_and_phase_times_arrive() {
    // The ball hung on a rope (`[[couple]]`): rigid sphere 0, then 100 pile spheres, then the
    // rope's 8 particles (the last one on the ball's top). Pulling the ball 0.5 m up drags the
    // rope's end with it through the joint.
    let (server, _) = start("scenes/rope_ball_pile.toml");
    let mut c = Client::connect(&server);
    let s = c.scene();
    let end = s.polylines[0].first_body + 7;
    assert_eq!(end, 108);
    let f = c.frame_where(|f| f.step > 0);
    // Each timed system's phase times of the last step, live: the rigid spheres time theirs.
    let rigid = f
        .phases
        .iter()
        .find(|(name, _)| name == "rigid")
        .unwrap_or_else(|| panic!("no rigid phase times in {:?}", f.phases));
    assert!(
        rigid.1.iter().all(|t| t.is_finite() && *t >= 0.0) && rigid.1.iter().sum::<f64>() > 0.0,
        "rigid phases {:?}",
        rigid.1
    );
    let p = f.bodies[0];
    let target = [f64::from(p[0]), f64::from(p[1]) + 0.5, f64::from(p[2])];
    let (before, after) = drag_for(&mut c, 0, target, 30);
    assert!(
        dist(after, target) < 0.5 * dist(before, target),
        "the ball went from {before:?} to {after:?}, target {target:?}"
    );
    c.send(&Command::Pause);
    let g = c.frame_where(|g| !g.running);
    let (ball, rope_end) = (g.bodies[0], g.bodies[end as usize]);
    // The attachment point is on the ball's surface (0.2 m from its centre, wherever the ball
    // turned), the joining link 0.05 m: the rope's end within 0.25 m of the centre, up to the
    // joint's stretch (2 cm allowed).
    let centre = ball.map(f64::from);
    let gap = dist(rope_end, centre);
    assert!(
        gap < 0.27,
        "the rope's end {rope_end:?} is {gap} m from the ball's centre {centre:?}"
    );
    let moved = f64::from(rope_end[1]) - f64::from(f.bodies[end as usize][1]);
    assert!(
        moved > 0.25,
        "the rope's end rose only {moved} m with the ball"
    );
    assert!(c.notices.is_empty(), "{:?}", c.notices);
    server.shutdown();
}

#[test]
fn malformed_and_oversized_messages_are_refused_and_the_simulation_goes_on() {
    let (server, scene) = start("scenes/bounce.toml");
    let mut c = Client::connect(&server);
    c.scene();
    c.send(&Command::Pause);
    let before = c.frame_where(|f| !f.running);

    let refusals: Vec<(Message, &str)> = vec![
        (Message::binary(vec![9u8, 1]), "version"),
        (Message::binary(vec![VERSION, 99]), "unknown command"),
        (Message::binary(vec![1u8]), "shorter"),
        (Message::binary(vec![VERSION, 5, 0]), "must be 10 bytes"),
        (Message::binary(vec![1u8; 100]), "longer than"),
        (Message::text("play"), "text"),
        (
            Message::binary(encode_command(&Command::Speed(f64::NAN))),
            "non-finite",
        ),
        (
            Message::binary(encode_command(&Command::Speed(1e6))),
            "speed",
        ),
        (
            Message::binary(encode_command(&Command::SetParam(0, -1.0))),
            "outside",
        ),
        (
            Message::binary(encode_command(&Command::SetParam(0, 1.0))),
            "outside",
        ),
        (
            Message::binary(encode_command(&Command::SetParam(7, 0.01))),
            "no parameter 7",
        ),
        (
            Message::binary(encode_command(&Command::Drag(1_000_000, [0.0, 2.0, 0.0]))),
            "dragged",
        ),
    ];
    for (m, needle) in refusals {
        let shown = format!("{m:?}");
        c.send_raw(m);
        let (level, text) = c.notice();
        assert_eq!(level, 1, "{shown}: {text}");
        assert!(text.starts_with("refused:"), "{shown}: {text}");
        assert!(text.to_lowercase().contains(needle), "{shown}: {text}");
    }
    // Nothing of that reached the simulation: still paused, same step, same dt.
    let after = c.frame_where(|_| true);
    assert_eq!((after.step, after.running), (before.step, false));
    assert_eq!(after.params[0], scene.dt);

    // A message over the framing limit closes that connection only.
    let mut other = Client::connect(&server);
    other.scene();
    let _ = c.ws.send(Message::binary(vec![1u8; 10_000]));
    let closed = (0..200).any(|_| match c.ws.read() {
        Ok(Message::Close(_)) | Err(_) => true,
        Ok(_) => false,
    });
    assert!(closed, "the oversized sender stays connected");
    other.send(&Command::Step);
    let f = other.frame_where(|f| f.step == before.step + 1);
    assert_eq!(f.params[0], scene.dt);
    server.shutdown();
}

#[test]
fn the_page_and_its_scripts_are_served_and_foreign_origins_refused() {
    use std::io::{Read, Write};
    let (server, _) = start("scenes/bounce.toml");
    let get = |path: &str, extra: &str| {
        let mut s = TcpStream::connect(server.addr()).unwrap();
        write!(
            s,
            "GET {path} HTTP/1.1\r\nHost: {}\r\n{extra}\r\n",
            server.addr()
        )
        .unwrap();
        let mut out = Vec::new();
        s.read_to_end(&mut out).unwrap();
        String::from_utf8_lossy(&out).into_owned()
    };
    let page = get("/", "");
    assert!(page.starts_with("HTTP/1.1 200"), "{page}");
    assert!(page.contains("importmap") && page.contains("/app.js"));
    for js in [
        "/app.js",
        "/three.module.min.js",
        "/OrbitControls.js",
        "/three.LICENSE",
    ] {
        assert!(get(js, "").starts_with("HTTP/1.1 200"), "{js}");
    }
    assert!(get("/nope", "").starts_with("HTTP/1.1 404"));
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                   Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    let foreign = get("/ws", &format!("{upgrade}Origin: http://evil.example\r\n"));
    assert!(foreign.starts_with("HTTP/1.1 403"), "{foreign}");
    let mut s = TcpStream::connect(server.addr()).unwrap();
    write!(
        s,
        "GET /ws HTTP/1.1\r\nHost: {}\r\n{upgrade}Origin: http://{}\r\n\r\n",
        server.addr(),
        server.addr()
    )
    .unwrap();
    let mut head = [0u8; 200];
    let n = s.read(&mut head).unwrap();
    let head = String::from_utf8_lossy(&head[..n]);
    // RFC 6455's own example key and accept value.
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    assert!(
        head.contains("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo="),
        "{head}"
    );
    drop(s);
    server.shutdown();
}

// ------------------------------------------------------------------ the viewer under abuse

fn start_with(scene: Scene, request_deadline: Duration) -> Server {
    let options = ViewOptions {
        port: 0,
        request_deadline,
        ..ViewOptions::default()
    };
    Server::start(scene, options).unwrap()
}

/// A cloth of 150 × 150 particles: frames of about 540 KB, 32 MB/s at 60 frames per second.
fn big_cloth() -> Scene {
    let text = "[world]\ndt = 0.016666666666666666\nsteps = 100000\ngravity = [0.0, -9.81, 0.0]\n\
                [cloth]\nnu = 150\nnv = 150\nintegrator = \"symplectic_euler\"\npins = \"edge\"\n";
    Scene::from_bytes(Path::new("big_cloth.toml"), text.as_bytes()).unwrap()
}

#[test]
fn a_client_that_stops_reading_holds_bounded_memory_and_the_others_keep_their_frames() {
    // Cost: 1–2 s on a quiet machine (up to 15 s under heavy load).
    let server = start_with(big_cloth(), Duration::from_secs(5));
    // The stalled client: it completes the handshake and never reads again.
    let mut stalled = Client::connect(&server);
    let mut live = Client::connect(&server);
    let mut scene_bytes = Vec::new();
    live.scene().encode(&mut scene_bytes);
    let first = live.frame_where(|_| true);
    let mut frame_bytes = Vec::new();
    first.encode(&mut frame_bytes);
    // Per client: a scene, one frame queued and one in flight, the notices (none here).
    let bound = 2 * (scene_bytes.len() + 2 * frame_bytes.len());

    // Run until the frames produced are far more than the stalled socket's kernel buffers
    // could absorb (about 4.5 MB on loopback here: a 4 MiB send buffer, a receive window that
    // does not grow while nothing is read) plus the bound: 4 × the bound, 13.6 MB (about 1 s
    // on a quiet machine, 10–15 s when it is loaded).
    let t0 = Instant::now();
    let (mut max_queued, mut frames, mut last_step) = (0usize, 0u64, first.step);
    while frames * (frame_bytes.len() as u64) < 4 * bound as u64 {
        assert!(
            t0.elapsed() < Duration::from_secs(40),
            "only {frames} new frames in 40 s"
        );
        if let ServerMsg::Frame(f) = live.next() {
            assert!(f.step >= last_step, "frames out of order");
            if f.step > last_step {
                frames += 1;
            }
            last_step = f.step;
        }
        max_queued = max_queued.max(server.queued_bytes());
    }
    eprintln!(
        "stalled client: {frames} frames of {} bytes in {:.1} s, {} bytes queued at most \
         (bound {bound}), {} messages dropped",
        frame_bytes.len(),
        t0.elapsed().as_secs_f64(),
        max_queued,
        server.dropped_messages()
    );
    // The live client kept getting fresh frames, the server held a bounded amount for the
    // stalled one,
    assert!(max_queued <= bound, "{max_queued} bytes queued > {bound}");
    // because the stalled client's stale frames were dropped, not queued.
    assert!(server.dropped_messages() > 10);

    // When it reads again it is still served and catches up with the live state.
    let t1 = Instant::now();
    loop {
        if let ServerMsg::Frame(f) = stalled.next()
            && f.step >= last_step
        {
            break;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(10),
            "the stalled client did not catch up"
        );
    }
    server.shutdown();
}

#[test]
fn a_page_that_does_not_ack_gets_at_most_two_frames_then_the_newest() {
    // Flow control: without acks the server stops after MAX_UNACKED_FRAMES frames (so a slow
    // page never has a backlog of stale frames in the socket buffers); one ack later, the next
    // frame is the newest, many steps on.
    use vsim_view::protocol::MAX_UNACKED_FRAMES;
    let (server, _) = start("scenes/bounce.toml");
    let stream = TcpStream::connect(server.addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_millis(600)))
        .unwrap();
    let url = format!("ws://{}/ws", server.addr());
    let (mut ws, _) = tungstenite::client(url.as_str(), stream).unwrap();
    let mut frames = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                if let Ok(ServerMsg::Frame(f)) = decode_server(&b) {
                    frames.push(f.step);
                }
            }
            Ok(_) => {}
            Err(_) => break, // 600 ms without a message: the server waits for an ack
        }
    }
    assert_eq!(frames.len(), MAX_UNACKED_FRAMES as usize, "{frames:?}");
    ws.send(Message::binary(encode_command(&Command::Ack)))
        .unwrap();
    let next = loop {
        if let Message::Binary(b) = ws.read().unwrap()
            && let Ok(ServerMsg::Frame(f)) = decode_server(&b)
        {
            break f.step;
        }
    };
    // 600 ms at 60 steps per second went by: the frame after the ack is that far on.
    assert!(next > frames[1] + 20, "{frames:?} then {next}");
    server.shutdown();
}

/// A connection that has sent part of a request head; `trickle` sends one more byte of an
/// endless header.
struct Slow(TcpStream);

impl Slow {
    fn open(server: &Server) -> Self {
        use std::io::Write;
        let mut s = TcpStream::connect(server.addr()).unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
            .unwrap();
        Self(s)
    }

    fn trickle(&mut self) {
        use std::io::Write;
        let _ = self.0.write_all(b"a");
    }

    /// What the server answered before it closed (within 5 s).
    fn answer(&mut self) -> String {
        use std::io::Read;
        self.0
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let mut out = Vec::new();
        let _ = self.0.read_to_end(&mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}

/// A browser's visit: the page, then a WebSocket that gets the scene and a frame. Returns how
/// long it took.
fn visit(server: &Server) -> Duration {
    use std::io::{Read, Write};
    let t0 = Instant::now();
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(s, "GET / HTTP/1.1\r\nHost: {}\r\n\r\n", server.addr()).unwrap();
    let mut page = Vec::new();
    s.read_to_end(&mut page).unwrap();
    assert!(page.starts_with(b"HTTP/1.1 200"), "the page was not served");
    let mut c = Client::connect(server);
    c.scene();
    c.frame_where(|_| true);
    t0.elapsed()
}

#[test]
fn slow_request_heads_do_not_lock_a_browser_out_and_each_head_has_a_deadline() {
    // Cost: about 5 s, 140 loopback connections.
    let deadline = Duration::from_millis(1500);
    let server = start_with(Scene::load(&repo("scenes/bounce.toml")).unwrap(), deadline);

    // 40 connections that send a byte of their head every 100 ms: each read succeeds, so
    // only a deadline for the whole head ends them.
    let mut attack: Vec<Slow> = (0..40).map(|_| Slow::open(&server)).collect();
    let t0 = Instant::now();
    let mut visited = false;
    while t0.elapsed() < deadline + Duration::from_millis(700) {
        for a in &mut attack {
            a.trickle();
        }
        if !visited && t0.elapsed() > Duration::from_millis(300) {
            // During the attack a browser is served at once.
            let took = visit(&server);
            eprintln!("visit during 40 slow heads: {took:?}");
            assert!(took < Duration::from_secs(2), "a visit took {took:?}");
            visited = true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    // Past the deadline every slow head has been answered 408 and closed.
    for a in &mut attack {
        let answer = a.answer();
        assert!(answer.starts_with("HTTP/1.1 408"), "{answer:?}");
    }
    assert_eq!(server.stats().timed_out, 40);

    // More slow connections than the server keeps: the oldest are closed to make room, and a
    // browser is still served.
    let mut attack: Vec<Slow> = (0..100).map(|_| Slow::open(&server)).collect();
    for a in &mut attack {
        a.trickle();
    }
    let took = visit(&server);
    let stats = server.stats();
    eprintln!("visit during 100 more slow heads: {took:?}; {stats:?}");
    assert!(took < Duration::from_secs(2), "a visit took {took:?}");
    assert!(stats.short <= vsim_view::MAX_SHORT, "{stats:?}");
    assert!(stats.evicted >= 100 - vsim_view::MAX_SHORT, "{stats:?}");
    drop(attack);
    server.shutdown();
}

#[test]
fn oversized_heads_and_unwanted_bodies_get_their_answer_before_the_close() {
    use std::io::{Read, Write};
    // Cost: well under a second; 2.1 MB over loopback.
    let server = start_with(
        Scene::load(&repo("scenes/bounce.toml")).unwrap(),
        Duration::from_secs(5),
    );
    let big_header = format!(
        "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: {}\r\n\r\n",
        "a".repeat(100 * 1024)
    );
    let big_line = format!(
        "GET /{} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
        "a".repeat(1 << 20)
    );
    // Not a head too large, but a 1 MB body the server does not want: its 405, then the close.
    let big_body = format!(
        "POST / HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {}\r\n\r\n{}",
        1 << 20,
        "b".repeat(1 << 20)
    );
    for (request, answer) in [
        (big_header, "HTTP/1.1 431 Request Header Fields Too Large"),
        (big_line, "HTTP/1.1 431 Request Header Fields Too Large"),
        (big_body, "HTTP/1.1 405 Method Not Allowed"),
    ] {
        let mut s = TcpStream::connect(server.addr()).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        // The whole request is written, as a client would, before reading the answer: the
        // server must read and discard the rest instead of resetting the connection.
        s.write_all(request.as_bytes())
            .expect("the server reset the connection while the request was sent");
        let mut out = Vec::new();
        s.read_to_end(&mut out)
            .expect("the server reset the connection instead of closing it");
        let out = String::from_utf8_lossy(&out);
        assert!(out.starts_with(answer), "{out:?}");
    }
    assert_eq!(server.stats().too_large, 2);
    // The server is unharmed.
    assert!(visit(&server) < Duration::from_secs(2));
    server.shutdown();
}

#[test]
fn viewers_beyond_the_session_limit_get_503_and_the_others_stay() {
    use std::io::{Read, Write};
    use vsim_view::MAX_SESSIONS;
    // Cost: about a second; 33 loopback WebSockets.
    let (server, _) = start("scenes/bounce.toml");
    let mut clients: Vec<Client> = (0..MAX_SESSIONS)
        .map(|_| Client::connect(&server))
        .collect();
    for c in &mut clients {
        c.scene();
    }
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET /ws HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
        server.addr()
    )
    .unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let out = String::from_utf8_lossy(&out);
    assert!(out.starts_with("HTTP/1.1 503"), "{out:?}");
    assert_eq!(server.stats().sessions, MAX_SESSIONS);
    // One leaves: a new viewer gets its place.
    let last = clients.pop().unwrap();
    drop(last);
    let t0 = Instant::now();
    while server.stats().sessions == MAX_SESSIONS {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the session was not freed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut c = Client::connect(&server);
    c.scene();
    server.shutdown();
}

// ------------------------------------------------------------------ the browser test

fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("VSIM_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|p| p.exists())
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => 0,
    };
    let bytes: Vec<u8> = s
        .bytes()
        .filter(|&c| c != b'=' && !c.is_ascii_whitespace())
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut n = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            n |= u32::from(val(c)) << (18 - 6 * i);
        }
        out.push((n >> 16) as u8);
        if chunk.len() > 2 {
            out.push((n >> 8) as u8);
        }
        if chunk.len() > 3 {
            out.push(n as u8);
        }
    }
    out
}

/// A DevTools-protocol session with one page.
struct Devtools {
    ws: WebSocket<TcpStream>,
    session: String,
    next_id: u64,
}

impl Devtools {
    fn call(&mut self, method: &str, params: Value, session: bool) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if session {
            msg["sessionId"] = json!(self.session);
        }
        self.ws.send(Message::text(msg.to_string())).unwrap();
        loop {
            if let Message::Text(t) = self.ws.read().unwrap() {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["id"] == json!(id) {
                    assert!(v.get("error").is_none(), "{method}: {v}");
                    return v["result"].clone();
                }
            }
        }
    }

    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expr, "returnByValue": true }),
            true,
        );
        r["result"]["value"].clone()
    }

    fn status(&mut self) -> Value {
        let s = self.eval("JSON.stringify(window.vsimStatus || null)");
        serde_json::from_str(s.as_str().unwrap_or("null")).unwrap_or(Value::Null)
    }

    /// A key press on the page (as the keyboard sends it).
    fn key(&mut self, key: &str) {
        for kind in ["keyDown", "keyUp"] {
            self.call(
                "Input.dispatchKeyEvent",
                json!({ "type": kind, "key": key, "text": if kind == "keyDown" { key } else { "" } }),
                true,
            );
        }
    }

    /// A mouse event with Shift held (the viewer's drag), left button.
    fn mouse(&mut self, kind: &str, x: f64, y: f64) {
        self.call(
            "Input.dispatchMouseEvent",
            json!({ "type": kind, "x": x, "y": y, "button": "left",
                    "buttons": if kind == "mouseReleased" { 0 } else { 1 },
                    "clickCount": 1, "modifiers": 8 }),
            true,
        );
    }

    /// A screenshot of the page, kept as `target/NAME`; returns the PNG.
    fn screenshot(&mut self, tmp: &Path, name: &str) -> Vec<u8> {
        let shot = self.call("Page.captureScreenshot", json!({ "format": "png" }), true);
        let png_bytes = base64_decode(shot["data"].as_str().unwrap());
        let out = tmp.parent().unwrap_or(tmp).join(name);
        std::fs::write(&out, &png_bytes).unwrap();
        eprintln!("browser screenshot: {}", out.display());
        png_bytes
    }

    fn wait_for(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let t0 = Instant::now();
        loop {
            let s = self.status();
            if pred(&s) {
                return s;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "timed out waiting for {what}: {s}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

struct Chromium(std::process::Child);

impl Drop for Chromium {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn browser_end_to_end_in_headless_chromium() {
    let Some(chromium) = find_chromium() else {
        // CI installs Chromium and sets VSIM_REQUIRE_BROWSER, so there a missing browser fails.
        assert!(
            std::env::var_os("VSIM_REQUIRE_BROWSER").is_none(),
            "VSIM_REQUIRE_BROWSER is set but Chromium was not found"
        );
        eprintln!(
            "SKIP browser_end_to_end_in_headless_chromium: Chromium not found \
             (apt-get install -y chromium, or set VSIM_CHROMIUM)"
        );
        return;
    };
    // A folder of four scenes: the page shows the first and picks the others.
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let folder = target.join(format!("browser-scenes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::create_dir_all(&folder).unwrap();
    for (from, to) in [
        ("scenes/pit_300.toml", "a_pit_300.toml"),
        ("scenes/cloth_hanging.toml", "b_cloth_hanging.toml"),
        ("scenes/rope_heavy_end.toml", "c_rope_heavy_end.toml"),
        ("scenes/cloth_planned.toml", "d_cloth_planned.toml"),
    ] {
        std::fs::copy(repo(from), folder.join(to)).unwrap();
    }
    let (catalog, refused) =
        vsim_view::Catalog::from_dir(&folder, vsim_sim_runner::scene::MemoryLimit::available())
            .unwrap();
    assert!(refused.is_empty());
    let scene = catalog.get(0).unwrap().scene.clone();
    let server = Server::start_catalog(
        catalog,
        ViewOptions {
            port: 0,
            ..ViewOptions::default()
        },
    )
    .unwrap();
    // Chromium takes seconds to start: a simulation that did not wait would be far along.
    let profile = target.join(format!("chromium-profile-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    std::fs::create_dir_all(&profile).unwrap();
    let _browser = Chromium(
        std::process::Command::new(&chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--remote-debugging-port=0",
                "--window-size=1200,800",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    // Chromium writes its DevTools port and browser path into the profile.
    let t0 = Instant::now();
    let active = loop {
        if let Ok(s) = std::fs::read_to_string(profile.join("DevToolsActivePort"))
            && s.lines().count() >= 2
        {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "Chromium did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut lines = active.lines();
    let port: u16 = lines.next().unwrap().trim().parse().unwrap();
    let path = lines.next().unwrap().trim().to_string();
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let (ws, _) =
        tungstenite::client(format!("ws://127.0.0.1:{port}{path}").as_str(), stream).unwrap();
    let mut dt = Devtools {
        ws,
        session: String::new(),
        next_id: 0,
    };
    let created = dt.call("Target.createTarget", json!({ "url": server.url() }), false);
    let attached = dt.call(
        "Target.attachToTarget",
        json!({ "targetId": created["targetId"], "flatten": true }),
        false,
    );
    dt.session = attached["sessionId"].as_str().unwrap().to_string();

    // Loaded, connected, drawing, the simulation running.
    let s = dt.wait_for("frames", |s| {
        s["connected"] == json!(true)
            && s["frames"].as_u64() > Some(10)
            && s["renders"].as_u64() > Some(10)
    });
    assert_eq!(s["webgl"], json!(true), "no WebGL in this Chromium: {s}");
    assert_eq!(s["bodies"], json!(300));
    // The page's first frame is step 0, or a step or two later when the first ticks' frames
    // replaced it before the page read it (a started simulation would be past step 100).
    assert!(
        s["firstStep"].as_u64() <= Some(3),
        "the simulation started before the page: {s}"
    );
    assert_eq!(s["scene"], json!("a_pit_300.toml"));
    assert_eq!(s["catalog"].as_array().map(Vec::len), Some(4));
    // The pit states no accuracy: no plan, and the planner's section is hidden.
    assert_eq!(s["plan"], json!(""), "{s}");
    assert_eq!(
        dt.eval("document.getElementById('plan-box').style.display"),
        json!("none")
    );
    assert_eq!(
        s["plots"],
        json!(["energy", "pen"]),
        "spheres: energy and penetration"
    );
    let step0 = s["step"].as_u64().unwrap();
    dt.wait_for("steps advancing", |s| s["step"].as_u64() > Some(step0 + 10));
    std::thread::sleep(Duration::from_millis(500));

    // The canvas draws a picture: many colours where the balls are, not one background.
    let png_bytes = dt.screenshot(target, "vsim-view-e2e.png");
    let mut reader = png::Decoder::new(std::io::Cursor::new(&png_bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    let view_w = w.saturating_sub(300); // the panel is the right 300 px
    let bg = [0xdd, 0xe5, 0xee];
    let (mut differ, mut colours) = (0usize, std::collections::BTreeSet::new());
    for y in 0..h {
        for x in 0..view_w {
            let i = (y * w + x) * channels;
            let p = [buf[i], buf[i + 1], buf[i + 2]];
            if p.iter().zip(bg).any(|(a, b)| a.abs_diff(b) > 12) {
                differ += 1;
            }
            colours.insert(p);
        }
    }
    let frac = differ as f64 / (view_w * h) as f64;
    assert!(
        frac > 0.03 && colours.len() > 200,
        "blank canvas? {frac:.4} differ, {} colours",
        colours.len()
    );

    // Pause stops the frames.
    dt.eval("document.getElementById('pause').click()");
    let paused = dt.wait_for("paused", |s| s["running"] == json!(false));
    let (step_p, frames_p) = (
        paused["step"].as_u64().unwrap(),
        paused["frames"].as_u64().unwrap(),
    );
    std::thread::sleep(Duration::from_millis(800));
    let later = dt.status();
    assert_eq!(later["step"].as_u64(), Some(step_p), "stepped while paused");
    assert!(
        later["frames"].as_u64().unwrap() <= frames_p + 3,
        "frames kept flowing: {later}"
    );

    // Single step, from the page.
    dt.eval("document.getElementById('step').click()");
    dt.wait_for("one step", |s| s["step"].as_u64() == Some(step_p + 1));

    // A parameter change from the page's input reaches the simulation (the frames report the
    // world's own dt).
    let half = scene.dt / 2.0;
    dt.eval(&format!(
        "(() => {{ const e = document.getElementById('param-dt'); e.value = '{half}'; \
         e.dispatchEvent(new Event('change')); }})()"
    ));
    dt.wait_for("dt change", |s| s["params"]["dt"].as_f64() == Some(half));
    dt.eval("document.getElementById('step').click()");
    let s = dt.wait_for("step with the new dt", |s| {
        s["step"].as_u64() == Some(step_p + 2)
    });
    let t_expected = (step_p + 1) as f64 * scene.dt + half;
    assert!(
        (s["time"].as_f64().unwrap() - t_expected).abs() < 1e-9,
        "{s}"
    );

    // The same colours as `vsim render`: the bodies' hues and the palette.
    let colours = dt.eval("JSON.stringify(window.vsimColors())");
    let colours: Value = serde_json::from_str(colours.as_str().unwrap()).unwrap();
    let close = |v: &Value, want: [f32; 3]| {
        v.as_array().is_some_and(|a| {
            a.len() == 3
                && a.iter()
                    .zip(want)
                    .all(|(x, w)| (x.as_f64().unwrap_or(-1.0) - f64::from(w)).abs() < 2e-3)
        })
    };
    for i in 0..8 {
        let want = vsim_render::draw::body_color(i);
        assert!(
            close(&colours["bodies"][i], want),
            "body {i}: page {} render {want:?}",
            colours["bodies"][i]
        );
    }

    // The plots run against simulated time, with units.
    let s = dt.status();
    let energy = &s["plotted"]["energy"];
    assert_eq!(energy["unit"], json!("J"), "{s}");
    assert!(
        energy["t1"].as_f64().unwrap() > energy["t0"].as_f64().unwrap(),
        "{s}"
    );

    // No parameter's name overlaps its control, and every control is inside the panel.
    let layout = dt.eval(
        "JSON.stringify((() => { const bad = []; const panel = document.getElementById('panel').getBoundingClientRect();
           const hit = (a, b) => a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom;
           for (const row of document.querySelectorAll('.param')) {
             const l = row.querySelector('label').getBoundingClientRect();
             for (const c of row.querySelectorAll('input, select')) {
               const r = c.getBoundingClientRect();
               if (hit(l, r)) bad.push(row.querySelector('label').textContent + ' overlaps ' + c.type);
               if (r.left < panel.left || r.right > panel.right) bad.push(c.id + ' outside the panel');
             }
           }
           return { rows: document.querySelectorAll('.param').length, bad }; })())",
    );
    let layout: Value = serde_json::from_str(layout.as_str().unwrap()).unwrap();
    assert!(layout["rows"].as_u64() >= Some(1), "{layout}");
    assert_eq!(layout["bad"], json!([]), "{layout}");
    // A parameter with a unit names it beside its name.
    let dt_label = dt.eval("document.querySelector('label[for=\"param-dt\"]').textContent");
    assert_eq!(dt_label, json!("dt (output step, s)"));

    // Every keyboard shortcut is listed on the page, and the keys work: S steps, Space plays.
    let listed = dt.eval("document.querySelectorAll('#shortcuts tr').length");
    let keys = dt.status()["shortcuts"].as_array().unwrap().len();
    assert!(
        keys >= 8 && listed.as_u64() > Some(keys as u64 - 1),
        "{listed} rows for {keys} keys"
    );
    let before = dt.status()["step"].as_u64().unwrap();
    dt.key("s");
    dt.wait_for("S steps", |s| s["step"].as_u64() == Some(before + 1));
    dt.key(" ");
    dt.wait_for("Space plays", |s| s["running"] == json!(true));
    dt.key(" ");
    dt.wait_for("Space pauses", |s| s["running"] == json!(false));

    // Pick the cloth from the page: its integrator is a select widget naming the five.
    dt.eval(
        "(() => { const e = document.getElementById('scene-picker'); e.value = '1'; \
         e.dispatchEvent(new Event('change')); })()",
    );
    let s = dt.wait_for("the cloth", |s| {
        s["scene"] == json!("b_cloth_hanging.toml") && s["params"]["cloth.integrator"].is_number()
    });
    assert_eq!(
        s["plots"],
        json!(["energy"]),
        "a cloth alone: no penetration: {s}"
    );
    let select = dt.eval(
        "(() => { const e = document.getElementById('param-cloth.integrator'); \
         return e.tagName + ':' + [...e.options].map((o) => o.textContent).join(','); })()",
    );
    assert_eq!(
        select,
        json!("SELECT:explicit_euler,symplectic_euler,implicit_euler,verlet,bdf2")
    );
    assert_eq!(
        s["params"]["cloth.integrator"].as_f64(),
        Some(2.0),
        "the scene's implicit Euler"
    );
    dt.eval(
        "(() => { const e = document.getElementById('param-cloth.integrator'); e.value = '1'; \
         e.dispatchEvent(new Event('change')); })()",
    );
    dt.wait_for("symplectic Euler", |s| {
        s["params"]["cloth.integrator"].as_f64() == Some(1.0)
    });
    std::thread::sleep(Duration::from_millis(300));
    dt.screenshot(target, "vsim-view-e2e-cloth.png");
    // Reset restores the scene's integrator.
    dt.eval("document.getElementById('reset').click()");
    let s = dt.wait_for("reset restores the integrator", |s| {
        s["params"]["cloth.integrator"].as_f64() == Some(2.0)
    });
    assert_eq!(s["pins"], json!(2), "two pinned corners drawn: {s}");
    let colours = dt.eval("JSON.stringify(window.vsimColors())");
    let colours: Value = serde_json::from_str(colours.as_str().unwrap()).unwrap();
    assert!(
        close(&colours["clothFront"], vsim_render::draw::CLOTH_FRONT),
        "{colours}"
    );

    // Shift-drag a free cloth vertex upwards on screen: the page picks it and the simulation
    // pulls it up (alone, under this scene's g = 0.00981 m/s^2, it only sags, by about
    // 0.5 g t^2: centimetres in a few seconds). Aim a quarter of the way from the free far
    // corner (particle 440 of 21 × 21) towards its diagonal neighbour (418), inside the cloth;
    // the page picks the nearest vertex of the face hit.
    let screen = |dt: &mut Devtools, id: u32| {
        let at = dt.eval(&format!("JSON.stringify(window.vsimProject({id}))"));
        let at: Value = serde_json::from_str(at.as_str().unwrap()).unwrap();
        (at["x"].as_f64().unwrap(), at["y"].as_f64().unwrap())
    };
    let (cx, cy) = screen(&mut dt, 440);
    let (nx, ny) = screen(&mut dt, 418);
    let (x, y) = (cx + 0.25 * (nx - cx), cy + 0.25 * (ny - cy));
    dt.mouse("mousePressed", x, y);
    let s = dt.status();
    let picked = s["lastDrag"].as_u64().unwrap_or(u64::MAX);
    assert!(
        picked < 441 && picked != 0 && picked != 20,
        "the page did not pick a free cloth vertex: {s}"
    );
    let before: Vec<f64> = serde_json::from_value(s["dragFrom"].clone()).unwrap();
    // Up the screen, then held there (the simulation keeps pulling while the pointer rests).
    for k in 1..=12 {
        dt.mouse("mouseMoved", x, y - 8.0 * f64::from(k));
        std::thread::sleep(Duration::from_millis(30));
    }
    let t_hold = dt.status()["time"].as_f64().unwrap();
    dt.wait_for("half a second held", |s| {
        s["time"].as_f64() > Some(t_hold + 0.5)
    });
    let after = dt.eval(&format!("JSON.stringify(window.vsimBody({picked}))"));
    let after: Vec<f64> = serde_json::from_str(after.as_str().unwrap()).unwrap();
    dt.mouse("mouseReleased", x, y - 96.0);
    let s = dt.status();
    let moved = before
        .iter()
        .zip(&after)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        moved > 0.05 && after[1] > before[1],
        "the dragged vertex {picked} moved {moved} m: {before:?} -> {after:?}; {}",
        s["notices"]
    );
    assert!(
        !s["notices"].to_string().contains("cannot be dragged"),
        "{s}"
    );
    dt.screenshot(target, "vsim-view-e2e-cloth-drag.png");

    // The rope: its stretch is plotted, not a penetration.
    dt.key("n");
    let s = dt.wait_for("the rope", |s| {
        s["scene"] == json!("c_rope_heavy_end.toml") && s["params"]["rope.iterations"].is_number()
    });
    assert_eq!(s["plots"], json!(["energy", "rope"]), "{s}");
    assert_eq!(
        (s["pins"].clone(), s["heavy"].clone()),
        (json!(1), json!(1)),
        "the pin and the 1000× end: {s}"
    );
    let it = dt.eval("document.getElementById('param-rope.iterations').step");
    assert_eq!(it, json!("1"), "an integer parameter moves in whole steps");
    std::thread::sleep(Duration::from_millis(300));
    dt.screenshot(target, "vsim-view-e2e-rope.png");

    // The planned cloth: the page shows the planner's choice, and the integrator select names
    // the integrator the plan chose.
    dt.key("n");
    let s = dt.wait_for("the planned cloth", |s| {
        s["scene"] == json!("d_cloth_planned.toml") && s["params"]["cloth.integrator"].is_number()
    });
    let plan = s["plan"].as_str().unwrap_or("").to_string();
    let chosen = plan
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("cloth: "))
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or_else(|| panic!("no plan for the cloth on the page: {s}"))
        .to_string();
    let shown = dt.eval(
        "(() => { const e = document.getElementById('param-cloth.integrator'); \
         return e.options[e.selectedIndex].textContent; })()",
    );
    assert_eq!(shown, json!(chosen), "{plan}");
    let visible = dt.eval(
        "(() => { const b = document.getElementById('plan-box'); \
         return b.style.display !== 'none' && document.getElementById('plan').textContent.length > 0; })()",
    );
    assert_eq!(visible, json!(true));
    dt.eval("document.getElementById('plan-box').scrollIntoView()");
    std::thread::sleep(Duration::from_millis(300));
    dt.screenshot(target, "vsim-view-e2e-planned.png");

    let _ = dt.call("Browser.close", json!({}), false);
    server.shutdown();
    let _ = std::fs::remove_dir_all(&profile);
    let _ = std::fs::remove_dir_all(&folder);
}
