//! Verification scenarios: each builds a scene, runs it and compares what it measured with a
//! closed form, a conserved quantity, a brute-force oracle or a converged reference run.
//!
//! A scenario module exposes `scenarios() -> Vec<Scenario>`; this file only collects them, runs
//! them, prints the table and writes `target/verify/results.json` (and any CSV a scenario
//! produces, under `target/verify/`). One module per system, so work on one system never touches
//! another's file.

mod cloth;
mod octree;
mod particles;
mod rigid;
mod rope;

use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// One measured quantity of a scenario, as written to `results.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    /// Scenario name (`particles/bounce_e0.5`).
    pub name: String,
    /// What was measured (`apex 2 height [m]`).
    pub quantity: String,
    /// The measured value.
    pub measured: f64,
    /// The reference value it is compared with.
    pub reference: f64,
    /// The allowed deviation (see [`Check`] for how it is applied).
    pub tolerance: f64,
    /// Whether the check held.
    pub passed: bool,
    /// Wall time of the scenario run, in milliseconds (the same for every row of a scenario).
    pub wall_ms: f64,
}

/// How a measurement is checked against its reference.
#[derive(Clone, Copy, Debug)]
pub enum Check {
    /// `|measured - reference| <= tolerance`.
    Abs,
    /// `|measured - reference| <= tolerance * |reference|`.
    Rel,
    /// `measured <= reference` (tolerance is reported but unused; set it to 0).
    AtMost,
    /// `measured >= reference`.
    AtLeast,
}

/// Rows a scenario returns before wall time is filled in.
#[derive(Default)]
pub struct Rows {
    rows: Vec<Measurement>,
}

impl Rows {
    /// Records a check of `measured` against `reference`.
    pub fn check(
        &mut self,
        quantity: impl Into<String>,
        measured: f64,
        reference: f64,
        tolerance: f64,
        how: Check,
    ) {
        let passed = measured.is_finite()
            && match how {
                Check::Abs => (measured - reference).abs() <= tolerance,
                Check::Rel => (measured - reference).abs() <= tolerance * reference.abs(),
                Check::AtMost => measured <= reference,
                Check::AtLeast => measured >= reference,
            };
        self.rows.push(Measurement {
            name: String::new(),
            quantity: quantity.into(),
            measured,
            reference,
            tolerance,
            passed,
            wall_ms: 0.0,
        });
    }

    /// Records a boolean check (measured and reference are 1 for true, 0 for false).
    pub fn check_true(&mut self, quantity: impl Into<String>, ok: bool) {
        self.check(quantity, if ok { 1.0 } else { 0.0 }, 1.0, 0.0, Check::Abs);
    }
}

/// A named verification scenario.
pub struct Scenario {
    /// Unique name, `system/case`.
    pub name: &'static str,
    /// Runs the scenario; may write CSV files under the given output folder.
    pub run: fn(&Path) -> Rows,
}

fn all_scenarios() -> Vec<Scenario> {
    let mut v = Vec::new();
    v.extend(octree::scenarios());
    v.extend(particles::scenarios());
    v.extend(cloth::scenarios());
    v.extend(rope::scenarios());
    v.extend(rigid::scenarios());
    v
}

/// The folder verification output goes to: `<workspace>/target/verify`.
pub fn out_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf();
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from);
    target.join("verify")
}

/// Writes `bytes` to `path` through a temporary file and a rename, so a reader never sees a
/// half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

pub fn main(only: Option<&str>, list: bool) -> ExitCode {
    let scenarios: Vec<Scenario> = all_scenarios()
        .into_iter()
        .filter(|s| only.is_none_or(|p| s.name.contains(p)))
        .collect();
    if list {
        for s in &scenarios {
            println!("{}", s.name);
        }
        return ExitCode::SUCCESS;
    }
    if scenarios.is_empty() {
        eprintln!("xtask verify: no scenario matches {:?}", only.unwrap_or(""));
        return ExitCode::FAILURE;
    }
    let dir = out_dir();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("xtask verify: cannot create {}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    let mut all = Vec::new();
    println!(
        "{:<36} {:<44} {:>14} {:>14} {:>10} {:>5} {:>9}",
        "scenario", "quantity", "measured", "reference", "tolerance", "pass", "wall ms"
    );
    for s in &scenarios {
        let t0 = Instant::now();
        let rows = (s.run)(&dir);
        let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
        if rows.rows.is_empty() {
            eprintln!("xtask verify: scenario {} measured nothing", s.name);
        }
        for mut m in rows.rows {
            m.name = s.name.to_string();
            m.wall_ms = wall_ms;
            println!(
                "{:<36} {:<44} {:>14} {:>14} {:>10} {:>5} {:>9.1}",
                m.name,
                m.quantity,
                fmt_num(m.measured),
                fmt_num(m.reference),
                fmt_num(m.tolerance),
                if m.passed { "ok" } else { "FAIL" },
                m.wall_ms
            );
            all.push(m);
        }
    }
    let json = serde_json::to_vec_pretty(&all).expect("measurements serialise");
    let path = dir.join("results.json");
    if let Err(e) = write_atomic(&path, &json) {
        eprintln!("xtask verify: cannot write {}: {e}", path.display());
        return ExitCode::FAILURE;
    }
    match crate::report::write(&dir, &all) {
        Ok((report, drawn, skipped)) => println!(
            "report: {} ({drawn} charts, {skipped} skipped)",
            report.display()
        ),
        Err(e) => eprintln!("xtask verify: cannot write the report: {e}"),
    }
    let failed = all.iter().filter(|m| !m.passed).count();
    let empty = scenarios.len()
        - all
            .iter()
            .map(|m| &m.name)
            .collect::<std::collections::BTreeSet<_>>()
            .len();
    println!(
        "\n{} checks in {} scenarios: {} passed, {} failed; results in {}",
        all.len(),
        scenarios.len(),
        all.len() - failed,
        failed,
        path.display()
    );
    if failed > 0 || empty > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.4e}")
    }
}
