//! The accuracy planner (issue 14): a scene states the accuracy it needs (`[accuracy]`,
//! `[cloth.accuracy]`, …) and the planner picks, per system, the cheapest method and settings
//! predicted to meet it; `dt` in `[world]` is then the output step and a system may substep
//! inside it.
//!
//! Planned today:
//! - the spring systems (the cloth and `[springs]`) from `position`: integrator × substeps from
//!   the stiffness (largest stable step) and a step-doubling error estimate, with costs from
//!   counted work ([`work`]: the same on every machine) ([`springs`]);
//! - the rigid spheres' contacts from `penetration`: solver (PGS, auto, direct) × substeps ×
//!   sweeps ([`contacts`]);
//! - each rope from `stretch`: solver (Gauss–Seidel, direct) × substeps × sweep cap
//!   ([`ropes`]); both through the probe-and-confirm search of [`grid`].
//!
//! The particle system runs as configured and says so.
//!
//! The planner reads the built [`World`] and only clones its systems; a scene without any
//! accuracy is never planned and runs bit-identically to before. [`replan`] plans again from
//! a running world's current state (after a parameter changed) for the steps left.

pub mod contacts;
pub mod grid;
pub mod ropes;
pub mod springs;
pub mod work;

use crate::World;
use crate::error::RunError;
use crate::scene::{Accuracy, Scene};
use std::fmt::Write as _;
use vsim_math::Real;
use vsim_springs::Integrator;

/// The cost of one substep and of one sweep or CG iteration of a method, in work units
/// ([`work`]: counted operations at fixed prices, so a plan does not depend on the machine).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UnitCost {
    /// One substep without its sweeps or CG iterations (a force pass and the update; for the
    /// implicit method the force + Jacobian pass; rows built, direct factors).
    pub base: f64,
    /// One Gauss–Seidel sweep or CG iteration.
    pub cg: f64,
}

/// Why a candidate was not chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejection {
    /// Even at the grid's most substeps its fastest mode grows by more than
    /// [`springs::GROWTH_LIMIT`] over the run.
    Unstable {
        /// The grid's most substeps.
        substeps: u32,
        /// The growth factor over the run there (`inf` when unbounded).
        growth: Real,
    },
    /// At its fewest stable substeps the method already costs more than the chosen one
    /// (rejected without a probe).
    CostlierAtLimit,
    /// The probe run diverged.
    ProbeDiverged,
    /// Not even the grid's most substeps are predicted to meet the budget.
    TooInaccurate,
    /// Meets the budget, but costs more than the chosen one.
    Costlier,
    /// Not confirmed: its next confirming probe is at a setting whose run costs more than the
    /// chosen one (the error shown is the prediction).
    UnconfirmedCostlier,
}

/// One integrator the planner considered, at the substeps it would need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The integrator.
    pub integrator: Integrator,
    /// Substeps per output step (the fewest stable, the fewest meeting the budget, or the most
    /// on the grid; see `rejection`).
    pub substeps: Option<u32>,
    /// Predicted largest position error over the run, m.
    pub predicted_error: Option<Real>,
    /// Predicted cost of the run, work units.
    pub predicted_work: Option<f64>,
    /// `None` for a candidate that meets the budget (the chosen one, unless `Costlier`).
    pub rejection: Option<Rejection>,
}

/// The plan of one spring system.
#[derive(Clone, Debug, PartialEq)]
pub struct SpringPlan {
    /// `cloth` or `springs`.
    pub system: &'static str,
    /// The budgets that apply (the system's override, else `[accuracy]`).
    pub accuracy: Accuracy,
    /// The system's size (bounding-box diagonal at the start), m.
    pub size: Real,
    /// The position budget in metres, when there is one.
    pub budget: Option<Real>,
    /// `w_max` by power iteration, rad/s.
    pub omega_power: Real,
    /// The Gershgorin bound on `w_max`, rad/s.
    pub omega_gershgorin: Real,
    /// `w_max` used for stability, rad/s.
    pub omega_used: Real,
    /// Smallest damping rate `c/m`, 1/s.
    pub damping_rate: Real,
    /// Output steps of each probe.
    pub probe_steps: u64,
    /// Every integrator considered.
    pub candidates: Vec<Candidate>,
    /// The integrator and substeps that run.
    pub chosen: (Integrator, u32),
    /// Its predicted error, m (`None` when run as configured).
    pub predicted_error: Option<Real>,
    /// Its predicted cost, work units.
    pub predicted_work: Option<f64>,
    /// Wall time of the planning (power iteration and probes), s.
    pub probe_seconds: f64,
    /// The probes' counted work, work units.
    pub probe_work: f64,
    /// Unit costs measured per probed integrator.
    pub units: Vec<(Integrator, UnitCost)>,
    /// Budgets not planned, fallbacks.
    pub notes: Vec<String>,
}

/// A scene's plan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plan {
    /// One per spring system with a budget.
    pub springs: Vec<SpringPlan>,
    /// The rigid spheres' contacts, when the scene has them and states an accuracy.
    pub contacts: Option<contacts::ContactPlan>,
    /// One per rope, when the scene states an accuracy.
    pub ropes: Vec<ropes::RopePlan>,
    /// Systems that run as configured whatever the budget (not planned in this slice).
    pub unplanned: Vec<&'static str>,
    /// Output steps planned for.
    pub steps: u64,
}

/// `true` when `scene` states any accuracy (scene-wide or in a system).
#[must_use]
pub fn has_accuracy(scene: &Scene) -> bool {
    !scene.accuracy.is_empty()
        || scene.cloth.as_ref().is_some_and(|c| !c.accuracy.is_empty())
        || scene.rigid.as_ref().is_some_and(|r| !r.accuracy.is_empty())
        || scene.rope_accuracy.iter().any(|a| !a.is_empty())
        || scene
            .springs
            .as_ref()
            .is_some_and(|s| !s.accuracy.is_empty())
}

/// Unit costs given to the planner instead of calibrating its own: one set fixed for a whole
/// comparison (the verification prices the planner's choice and its brute-force grid with the
/// same units, so the cost ratio is one of counted work).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Units {
    /// Per spring system (`cloth`, `springs`): per integrator.
    pub springs: Vec<(&'static str, Vec<(Integrator, UnitCost)>)>,
    /// The rigid spheres' contacts: per solver.
    pub contacts: Option<Vec<(vsim_rigid::ContactMethod, UnitCost)>>,
    /// Per rope (by index): per solver.
    pub ropes: Vec<(usize, Vec<(vsim_spook_solver::SolverKind, UnitCost)>)>,
}

/// Plans `world` (built from `scene`) for a run of `steps` output steps. Clones the systems it
/// probes; `world` is not changed. Unit costs are counted once here, per system and method
/// ([`work`]), and reported in the plan.
#[must_use]
pub fn plan(scene: &Scene, world: &World, steps: u64) -> Plan {
    plan_with(scene, world, steps, None)
}

/// [`plan`] with the unit costs `units` (a system or method missing from them is counted).
#[must_use]
pub fn plan_with(scene: &Scene, world: &World, steps: u64, units: Option<&Units>) -> Plan {
    let mut out = Plan {
        steps,
        ..Plan::default()
    };
    for (name, own) in [
        ("cloth", scene.cloth.as_ref().map(|c| c.accuracy)),
        ("springs", scene.springs.as_ref().map(|s| s.accuracy)),
    ] {
        let (Some(own), Some(sys), Some(configured)) =
            (own, world.spring_system(name), world.spring_method(name))
        else {
            continue;
        };
        let accuracy = own.or(scene.accuracy);
        if accuracy.is_empty() {
            continue;
        }
        let given = units.and_then(|u| {
            u.springs
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| &v[..])
        });
        out.springs.push(springs::plan(
            name,
            sys,
            accuracy,
            world.dt(),
            steps.max(1),
            configured,
            given,
        ));
    }
    // The rigid spheres and each rope: their own `[rigid.accuracy]` / `[ropes.accuracy]`
    // over the scene's `[accuracy]`, field by field.
    let rigid_accuracy = scene
        .rigid
        .as_ref()
        .map_or(scene.accuracy, |r| r.accuracy.or(scene.accuracy));
    {
        if let Some(rb) = world.rigid()
            && !rigid_accuracy.is_empty()
        {
            out.contacts = Some(contacts::plan(
                rb,
                rigid_accuracy,
                world.dt(),
                steps.max(1),
                units.and_then(|u| u.contacts.as_deref()),
            ));
        }
        for (i, rope) in world.ropes().iter().enumerate() {
            let accuracy = scene
                .rope_accuracy
                .get(i)
                .map_or(scene.accuracy, |a| a.or(scene.accuracy));
            if accuracy.is_empty() {
                continue;
            }
            // An attached rope takes the SPOOK velocity step with one substep (its joint
            // solve; docs/physics.md#coupling) and rebuilding it would drop the attachment:
            // it runs as configured.
            if scene.couple.iter().any(|c| c.rope == i) {
                if !out.unplanned.contains(&"coupled ropes") {
                    out.unplanned.push("coupled ropes");
                }
                continue;
            }
            if let Some(desc) = world.rope_desc(i) {
                out.ropes.push(ropes::plan(
                    i,
                    rope,
                    desc,
                    accuracy,
                    world.dt(),
                    steps.max(1),
                    units.and_then(|u| u.ropes.iter().find(|(j, _)| *j == i).map(|(_, v)| &v[..])),
                ));
            }
        }
        if scene.particles.is_some() && !scene.accuracy.is_empty() {
            out.unplanned.push("particles");
        }
    }
    out
}

/// Plans `world` again from its current state for the `remaining` output steps (after a
/// parameter changed: a stiffness raised, a body made heavier) and applies the plan, so the
/// next step already runs the new choice. The budgets are `scene`'s.
///
/// # Errors
/// [`RunError::Usage`] when `world` is not `scene`'s.
pub fn replan(scene: &Scene, world: &mut World, remaining: u64) -> Result<Plan, RunError> {
    let p = plan(scene, world, remaining);
    p.apply(world)?;
    Ok(p)
}

/// Builds `scene`'s world and, when the scene states an accuracy, plans it for `steps` output
/// steps and applies the plan (what `vsim run`, `vsim render` and `vsim view` run).
///
/// # Errors
/// [`RunError::Scene`] when a system rejects the scene.
pub fn planned_world(scene: &Scene, steps: u64) -> Result<(World, Option<Plan>), RunError> {
    let mut world = World::new(scene)?;
    if !has_accuracy(scene) {
        return Ok((world, None));
    }
    let p = plan(scene, &world, steps);
    p.apply(&mut world)?;
    Ok((world, Some(p)))
}

/// What a finished run measured against the plan's budgets, one line per budget the run can
/// measure directly: the largest penetration and rope stretch over the run, and the relative
/// drift of the total energy per second (`|E_end - E_start| / max(|E_start|, KE_start, 1e-300)
/// / t`; validated, not planned: a budget the plan does not steer, reported with its measured
/// value). Position errors need a converged reference run and are measured by
/// `cargo xtask verify`, not here.
#[must_use]
pub fn measured(plan: &Plan, summary: &crate::Summary) -> Vec<String> {
    let mut v = Vec::new();
    let verdict = |m: Real, b: Real| if m <= b { "met" } else { "MISSED" };
    if let Some(b) = plan.contacts.as_ref().and_then(|c| c.budget) {
        let m = summary.max_penetration_ratio;
        v.push(format!(
            "rigid penetration {m:.3e} of the smallest radius (budget {b:.3e}: {})",
            verdict(m, b)
        ));
    }
    if let Some(b) = plan.ropes.iter().filter_map(|r| r.budget).reduce(Real::min) {
        let m = summary.max_rel_violation;
        v.push(format!(
            "rope stretch {m:.3e} (budget {b:.3e}: {})",
            verdict(m, b)
        ));
    }
    let drift_budget = plan
        .springs
        .iter()
        .map(|p| p.accuracy.energy_drift)
        .chain(plan.contacts.iter().map(|c| c.accuracy.energy_drift))
        .chain(plan.ropes.iter().map(|r| r.accuracy.energy_drift))
        .flatten()
        .reduce(Real::min);
    if let Some(b) = drift_budget
        && summary.time > 0.0
    {
        let scale = summary
            .energy_start
            .abs()
            .max(summary.kinetic_start)
            .max(1e-300);
        let m = (summary.energy_end - summary.energy_start).abs() / scale / summary.time;
        v.push(format!(
            "energy drift {m:.3e} per second (budget {b:.3e}: {}; validated, not planned)",
            verdict(m, b)
        ));
    }
    v
}

impl Plan {
    /// Sets every planned system's method in `world`.
    ///
    /// # Errors
    /// [`RunError::Usage`] when `world` lacks a planned system (a plan of another scene).
    pub fn apply(&self, world: &mut World) -> Result<(), RunError> {
        for p in &self.springs {
            world.set_spring_method(p.system, p.chosen.0, p.chosen.1)?;
        }
        if let Some(c) = &self.contacts
            && c.budget.is_some()
        {
            let (m, s, k) = c.chosen;
            world.set_rigid_method(m, s, k)?;
        }
        for r in &self.ropes {
            if r.budget.is_some() {
                let (kind, s, k) = r.chosen;
                world.set_rope_method(r.index, kind, s, k)?;
            }
        }
        Ok(())
    }

    /// Wall time spent planning, s.
    #[must_use]
    pub fn seconds(&self) -> f64 {
        self.springs.iter().map(|p| p.probe_seconds).sum::<f64>()
            + self.contacts.as_ref().map_or(0.0, |c| c.probe_seconds)
            + self.ropes.iter().map(|r| r.probe_seconds).sum::<f64>()
    }

    /// The plan as text, one block per system: the choice, its predicted error and cost, and
    /// why every other candidate was rejected.
    #[must_use]
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "plan for {} output steps:", self.steps);
        for p in &self.springs {
            describe_spring(&mut s, p);
        }
        if let Some(c) = &self.contacts {
            describe_grid(
                &mut s,
                &GridView {
                    system: "rigid".into(),
                    what: "penetration (of the smallest radius)",
                    budget: c.budget,
                    chosen: (contacts::method_name(c.chosen.0), c.chosen.1, c.chosen.2),
                    measured: c.predicted_penetration,
                    seconds: c.predicted_work,
                    probe_steps: c.probe_steps,
                    confirmations: c.confirmations,
                    calibration_seconds: c.calibration_seconds,
                    units: c
                        .units
                        .iter()
                        .map(|(m, u)| (contacts::method_name(*m), *u))
                        .collect(),
                    candidates: c
                        .candidates
                        .iter()
                        .map(|g| erase(g, contacts::method_name(g.method)))
                        .collect(),
                    notes: &c.notes,
                },
            );
        }
        for r in &self.ropes {
            describe_grid(
                &mut s,
                &GridView {
                    system: format!("rope {}", r.index),
                    what: "stretch",
                    budget: r.budget,
                    chosen: (ropes::solver_name(r.chosen.0), r.chosen.1, r.chosen.2),
                    measured: r.predicted_stretch,
                    seconds: r.predicted_work,
                    probe_steps: r.probe_steps,
                    confirmations: r.confirmations,
                    calibration_seconds: r.calibration_seconds,
                    units: r
                        .units
                        .iter()
                        .map(|(m, u)| (ropes::solver_name(*m), *u))
                        .collect(),
                    candidates: r
                        .candidates
                        .iter()
                        .map(|g| erase(g, ropes::solver_name(g.method)))
                        .collect(),
                    notes: &r.notes,
                },
            );
        }
        for name in &self.unplanned {
            let _ = writeln!(
                s,
                "  {name}: runs as configured (this planner does not plan {name} yet)"
            );
        }
        let _ = writeln!(s, "  planning took {:.3} s", self.seconds());
        s
    }
}

/// The notes each planner writes for the budgets it does not plan: `energy_drift` is checked by
/// `vsim run`, not planned; of `position`, `penetration` and `stretch`, every field but `planned`
/// is ignored `for_system` (e.g. "for a rope").
fn unplanned_notes(accuracy: &Accuracy, planned: &str, for_system: &str) -> Vec<String> {
    let mut notes = Vec::new();
    if accuracy.energy_drift.is_some() {
        notes.push(
            "`energy_drift` is validated, not planned: `vsim run` measures the run's drift against it".into(),
        );
    }
    for (what, given) in [
        ("position", accuracy.position.is_some()),
        ("penetration", accuracy.penetration.is_some()),
        ("stretch", accuracy.stretch.is_some()),
    ] {
        if given && what != planned {
            notes.push(format!(
                "`{what}` is not planned {for_system} (this planner plans `{planned}`); ignored"
            ));
        }
    }
    notes
}

fn describe_spring(s: &mut String, p: &SpringPlan) {
    let (integrator, substeps) = p.chosen;
    let _ = write!(
        s,
        "  {}: {} x {} substep{}",
        p.system,
        integrator.name(),
        substeps,
        if substeps == 1 { "" } else { "s" }
    );
    match (p.predicted_error, p.predicted_work, p.budget) {
        (Some(e), Some(c), Some(b)) => {
            let _ = writeln!(
                s,
                ", predicted error {e:.3e} m (budget {b:.3e} m), predicted cost {c:.4e} work units"
            );
        }
        _ => {
            let _ = writeln!(s, " (as configured)");
        }
    }
    if p.budget.is_some() {
        let _ = writeln!(
            s,
            "    w_max {:.4} rad/s (power iteration {:.4} x {}, Gershgorin bound {:.4}), damping rate {:.4} 1/s, probes of {} output steps",
            p.omega_used,
            p.omega_power,
            springs::OMEGA_MARGIN,
            p.omega_gershgorin,
            p.damping_rate,
            p.probe_steps
        );
    }
    for (i, u) in &p.units {
        let _ = writeln!(
            s,
            "    counted {}: {:.4e} work units per substep{}",
            i.name(),
            u.base,
            if u.cg > 0.0 {
                format!(" + {:.4e} per CG iteration", u.cg)
            } else {
                String::new()
            }
        );
    }
    for c in &p.candidates {
        let sub = c.substeps.map_or(String::from("-"), |n| n.to_string());
        let err = c
            .predicted_error
            .map_or(String::new(), |e| format!(", predicted error {e:.3e} m"));
        let cost = c
            .predicted_work
            .map_or(String::new(), |e| format!(", cost {e:.4e}"));
        let why = match c.rejection {
            None => "chosen".to_string(),
            Some(Rejection::Unstable { substeps, growth }) => format!(
                "rejected: unstable; even at {substeps} substeps its fastest mode grows {growth:.3e}x over the run (limit {}x)",
                springs::GROWTH_LIMIT
            ),
            Some(Rejection::CostlierAtLimit) => {
                "rejected: at its fewest stable substeps it already costs more than the chosen"
                    .to_string()
            }
            Some(Rejection::ProbeDiverged) => "rejected: the probe run diverged".to_string(),
            Some(Rejection::TooInaccurate) => {
                "rejected: misses the budget even at the grid's most substeps".to_string()
            }
            Some(Rejection::Costlier) => "rejected: meets the budget at a higher cost".to_string(),
            Some(Rejection::UnconfirmedCostlier) => {
                "rejected: not confirmed within the chosen's cost".to_string()
            }
        };
        let _ = writeln!(s, "    {} x {sub}{err}{cost}: {why}", c.integrator.name());
    }
    for n in &p.notes {
        let _ = writeln!(s, "    note: {n}");
    }
}

/// A constraint plan (contacts, a rope) for [`describe_grid`], its methods by name.
struct GridView<'a> {
    system: String,
    what: &'static str,
    budget: Option<Real>,
    chosen: (&'static str, u32, u32),
    measured: Option<Real>,
    seconds: Option<f64>,
    probe_steps: u64,
    confirmations: u32,
    calibration_seconds: f64,
    units: Vec<(&'static str, UnitCost)>,
    candidates: Vec<grid::GridCandidate<&'static str>>,
    notes: &'a [String],
}

fn erase<M>(g: &grid::GridCandidate<M>, name: &'static str) -> grid::GridCandidate<&'static str> {
    grid::GridCandidate {
        method: name,
        settings: g.settings,
        predicted_error: g.predicted_error,
        predicted_work: g.predicted_work,
        rejection: g.rejection,
    }
}

fn describe_grid(s: &mut String, g: &GridView<'_>) {
    let (name, subs, sweeps) = g.chosen;
    let _ = write!(
        s,
        "  {}: {name}, {subs} substeps x {sweeps} sweeps",
        g.system
    );
    match (g.budget, g.measured, g.seconds) {
        (Some(b), Some(m), Some(c)) => {
            let _ = writeln!(
                s,
                ", {} {m:.3e} in the confirming probe (budget {b:.3e}, target {:.3e}), predicted cost {c:.4e} work units",
                g.what,
                b / grid::MARGIN
            );
        }
        _ => {
            let _ = writeln!(s, " (as configured)");
        }
    }
    if g.budget.is_some() {
        let _ = writeln!(
            s,
            "    probes of {} output steps, {} confirming probe(s)",
            g.probe_steps, g.confirmations
        );
    }
    if g.budget.is_some() {
        let _ = writeln!(
            s,
            "    cost model: N x substeps x (unit per substep + sweeps x unit per sweep) in work units counted from the system ({:.3} ms)",
            1e3 * g.calibration_seconds
        );
    }
    for (m, u) in &g.units {
        let _ = writeln!(
            s,
            "    counted {m}: {:.4e} work units per substep + {:.4e} per sweep",
            u.base, u.cg
        );
    }
    for c in &g.candidates {
        let set = c
            .settings
            .map_or(String::from("-"), |(a, b)| format!("{a} x {b}"));
        let err = c
            .predicted_error
            .map_or(String::new(), |e| format!(", {} {e:.3e}", g.what));
        let cost = c
            .predicted_work
            .map_or(String::new(), |e| format!(", cost {e:.4e}"));
        let why = match c.rejection {
            None => "chosen".to_string(),
            Some(Rejection::ProbeDiverged) => "rejected: the probe run diverged".to_string(),
            Some(Rejection::TooInaccurate) => {
                "rejected: misses the budget on the grid (or in its confirming probes)".to_string()
            }
            Some(Rejection::Costlier) => "rejected: meets the budget in its confirming probe at a higher cost".to_string(),
            Some(Rejection::UnconfirmedCostlier) => "rejected: missed in its confirming probes so far; the next one is at a setting that costs more than the chosen (error shown: the first probe's prediction)".to_string(),
            Some(Rejection::CostlierAtLimit) => {
                "rejected without a probe: at one substep and the fewest sweeps it already costs more than the chosen".to_string()
            }
            Some(_) => "rejected".to_string(),
        };
        let _ = writeln!(s, "    {} at {set}{err}{cost}: {why}", c.method);
    }
    for n in g.notes {
        let _ = writeln!(s, "    note: {n}");
    }
}
