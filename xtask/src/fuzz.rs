//! `cargo xtask fuzz`: a mutation fuzzer over scene parsing and the first steps of simulation.
//!
//! Seeds are the shipped scenes and the malformed corpus; each case applies a few random
//! mutations (byte flips, tokens from a dictionary of edge values and field names, deleted and
//! duplicated lines), parses the result with `Scene::from_bytes` and, when it is accepted, builds
//! the world and takes a few steps. A case passes when nothing panics and it finishes within the
//! time limit; a failing input is saved under `target/fuzz/` for replay. The generator is
//! SplitMix64, so a seed reproduces a run exactly.

use crate::util::Outcome;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vsim_math::SplitMix64;
use vsim_sim_runner::{Scene, World};

/// Tokens that exercise edge cases of the scene format.
const DICTIONARY: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "0.0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "18446744073709551616",
    "4294967296",
    "9999999",
    "2",
    "1",
    "\"\"",
    "\"x\"",
    "[",
    "]",
    "[]",
    "[0.0, 0.0]",
    "[0.0, 0.0, 0.0, 0.0]",
    "{}",
    "=",
    "==",
    "#",
    "\n",
    "\"",
    "'",
    "true",
    "1979-05-27T07:32:00Z",
    "[world]",
    "[[particles.spheres]]",
    "[[particles.random]]",
    "[cloth]",
    "[[ropes]]",
    "[[obstacles.planes]]",
    "[[obstacles.boxes]]",
    "[particles.octree]",
    "dt",
    "steps",
    "gravity",
    "mass",
    "radius",
    "count",
    "nu",
    "nv",
    "particles",
    "kind",
    "\"walls\"",
    "\"solid\"",
    "\"implicit_euler\"",
    "\"gauss_seidel\"",
    "pinned",
    "\u{ff}",
];

/// Options of a fuzz run.
pub struct FuzzOptions {
    /// Cases to try.
    pub cases: u64,
    /// Seed of the mutation generator.
    pub seed: u64,
    /// Steps to simulate for every accepted scene.
    pub steps: u32,
    /// Per-case wall-time limit.
    pub case_limit: Duration,
}

fn seeds(root: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for dir in ["scenes", "tests/bad_scenes"] {
        let Ok(rd) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        let mut paths: Vec<_> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            if p.extension().is_some_and(|e| e == "toml")
                && let Ok(b) = std::fs::read(&p)
            {
                out.push((p, b));
            }
        }
    }
    out
}

fn mutate(rng: &mut SplitMix64, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    let n = 1 + rng.below(4);
    for _ in 0..n {
        let len = b.len() as u64;
        match rng.below(6) {
            0 if len > 0 => {
                let i = rng.below(len) as usize;
                b[i] ^= 1 << rng.below(8);
            }
            1 | 2 => {
                let tok = DICTIONARY[rng.below(DICTIONARY.len() as u64) as usize].as_bytes();
                let i = rng.below(len + 1) as usize;
                // Replace the number or word at i, or insert.
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_alphanumeric() || b"._-+\"".contains(&b[j])) {
                    j += 1;
                }
                b.splice(i..j, tok.iter().copied());
            }
            3 => {
                let lines: Vec<&[u8]> = b.split(|&c| c == b'\n').collect();
                if !lines.is_empty() {
                    let k = rng.below(lines.len() as u64) as usize;
                    let mut out = Vec::with_capacity(b.len());
                    for (i, l) in lines.iter().enumerate() {
                        if i != k {
                            out.extend_from_slice(l);
                            out.push(b'\n');
                        }
                    }
                    b = out;
                }
            }
            4 => {
                let lines: Vec<Vec<u8>> = b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect();
                if !lines.is_empty() {
                    let k = rng.below(lines.len() as u64) as usize;
                    let mut out = Vec::with_capacity(b.len() * 2);
                    for (i, l) in lines.iter().enumerate() {
                        out.extend_from_slice(l);
                        out.push(b'\n');
                        if i == k {
                            out.extend_from_slice(l);
                            out.push(b'\n');
                        }
                    }
                    b = out;
                }
            }
            _ if len > 0 => {
                let i = rng.below(len) as usize;
                b.truncate(i.max(1));
            }
            _ => {}
        }
    }
    b
}

/// Outcome counts of a run.
#[derive(Default)]
struct Tally {
    accepted: u64,
    refused: u64,
    stepped: u64,
    diverged: u64,
    skipped_large: u64,
    panics: u64,
    slow: u64,
}

fn run_case(bytes: &[u8], steps: u32, tally: &mut Tally) -> Result<(), String> {
    let outcome = std::panic::catch_unwind(|| -> Result<(bool, bool, bool), String> {
        match Scene::from_bytes(Path::new("fuzz.toml"), bytes) {
            Err(e) => {
                let msg = e.to_string();
                if !msg.starts_with("fuzz.toml:") || msg.lines().count() != 1 {
                    return Err(format!("unlocated or multi-line message: {msg}"));
                }
                Ok((false, false, false))
            }
            Ok(scene) => {
                let bodies = scene.particles.as_ref().map_or(0, |p| p.spheres.len())
                    + scene
                        .cloth
                        .as_ref()
                        .map_or(0, |c| (c.builder.nu * c.builder.nv) as usize)
                    + scene.ropes.iter().map(|r| r.positions.len()).sum::<usize>()
                    + scene.rigid.as_ref().map_or(0, |r| r.spheres.len())
                    + scene.springs.as_ref().map_or(0, |s| s.particles.len());
                if bodies > 5_000 {
                    return Ok((true, false, true));
                }
                let Ok(mut world) = World::new(&scene) else {
                    return Ok((true, false, false));
                };
                for _ in 0..steps {
                    if world.step().is_err() {
                        return Ok((true, true, false));
                    }
                }
                Ok((true, false, false))
            }
        }
    });
    match outcome {
        Err(_) => {
            tally.panics += 1;
            Err("panicked".into())
        }
        Ok(Err(e)) => Err(e),
        Ok(Ok((accepted, diverged, large))) => {
            if accepted {
                tally.accepted += 1;
                if large {
                    tally.skipped_large += 1;
                } else {
                    tally.stepped += 1;
                }
                tally.diverged += u64::from(diverged);
            } else {
                tally.refused += 1;
            }
            Ok(())
        }
    }
}

/// Runs the fuzzer; exits non-zero when a case panicked, hung past the limit or produced an
/// unlocated error message.
pub fn main(opts: &FuzzOptions) -> Outcome {
    let root = crate::util::workspace_root();
    let corpus = seeds(&root);
    if corpus.is_empty() {
        return Err(format!("no seed scenes found under {}", root.display()));
    }
    let out_dir = crate::util::target_dir().join("fuzz");
    let mut rng = SplitMix64::new(opts.seed);
    let mut tally = Tally::default();
    let mut failures = Vec::new();
    std::panic::set_hook(Box::new(|_| {}));
    let t0 = Instant::now();
    for case in 0..opts.cases {
        // Three cases in four start from a shipped (valid) scene, so mutations reach deep fields.
        let valid = corpus
            .iter()
            .take_while(|(p, _)| !p.to_string_lossy().contains("bad_scenes"))
            .count()
            .max(1);
        let pick = if rng.below(4) < 3 {
            rng.below(valid as u64)
        } else {
            rng.below(corpus.len() as u64)
        };
        let (_, base) = &corpus[pick as usize];
        let bytes = mutate(&mut rng, base);
        let start = Instant::now();
        let result = run_case(&bytes, opts.steps, &mut tally);
        let slow = start.elapsed() > opts.case_limit;
        if slow {
            tally.slow += 1;
        }
        if result.is_err() || slow {
            let _ = std::fs::create_dir_all(&out_dir);
            let path = out_dir.join(format!("case-{case}.toml"));
            let _ = std::fs::write(&path, &bytes);
            let why = result
                .err()
                .unwrap_or_else(|| format!("took {:?}", start.elapsed()));
            failures.push(format!(
                "case {case}: {why} (input saved to {})",
                path.display()
            ));
        }
    }
    let _ = std::panic::take_hook();
    println!(
        "fuzz: {} cases in {:.1} s (seed {}): {} refused with a located message, {} accepted ({} stepped {} steps, {} of them diverged and stopped cleanly, {} too large to step), {} panics, {} over {:?}",
        opts.cases,
        t0.elapsed().as_secs_f64(),
        opts.seed,
        tally.refused,
        tally.accepted,
        tally.stepped,
        opts.steps,
        tally.diverged,
        tally.skipped_large,
        tally.panics,
        tally.slow,
        opts.case_limit
    );
    for f in &failures {
        println!("  {f}");
    }
    println!(
        "{} passed, {} failed",
        opts.cases - failures.len() as u64,
        failures.len()
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("{} of {} cases failed", failures.len(), opts.cases))
    }
}
