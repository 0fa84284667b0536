//! The report's 4-particle rope claims (docs/physics.md#report-rope-claims), with "holds" as
//! numbers: equal masses, and the bottom particle 30x heavier, per sweep order.

use super::{D_REPORT, FIT_D, H_REPORT, ORDERS, STEPS_REPORT, write_csv};
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::Real;
use vsim_spook_solver::SweepOrder;
use vsim_testkit::scenes::rope::{HoldStats, hold_test, report_rope};

fn hold(heavy: Real, it: u32, d: Real, order: SweepOrder) -> HoldStats {
    hold_test(&report_rope(heavy, it, d, order), H_REPORT, STEPS_REPORT).expect("valid scene")
}

/// Smallest fixed iteration count (1..=cap) at which the report's rope holds.
fn min_hold_iterations(heavy: Real, d: Real, order: SweepOrder, cap: u32) -> Option<u32> {
    (1..=cap).find(|&it| hold(heavy, it, d, order).holds())
}

fn record_hold(rows: &mut Rows, label: &str, s: &HoldStats, expect: bool) {
    if expect {
        rows.check(
            format!("{label} max rel violation"),
            s.max_violation,
            0.01,
            Check::AtMost,
        )
        .fitted(FIT_D);
        rows.check(
            format!("{label} energy growth / KE0"),
            s.energy_growth,
            0.1,
            Check::AtMost,
        )
        .fitted(FIT_D);
    } else {
        rows.check(
            format!("{label} max rel violation"),
            s.max_violation,
            0.01,
            Check::AtLeast,
        )
        .fitted(FIT_D);
    }
    rows.check_true(format!("{label} holds == {expect}"), s.holds() == expect)
        .fitted(FIT_D);
}

pub(super) fn report_4_equal(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    for (order, name) in ORDERS {
        let s = hold(1.0, 10, D_REPORT, order);
        record_hold(&mut rows, &format!("m=0.5, 10 it, {name}:"), &s, true);
    }
    let min =
        min_hold_iterations(1.0, D_REPORT, SweepOrder::Forward, 120).map_or(Real::NAN, Real::from);
    rows.check(
        format!("min iterations to hold (d = {D_REPORT})"),
        min,
        10.0,
        Check::AtMost,
    )
    .fitted(FIT_D);
    // The d sweep: minimal iterations for equal masses and for the 30x bottom, every order.
    let mut csv = String::from(
        "d,gamma,order,min_iters_equal,min_iters_heavy30,heavy30_10it_violation,heavy30_65it_violation\n",
    );
    for d in [1.0 / 16.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, 8.0] {
        for (order, name) in ORDERS {
            let me = min_hold_iterations(1.0, d, order, 120).map_or(-1, i64::from);
            let mh = min_hold_iterations(30.0, d, order, 150).map_or(-1, i64::from);
            let v10 = hold(30.0, 10, d, order).max_violation;
            let v65 = hold(30.0, 65, d, order).max_violation;
            if d == 1.0 / 16.0 && order == SweepOrder::Forward {
                // The report's own gamma = 0.8 (d = 1/16): its claims do not hold there.
                rows.record(
                    "gamma = 0.8 (d = 1/16), forward: min iterations to hold, equal masses \
                     (report: 10)",
                    me as f64,
                );
                match mh {
                    -1 => rows.record(
                        "gamma = 0.8 (d = 1/16), forward: 30x bottom holds within 150 \
                         iterations (0 = did not; report: 65)",
                        0.0,
                    ),
                    _ => rows.record(
                        "gamma = 0.8 (d = 1/16), forward: min iterations to hold, 30x bottom \
                         (report: 65)",
                        mh as f64,
                    ),
                }
            }
            let _ = writeln!(
                csv,
                "{d},{},{name},{me},{mh},{v10:.4e},{v65:.4e}",
                1.0 / (1.0 + 4.0 * d)
            );
        }
    }
    write_csv(dir, "rope_report_d_sweep.csv", &csv, &mut rows);
    rows
}

pub(super) fn report_4_heavy30(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut mins = Vec::new();
    // The report's claim is about the sweep *direction*: forward and backward.
    for (order, name) in &ORDERS[..2] {
        let s10 = hold(30.0, 10, D_REPORT, *order);
        record_hold(&mut rows, &format!("30x, 10 it, {name}:"), &s10, false);
        let s65 = hold(30.0, 65, D_REPORT, *order);
        record_hold(&mut rows, &format!("30x, 65 it, {name}:"), &s65, true);
        let min = min_hold_iterations(30.0, D_REPORT, *order, 150).map_or(Real::NAN, Real::from);
        mins.push(min);
        rows.check(
            format!("30x min iterations to hold, {name}"),
            min,
            65.0,
            Check::Rel(0.15),
        )
        .fitted(FIT_D);
    }
    rows.check(
        "min iterations: |forward - backward| / forward",
        (mins[0] - mins[1]).abs() / mins[0],
        0.1,
        Check::AtMost,
    )
    .fitted(FIT_D);
    // Symmetric (alternating) sweeps are a different iteration, recorded beside.
    let s10 = hold(30.0, 10, D_REPORT, SweepOrder::Symmetric);
    record_hold(&mut rows, "30x, 10 it, symmetric:", &s10, false);
    let min = min_hold_iterations(30.0, D_REPORT, SweepOrder::Symmetric, 150)
        .map_or(Real::NAN, Real::from);
    rows.check(
        "30x min iterations to hold, symmetric (alternating)",
        min,
        mins[0],
        Check::AtLeast,
    )
    .regression();
    rows
}
