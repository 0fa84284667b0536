//! A slack chain laid straight between two pins settles on the discrete catenary: the
//! stabilisation limiter (docs/physics.md#stabilisation-limiter) and dependent rows
//! (docs/physics.md#direct-solve).

use super::write_csv;
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::Real;
use vsim_spook_solver::rope::scenes::{discrete_catenary, slack_chain};
use vsim_spook_solver::{Rope, RopeMethod, SolverKind};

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
                        vsim_spook_solver::SpookError::Diverged(d) => d.step,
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
    // The second failure: with compliance 1e-9 the direct solve blew up at step 2. It
    // runs now, but with one substep it lands in a period-4 limit cycle of the SPOOK velocity
    // step (links stretched ~0.6 %, kinetic energy ~1e-2 J, not damped by the drag): the
    // rotating links stretch by h^2 |u_perp|^2 / (2 l) per step and the stabilisation's pull
    // back feeds the oscillation. The cycle is an attractor of the step itself, not of the
    // compliance: continued from it with compliance 0, or without the limiter, it stays
    // (recorded below); which transients reach it is chaotic (compliance 1e-8 and 1e-10
    // settle). Two substeps (h = 1/120) leave it and settle on the catenary, the check below.
    // Compliant links settle stretched by eps times the tension (~5e-9 m here, 1e-9 of the
    // span), far inside the 1e-4 tolerance, so the inextensible catenary is the oracle.
    let settle = |compliance: Real, substeps: u32, from: Option<&Rope>| {
        let mut desc = slack_chain(links, l, span, m, 2.0);
        desc.compliance = compliance;
        desc.method.substeps = substeps;
        if let Some(r) = from {
            desc.positions = r.positions().to_vec();
            desc.velocities = r.velocities().to_vec();
        }
        let mut rope = desc.build().expect("scene");
        let mut ok = true;
        for _ in 0..1800 {
            ok &= rope.step(1.0 / 60.0).is_ok();
        }
        let err = rope
            .positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max)
            / span;
        (rope, ok, err)
    };
    let (rope, ok, err) = settle(1e-9, 1, None);
    rows.check_true("compliance 1e-9: runs 30 s without divergence", ok)
        .closed_form();
    rows.record(
        "compliance 1e-9, 1 substep: max |x - x_catenary| / span after 30 s (limit cycle)",
        err,
    );
    rows.record(
        "compliance 1e-9, 1 substep: kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
    );
    let (cont, _, cont_err) = settle(0.0, 1, Some(&rope));
    rows.record(
        "the 1e-9 end state continued 30 s at compliance 0: max |x - x_catenary| / span",
        cont_err,
    );
    rows.record(
        "the 1e-9 end state continued 30 s at compliance 0: kinetic energy [J]",
        cont.kinetic_energy(),
    );
    let (rope2, ok2, err2) = settle(1e-9, 2, None);
    rows.check_true("compliance 1e-9, 2 substeps: runs 30 s", ok2)
        .closed_form();
    rows.check(
        "compliance 1e-9, 2 substeps: max |x - x_catenary| / span after 30 s",
        err2,
        1e-4,
        Check::AtMost,
    )
    .oracle();
    rows.check(
        "compliance 1e-9, 2 substeps: kinetic energy after 30 s [J]",
        rope2.kinetic_energy(),
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    write_csv(dir, "rope_slack_chain.csv", &csv, &mut rows);
    rows
}
