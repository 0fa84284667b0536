//! The `vsim` binary at the OS boundary (issue 12, items 1–10 and "Also"): standard streams
//! that cannot be written, outputs that are devices, FIFOs, symlinks, directories or the scene
//! itself, temporary files on errors and signals, unbounded inputs, memory and pair budgets,
//! divergence of non-finite energy, and world errors located at their field.
//!
//! Device and full-disk cases run in a private mount namespace (`unshare -m`) on a tmpfs of
//! their own, with device nodes made there by `mknod`: the real `/dev` is never touched. They
//! skip with a message where `unshare` is not permitted. Every case is bounded in time (a few
//! seconds each; the whole file about 10 s at the test profile).

use std::io::Write;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_vsim")
}

fn vsim() -> Command {
    Command::new(bin())
}

/// A fresh directory for one test.
fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("os_boundary")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

const BALL: &str = "[world]\ndt = 0.01\nsteps = 50\n\n[[obstacles.planes]]\nnormal = [0.0, 1.0, 0.0]\n\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n";

/// A ball that bounces for as many steps as asked (`--steps`), writing 1 row per step.
fn ball(d: &Path) -> PathBuf {
    let p = d.join("ball.toml");
    std::fs::write(&p, BALL).unwrap();
    p
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn no_panic(o: &Output) {
    let e = stderr(o);
    assert!(
        !e.contains("panicked") && o.status.code() != Some(101),
        "panic: {e}"
    );
}

/// Runs `script` under `sh -e` in a private mount namespace, with `$D` a fresh tmpfs of
/// `size` (`64k`, `8m`), `$V` the binary, `$REPO` the repository; `None` (with a message)
/// when unshare is not permitted here.
fn in_namespace(name: &str, size: &str, script: &str) -> Option<Output> {
    let d = dir(name);
    let probe = Command::new("unshare")
        .args(["-m", "--propagation", "private", "true"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped {name}: unshare -m is not permitted here");
        return None;
    }
    let full = format!("mount -t tmpfs -o size={size} tmpfs \"$D\"\ncd \"$D\"\n{script}");
    let out = Command::new("timeout")
        .args([
            "60",
            "unshare",
            "-m",
            "--propagation",
            "private",
            "sh",
            "-c",
        ])
        .arg(full)
        .env("D", &d)
        .env("V", bin())
        .env("REPO", repo(""))
        .env("BALL", BALL)
        .output()
        .unwrap();
    assert!(
        !String::from_utf8_lossy(&out.stdout).contains("panicked")
            && !stderr(&out).contains("panicked"),
        "{name}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        stderr(&out)
    );
    Some(out)
}

/// The lines `key=value` a namespace script printed, as a lookup.
fn field(o: &Output, key: &str) -> String {
    let text = String::from_utf8_lossy(&o.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key}= in\n{text}\nstderr: {}", stderr(o)))
        .to_owned()
}

// ---- 1. standard output and error that cannot be written --------------------------------

/// A stdout whose reader has gone: one end of a socket pair, the other end closed.
fn closed_stdout() -> Stdio {
    let (a, b) = UnixStream::pair().unwrap();
    drop(b);
    Stdio::from(std::os::fd::OwnedFd::from(a))
}

#[test]
fn closed_stdout_is_the_readers_choice_for_every_command() {
    let d = dir("closed_stdout");
    let scene = ball(&d);
    let png = d.join("out.png");
    let cases: Vec<Vec<&std::ffi::OsStr>> = vec![
        vec!["run".as_ref(), scene.as_os_str()],
        vec!["check".as_ref(), scene.as_os_str()],
        vec![
            "render".as_ref(),
            scene.as_os_str(),
            "--out".as_ref(),
            png.as_os_str(),
            "--size".as_ref(),
            "64x48".as_ref(),
        ],
    ];
    for args in cases {
        let o = vsim().args(&args).stdout(closed_stdout()).output().unwrap();
        no_panic(&o);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
    }
    // The file is still written whole when the summary's reader has gone.
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // `vsim view` goes on serving with its banner unread, and stops cleanly on SIGTERM.
    let mut child = vsim()
        .arg("view")
        .arg(&scene)
        .args(["--port", "0"])
        .stdout(closed_stdout())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    assert!(child.try_wait().unwrap().is_none(), "view exited early");
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    no_panic(&o);
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
}

#[test]
fn full_stdout_and_stderr_exit_1_with_a_message_never_a_panic() {
    let script = r#"
mknod full c 1 7
mknod null c 1 3
printf '%s' "$BALL" > ball.toml
$V run ball.toml > full 2> err1 && echo run=0 || echo run=$?
$V check ball.toml > full 2> err2 && echo check=0 || echo check=$?
$V render ball.toml --out x.png --size 32x24 > full 2> err3 && echo render=0 || echo render=$?
timeout 10 $V view ball.toml --port 0 > full 2> err4 && echo view=0 || echo view=$?
echo msg="$(cat err1 err2 err3 err4 | grep -c 'cannot write to standard output')"
printf '[world]\ndt = -1\n' > bad.toml
$V check bad.toml 2> full && echo bad=0 || echo bad=$?
$V run ball.toml > null 2> full && echo quiet=0 || echo quiet=$?
"#;
    let Some(o) = in_namespace("full_stdout", "1m", script) else {
        return;
    };
    for cmd in ["run", "check", "render", "view"] {
        assert_eq!(field(&o, cmd), "1", "{cmd}: {}", stderr(&o));
    }
    assert_eq!(field(&o, "msg"), "4");
    // A stderr that cannot be written changes nothing but the message being lost.
    assert_eq!(field(&o, "bad"), "2");
    assert_eq!(field(&o, "quiet"), "0");
}

// ---- 2. outputs that are not regular files ------------------------------------------------

#[test]
fn out_writes_through_devices_fifos_and_symlinks_never_replacing_them() {
    let script = r#"
mknod null c 1 3
mknod full c 1 7
mknod blk b 7 200
mkfifo fifo
printf '%s' "$BALL" > ball.toml
$V run ball.toml --steps 5 --out null > /dev/null && echo null=0 || echo null=$?
test -c null && echo nullkind=char
$V run ball.toml --steps 5 --out full > /dev/null 2> err && echo full=0 || echo full=$?
test -c full && echo fullkind=char
echo fullmsg="$(grep -c 'No space left' err)"
$V run ball.toml --steps 5 --out blk > /dev/null 2> err && echo blk=0 || echo blk=$?
test -b blk && echo blkkind=block
cat fifo > got &
$V run ball.toml --steps 5 --out fifo > /dev/null && echo fifo=0 || echo fifo=$?
wait
test -p fifo && echo fifokind=fifo
echo fiforows="$(wc -l < got)"
echo old > target.csv
ln -s target.csv link.csv
$V run ball.toml --steps 5 --out link.csv > /dev/null && echo link=0 || echo link=$?
test -L link.csv && echo linkkind=link
echo linkrows="$(wc -l < target.csv)"
mkdir sub
ln -s sub/new.csv dangling.csv
$V run ball.toml --steps 5 --out dangling.csv > /dev/null && echo dangling=0 || echo dangling=$?
echo danglingrows="$(wc -l < sub/new.csv)"
ln -s null tonull
$V run ball.toml --steps 5 --out tonull > /dev/null && echo tonull=0 || echo tonull=$?
test -c null && echo tonullkind=char
echo temps="$(find . -name '*.tmp' | wc -l)"
"#;
    let Some(o) = in_namespace("devices", "1m", script) else {
        return;
    };
    let expect = [
        ("null", "0"),
        ("nullkind", "char"),
        ("full", "1"),
        ("fullkind", "char"),
        ("fullmsg", "1"),
        ("blk", "1"),
        ("blkkind", "block"),
        ("fifo", "0"),
        ("fifokind", "fifo"),
        ("fiforows", "7"),
        ("link", "0"),
        ("linkkind", "link"),
        ("linkrows", "7"),
        ("dangling", "0"),
        ("danglingrows", "7"),
        ("tonull", "0"),
        ("tonullkind", "char"),
        ("temps", "0"),
    ];
    for (k, v) in expect {
        assert_eq!(field(&o, k), v, "{k}: {}", stderr(&o));
    }
}

// ---- 3. the output is the scene ------------------------------------------------------------

#[test]
fn out_equal_to_the_scene_is_refused_however_spelt() {
    let d = dir("same_file");
    let scene = ball(&d);
    std::fs::hard_link(&scene, d.join("hard.csv")).unwrap();
    std::os::unix::fs::symlink("ball.toml", d.join("sym.csv")).unwrap();
    std::fs::hard_link(&scene, d.join("hard.png")).unwrap();
    std::fs::create_dir_all(d.join("sub")).unwrap();
    let spellings = [
        "ball.toml",
        "./ball.toml",
        "sub/../ball.toml",
        "../same_file/ball.toml",
        "hard.csv",
        "sym.csv",
    ];
    for out in spellings {
        let o = vsim()
            .current_dir(&d)
            .args(["run", "ball.toml", "--steps", "1000000", "--out", out])
            .output()
            .unwrap();
        no_panic(&o);
        assert_eq!(o.status.code(), Some(2), "{out}: {}", stderr(&o));
        assert!(stderr(&o).contains("is the scene file"), "{}", stderr(&o));
        assert!(o.stdout.is_empty(), "refused before the run");
    }
    let o = vsim()
        .current_dir(&d)
        .args(["render", "ball.toml", "--out", "hard.png"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&scene).unwrap(),
        BALL,
        "scene intact"
    );
    assert!(
        std::fs::symlink_metadata(d.join("sym.csv"))
            .unwrap()
            .is_symlink()
    );
}

// ---- 4. every output checked before the first step ----------------------------------------

#[test]
fn unusable_outputs_fail_before_the_first_step() {
    // 10^9 steps would run for hours: each failure must come at once, with nothing on stdout.
    let d = dir("early");
    let scene = ball(&d);
    std::fs::create_dir_all(d.join("adir")).unwrap();
    std::fs::create_dir_all(d.join("dir.png")).unwrap();
    let cases = [
        ("run", d.join("adir")),
        ("run", d.join("missing/parent.csv")),
        ("run", d.join("adir/..")),
        ("render", d.join("dir.png")),
        ("render", d.join("missing/parent.png")),
    ];
    for (cmd, out) in &cases {
        let t = Instant::now();
        let mut c = vsim();
        c.arg(cmd).arg(&scene).arg("--out").arg(out);
        if *cmd == "render" {
            c.args(["--frames", "5000", "--every", "100000"]);
        } else {
            c.args(["--steps", "1000000000"]);
        }
        let o = c.output().unwrap();
        no_panic(&o);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{cmd} {}: {}",
            out.display(),
            stderr(&o)
        );
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{cmd}: not before the run"
        );
        assert!(o.stdout.is_empty());
    }
    let script = r#"
mkdir ro && mount -t tmpfs -o ro,size=64k tmpfs ro
printf '%s' "$BALL" > ball.toml
timeout 10 $V run ball.toml --steps 1000000000 --out ro/x.csv 2> err && echo ro=0 || echo ro=$?
echo romsg="$(grep -c 'Read-only file system' err)"
"#;
    if let Some(o) = in_namespace("early_ro", "64k", script) {
        assert_eq!(field(&o, "ro"), "1", "{}", stderr(&o));
        assert_eq!(field(&o, "romsg"), "1");
    }
}

// ---- 5. temporary files ----------------------------------------------------------------------

#[test]
fn a_full_disk_leaves_no_temp_and_no_target() {
    let script = r#"
printf '%s' "$BALL" > ball.toml
$V run ball.toml --steps 100000 --out x.csv > /dev/null 2> err && echo full=0 || echo full=$?
echo msg="$(grep -c 'No space left' err)"
echo files="$(ls -A | grep -v -e '^ball.toml$' -e '^err$' | wc -l)"
"#;
    let Some(o) = in_namespace("full_disk", "256k", script) else {
        return;
    };
    assert_eq!(field(&o, "full"), "1", "{}", stderr(&o));
    assert_eq!(field(&o, "msg"), "1");
    assert_eq!(field(&o, "files"), "0", "no temp, no torn target");
}

#[test]
fn errors_after_the_output_is_opened_leave_no_temp() {
    // The output is opened before the first step, so every later failure must remove the
    // temporary file: here a divergence while rendering (exit 3), for both formats.
    let d = dir("error_temps");
    let scene = d.join("overflow.toml");
    std::fs::write(
        &scene,
        "[world]\ndt = 1.0\nsteps = 50\ngravity = [0.0, -1e306, 0.0]\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
    )
    .unwrap();
    for out in ["x.png", "x.gif"] {
        let o = vsim()
            .arg("render")
            .arg(&scene)
            .arg("--out")
            .arg(d.join(out))
            .args(["--size", "32x24"])
            .output()
            .unwrap();
        no_panic(&o);
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert!(!d.join(out).exists(), "no image of a diverged run");
    }
    assert!(temps(&d).is_empty(), "left {:?}", temps(&d));
}

/// Waits until a file named like `.NAME.*.tmp` exists in `d`.
fn wait_for_temp(d: &Path, name: &str) -> PathBuf {
    let t = Instant::now();
    loop {
        if let Some(p) = std::fs::read_dir(d).unwrap().flatten().find_map(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            (f.starts_with(&format!(".{name}.")) && f.ends_with(".tmp")).then(|| e.path())
        }) {
            return p;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "no temp appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn temps(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".tmp"))
        .collect()
}

#[test]
fn signals_remove_the_temp_and_stale_temps_of_dead_runs_are_removed() {
    let d = dir("signals");
    let scene = repo("scenes/pit_300.toml");
    for (sig, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let csv = d.join(format!("{sig}.csv"));
        let child = vsim()
            .arg("run")
            .arg(&scene)
            .args(["--steps", "1000000000", "--out"])
            .arg(&csv)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_for_temp(&d, &format!("{sig}.csv"));
        std::thread::sleep(Duration::from_millis(200));
        Command::new("kill")
            .args([format!("-{sig}"), child.id().to_string()])
            .status()
            .unwrap();
        let o = child.wait_with_output().unwrap();
        no_panic(&o);
        assert_eq!(o.status.code(), Some(code), "SIG{sig}: {}", stderr(&o));
        assert!(temps(&d).is_empty(), "SIG{sig} left {:?}", temps(&d));
        assert!(!csv.exists(), "SIG{sig}: no torn target");
    }
    // kill -9 cannot be caught: its temp stays, and the next run to the same target removes it,
    // while the temp of a run still going is kept.
    let csv = d.join("nine.csv");
    let mut killed = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "1000000000", "--out"])
        .arg(&csv)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let stale = wait_for_temp(&d, "nine.csv");
    killed.kill().unwrap();
    killed.wait().unwrap();
    assert!(stale.exists());
    let mut live = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "1000000000", "--out"])
        .arg(d.join("live.csv"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let live_tmp = wait_for_temp(&d, "live.csv");
    let live_as_nine = d.join(format!(".nine.csv.{}.tmp", live.id()));
    std::fs::copy(&live_tmp, &live_as_nine).unwrap();
    let o = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "3", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stale.exists(), "stale temp of a dead process removed");
    assert!(live_as_nine.exists(), "temp of a running vsim kept");
    live.kill().unwrap();
    live.wait().unwrap();
    let _ = std::fs::remove_file(live_as_nine);
    let _ = std::fs::remove_file(live_tmp);
}

// ---- 6. bounded reads ------------------------------------------------------------------------

#[test]
fn scenes_are_read_only_from_regular_files_and_with_a_bound() {
    let script = r#"
mknod zero c 1 5
mkfifo fifo
timeout 5 $V check zero 2> e1 && echo zero=0 || echo zero=$?
timeout 5 $V check fifo 2> e2 && echo fifo=0 || echo fifo=$?
timeout 5 $V run fifo 2> e3 && echo runfifo=0 || echo runfifo=$?
echo msgs="$(cat e1 e2 e3 | grep -c 'regular files only')"
"#;
    if let Some(o) = in_namespace("reads", "64k", script) {
        assert_eq!(field(&o, "zero"), "2", "{}", stderr(&o));
        assert_eq!(field(&o, "fifo"), "2");
        assert_eq!(field(&o, "runfifo"), "2");
        assert_eq!(field(&o, "msgs"), "3");
    }
    // A regular file past the limit: 64 MiB + 1 byte (sparse, so cheap), refused at the bound.
    let d = dir("big");
    let big = d.join("big.toml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(64 * 1024 * 1024 + 1).unwrap();
    let o = vsim().arg("check").arg(&big).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("more than 67108864 bytes"),
        "{}",
        stderr(&o)
    );
    // A directory is not a scene either.
    let o = vsim().arg("check").arg(&d).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is a directory"), "{}", stderr(&o));
}

// ---- 7. the memory budget ------------------------------------------------------------------

fn ropes(n: usize, particles: u64) -> String {
    let mut t = String::from("[world]\ndt = 0.01\nsteps = 2\n");
    for _ in 0..n {
        t += &format!(
            "[[ropes]]\nparticles = {particles}\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nmass = 1.0\n"
        );
    }
    t
}

#[test]
fn scenes_over_the_memory_limit_are_refused_before_allocating() {
    let d = dir("memory");
    let thirty = d.join("ropes30.toml");
    std::fs::write(&thirty, ropes(30, 1_000_000)).unwrap();
    // Every system at its cap, and the 10^7-sphere pit, each alone.
    let caps = d.join("caps.toml");
    std::fs::write(
        &caps,
        "[world]\ndt = 0.01\n[[particles.random]]\ncount = 10000000\nmin = [-1000.0, 0.0, -1000.0]\nmax = [1000.0, 1000.0, 1000.0]\nradius = [0.1, 0.3]\nmass = 1.0\n[[rigid.random]]\ncount = 10000000\nmin = [-1000.0, 0.0, -1000.0]\nmax = [1000.0, 1000.0, 1000.0]\nradius = [0.1, 0.3]\nmass = 1.0\n[cloth]\nnu = 2000\nnv = 2000\n[[ropes]]\nparticles = 1000000\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nmass = 1.0\n",
    )
    .unwrap();
    let pit = d.join("pit1e7.toml");
    std::fs::write(
        &pit,
        "[world]\ndt = 0.01\n[[rigid.random]]\ncount = 10000000\nmin = [-1000.0, 0.0, -1000.0]\nmax = [1000.0, 1000.0, 1000.0]\nradius = [0.1, 0.3]\nmass = 1.0\n",
    )
    .unwrap();
    for (scene, field) in [
        (&thirty, "ropes[0].particles"),
        // The largest item is named: the rigid pit (10 000 B a sphere) over the particle one
        // (8 000 B).
        (&caps, "rigid.random[0].count"),
        (&pit, "rigid.random[0].count"),
    ] {
        for cmd in ["check", "run"] {
            let t = Instant::now();
            let o = vsim()
                .arg(cmd)
                .arg(scene)
                .args(["--memory-limit", "8G"])
                .output()
                .unwrap();
            no_panic(&o);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{e}");
            assert!(e.contains(&format!("field `{field}`")), "{e}");
            assert!(
                e.contains("the scene needs about") && e.contains("the limit is 8.000 GiB"),
                "{e}"
            );
            assert!(
                t.elapsed() < Duration::from_secs(2),
                "refused before allocating"
            );
        }
    }
    // The line and column point at the count that drives the estimate.
    let o = vsim()
        .args(["check", "--memory-limit", "8G"])
        .arg(&thirty)
        .output()
        .unwrap();
    assert!(
        stderr(&o).contains("ropes30.toml:5:13: field `ropes[0].particles`"),
        "{}",
        stderr(&o)
    );
    // A rope of 10^5 particles: estimated 125 MB; refused under 64M, accepted under 1G, and
    // `check` prints the estimate.
    let one = d.join("rope1e5.toml");
    std::fs::write(&one, ropes(1, 100_000)).unwrap();
    let o = vsim()
        .args(["check", "--memory-limit", "64M"])
        .arg(&one)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = vsim()
        .args(["check", "--memory-limit", "1G"])
        .arg(&one)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("memory: about 119.709 MiB") && out.contains("ropes[0].particles"),
        "{out}"
    );
    let o = vsim()
        .args(["check", "--memory-limit", "lots"])
        .arg(&one)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "a bad size is a usage error");
}

// ---- 8. candidate pairs bounded ----------------------------------------------------------

#[test]
fn long_steps_tiny_radii_and_piled_spheres_do_not_grow_pairs_as_n_squared() {
    let d = dir("pairs");
    // The shipped 1000-sphere rigid pit at dt = 10: contacts stay bounded per sphere (every
    // pair would be 500 500).
    let text = std::fs::read_to_string(repo("scenes/rigid_pit_1k.toml"))
        .unwrap()
        .lines()
        .map(|l| {
            if l.starts_with("dt =") {
                "dt = 10.0"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let rigid = d.join("rigid_dt10.toml");
    std::fs::write(&rigid, text).unwrap();
    let o = vsim()
        .arg("run")
        .arg(&rigid)
        .args(["--steps", "2"])
        .output()
        .unwrap();
    no_panic(&o);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let most: usize = out
        .lines()
        .find_map(|l| l.strip_prefix("contacts"))
        .and_then(|l| l.split(", ").nth(1))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(
        most <= 64 * 1000,
        "{most} contacts for 1000 spheres at dt = 10"
    );
    // The particle system sweeps exact free flight: at dt = 10 a 10 000-sphere pit would test
    // every pair; refused at world.dt before the first step.
    let pit = std::fs::read_to_string(repo("scenes/pit_300.toml"))
        .unwrap()
        .replace("count = 300", "count = 10000")
        .replace("max = [2.0, 10.0, 2.0]", "max = [2.0, 300.0, 2.0]")
        .replace("max = [1.8, 9.8, 1.8]", "max = [1.8, 299.8, 1.8]")
        .lines()
        .map(|l| {
            if l.starts_with("dt =") {
                "dt = 10.0"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let particles = d.join("particles_dt10.toml");
    std::fs::write(&particles, pit).unwrap();
    let t = Instant::now();
    let o = vsim().arg("run").arg(&particles).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("field `world.dt`"), "{}", stderr(&o));
    assert!(t.elapsed() < Duration::from_secs(5));
    // Radii of 1e-300: refused at the radius.
    let tiny = d.join("tiny.toml");
    std::fs::write(&tiny, "[world]\ndt = 0.01\n[[rigid.random]]\ncount = 100\nmin = [0.0, 0.0, 0.0]\nmax = [1e-297, 1e-297, 1e-297]\nradius = [1e-300, 2e-300]\nmass = 1.0\n").unwrap();
    let o = vsim().arg("check").arg(&tiny).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains(":7:11: field `rigid.random[0].radius[0]`"),
        "{}",
        stderr(&o)
    );
    // 3000 spheres listed at one point: 4.5 million overlapping pairs, refused at load.
    let mut piled = String::from("[world]\ndt = 0.01\n");
    for _ in 0..3000 {
        piled += "[[rigid.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n";
    }
    let pile = d.join("pile.toml");
    std::fs::write(&pile, piled).unwrap();
    let o = vsim().arg("check").arg(&pile).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("overlap in more than"),
        "{}",
        stderr(&o)
    );
}

// ---- 9. non-finite energy is divergence ------------------------------------------------------

#[test]
fn non_finite_energy_is_divergence_in_every_system() {
    let d = dir("energy");
    let cases = [
        (
            "particles",
            "[world]\ndt = 0.01\nsteps = 10\ngravity = [0.0, -1e300, 0.0]\n[[particles.spheres]]\nposition = [0.0, 1e300, 0.0]\nmass = 1e300\nradius = 0.1\n",
        ),
        (
            "rigid",
            "[world]\ndt = 0.01\nsteps = 10\ngravity = [0.0, -1e300, 0.0]\n[[rigid.spheres]]\nposition = [0.0, 1e300, 0.0]\nmass = 1e300\nradius = 0.1\n",
        ),
        (
            "rope",
            "[world]\ndt = 0.01\nsteps = 10\ngravity = [0.0, -1e300, 0.0]\n[[ropes]]\nparticles = 3\nstart = [0.0, 1e300, 0.0]\nend = [1.0, 1e300, 0.0]\nmass = 1e300\n",
        ),
        (
            "springs",
            "[world]\ndt = 0.01\nsteps = 10\ngravity = [0.0, -1e300, 0.0]\n[springs]\n[[springs.particles]]\nposition = [0.0, 1e300, 0.0]\nmass = 1e300\n",
        ),
        (
            "cloth",
            "[world]\ndt = 0.01\nsteps = 10\ngravity = [0.0, -1e300, 0.0]\n[cloth]\nnu = 2\nnv = 2\norigin = [0.0, 1e300, 0.0]\nmass = 1e300\n",
        ),
    ];
    for (system, text) in cases {
        let p = d.join(format!("{system}.toml"));
        std::fs::write(&p, text).unwrap();
        let o = vsim().arg("run").arg(&p).output().unwrap();
        no_panic(&o);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(3), "{system}: {e}");
        assert!(
            e.contains("diverged at step") && e.contains(&format!("in {system}:")),
            "{system}: {e}"
        );
        assert!(o.stdout.is_empty(), "{system}: no summary of NaN energy");
    }
}

// ---- 10. world errors at their field; check runs what run runs --------------------------

#[test]
fn world_errors_point_at_their_field_in_check_and_run() {
    let d = dir("fields");
    let cases = [
        (
            "normal.toml",
            "[world]\ndt = 0.01\n[[obstacles.planes]]\nnormal = [0.0, 1e-310, 0.0]\noffset = 1.0\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            ":5:10: field `obstacles.planes[0].offset`",
        ),
        (
            "offset.toml",
            "[world]\ndt = 0.01\n[[obstacles.planes]]\nnormal = [0.0, 0.5, 0.0]\noffset = 1e308\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            ":5:10: field `obstacles.planes[0].offset`",
        ),
        (
            "span.toml",
            "[world]\ndt = 0.01\n[springs]\n[[springs.particles]]\nposition = [-1e308, 0.0, 0.0]\nmass = 1.0\n[[springs.particles]]\nposition = [1e308, 0.0, 0.0]\nmass = 1.0\n[[springs.links]]\na = 0\nb = 1\nstiffness = 1.0\n",
            ":12:5: field `springs.links[0].b`",
        ),
        (
            "via.toml",
            "[world]\ndt = 0.01\n[[ropes]]\nparticles = 5\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nvia = [1e308, 1e308, 0.0]\nmass = 1.0\n",
            ":7:7: field `ropes[0].via`",
        ),
        (
            "rope_span.toml",
            "[world]\ndt = 0.01\n[[ropes]]\nparticles = 5\nstart = [-1e308, 0.0, 0.0]\nend = [1e308, 0.0, 0.0]\nmass = 1.0\n",
            ":6:7: field `ropes[0].end`",
        ),
        (
            "box.toml",
            "[world]\ndt = 0.01\n[[obstacles.boxes]]\nmin = [-1e308, 0.0, 0.0]\nmax = [1e308, 1.0, 1.0]\nkind = \"solid\"\n[cloth]\n",
            ":5:7: field `obstacles.boxes[0].max`",
        ),
        (
            "cloth.toml",
            "[world]\ndt = 0.01\n[cloth]\nu_extent = [1e200, 0.0, 0.0]\n",
            ":4:12: field `cloth.u_extent`",
        ),
    ];
    for (name, text, want) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let mut messages = Vec::new();
        for cmd in ["check", "run"] {
            let o = vsim().arg(cmd).arg(&p).output().unwrap();
            no_panic(&o);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{name} {cmd}: {e}");
            assert!(e.contains(want), "{name} {cmd}: {e}");
            assert!(!e.contains(":1:1:") && !e.contains("not finite"), "{e}");
            messages.push(e);
        }
        assert_eq!(
            messages[0], messages[1],
            "{name}: check and run say the same"
        );
    }
    // A normal of 1e200 alone is a direction like any other: the scene runs.
    let p = d.join("normal_ok.toml");
    std::fs::write(&p, "[world]\ndt = 0.01\nsteps = 20\n[[obstacles.planes]]\nnormal = [0.0, 1e200, 0.0]\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n").unwrap();
    let o = vsim().arg("run").arg(&p).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

// ---- Also: warnings at load, progress only on a terminal --------------------------------

#[test]
fn load_warns_of_bad_placement_and_thin_boxes() {
    let d = dir("warnings");
    let cases = [
        (
            "outside.toml",
            "[world]\ndt = 0.01\nsteps = 2\n[[obstacles.boxes]]\nmin = [-1.0, 0.0, -1.0]\nmax = [1.0, 2.0, 1.0]\nkind = \"walls\"\n[[particles.spheres]]\nposition = [5.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            "start outside the walls of obstacles.boxes[0]",
        ),
        (
            "overlap.toml",
            "[world]\ndt = 0.01\nsteps = 2\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n[[particles.spheres]]\nposition = [0.05, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            "1 pair(s) of [particles] spheres overlap by more than 10 %",
        ),
        (
            "thin.toml",
            "[world]\ndt = 0.01\nsteps = 2\n[[obstacles.boxes]]\nmin = [-1.0, 0.0, -1.0]\nmax = [1.0, 1e-9, 1.0]\nkind = \"solid\"\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            "obstacles.boxes[0] is 1e-9 m thick along axis 1",
        ),
        (
            "behind.toml",
            "[world]\ndt = 0.01\nsteps = 2\n[[obstacles.planes]]\nnormal = [0.0, 1.0, 0.0]\n[[particles.spheres]]\nposition = [0.0, -0.5, 0.0]\nmass = 1.0\nradius = 0.1\n",
            "behind obstacles.planes[0]",
        ),
    ];
    for (name, text, want) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        for cmd in ["check", "run"] {
            let o = vsim().arg(cmd).arg(&p).output().unwrap();
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(0), "{name}: {e}");
            assert!(
                e.starts_with("warning: ") && e.contains(want),
                "{name} {cmd}: {e}"
            );
        }
    }
    // The shipped scenes are placed well: not a word.
    for entry in std::fs::read_dir(repo("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let o = vsim().arg("check").arg(&path).output().unwrap();
            assert!(o.stderr.is_empty(), "{}: {}", path.display(), stderr(&o));
        }
    }
}

#[test]
fn progress_is_drawn_on_a_terminal_only() {
    let d = dir("progress");
    let scene = ball(&d);
    let o = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "200000"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(
        o.stderr.is_empty(),
        "no progress off a terminal: {}",
        stderr(&o)
    );
    // `script` gives the run a terminal: the bar shows steps per second and the time left.
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped the terminal half: no `script` here");
        return;
    }
    // A run of about a second on a quiet machine, long enough for indicatif's drawing; the
    // timeout only guards against a hang (under load the run takes several times longer, and a
    // tight limit made this test fail for the machine's speed, not the bar).
    let cmd = format!("{} run {} --steps 300000", bin(), scene.display());
    let o = Command::new("timeout")
        .args(["600", "script", "-qec", &cmd, "/dev/null"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("/300000 steps") && text.contains("/s") && text.contains("left"),
        "{text}"
    );
    let _ = std::io::stderr().flush();
}
