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

/// (scene text, expected `line:col: field `name``) for malformed scenes.
const BAD: &[(&str, &str, &str)] = &[
    ("syntax", "[world\ndt = 0.01\n", ":1:"),
    (
        "unknown_field",
        "[world]\ndt = 0.01\nstepz = 5\n",
        ":3:1: field `world.stepz`",
    ),
    (
        "missing_dt",
        "[world]\nsteps = 5\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=1.0\n",
        "field `world`",
    ),
    (
        "wrong_type",
        "[world]\ndt = \"fast\"\n",
        ":2:6: field `world.dt`",
    ),
    (
        "negative_dt",
        "[world]\ndt = -0.01\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=1.0\n",
        ":2:6: field `world.dt`: must be > 0",
    ),
    (
        "nan_mass",
        "[world]\ndt = 0.01\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=nan\nradius=1.0\n",
        ":5:6: field `particles.spheres[0].mass`: must be a finite number",
    ),
    (
        "zero_radius",
        "[world]\ndt = 0.01\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=0.0\n",
        ":6:8: field `particles.spheres[0].radius`: must be > 0",
    ),
    (
        "inf_position",
        "[world]\ndt = 0.01\n[[particles.spheres]]\nposition=[0.0,inf,0.0]\nmass=1.0\nradius=1.0\n",
        ":4:15: field `particles.spheres[0].position[1]`",
    ),
    (
        "restitution_above_one",
        "[world]\ndt = 0.01\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=1.0\nrestitution=1.5\n",
        ":7:13: field `particles.spheres[0].restitution`",
    ),
    (
        "no_system",
        "[world]\ndt = 0.01\n",
        "field `(document)`: the scene has no system",
    ),
    (
        "zero_plane_normal",
        "[world]\ndt = 0.01\n[[obstacles.planes]]\nnormal=[0.0,0.0,0.0]\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=1.0\n",
        ":4:8: field `obstacles.planes[0].normal`",
    ),
    (
        "inverted_box",
        "[world]\ndt = 0.01\n[[obstacles.boxes]]\nmin=[0.0,0.0,0.0]\nmax=[1.0,-1.0,1.0]\nkind=\"walls\"\n[[particles.spheres]]\nposition=[0.0,0.0,0.0]\nmass=1.0\nradius=1.0\n",
        ":5:10: field `obstacles.boxes[0].max[1]`",
    ),
    (
        "bad_box_kind",
        "[world]\ndt = 0.01\n[[obstacles.boxes]]\nmin=[0.0,0.0,0.0]\nmax=[1.0,1.0,1.0]\nkind=\"glass\"\n",
        ":6:6: field `obstacles.boxes[0].kind`",
    ),
    (
        "absurd_count",
        "[world]\ndt = 0.01\n[[particles.random]]\ncount=1000000000000\nmin=[0.0,0.0,0.0]\nmax=[1.0,1.0,1.0]\nradius=[0.1,0.1]\nmass=1.0\n",
        ":4:7: field `particles.random[0].count`: 1000000000000 exceeds the limit",
    ),
    (
        "count_does_not_fit",
        "[world]\ndt = 0.01\n[[particles.random]]\ncount=100\nmin=[0.0,0.0,0.0]\nmax=[1.0,1.0,1.0]\nradius=[0.1,0.2]\nmass=1.0\n",
        ":4:7: field `particles.random[0].count`: 100 spheres",
    ),
    ("empty", "", "field `world`"),
];

#[test]
fn malformed_scenes_exit_2_with_located_messages() {
    for (name, text, expected) in BAD {
        let path = write(&format!("{name}.toml"), text.as_bytes());
        let out = vsim().arg("check").arg(&path).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        let located = format!("{}{}", path.display(), expected);
        assert!(
            stderr.contains(&located)
                || (expected.starts_with("field") && stderr.contains(expected)),
            "{name}: expected `{located}` in:\n{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        // `run` rejects the same way.
        let out = vsim().arg("run").arg(&path).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{name} (run)");
    }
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
