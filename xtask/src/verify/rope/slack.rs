//! A slack chain laid straight between two pins settles on the discrete catenary: the
//! stabilisation limiter (docs/physics.md#stabilisation-limiter) and dependent rows
//! (docs/physics.md#direct-solve).

use super::write_csv;
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::Real;
use vsim_spook_solver::rope::scenes::{discrete_catenary, slack_chain};
use vsim_spook_solver::{RopeMethod, SolverKind};

/// Issue 11: a chain laid straight between two pins with links 25 % longer than the spacing
/// (50 links of 0.1 m over 4 m, masses 0.1, drag 2/s), `solver = auto`, h = 1/60, 30 s. At
/// the start `D` is singular (one dependent row); then nearly so. The direct solve keeps the
/// minimum-norm multipliers and the stabilisation limiter (trust `rho`) keeps the correction
/// from jumping along the near-null direction; it must settle on the discrete catenary. The
/// sweep of `rho` goes to `rope_slack_chain.csv`.
pub(super) fn slack_chain_settles(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (links, l, span, m, g) = (50usize, 0.1, 4.0, 0.1, 9.81);
    let reference = discrete_catenary(links, l, span, m, g);
    let mut csv = String::from(
        "stabilisation_trust,max_rel_stretch,final_max_dist_to_catenary_over_span,final_kinetic_energy,limited_steps,diverged\n",
    );
    let default_rho = RopeMethod::default().stabilisation_trust;
    for rho in [0.02, 0.05, default_rho, 0.2, 0.5, Real::INFINITY] {
        let mut desc = slack_chain(links, l, span, m, 2.0);
        desc.method.stabilisation_trust = rho;
        let mut rope = desc.build().expect("scene");
        let (mut worst, mut limited, mut diverged): (Real, u64, Option<u64>) = (0.0, 0, None);
        for step in 0..1800 {
            match rope.step(1.0 / 60.0) {
                Ok(s) => {
                    worst = worst.max(s.max_rel_violation);
                    limited += u64::from(s.stabilisation_limited);
                    if step == 0 && rho == default_rho {
                        rows.check(
                            "dependent rows in the first step (straight chain between pins)",
                            rope.solver_mut().dependent_rows() as Real,
                            1.0,
                            Check::Exact,
                        )
                        .closed_form();
                    }
                }
                Err(e) => {
                    diverged = Some(match e {
                        vsim_spook_solver::SpookError::Diverged { step, .. } => step,
                        _ => 0,
                    });
                    break;
                }
            }
        }
        let err = if diverged.is_none() {
            rope.positions()
                .iter()
                .zip(&reference)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0, Real::max)
                / span
        } else {
            Real::INFINITY
        };
        let ke = rope.kinetic_energy();
        let _ = writeln!(
            csv,
            "{rho},{worst:.4e},{err:.4e},{ke:.4e},{limited},{}",
            diverged.map_or(String::new(), |s| format!("step {s}"))
        );
        if rho == default_rho {
            rows.check_true(
                "solver = auto chooses the direct solve",
                rope.solver_kind() == SolverKind::Direct,
            )
            .closed_form();
            rows.check(
                "max |x - x_catenary| / span after 30 s (default trust)",
                err,
                1e-4,
                Check::AtMost,
            )
            .oracle();
            rows.check(
                "kinetic energy after 30 s [J] (default trust)",
                ke,
                1e-8,
                Check::AtMost,
            )
            .closed_form();
        } else if rho.is_infinite() {
            rows.check(
                "without the limiter: diverges by step",
                diverged.map_or(Real::INFINITY, |s| s as Real),
                2.0,
                Check::AtMost,
            )
            .regression();
        } else {
            rows.record(format!("trust {rho}: max |x - x_catenary| / span"), err);
        }
    }
    // The second failure: with compliance 1e-9 the direct solve blew up at step 2.
    // Compliant links settle stretched (by eps times the tension), so this is recorded, not
    // compared with the inextensible catenary.
    let mut desc = slack_chain(links, l, span, m, 2.0);
    desc.compliance = 1e-9;
    let mut rope = desc.build().expect("scene");
    let mut ok = true;
    for _ in 0..1800 {
        ok &= rope.step(1.0 / 60.0).is_ok();
    }
    rows.check_true("compliance 1e-9: runs 30 s without divergence", ok)
        .closed_form();
    rows.record(
        "compliance 1e-9: max |x - x_catenary(inextensible)| / span after 30 s",
        rope.positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max)
            / span,
    );
    rows.record(
        "compliance 1e-9: kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
    );
    write_csv(dir, "rope_slack_chain.csv", &csv, &mut rows);
    rows
}
