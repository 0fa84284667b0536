//! The `vsim` binary end to end: exit codes, located error messages, CSV output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn vsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vsim"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn write(name: &str, text: &[u8]) -> PathBuf {
    let p = scratch(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

const BALL: &str = "[world]\ndt = 0.01\nsteps = 50\n\n[[obstacles.planes]]\nnormal = [0.0, 1.0, 0.0]\n\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n";

#[test]
fn malformed_corpus_exits_2_with_one_located_message() {
    // The corpus and its expected positions live in the workspace's tests/bad_scenes; here the
    // binary's side: exit code 2, one `error:` line naming the file, no panic, for check and run.
    let dir = repo("tests/bad_scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        for cmd in ["check", "run"] {
            let out = vsim().arg(cmd).arg(&path).output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(2),
                "{} ({cmd}): {stderr}",
                path.display()
            );
            assert!(
                stderr.starts_with(&format!("error: {}:", path.display())),
                "{stderr}"
            );
            assert_eq!(stderr.lines().count(), 1, "{stderr}");
            assert!(
                out.stdout.is_empty(),
                "nothing on stdout for a refused scene"
            );
        }
        n += 1;
    }
    assert!(n >= 40, "{n} corpus files");
}

#[test]
fn binary_file_is_refused_with_position() {
    let path = write("binary.toml", b"[world]\ndt = 0.01\n\xff\xfe\x00\x01");
    let out = vsim().arg("check").arg(&path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{}:3:1: field `(file)`: not UTF-8 text",
            path.display()
        )),
        "{stderr}"
    );
}

#[test]
fn missing_file_is_invalid_input() {
    let out = vsim()
        .args(["check", "/nonexistent/scene.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/scene.toml"));
}

#[test]
fn run_writes_csv_with_header_and_every_kth_frame() {
    let scene = write("ball.toml", BALL.as_bytes());
    let csv = scratch("ball.csv");
    let _ = std::fs::remove_file(&csv);
    let out = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "20", "--every", "5", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "step,t,id,x,y,z,vx,vy,vz");
    let steps: Vec<u64> = lines[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps, vec![0, 5, 10, 15, 20]);
    // Free fall before the ball reaches the ground: y(t) = 1 - g t^2 / 2 exactly (to rounding).
    let row: Vec<f64> = lines[3].split(',').map(|x| x.parse().unwrap()).collect();
    let t = row[1];
    assert!(
        (row[4] - (1.0 - 0.5 * 9.81 * t * t)).abs() < 1e-12,
        "{row:?}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("steps        20"), "{stdout}");
}

#[test]
fn two_runs_write_identical_files() {
    let scene = repo("scenes/pit_300.toml");
    let a = scratch("pit_a.csv");
    let b = scratch("pit_b.csv");
    for p in [&a, &b] {
        let out = vsim()
            .arg("run")
            .arg(&scene)
            .args(["--steps", "120", "--every", "10", "--out"])
            .arg(p)
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn divergence_exits_3_names_step_and_keeps_finite_frames() {
    // Gravity near the largest f64 overflows positions within a few steps.
    let text = BALL
        .replace(
            "[world]\ndt = 0.01",
            "[world]\ndt = 1.0\ngravity = [0.0, -1e306, 0.0]",
        )
        .replace("[[obstacles.planes]]\nnormal = [0.0, 1.0, 0.0]\n", "");
    let scene = write("overflow.toml", text.as_bytes());
    let csv = scratch("overflow.csv");
    let _ = std::fs::remove_file(&csv);
    let out = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "50", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("diverged at step") && stderr.contains("particles"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines().count() >= 2,
        "the frames before the failure are kept"
    );
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
}

#[test]
fn cloth_divergence_exits_3_naming_cloth_and_the_quantity() {
    // Explicit Euler at 50 x the report's stiffness: linearly unstable, it blows up in seconds.
    let text = "[world]\ndt = 0.0166\nsteps = 3615\ngravity = [0.0, -0.00981, 0.0]\n[cloth]\nstiffness_factor = 50.0\nintegrator = \"explicit_euler\"\npins = \"two_corners\"\n";
    let scene = write("cloth_x50.toml", text.as_bytes());
    let csv = scratch("cloth_x50.csv");
    let out = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--every", "100", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("in cloth: strain ="), "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines().count() > 441,
        "frames before the blow-up are kept"
    );
    assert!(!text.contains("NaN") && !text.contains("inf"));
}

#[test]
fn a_killed_run_leaves_no_file_or_a_whole_one() {
    // Kill `vsim run` at several moments; the target is either absent or a complete CSV whose
    // every line has the header's 9 fields (the temporary file is never renamed half-written).
    let scene = repo("scenes/pit_300.toml");
    for (k, delay_ms) in [5u64, 40, 150, 400].into_iter().enumerate() {
        let csv = scratch(&format!("killed_{k}.csv"));
        let _ = std::fs::remove_file(&csv);
        let mut child = vsim()
            .arg("run")
            .arg(&scene)
            .args(["--steps", "100000", "--out"])
            .arg(&csv)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        child.kill().unwrap();
        child.wait().unwrap();
        if let Ok(text) = std::fs::read_to_string(&csv) {
            assert!(text.starts_with("step,t,id,x,y,z,vx,vy,vz\n"), "{k}");
            assert!(text.ends_with('\n'), "{k}: torn file");
            assert!(
                text.lines().all(|l| l.split(',').count() == 9),
                "{k}: torn line"
            );
        }
    }
    // And a run that finishes leaves a whole file with every frame.
    let csv = scratch("whole.csv");
    let out = vsim()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "30", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 31 * 300
    );
}

#[test]
fn rope_and_spring_divergence_exit_3_naming_the_subsystem() {
    // Plain SPOOK on a rope with a 10^5x heavy end at h = 1/60 diverges even with the substep rule
    // (docs/physics.md#rope-remedies, #rope-substep-rule: 1000x now holds with its 8 substeps);
    // an explicit-Euler spring far past its stability limit blows up.
    let cases = [
        (
            "rope_plain.toml",
            "[world]\ndt = 0.016666666666666666\nsteps = 2000\n[[ropes]]\nparticles = 20\nstart = [0.0, 2.0, 0.0]\nend = [1.9, 2.0, 0.0]\nmass = 0.01\nend_mass = 1000.0\nsolver = \"direct\"\n",
            "in rope: rope 0:",
        ),
        (
            "spring_explicit.toml",
            "[world]\ndt = 0.01\nsteps = 100000\n[springs]\nintegrator = \"explicit_euler\"\n[[springs.particles]]\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\npinned = true\n[[springs.particles]]\nposition = [0.0, -1.0, 0.0]\nmass = 1.0\n[[springs.links]]\na = 0\nb = 1\nstiffness = 1e6\n",
            "in springs:",
        ),
        (
            "rigid_overflow.toml",
            "[world]\ndt = 1.0\nsteps = 50\ngravity = [0.0, -1e306, 0.0]\n[[rigid.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = 1.0\nradius = 0.1\n",
            "in rigid:",
        ),
    ];
    for (name, text, needle) in cases {
        let scene = write(name, text.as_bytes());
        let csv = scratch(&format!("{name}.csv"));
        let out = vsim()
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(&csv)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{name}: {stderr}");
        assert!(
            stderr.contains("diverged at step") && stderr.contains(needle),
            "{name}: {stderr}"
        );
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(
            text.lines().count() >= 2,
            "{name}: frames before the failure are kept"
        );
        assert!(!text.contains("NaN") && !text.contains("inf"), "{name}");
    }
}

#[test]
fn shipped_scenes_validate() {
    for entry in std::fs::read_dir(repo("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = vsim().arg("check").arg(&path).output().unwrap();
            assert_eq!(
                out.status.code(),
                Some(0),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}

#[test]
fn plan_prints_the_choice_and_run_prints_it_in_the_summary() {
    let text = std::fs::read_to_string(repo("scenes/cloth_cuboid.toml")).unwrap();
    let scene = write(
        "planned_cloth.toml",
        format!("{text}\n[accuracy]\nposition = 3e-3\n").as_bytes(),
    );
    let out = vsim()
        .args(["plan", "--steps", "100"])
        .arg(&scene)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("plan for 100 output steps"), "{stdout}");
    assert!(
        stdout.contains("cloth: ") && stdout.contains(": chosen"),
        "{stdout}"
    );
    let out = vsim()
        .args(["run", "--steps", "20"])
        .arg(&scene)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("plan for 20 output steps"), "{stdout}");
    assert!(stdout.contains("planning was"), "{stdout}");
    // Without an accuracy: nothing planned, said so.
    let out = vsim()
        .arg("plan")
        .arg(repo("scenes/cloth_cuboid.toml"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("no accuracy stated"));
}

#[test]
fn run_json_is_the_summary_and_quiet_prints_nothing() {
    // `--json`: one JSON object whose numbers are the run's exact values (shortest round-trip
    // floats): the end energy equals the same scene's world stepped here, bit for bit.
    let scene = write("json_ball.toml", BALL.as_bytes());
    let csv = scratch("json_ball.csv");
    let out = vsim()
        .args(["run", "--json", "--steps", "30", "--out"])
        .arg(&csv)
        .arg(&scene)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1, "{text}");
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    let loaded = vsim_sim_runner::Scene::load(&scene).unwrap();
    let mut world = vsim_sim_runner::World::new(&loaded).unwrap();
    let e0 = world.kinetic_energy() + world.potential_energy();
    for _ in 0..30 {
        world.step().unwrap();
    }
    assert_eq!(j["steps"], 30);
    assert_eq!(j["time"].as_f64(), Some(world.time()));
    assert_eq!(j["energy_start"].as_f64(), Some(e0));
    assert_eq!(
        j["energy_end"].as_f64(),
        Some(world.kinetic_energy() + world.potential_energy())
    );
    assert_eq!(j["systems"], serde_json::json!(["particles"]));
    assert_eq!(j["frames_written"], 31);
    assert_eq!(j["out"].as_str(), Some(csv.to_str().unwrap()));
    assert!(j["plan"].is_null() && j["rigid_solver"].is_null());
    // `--quiet`: nothing on stdout or stderr, the file still written; an error still speaks.
    std::fs::remove_file(&csv).unwrap();
    let out = vsim()
        .args(["run", "--quiet", "--out"])
        .arg(&csv)
        .arg(&scene)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty() && out.stderr.is_empty());
    assert!(csv.exists());
    let bad = write("json_bad.toml", b"[world]\ndt = -1.0\n");
    let out = vsim().args(["run", "-q"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: "));
    // The two do not go together.
    let out = vsim()
        .args(["run", "--json", "--quiet"])
        .arg(&scene)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
