//! The verification report: `target/verify/report.md` with a table per system of every
//! scenario's figures (from `results.json`) and SVG charts drawn from the scenarios' CSVs
//! (under `target/verify/charts/`).
//!
//! `cargo xtask verify` writes it after `results.json`; `cargo xtask report` redraws it from the
//! files already there without rerunning physics; `cargo xtask report --publish` also copies the
//! key charts to `docs/charts/`.

pub mod chart;
mod charts;
pub mod csv;

use crate::util::Outcome;
use crate::verify::Measurement;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Charts copied to `docs/charts/` by `--publish`: (folder under target/, file).
const PUBLISHED: [(&str, &str); 12] = [
    ("verify/charts", "cloth_work_precision.svg"),
    ("verify/charts", "cloth_stability.svg"),
    ("verify/charts", "rope_work_precision.svg"),
    ("verify/charts", "rope_iters_mass_ratio.svg"),
    ("verify/charts", "rope_convergence.svg"),
    ("verify/charts", "rope_heavy_end_damping.svg"),
    ("verify/charts", "rigid_iters_mass_ratio.svg"),
    ("verify/charts", "rigid_pyramid_sweeps.svg"),
    ("verify/charts", "rigid_iters_height.svg"),
    ("bench", "bench_octree.svg"),
    ("bench", "bench_cloth.svg"),
    ("bench", "bench_rope.svg"),
];

/// Writes `dir/report.md` and `dir/charts/*.svg` from `measurements` and the CSVs in `dir`.
/// Returns the report's path and how many charts were drawn and skipped.
///
/// # Errors
/// The folder or a file could not be written.
pub fn write(dir: &Path, measurements: &[Measurement]) -> std::io::Result<(PathBuf, usize, usize)> {
    let charts_dir = dir.join("charts");
    std::fs::create_dir_all(&charts_dir)?;
    let mut md = String::new();
    let _ = writeln!(md, "# vsim verification report\n");
    let checks = measurements.iter().filter(|m| m.is_check()).count();
    let passed = measurements
        .iter()
        .filter(|m| m.is_check() && m.passed)
        .count();
    let recorded = measurements.len() - checks;
    let scenarios: std::collections::BTreeSet<&str> =
        measurements.iter().map(|m| m.name.as_str()).collect();
    let _ = writeln!(
        md,
        "{checks} checks in {} scenarios: **{passed} passed, {} failed**; {recorded} figures \
         recorded, not checked. Written by `cargo xtask verify` \
         (physics) and redrawn by `cargo xtask report` (charts from the CSVs in this folder, no \
         physics). Wall times are of one scenario run on this machine, single thread, release \
         build: compare them only within one run.\n\n\
         Each row states its comparison (`abs`: |measured − reference| ≤ tolerance; `rel`: \
         |measured − reference| ≤ tolerance·|reference|; `at_most`/`at_least`: the reference is \
         the bound; `exact`: equal; `bool`: a yes/no property; `recorded`: a figure kept, not \
         checked) and its reference's kind (`closed_form`, `conserved`, `oracle`, `converged` \
         with its step, `literature` with its source, `report`: the course report's claim, \
         `regression`: a value pinned from an earlier run, `fitted`: fitted on the data, with \
         what).\n",
        scenarios.len(),
        checks - passed
    );
    let _ = writeln!(md, "Other outputs:\n");
    let target = dir.parent().unwrap_or(dir);
    for (path, what) in [
        (
            "bench/bench.md",
            "scaling benchmarks with fitted exponents (`cargo xtask bench`)",
        ),
        (
            "compare/compare.md",
            "vsim against Rapier 0.36, side by side (`cargo xtask compare`)",
        ),
        (
            "criterion/report/index.html",
            "criterion micro benchmarks (`cargo bench`)",
        ),
    ] {
        let there = target.join(path).exists();
        let _ = writeln!(
            md,
            "- [{path}](../{path}): {what}{}",
            if there { "" } else { " — not run yet" }
        );
    }
    md.push('\n');

    // Group the measurements and the charts by system (`system/case`).
    let mut systems: BTreeMap<&str, Vec<&Measurement>> = BTreeMap::new();
    for m in measurements {
        let sys = m.name.split('/').next().unwrap_or(&m.name);
        systems.entry(sys).or_default().push(m);
    }
    let specs = charts::all();
    for s in &specs {
        systems.entry(s.system).or_default();
    }
    let (mut drawn, mut skipped) = (0, 0);
    for (sys, rows) in &systems {
        let _ = writeln!(md, "## {sys}\n");
        for spec in specs.iter().filter(|s| s.system == *sys) {
            match (spec.build)(dir).and_then(|c| {
                if c.drawable_points() == 0 {
                    return Err(format!("`{}` has no drawable points", spec.csv));
                }
                let svg = c.svg()?;
                Ok((c, svg))
            }) {
                Ok((c, svg)) => {
                    let name = format!("{}.svg", c.file);
                    crate::util::write_atomic(&charts_dir.join(&name), svg.as_bytes())?;
                    let _ = writeln!(
                        md,
                        "### {}\n\n![{}](charts/{name})\n\n{}\n",
                        c.title, c.title, c.caption
                    );
                    drawn += 1;
                }
                Err(note) => {
                    let _ = writeln!(md, "*Chart from `{}` skipped: {note}.*\n", spec.csv);
                    skipped += 1;
                }
            }
        }
        if !rows.is_empty() {
            let _ = writeln!(md, "### Checks\n");
            md.push_str(&table(rows));
            md.push('\n');
        }
        md.push_str(&csv_tables(dir, sys));
    }
    let path = dir.join("report.md");
    crate::util::write_atomic(&path, md.as_bytes())?;
    Ok((path, drawn, skipped))
}

/// The markdown table of one system's checks.
fn table(rows: &[&Measurement]) -> String {
    let mut s = String::from(
        "| scenario | quantity | measured | reference | tolerance | comparison | reference kind | pass | wall ms |\n\
         |---|---|---:|---:|---:|---|---|:-:|---:|\n",
    );
    for m in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |",
            m.name,
            m.quantity.replace('|', "\\|"),
            num(m.measured),
            m.reference.map_or_else(|| "–".into(), num),
            m.tolerance.map_or_else(|| "–".into(), num),
            m.comparison_label(),
            m.kind_label().replace('|', "\\|"),
            if !m.passed {
                "**FAIL**"
            } else if m.is_check() {
                "ok"
            } else {
                "recorded"
            },
            m.wall_ms
        );
    }
    s
}

/// A number for a table: fixed for moderate magnitudes, scientific otherwise.
pub fn num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.4e}")
    }
}

/// The uncharted CSVs of system `sys` (file names starting with `sys_`), as markdown tables
/// (up to 40 rows; longer ones are linked).
fn csv_tables(dir: &Path, sys: &str) -> String {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| Some(e.ok()?.file_name().to_string_lossy().to_string()))
        .filter(|n| n.ends_with(".csv") && n.starts_with(&format!("{sys}_")) && !charts::charted(n))
        .collect();
    names.sort();
    let mut s = String::new();
    for name in names {
        let Some(t) = csv::Table::read(&dir.join(&name)) else {
            continue;
        };
        let _ = writeln!(s, "### Data: `{name}`\n");
        if t.rows.len() > 40 {
            let _ = writeln!(s, "{} rows: [{name}]({name}).\n", t.rows.len());
            continue;
        }
        let _ = writeln!(s, "| {} |", t.header.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(t.header.len()));
        for r in &t.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s.push('\n');
    }
    s
}

/// A row of `results.json` as read back (mirrors [`Measurement`]).
#[derive(Deserialize)]
struct Stored {
    name: String,
    quantity: String,
    measured: Option<f64>,
    reference: Option<f64>,
    tolerance: Option<f64>,
    comparison: crate::verify::Comparison,
    reference_kind: Option<crate::verify::ReferenceKind>,
    reference_source: Option<String>,
    passed: bool,
    wall_ms: f64,
}

/// `cargo xtask report [--publish]`: redraws the report from `target/verify/` (no physics);
/// with `publish`, copies the key charts to `docs/charts/`.
pub fn main(publish: bool) -> Outcome {
    let dir = crate::util::verify_dir();
    let json = dir.join("results.json");
    let measurements: Vec<Measurement> = match std::fs::read(&json)
        .map_err(|e| e.to_string())
        .and_then(|b| serde_json::from_slice::<Vec<Stored>>(&b).map_err(|e| e.to_string()))
    {
        Ok(v) => v
            .into_iter()
            .map(|s| Measurement {
                name: s.name,
                quantity: s.quantity,
                // serde_json writes non-finite numbers as null.
                measured: s.measured.unwrap_or(f64::NAN),
                reference: s.reference,
                tolerance: s.tolerance,
                comparison: s.comparison,
                reference_kind: s.reference_kind,
                reference_source: s.reference_source,
                passed: s.passed,
                wall_ms: s.wall_ms,
            })
            .collect(),
        Err(e) => {
            return Err(format!(
                "cannot read {} ({e}); run `cargo xtask verify` first",
                json.display()
            ));
        }
    };
    match write(&dir, &measurements) {
        Ok((path, drawn, skipped)) => println!(
            "report: {} ({drawn} charts, {skipped} skipped)",
            path.display()
        ),
        Err(e) => {
            return Err(format!("{e}"));
        }
    }
    if publish {
        return self::publish(dir.parent().unwrap_or(&dir));
    }
    Ok(())
}

/// Copies the key charts from `target` to `docs/charts/`.
fn publish(target: &Path) -> Outcome {
    let docs = crate::util::workspace_root().join("docs").join("charts");
    if let Err(e) = std::fs::create_dir_all(&docs) {
        return Err(format!("cannot create {}: {e}", docs.display()));
    }
    let mut missing = 0;
    for (sub, file) in PUBLISHED {
        let from = target.join(sub).join(file);
        match std::fs::copy(&from, docs.join(file)) {
            Ok(_) => println!("published docs/charts/{file}"),
            Err(_) => {
                eprintln!(
                    "xtask report: {} missing (run `cargo xtask verify` and `cargo xtask bench`)",
                    from.display()
                );
                missing += 1;
            }
        }
    }
    if missing > 0 {
        Err(format!("{missing} chart(s) missing"))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(name: &str, passed: bool) -> Measurement {
        Measurement {
            name: name.into(),
            quantity: "a | b".into(),
            measured: 1.0,
            reference: Some(2.0),
            tolerance: Some(0.5),
            comparison: crate::verify::Comparison::Abs,
            reference_kind: Some(crate::verify::ReferenceKind::ClosedForm),
            reference_source: None,
            passed,
            wall_ms: 3.0,
        }
    }

    #[test]
    fn missing_csvs_are_skipped_with_a_note_and_present_ones_drawn() {
        let dir = std::env::temp_dir().join(format!("vsim-report-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("cloth_accuracy.csv"),
            "integrator,h,steps,wall_ms,error\nexplicit_euler,0.01,600,10,1e-3\n\
             explicit_euler,0.005,1200,20,5e-4\nreference_x,,,,1e-6\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("rope_heavy_end.csv"),
            "method,stretch\nplain,inf\n",
        )
        .unwrap();
        let (path, drawn, skipped) =
            write(&dir, &[m("cloth/accuracy", true), m("rope/x", false)]).unwrap();
        assert_eq!(drawn, 1);
        assert_eq!(skipped, charts::all().len() - 1);
        let md = std::fs::read_to_string(path).unwrap();
        assert!(
            md.contains("![Cloth integrators: work-precision](charts/cloth_work_precision.svg)")
        );
        assert!(md.contains("skipped: `rope_convergence.csv` not found"));
        assert!(md.contains("1 passed, 1 failed"));
        assert!(md.contains("a \\| b"), "pipes escaped in tables");
        assert!(
            md.contains("| plain | inf |"),
            "uncharted CSV listed as a table"
        );
        let svg = std::fs::read_to_string(dir.join("charts/cloth_work_precision.svg")).unwrap();
        assert!(svg.contains("h=1.000e-2"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
