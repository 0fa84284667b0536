//! `vsim run --snapshot/--resume/--record` and `vsim replay` end to end: a run stopped at a
//! snapshot and resumed writes the CSV and the state hashes of the run never stopped, byte for
//! byte; a replay of a true record matches; a tampered record is named at the tampered step
//! with exit code 4; another scene's snapshot or record is refused with exit code 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vsim(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vsim"));
    for a in args {
        c.arg(a);
    }
    c.output().unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-snapshot");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

fn ok(o: &Output) -> String {
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The hash lines (`step hash`) of a record from step `from` on.
fn hashes(path: &Path, from: u64) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| {
            l.split(' ')
                .next()
                .and_then(|s| s.parse::<u64>().ok())
                .is_some_and(|s| s >= from)
        })
        .map(str::to_string)
        .collect()
}

#[test]
fn resumed_run_writes_what_the_straight_run_wrote() {
    // The pit: particles in contact, warm starts and a reused broad phase when saved.
    let s = scene("pit_300.toml");
    let (full_csv, full_rec) = (scratch("full.csv"), scratch("full.rec"));
    let snap = scratch("mid.snapshot.toml");
    let (rest_csv, rest_rec) = (scratch("rest.csv"), scratch("rest.rec"));
    ok(&vsim(&[
        &"run",
        &s,
        &"--steps",
        &"160",
        &"--every",
        &"40",
        &"--out",
        &full_csv,
        &"--record",
        &full_rec,
    ]));
    let out = ok(&vsim(&[
        &"run",
        &s,
        &"--steps",
        &"80",
        &"--snapshot",
        &snap,
        &"--snapshot-every",
        &"30",
    ]));
    assert!(out.contains("4 saves, the last at step 80"), "{out}");
    let out = ok(&vsim(&[
        &"run",
        &s,
        &"--steps",
        &"160",
        &"--every",
        &"40",
        &"--resume",
        &snap,
        &"--out",
        &rest_csv,
        &"--record",
        &rest_rec,
    ]));
    assert!(out.contains("resumed      at step 80"), "{out}");
    assert!(out.contains("steps        160"), "{out}");
    // The CSV rows of steps 80..=160 are the same bytes.
    let rows = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| {
                l.split(',')
                    .next()
                    .and_then(|s| s.parse::<u64>().ok())
                    .is_some_and(|s| s >= 80)
            })
            .map(str::to_string)
            .collect()
    };
    let (a, b) = (rows(&full_csv), rows(&rest_csv));
    assert_eq!(a.len(), 3 * 300, "three frames of 300 spheres");
    assert_eq!(a, b);
    let (a, b) = (hashes(&full_rec, 80), hashes(&rest_rec, 80));
    assert_eq!(a.len(), 81);
    assert_eq!(a, b);
    // Replays: the straight record from the scene, the resumed one from its snapshot.
    let out = ok(&vsim(&[&"replay", &s, &full_rec]));
    assert!(out.contains("161 recorded steps compared"), "{out}");
    let out = ok(&vsim(&[&"replay", &s, &rest_rec, &"--resume", &snap]));
    assert!(out.contains("81 recorded steps compared"), "{out}");
}

#[test]
fn a_tampered_record_is_named_at_its_first_differing_step() {
    let s = scene("rope_report.toml");
    let rec = scratch("rope.rec");
    ok(&vsim(&[&"run", &s, &"--steps", &"60", &"--record", &rec]));
    let text = std::fs::read_to_string(&rec).unwrap();
    // Flip one hex digit of step 37's hash, and (later) step 50's: 37 is named.
    let tampered: String = text
        .lines()
        .map(|l| match l.split_once(' ') {
            Some((step @ ("37" | "50"), h)) => {
                let mut h: Vec<u8> = h.bytes().collect();
                h[15] = if h[15] == b'0' { b'1' } else { b'0' };
                format!("{step} {}\n", String::from_utf8(h).unwrap())
            }
            _ => format!("{l}\n"),
        })
        .collect();
    assert_ne!(tampered, text);
    let bad = scratch("rope.tampered.rec");
    std::fs::write(&bad, tampered).unwrap();
    let o = vsim(&[&"replay", &s, &bad]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(err.contains("differs from the record at step 37"), "{err}");
    // The true record still matches.
    ok(&vsim(&[&"replay", &s, &rec]));
}

#[test]
fn another_scenes_snapshot_or_record_and_bad_files_exit_2() {
    let (a, b) = (scene("rope_report.toml"), scene("rope_long.toml"));
    let (snap, rec) = (scratch("a.snapshot.toml"), scratch("a.rec"));
    ok(&vsim(&[
        &"run",
        &a,
        &"--steps",
        &"5",
        &"--snapshot",
        &snap,
        &"--record",
        &rec,
    ]));
    for args in [
        vec![
            &"run" as &dyn AsRef<std::ffi::OsStr>,
            &b,
            &"--resume",
            &snap,
        ],
        vec![&"replay", &b, &rec],
    ] {
        let o = vsim(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("another scene"), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    let junk = scratch("junk.toml");
    std::fs::write(&junk, "format = \"vsim-snapshot\"\nversion = 7\n").unwrap();
    let o = vsim(&[&"run", &a, &"--resume", &junk]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("version 7"), "{err}");
    std::fs::write(&junk, "vsim-record 1\nscene zz\n").unwrap();
    let o = vsim(&[&"replay", &a, &junk]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("line 2"), "{err}");
    let o = vsim(&[&"run", &a, &"--snapshot-every", &"3"]);
    assert_eq!(o.status.code(), Some(2));
    // The scene itself is never overwritten by a snapshot.
    let o = vsim(&[&"run", &a, &"--steps", &"2", &"--snapshot", &a]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
