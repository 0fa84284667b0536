//! `vsim view`: the protocol over a real local WebSocket, refusals that leave the simulation
//! unharmed, and the page end to end in headless Chromium (skipped, with a message, when
//! Chromium is not installed).

use serde_json::{Value, json};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket};
use vsim_sim_runner::view::protocol::{
    Command, FrameMsg, SceneMsg, ServerMsg, decode_server, encode_command,
};
use vsim_sim_runner::view::{Server, ViewOptions};
use vsim_sim_runner::{Scene, World};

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
                    if let ServerMsg::Notice(level, text) = &m {
                        self.notices.push((*level, text.clone()));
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

    // A parameter change reaches the simulation: the frames report the new dt, and the
    // next steps use it.
    let half = scene.dt / 2.0;
    c.send(&Command::SetParam(0, half));
    c.frame_where(|f| f.params[0] == half);
    c.send(&Command::Reset);
    c.scene();
    c.frame_where(|f| f.step == 0);
    for _ in 0..4 {
        c.send(&Command::Step);
    }
    let f4 = c.frame_where(|f| f.step == 4);
    assert_eq!(f4.params[0], half, "reset keeps the parameters");
    assert_eq!(f4.bodies, reference(&scene, 4, Some(half)));
    assert!((f4.time - 4.0 * half).abs() < 1e-15);

    // Speed is accepted and reported.
    c.send(&Command::Speed(0.25));
    c.frame_where(|f| f.speed == 0.25);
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
        (Message::binary(vec![1u8, 99]), "unknown command"),
        (Message::binary(vec![1u8]), "shorter"),
        (Message::binary(vec![1u8, 5, 0]), "must be 10 bytes"),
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
    // Cost: about 4 s (longer under load).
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
    // could absorb (a few MB on loopback): 6 × the bound (about 4 s here, more under load).
    let t0 = Instant::now();
    let (mut max_queued, mut frames, mut last_step) = (0usize, 0u64, first.step);
    while frames * (frame_bytes.len() as u64) < 6 * bound as u64 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "only {frames} new frames in 20 s"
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
    assert!(took < Duration::from_secs(2), "a visit took {took:?}");
    let stats = server.stats();
    assert!(stats.short <= vsim_sim_runner::view::MAX_SHORT, "{stats:?}");
    assert!(
        stats.evicted >= 100 - vsim_sim_runner::view::MAX_SHORT,
        "{stats:?}"
    );
    drop(attack);
    server.shutdown();
}

#[test]
fn oversized_heads_get_their_431_before_the_close() {
    use std::io::{Read, Write};
    // Cost: well under a second; 1.1 MB over loopback.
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
    for request in [big_header, big_line] {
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
        assert!(
            out.starts_with("HTTP/1.1 431 Request Header Fields Too Large"),
            "{out:?}"
        );
    }
    assert_eq!(server.stats().too_large, 2);
    // The server is unharmed.
    assert!(visit(&server) < Duration::from_secs(2));
    server.shutdown();
}

#[test]
fn viewers_beyond_the_session_limit_get_503_and_the_others_stay() {
    use std::io::{Read, Write};
    use vsim_sim_runner::view::MAX_SESSIONS;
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
    let (server, scene) = start("scenes/pit_300.toml");
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"));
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
    let step0 = s["step"].as_u64().unwrap();
    dt.wait_for("steps advancing", |s| s["step"].as_u64() > Some(step0 + 10));
    std::thread::sleep(Duration::from_millis(500));

    // The canvas draws a picture: many colours where the balls are, not one background.
    let shot = dt.call("Page.captureScreenshot", json!({ "format": "png" }), true);
    let png_bytes = base64_decode(shot["data"].as_str().unwrap());
    let out = target.parent().unwrap_or(target).join("vsim-view-e2e.png");
    std::fs::write(&out, &png_bytes).unwrap();
    eprintln!("browser screenshot: {}", out.display());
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

    let _ = dt.call("Browser.close", json!({}), false);
    server.shutdown();
    let _ = std::fs::remove_dir_all(&profile);
}
