//! Verification scenarios: each builds a scene, runs it and compares what it measured with a
//! closed form, a conserved quantity, a brute-force oracle or a converged reference run.
//!
//! Every row states how it is compared ([`Comparison`]) and where its reference comes from
//! ([`ReferenceKind`]): [`Rows::check`] returns a [`Label`] to name it, and a row left
//! unlabelled fails. Figures kept without a check go through [`Rows::record`] and are not
//! counted as checks.
//!
//! A scenario module exposes `scenarios() -> Vec<Scenario>`; this file only collects them, runs
//! them, prints the table and writes `target/verify/results.json` (and any CSV a scenario
//! produces, under `target/verify/`). One module per system, so work on one system never touches
//! another's file.

mod cloth;
mod cloth_statics;
mod contact;
mod couple;
mod couple_contact;
mod friction;
mod mesh_depth;
#[cfg(feature = "mutation")]
pub mod mutation;
mod octree;
mod particles;
mod pile_statics;
mod plan;
mod plan_constraints;
mod rigid;
mod rope;
pub(crate) use rope::chain_system;
mod spook;

use crate::util::Outcome;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// How a row's measured value is compared with its reference (`comparison` in `results.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Comparison {
    /// `|measured - reference| <= tolerance`.
    Abs,
    /// `|measured - reference| <= tolerance * |reference|`.
    Rel,
    /// `measured <= reference` (no tolerance: the reference is the bound).
    AtMost,
    /// `measured >= reference` (no tolerance: the reference is the bound).
    AtLeast,
    /// `measured == reference`, bit for bit (counts, mismatches, identical runs).
    Exact,
    /// A yes/no property: measured and reference are 1 for true, 0 for false.
    Bool,
    /// A figure recorded, not checked (a CSV written, a value reported for the reader). Not
    /// counted as a check; it fails only when the figure could not be produced.
    Recorded,
}

/// Where a row's reference comes from (`reference_kind` in `results.json`; the step of a
/// converged run, the source of a literature value or what a fit used is in
/// `reference_source`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// A closed-form solution or a theorem's exact value.
    ClosedForm,
    /// A quantity the physics conserves (its initial value).
    Conserved,
    /// An independent brute-force or exact computation of the same quantity.
    Oracle,
    /// A run of the same method at a much finer step (the step in `reference_source`).
    Converged,
    /// A published value (the source in `reference_source`).
    Literature,
    /// The course report's figure (a claim being reproduced, not a truth).
    Report,
    /// A value this code measured before, pinned to catch a change (not a truth).
    Regression,
    /// A value fitted on this run's data (what was fitted in `reference_source`): the check
    /// only shows the fit is consistent, not that a prediction holds.
    Fitted,
}

/// The comparison of a [`Rows::check`], with its tolerance where it has one.
#[derive(Clone, Copy, Debug)]
pub enum Check {
    /// `|measured - reference| <= tol`; `tol` must be > 0 (use [`Check::Exact`] for 0).
    Abs(f64),
    /// `|measured - reference| <= tol * |reference|`; `tol` must be > 0.
    Rel(f64),
    /// `measured <= reference`.
    AtMost,
    /// `measured >= reference`.
    AtLeast,
    /// `measured == reference`.
    Exact,
}

/// One measured quantity of a scenario, as written to `results.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Measurement {
    /// Scenario name (`particles/bounce_e0.5`).
    pub name: String,
    /// What was measured (`apex 2 height [m]`).
    pub quantity: String,
    /// The measured value (`null` when not finite; read back as NaN).
    #[serde(deserialize_with = "null_as_nan")]
    pub measured: f64,
    /// The reference value it is compared with (`null` for a recorded figure).
    pub reference: Option<f64>,
    /// The allowed deviation, only for `abs` (absolute) and `rel` (relative) comparisons.
    pub tolerance: Option<f64>,
    /// How measured and reference are compared.
    pub comparison: Comparison,
    /// Where the reference comes from (`null` only for a recorded figure).
    pub reference_kind: Option<ReferenceKind>,
    /// The converged run's step, the literature source, or what a fit used.
    pub reference_source: Option<String>,
    /// Whether the check held.
    pub passed: bool,
    /// Wall time of the scenario run, in milliseconds (the same for every row of a scenario).
    pub wall_ms: f64,
}

/// `results.json` writes a non-finite `measured` as `null`; it reads back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The rows `results.json` holds after a run of `ran` (scenario names) that measured `run`:
/// every scenario of `order` (all scenarios, in their order) that ran has this run's rows;
/// one that did not keeps its rows of `previous` (the file before the run). Rows of scenarios
/// that no longer exist are dropped.
fn merge_results(
    order: &[&str],
    ran: &[&str],
    previous: Vec<Measurement>,
    run: &[Measurement],
) -> Vec<Measurement> {
    let mut out = Vec::with_capacity(previous.len() + run.len());
    for &name in order {
        if ran.contains(&name) {
            out.extend(run.iter().filter(|m| m.name == name).cloned());
        } else {
            out.extend(previous.iter().filter(|m| m.name == name).cloned());
        }
    }
    out
}

impl Measurement {
    /// Whether the row is a check (not a recorded figure): what the summary line counts.
    #[must_use]
    pub fn is_check(&self) -> bool {
        self.comparison != Comparison::Recorded
    }

    /// `kind` or `kind (source)`, for the tables.
    #[must_use]
    pub fn kind_label(&self) -> String {
        let kind = match self.reference_kind {
            None => return "-".into(),
            Some(k) => serde_json::to_value(k)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        };
        match &self.reference_source {
            Some(s) => format!("{kind} ({s})"),
            None => kind,
        }
    }

    /// The comparison's name as in `results.json`.
    #[must_use]
    pub fn comparison_label(&self) -> String {
        serde_json::to_value(self.comparison)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }
}

/// Rows a scenario returns before wall time is filled in.
#[derive(Default)]
pub struct Rows {
    rows: Vec<Measurement>,
}

/// A row just recorded by [`Rows::check`] or [`Rows::check_true`], waiting for the kind of its
/// reference. A row left unlabelled fails `cargo xtask verify` with a message naming it.
#[must_use = "label the row's reference: .closed_form(), .conserved(), .oracle(), .converged(step), \
              .literature(source), .report(), .regression() or .fitted(on)"]
pub struct Label<'a> {
    row: &'a mut Measurement,
}

impl Label<'_> {
    fn set(self, kind: ReferenceKind, source: Option<&str>) {
        self.row.reference_kind = Some(kind);
        self.row.reference_source = source.map(str::to_string);
    }
    /// The reference is a closed-form solution or a theorem's exact value.
    pub fn closed_form(self) {
        self.set(ReferenceKind::ClosedForm, None);
    }
    /// The reference is a conserved quantity's initial value.
    pub fn conserved(self) {
        self.set(ReferenceKind::Conserved, None);
    }
    /// The reference is an independent brute-force or exact computation.
    pub fn oracle(self) {
        self.set(ReferenceKind::Oracle, None);
    }
    /// The reference is a run at a much finer step, `step` (for instance `"h/256"`).
    pub fn converged(self, step: &str) {
        self.set(ReferenceKind::Converged, Some(step));
    }
    /// The reference is a published value from `source`.
    pub fn literature(self, source: &str) {
        self.set(ReferenceKind::Literature, Some(source));
    }
    /// The reference is the course report's figure.
    pub fn report(self) {
        self.set(ReferenceKind::Report, None);
    }
    /// The reference is a value this code measured before (a pin, not a truth).
    pub fn regression(self) {
        self.set(ReferenceKind::Regression, None);
    }
    /// The reference or the threshold was fitted on data (`on` says which).
    pub fn fitted(self, on: &str) {
        self.set(ReferenceKind::Fitted, Some(on));
    }
}

impl Rows {
    fn push(
        &mut self,
        quantity: String,
        measured: f64,
        reference: Option<f64>,
        tolerance: Option<f64>,
        comparison: Comparison,
        passed: bool,
    ) -> &mut Measurement {
        self.rows.push(Measurement {
            name: String::new(),
            quantity,
            measured,
            reference,
            tolerance,
            comparison,
            reference_kind: None,
            reference_source: None,
            passed,
            wall_ms: 0.0,
        });
        self.rows.last_mut().expect("just pushed")
    }

    /// Records a check of `measured` against `reference`; label its reference on the returned
    /// handle. A non-finite measurement fails, and so does an `Abs`/`Rel` tolerance that is not
    /// a positive finite number.
    pub fn check(
        &mut self,
        quantity: impl Into<String>,
        measured: f64,
        reference: f64,
        how: Check,
    ) -> Label<'_> {
        let tol_ok = |t: f64| t.is_finite() && t > 0.0;
        let (comparison, tolerance, passed) = match how {
            Check::Abs(t) => (
                Comparison::Abs,
                Some(t),
                tol_ok(t) && (measured - reference).abs() <= t,
            ),
            Check::Rel(t) => (
                Comparison::Rel,
                Some(t),
                tol_ok(t) && (measured - reference).abs() <= t * reference.abs(),
            ),
            Check::AtMost => (Comparison::AtMost, None, measured <= reference),
            Check::AtLeast => (Comparison::AtLeast, None, measured >= reference),
            Check::Exact => (Comparison::Exact, None, measured == reference),
        };
        let passed = passed && measured.is_finite();
        let row = self.push(
            quantity.into(),
            measured,
            Some(reference),
            tolerance,
            comparison,
            passed,
        );
        Label { row }
    }

    /// Records a yes/no check (measured and reference are 1 for true, 0 for false).
    pub fn check_true(&mut self, quantity: impl Into<String>, ok: bool) -> Label<'_> {
        let row = self.push(
            quantity.into(),
            if ok { 1.0 } else { 0.0 },
            Some(1.0),
            None,
            Comparison::Bool,
            ok,
        );
        Label { row }
    }

    /// Records a figure without checking it (not counted as a check). It fails only when the
    /// figure could not be produced (`value` not finite).
    pub fn record(&mut self, quantity: impl Into<String>, value: f64) {
        let ok = value.is_finite();
        self.push(quantity.into(), value, None, None, Comparison::Recorded, ok);
    }

    /// Records that a file (a CSV for the report) was written; fails when it was not.
    pub fn wrote(&mut self, quantity: impl Into<String>, ok: bool) {
        self.push(
            quantity.into(),
            if ok { 1.0 } else { 0.0 },
            None,
            None,
            Comparison::Recorded,
            ok,
        );
    }

    /// The rows whose reference kind was never labelled (their quantities).
    #[cfg(test)]
    fn unlabelled(&self) -> impl Iterator<Item = &str> {
        self.rows
            .iter()
            .filter(|m| m.is_check() && m.reference_kind.is_none())
            .map(|m| m.quantity.as_str())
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
    v.extend(friction::scenarios());
    v.extend(spook::scenarios());
    v.extend(contact::scenarios());
    v.extend(plan::scenarios());
    v.extend(plan_constraints::scenarios());
    v.extend(couple::scenarios());
    v.extend(couple_contact::scenarios());
    v
}

/// The one atomic file write (`crate::util`), for the scenarios' CSVs.
pub use crate::util::write_atomic;

/// Runs one scenario: its rows, named, timed, and an unlabelled check marked failed.
fn run_scenario(s: &Scenario, dir: &Path) -> Vec<Measurement> {
    let t0 = Instant::now();
    let rows = (s.run)(dir);
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    rows.rows
        .into_iter()
        .map(|mut m| {
            m.name = s.name.to_string();
            m.wall_ms = wall_ms;
            if m.is_check() && m.reference_kind.is_none() {
                m.passed = false;
            }
            m
        })
        .collect()
}

pub fn main(only: Option<&str>, list: bool) -> Outcome {
    let scenarios: Vec<Scenario> = all_scenarios()
        .into_iter()
        .filter(|s| only.is_none_or(|p| s.name.contains(p)))
        .collect();
    if list {
        for s in &scenarios {
            println!("{}", s.name);
        }
        return Ok(());
    }
    if scenarios.is_empty() {
        return Err(format!("no scenario matches {:?}", only.unwrap_or("")));
    }
    let dir = crate::util::verify_dir();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return Err(format!("cannot create {}: {e}", dir.display()));
    }
    let mut all = Vec::new();
    println!(
        "{:<36} {:<44} {:>14} {:>14} {:>10} {:<8} {:<14} {:>5} {:>9}",
        "scenario",
        "quantity",
        "measured",
        "reference",
        "tolerance",
        "compare",
        "reference kind",
        "pass",
        "wall ms"
    );
    let mut unlabelled = 0;
    for s in &scenarios {
        let rows = run_scenario(s, &dir);
        if rows.is_empty() {
            eprintln!("xtask verify: scenario {} measured nothing", s.name);
        }
        for m in rows {
            if m.is_check() && m.reference_kind.is_none() {
                eprintln!(
                    "xtask verify: scenario {}: row `{}` has no reference kind (label it with \
                     .closed_form(), .conserved(), .oracle(), .converged(step), \
                     .literature(source), .report(), .regression() or .fitted(on)); counted \
                     as failed",
                    s.name, m.quantity
                );
                unlabelled += 1;
            }
            println!(
                "{:<36} {:<44} {:>14} {:>14} {:>10} {:<8} {:<14} {:>5} {:>9.1}",
                m.name,
                m.quantity,
                fmt_num(m.measured),
                m.reference.map_or_else(|| "-".into(), fmt_num),
                m.tolerance.map_or_else(|| "-".into(), fmt_num),
                m.comparison_label(),
                m.kind_label(),
                if m.passed { "ok" } else { "FAIL" },
                m.wall_ms
            );
            all.push(m);
        }
    }
    let path = dir.join("results.json");
    // `--only`: the other scenarios' rows of the last run are kept (this run's replace its own).
    let merged = if only.is_some() {
        let previous = match std::fs::read(&path) {
            Ok(bytes) => match serde_json::from_slice::<Vec<Measurement>>(&bytes) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!(
                        "xtask verify: {} unreadable ({e}); written with this run's rows only",
                        path.display()
                    );
                    Vec::new()
                }
            },
            Err(_) => Vec::new(),
        };
        let order: Vec<&str> = all_scenarios().iter().map(|s| s.name).collect();
        let ran: Vec<&str> = scenarios.iter().map(|s| s.name).collect();
        let merged = merge_results(&order, &ran, previous, &all);
        println!(
            "results.json: {} rows of this run, {} kept from earlier runs",
            all.len(),
            merged.len() - all.len()
        );
        merged
    } else {
        all.clone()
    };
    let json = serde_json::to_vec_pretty(&merged).expect("measurements serialise");
    if let Err(e) = write_atomic(&path, &json) {
        return Err(format!("cannot write {}: {e}", path.display()));
    }
    match crate::report::write(&dir, &merged) {
        Ok((report, drawn, skipped)) => println!(
            "report: {} ({drawn} charts, {skipped} skipped)",
            report.display()
        ),
        Err(e) => eprintln!("xtask verify: cannot write the report: {e}"),
    }
    let checks = all.iter().filter(|m| m.is_check()).count();
    let failed = all.iter().filter(|m| m.is_check() && !m.passed).count();
    let recorded = all.len() - checks;
    let not_produced = all.iter().filter(|m| !m.is_check() && !m.passed).count();
    let empty = scenarios.len()
        - all
            .iter()
            .map(|m| &m.name)
            .collect::<std::collections::BTreeSet<_>>()
            .len();
    println!(
        "\n{checks} checks in {} scenarios: {} passed, {failed} failed ({unlabelled} unlabelled); \
         {recorded} figures recorded, not checked ({not_produced} not produced); results in {}",
        scenarios.len(),
        checks - failed,
        path.display()
    );
    if failed > 0 || empty > 0 || not_produced > 0 {
        Err(format!(
            "{failed} check(s) failed, {empty} scenario(s) measured nothing, \
             {not_produced} figure(s) not produced"
        ))
    } else {
        Ok(())
    }
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.4e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unlabelled_rows_are_named_and_recorded_rows_are_not_checks() {
        let mut rows = Rows::default();
        let _ = rows.check("forgotten", 1.0, 1.0, Check::Exact);
        rows.check("labelled", 1.0, 1.0, Check::Exact).closed_form();
        rows.record("a figure", 2.5);
        rows.wrote("a.csv", true);
        assert_eq!(rows.unlabelled().collect::<Vec<_>>(), ["forgotten"]);
        assert_eq!(rows.rows.iter().filter(|m| m.is_check()).count(), 2);
    }

    #[test]
    fn only_runs_merge_into_the_results_and_replace_their_own_rows() {
        let row = |name: &str, q: &str, x: f64| {
            let mut rows = Rows::default();
            rows.record(q, x);
            let mut m = rows.rows.remove(0);
            m.name = name.into();
            m
        };
        let previous = vec![
            row("a", "x", 1.0),
            row("b", "old", 2.0),
            row("b", "gone", 3.0),
            row("c", "x", f64::NAN),
            row("removed", "x", 5.0),
        ];
        // Through the file format: a NaN is written as null and read back.
        let json = serde_json::to_vec(&previous).unwrap();
        let previous: Vec<Measurement> = serde_json::from_slice(&json).unwrap();
        let run = vec![row("b", "new", 4.0)];
        let got = merge_results(&["a", "b", "c"], &["b"], previous, &run);
        let names: Vec<(&str, &str)> = got
            .iter()
            .map(|m| (m.name.as_str(), m.quantity.as_str()))
            .collect();
        assert_eq!(names, [("a", "x"), ("b", "new"), ("c", "x")]);
        assert!(got[2].measured.is_nan());
        assert_eq!((got[0].measured, got[1].measured), (1.0, 4.0));
    }

    #[test]
    fn comparisons_apply_what_they_say() {
        let mut rows = Rows::default();
        rows.check("abs in", 1.05, 1.0, Check::Abs(0.1)).oracle();
        rows.check("abs out", 1.2, 1.0, Check::Abs(0.1)).oracle();
        rows.check("abs zero tolerance", 1.0, 1.0, Check::Abs(0.0))
            .oracle();
        rows.check("rel in", 105.0, 100.0, Check::Rel(0.1)).oracle();
        rows.check("rel out", 120.0, 100.0, Check::Rel(0.1))
            .oracle();
        rows.check("at most", 1.0, 1.0, Check::AtMost).oracle();
        rows.check("at least out", 0.9, 1.0, Check::AtLeast)
            .oracle();
        rows.check("exact out", 1.0 + 1e-15, 1.0, Check::Exact)
            .oracle();
        rows.check("nan", f64::NAN, 1.0, Check::AtLeast).oracle();
        rows.check_true("bool", true).converged("h/16");
        rows.record("not produced", f64::NAN);
        let got: Vec<(&str, bool)> = rows
            .rows
            .iter()
            .map(|m| (m.quantity.as_str(), m.passed))
            .collect();
        assert_eq!(
            got,
            [
                ("abs in", true),
                ("abs out", false),
                ("abs zero tolerance", false),
                ("rel in", true),
                ("rel out", false),
                ("at most", true),
                ("at least out", false),
                ("exact out", false),
                ("nan", false),
                ("bool", true),
                ("not produced", false),
            ]
        );
        let at_most = &rows.rows[5];
        assert_eq!(
            (at_most.tolerance, at_most.comparison_label().as_str()),
            (None, "at_most")
        );
        assert_eq!(rows.rows[9].kind_label(), "converged (h/16)");
    }
}
