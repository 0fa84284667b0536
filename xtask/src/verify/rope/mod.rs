//! Rope scenarios (docs/physics.md#spook), one file per study: `report` (the report's
//! 4-particle claims with "holds" as numbers), `iterations` (Gauss–Seidel iterations versus
//! mass ratio and length beside the direct chain solver, convergence curves), `closed_form`
//! (the pendulum period, the catenary), `heavy_end` (the heavy-end ropes' remedies, the
//! two-ball chain), `slack` (the slack chain between pins). Shared here: the report's
//! constants and the CSV helper.

use std::path::Path;

use vsim_math::Real;
use vsim_spook_solver::SweepOrder;

use super::{Rows, Scenario};

mod closed_form;
mod heavy_end;
mod iterations;
mod report;
mod slack;

use closed_form::{catenary_50, pendulum_period};
use heavy_end::{heavy_end_1e5, heavy_end_1000, two_ball_chain_thrown};
pub(crate) use iterations::chain_system;
use iterations::{convergence, iterations_vs_length, iterations_vs_mass_ratio};
use report::{report_4_equal, report_4_heavy30};
use slack::slack_chain_settles;

/// The relaxation (in steps) that reproduces the report's claims (see `report_d_sweep`).
const D_REPORT: Real = 0.75;
/// How the report's rope claims are reproduced: with a relaxation chosen for them.
const FIT_D: &str = "d = 0.75, tuned to reproduce the report's claims";
/// The report's step.
const H_REPORT: Real = 0.02;
/// 20 s at the report's step.
const STEPS_REPORT: u64 = 1000;
const ORDERS: [(SweepOrder, &str); 3] = [
    (SweepOrder::Forward, "forward"),
    (SweepOrder::Backward, "backward"),
    (SweepOrder::Symmetric, "symmetric"),
];

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "rope/report_4_equal",
            run: report_4_equal,
        },
        Scenario {
            name: "rope/report_4_heavy30",
            run: report_4_heavy30,
        },
        Scenario {
            name: "rope/iterations_vs_mass_ratio",
            run: iterations_vs_mass_ratio,
        },
        Scenario {
            name: "rope/iterations_vs_length",
            run: iterations_vs_length,
        },
        Scenario {
            name: "rope/convergence",
            run: convergence,
        },
        Scenario {
            name: "rope/pendulum_period",
            run: pendulum_period,
        },
        Scenario {
            name: "rope/catenary_50",
            run: catenary_50,
        },
        Scenario {
            name: "rope/heavy_end_1000",
            run: heavy_end_1000,
        },
        Scenario {
            name: "rope/heavy_end_1e5",
            run: heavy_end_1e5,
        },
        Scenario {
            name: "rope/two_ball_chain",
            run: two_ball_chain_thrown,
        },
        Scenario {
            name: "rope/slack_chain",
            run: slack_chain_settles,
        },
    ]
}

fn write_csv(dir: &Path, name: &str, text: &str, rows: &mut Rows) {
    let ok = super::write_atomic(&dir.join(name), text.as_bytes()).is_ok();
    rows.wrote(format!("wrote {name}"), ok);
}
