//! The mutation test: each physics broken on purpose (the `mutation` feature's named mutants,
//! see `vsim_math::mutation`) must make at least one verification check fail, and the same
//! scenarios must pass unbroken. Run with `cargo test -p xtask --features mutation` (about
//! a minute on 2 loaded cores), or `cargo xtask-mutation mutants` (the same function from the
//! binary that `.ci/run` also runs `verify` and `fuzz` with: one release build for the three).

use super::{Measurement, all_scenarios, run_scenario};
use crate::util::Outcome;

/// Each mutant, what it breaks, and the (cheap) scenarios that must catch it.
const MUTANTS: &[(&str, &str, &[&str])] = &[
    (
        "friction_box",
        "friction clamped per tangent axis (a box) instead of to the disc",
        &[
            "friction/diagonal_slip",
            "particles/box_300",
            "rigid/pit_1000",
        ],
    ),
    (
        "friction_mu_halved",
        "contact rows' Coulomb bound mu/2 lambda_n (rigid contacts, the particles' resting pass)",
        &["friction/incline_rigid", "friction/incline_particles"],
    ),
    (
        "restitution_squared",
        "restitution e^2 instead of e (particles' impulse law, rigid contacts' bounce target)",
        &[
            "particles/bounce_e0.5",
            "particles/head_on",
            "rigid/restitution_head_on",
            "rigid/clustered_impacts",
        ],
    ),
    (
        "free_flight_euler",
        "particles' free flight by a symplectic Euler step instead of the exact parabola",
        &["particles/bounce_e0.5"],
    ),
    (
        "rest_displacement_off",
        "particles' resting impulse moves no body (a sticking sphere creeps down an incline)",
        &["friction/incline_particles"],
    ),
    (
        "inelastic_target_off",
        "rigid contacts: no target G v = 0 for a touching e = 0 impact",
        &["rigid/restitution_head_on"],
    ),
    (
        "impact_time_off",
        "rigid contacts: an impact's impulse at the start of the step, not at its time of impact",
        &[
            "rigid/restitution_head_on",
            "rigid/bounce_apex",
            "rigid/clustered_impacts",
        ],
    ),
    (
        "impact_group_split",
        "rigid contacts: impacts at one instant resolved one at a time, not together",
        &["rigid/clustered_impacts"],
    ),
    (
        "impact_rescan_off",
        "rigid contacts: after an impact the contacts of its bodies are not examined again",
        &["rigid/clustered_impacts"],
    ),
    (
        "contact_lever_surface",
        "rigid contacts: friction levers to each sphere's own surface point, not one contact point",
        &["rigid/spin_transfer"],
    ),
    (
        "sphere_inertia_shell",
        "rigid spheres with a hollow shell's inertia 2/3 m r^2 instead of 2/5 m r^2",
        &["friction/rolling_incline", "rigid/slide_to_roll"],
    ),
    (
        "cuboid_projection_off",
        "cloth particles inside the cuboid are not moved out",
        &["cloth/cuboid_contact", "cloth/cuboid_rest"],
    ),
    (
        "sphere_projection_off",
        "cloth particles inside a sphere obstacle are not moved out",
        &["cloth/sphere_statics"],
    ),
    (
        "spring_force_sign",
        "the spring force with the wrong sign",
        &["cloth/spring_column", "cloth/sphere_statics"],
    ),
    (
        "damping_sign",
        "the per-particle damping force +c v instead of -c v (springs' force pass)",
        &["cloth/spring_column"],
    ),
    (
        "symplectic_position_first",
        "symplectic Euler moving positions with the old velocity (explicit Euler)",
        &["cloth/energy"],
    ),
    (
        "euler_position_half_step",
        "symplectic Euler moving the position by h/2 v (inconsistent, order 0)",
        &["cloth/order_first"],
    ),
    (
        "verlet_first_order_velocity",
        "velocity Verlet's new velocity from the old force only (v += h a_n): first order",
        &["cloth/order_second"],
    ),
    (
        "bdf2_clamped_rhs",
        "BDF2's right-hand side with the clamped (inexact) Jacobian: first order",
        &["cloth/order_second"],
    ),
    (
        "octree_no_ownership",
        "pairs reported by every leaf two spheres share",
        &["octree/report_300"],
    ),
    (
        "chain_coupling_sign",
        "the fused chain solve's off-diagonal coupling with the wrong sign",
        &["rope/catenary_50"],
    ),
    (
        "substep_rule_off",
        "the rope's substep rule off (always the configured substeps)",
        &["rope/slack_chain"],
    ),
    (
        "octree_no_split",
        "the octree never splits: one leaf, every pair a candidate (pairs still exact)",
        &["octree/report_300"],
    ),
    (
        "spook_velocity_sign",
        "SPOOK's old-velocity term with the wrong sign",
        &["spook/relaxation"],
    ),
    (
        "relaxation_per_substep",
        "the SPOOK softness counted per substep again (k substeps relax k times faster)",
        &["spook/relaxation_time"],
    ),
    (
        "plan_substeps_doubled",
        "the constraint planners run twice the substeps their search chose",
        &["plan/ropes"],
    ),
    (
        "plan_relaxation_model_s2",
        "the constraint planners' substep model s^-2 whatever the relaxation (a time's is s^-1)",
        &["plan/relaxation_model"],
    ),
    (
        "attach_lever_sign",
        "the rope-to-sphere joint's angular Jacobian with the wrong sign",
        &["couple/ball_on_rope_period"],
    ),
    (
        "couple_sphere_side_dropped",
        "the particle-sphere contacts' impulse applied to the particles only",
        &["couple/closed_momentum"],
    ),
    (
        "couple_particle_sphere_side_dropped",
        "the particle-sphere contacts' impulse not applied to the [particles] spheres",
        &["couple/closed_momentum"],
    ),
    (
        "couple_surface_sphere_side_dropped",
        "the sphere-triangle and sphere-link contacts' impulse applied to the particles only",
        &["couple/closed_momentum"],
    ),
];

/// Mutants hooked into several systems, and a row name part per system that must fail.
const MUST_CATCH: &[(&str, &str)] = &[
    (
        "euler_position_half_step",
        "symplectic_euler: observed order",
    ),
    ("verlet_first_order_velocity", "verlet: observed order"),
    ("bdf2_clamped_rhs", "bdf2: observed order"),
    ("friction_box", "particles: slip direction"),
    ("friction_box", "cloth particle: slip direction"),
    ("friction_box", "mu J_n"),
    ("friction_box", "rigid: slip direction"),
    ("friction_box", "every contact of the last step"),
    ("restitution_squared", "particles/"),
    ("restitution_squared", "rigid/restitution_head_on"),
    ("impact_time_off", "rigid/restitution_head_on"),
    ("impact_time_off", "rigid/clustered_impacts"),
    ("restitution_squared", "rigid/clustered_impacts"),
    ("spring_force_sign", "cloth/sphere_statics"),
    ("octree_no_split", "narrow tests per sphere"),
    ("friction_mu_halved", "friction/incline_rigid"),
    ("friction_mu_halved", "friction/incline_particles"),
    ("sphere_inertia_shell", "friction/rolling_incline"),
    ("sphere_inertia_shell", "rigid/slide_to_roll"),
    ("cuboid_projection_off", "cloth/cuboid_rest"),
    ("cuboid_projection_off", "cloth/cuboid_contact"),
    ("relaxation_per_substep", "rope link"),
    ("relaxation_per_substep", "sphere on a plane"),
];

fn run(names: &[&str]) -> Vec<Measurement> {
    let dir = std::env::temp_dir().join(format!("vsim-mutation-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut out = Vec::new();
    for name in names {
        let s = all_scenarios()
            .into_iter()
            .find(|s| s.name == *name)
            .unwrap_or_else(|| panic!("no scenario {name}"));
        out.extend(run_scenario(&s, &dir));
    }
    let _ = std::fs::remove_dir_all(&dir);
    out
}

/// Runs every mutant's scenarios unbroken (all must pass) and broken (at least one check must
/// fail, and each system of `MUST_CATCH`); prints one line per mutant. `Err` names the mutants
/// no check caught and the scenarios that failed unbroken.
pub fn main() -> Outcome {
    let mut escaped = Vec::new();
    let mut unbroken_failing = Vec::new();
    for &(mutant, what, scenarios) in MUTANTS {
        let clean = run(scenarios);
        unbroken_failing.extend(
            clean
                .iter()
                .filter(|m| !m.passed)
                .map(|m| format!("{}: {}", m.name, m.quantity)),
        );
        let broken = vsim_math::mutation::with(mutant, || run(scenarios));
        let caught: Vec<String> = broken
            .iter()
            .filter(|m| m.is_check() && !m.passed)
            .map(|m| format!("{}: {}", m.name, m.quantity))
            .collect();
        eprintln!(
            "mutant {mutant} ({what}): {} checks fail, e.g. {:?}",
            caught.len(),
            caught.first()
        );
        if caught.is_empty() {
            escaped.push(mutant.to_string());
        }
        // Where one mutant breaks several systems, each system must catch it.
        for &(m, part) in MUST_CATCH {
            if m == mutant && !caught.iter().any(|c| c.contains(part)) {
                escaped.push(format!("{mutant} in `{part}`"));
            }
        }
    }
    unbroken_failing.sort();
    unbroken_failing.dedup();
    if escaped.is_empty() && unbroken_failing.is_empty() {
        eprintln!("{} mutants, each caught by a verify check", MUTANTS.len());
        Ok(())
    } else {
        Err(format!(
            "mutants no verify check caught: {escaped:?}; checks failing unbroken: \
             {unbroken_failing:?}"
        ))
    }
}

#[cfg(test)]
#[test]
fn every_mutant_fails_a_verify_check_its_scenarios_pass_unbroken() {
    if let Err(e) = main() {
        panic!("{e}");
    }
}
