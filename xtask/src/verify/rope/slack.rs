//! A slack chain laid straight between two pins settles on the discrete catenary: the
//! stabilisation limiter (docs/physics.md#stabilisation-limiter) and dependent rows
//! (docs/physics.md#direct-solve).

use super::write_csv;
use crate::verify::{Check, Rows};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::Real;
use vsim_spook_solver::{Rope, RopeMethod, SolverKind};
use vsim_testkit::scenes::rope::{discrete_catenary, slack_chain};

/// Issue 11: a chain laid straight between two pins with links 25 % longer than the spacing
/// (50 links of 0.1 m over 4 m, masses 0.1, drag 2/s), `solver = auto`, h = 1/60, 30 s. At
/// the start `D` is singular (one dependent row); then nearly so. The direct solve keeps the
/// minimum-norm multipliers and the stabilisation limiter (trust `rho`) keeps the correction
/// from jumping along the near-null direction; it must settle on the discrete catenary. The
/// sweep of `rho` (one substep, no substep rule) goes to `rope_slack_chain.csv`. Then the
/// compliance-1e-9 chain with and without the substep rule (docs/physics.md#rope-substep-rule),
/// and an 80-link chain held out from the rule's design.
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
        // The limiter alone, one substep (the substep rule is studied below).
        desc.method.max_auto_substeps = 0;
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
    // runs now; with one substep and no substep rule it lands in a period-4 limit cycle of the
    // SPOOK velocity step (links stretched ~0.6 %, kinetic energy ~1e-2 J, not damped by the
    // drag). The tension near the pins puts the fastest transverse mode at h omega = 1.36-1.80,
    // past symplectic Euler's 1:4 resonance at sqrt 2 (docs/physics.md#rope-substep-rule);
    // which transients reach the cycle is chaotic (compliance 1e-8 and 1e-10 settle). The
    // default substep rule takes 2 substeps from the tensions and settles it at the shipped one
    // substep: the check below. Compliant links settle stretched by eps times the tension
    // (~5e-9 m here, 1e-9 of the span), far inside the 1e-4 tolerance, so the inextensible
    // catenary is the oracle.
    let settle = |links: usize, span: Real, compliance: Real, rule: bool, from: Option<&Rope>| {
        let reference = discrete_catenary(links, l, span, m, g);
        let mut desc = slack_chain(links, l, span, m, 2.0);
        desc.compliance = compliance;
        if !rule {
            desc.method.max_auto_substeps = 0;
        }
        if let Some(r) = from {
            desc.positions = r.positions().to_vec();
            desc.velocities = r.velocities().to_vec();
        }
        let mut rope = desc.build().expect("scene");
        let (mut ok, mut most) = (true, 0);
        for _ in 0..1800 {
            match rope.step(1.0 / 60.0) {
                Ok(s) => most = most.max(s.substeps),
                Err(_) => ok = false,
            }
        }
        let err = rope
            .positions()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max)
            / span;
        (rope, ok, err, most)
    };
    let (rope, ok, err, _) = settle(links, span, 1e-9, false, None);
    rows.check_true(
        "compliance 1e-9, 1 substep, no substep rule: runs 30 s without divergence",
        ok,
    )
    .closed_form();
    rows.record(
        "compliance 1e-9, 1 substep, no substep rule: max |x - x_catenary| / span after 30 s (limit cycle)",
        err,
    );
    rows.record(
        "compliance 1e-9, 1 substep, no substep rule: kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
    );
    let (cont, _, cont_err, _) = settle(links, span, 0.0, false, Some(&rope));
    rows.record(
        "the cycling end state continued 30 s at compliance 0, no rule: max |x - x_catenary| / span",
        cont_err,
    );
    rows.record(
        "the cycling end state continued 30 s at compliance 0, no rule: kinetic energy [J]",
        cont.kinetic_energy(),
    );
    // The shipped default: one substep, the substep rule on.
    let (rope2, ok2, err2, most2) = settle(links, span, 1e-9, true, None);
    rows.check_true("compliance 1e-9, default (substep rule): runs 30 s", ok2)
        .closed_form();
    rows.check(
        "compliance 1e-9, default (substep rule): max |x - x_catenary| / span after 30 s",
        err2,
        1e-4,
        Check::AtMost,
    )
    .oracle();
    rows.check(
        "compliance 1e-9, default (substep rule): kinetic energy after 30 s [J]",
        rope2.kinetic_energy(),
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    rows.record(
        "compliance 1e-9, default (substep rule): most substeps a step",
        Real::from(most2),
    );
    // Held out from the rule's design: 80 links of 0.1 m over 6.4 m (h omega_G = 2.3 at the
    // pins, past symplectic Euler's linear limit 2): every compliance cycles without the rule.
    let span80 = 6.4;
    for compliance in [0.0, 1e-9] {
        let (r80, ok80, e80, most80) = settle(80, span80, compliance, true, None);
        rows.check(
            format!(
                "80 links over {span80} m, compliance {compliance:e}, default: max |x - x_catenary| / span after 30 s"
            ),
            if ok80 { e80 } else { Real::INFINITY },
            1e-4,
            Check::AtMost,
        )
        .oracle();
        rows.check(
            format!("80 links, compliance {compliance:e}, default: kinetic energy after 30 s [J]"),
            r80.kinetic_energy(),
            1e-8,
            Check::AtMost,
        )
        .closed_form();
        rows.record(
            format!("80 links, compliance {compliance:e}, default: most substeps a step"),
            Real::from(most80),
        );
        let (r80n, _, e80n, _) = settle(80, span80, compliance, false, None);
        rows.record(
            format!(
                "80 links, compliance {compliance:e}, no substep rule: max |x - x_catenary| / span (kinetic {:.2e} J)",
                r80n.kinetic_energy()
            ),
            e80n,
        );
    }
    write_csv(dir, "rope_slack_chain.csv", &csv, &mut rows);
    rows
}
