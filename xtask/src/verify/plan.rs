//! Verification of the accuracy planner (issue 14, `vsim_sim_runner::plan`); see `mod.rs` for
//! the contract.
//!
//! - `plan/springs`: shipped spring scenes (the cloth hung at 1000x stiffness, the report's
//!   cloth on the cuboid, the undamped three-link spring pendulum), each given a loose and a
//!   tight position budget (`[accuracy] position = ...` appended to the scene text; budgets
//!   set a decade apart around the errors of a few substeps), over a shortened run. For each:
//!   the planner's choice is run and its largest position error over the run (every output
//!   step, every particle) is measured against a converged reference (symplectic Euler at
//!   `case.reference` = 128 substeps, itself checked against half as many); the error must meet the
//!   budget. A brute-force search over the method grid (every integrator × substeps, the same
//!   grid the planner uses) in the same run finds the cheapest setting that meets the budget;
//!   the planner's run must cost at most 1.5× that (checked on the two cloth scenes; on the
//!   undamped pendulum the ratio is recorded: the planner's linear error-growth model
//!   overestimates symplectic Euler's error there, whose O(h) part stays bounded). Costs are counted work in work units
//!   (`plan::work`: substeps × (particles + springs, the implicit Jacobian assembly), CG
//!   iterations × a stiffness product), the units the planner chooses by, so the ratio is a
//!   function of the scene: the same on every machine and under any load. CSV `plan_cloth.csv` (every grid
//!   point, its error and cost, the front and the planner's choices) for the work-precision
//!   chart.

use super::{Check, Rows, Scenario};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::plan::UnitCost;
use vsim_sim_runner::plan::springs::{METHODS, SUBSTEPS, counted_units, unit_of};
use vsim_sim_runner::{Scene, World};
use vsim_springs::{Integrator, SpringSystem};

pub fn scenarios() -> Vec<Scenario> {
    vec![Scenario {
        name: "plan/springs",
        run: cloth,
    }]
}

/// The largest cost ratio allowed (the bound).
const COST_RATIO: f64 = 1.5;

struct Case {
    /// Scene file under `scenes/`.
    scene: &'static str,
    /// The spring system planned (`cloth` or `springs`).
    system: &'static str,
    /// Output steps run (shorter than the scene's own, to keep the grid cheap).
    steps: u64,
    /// Position budgets, m: loose and tight.
    budgets: [Real; 2],
    /// Substeps of the converged reference (symplectic Euler).
    reference: u32,
    /// Whether the cost ratio is checked; `false` records it with the known reason (the
    /// planner's error model is too pessimistic there; issue 14 stays open for it).
    ratio_checked: bool,
}

const CASES: [Case; 3] = [
    Case {
        scene: "cloth_hanging.toml",
        system: "cloth",
        steps: 300,
        budgets: [1e-3, 1e-4],
        reference: 128,
        ratio_checked: true,
    },
    Case {
        scene: "cloth_cuboid.toml",
        system: "cloth",
        steps: 1000,
        budgets: [3e-3, 3e-4],
        reference: 128,
        ratio_checked: true,
    },
    Case {
        scene: "spring_pendulum.toml",
        system: "springs",
        steps: 400,
        budgets: [1e-2, 1e-3],
        reference: 512,
        ratio_checked: false,
    },
];

/// One run's counted work and its largest error against the reference.
#[derive(Clone, Copy)]
struct Outcome {
    substeps_total: u64,
    cg_total: u64,
    error: Real,
    diverged: bool,
}

impl Outcome {
    /// Counted work of `integrator`'s run, work units.
    fn cost(&self, units: &[(Integrator, UnitCost)], integrator: Integrator) -> f64 {
        let unit = unit_of(units, integrator);
        self.substeps_total as f64 * unit.base + self.cg_total as f64 * unit.cg
    }
}

/// Runs `sys` with `integrator` at `s` substeps for `steps` output steps of `dt`; the error
/// against `reference` (one frame of positions per output step) when given, else the frames.
fn run(
    sys: &SpringSystem,
    integrator: Integrator,
    s: u32,
    dt: Real,
    steps: u64,
    reference: Option<&[Vec<Vec3>]>,
    frames: &mut Vec<Vec<Vec3>>,
) -> Outcome {
    let mut sys = sys.clone();
    sys.set_integrator(integrator);
    let h = dt / Real::from(s);
    let mut out = Outcome {
        substeps_total: 0,
        cg_total: 0,
        error: 0.0,
        diverged: false,
    };
    for k in 0..steps as usize {
        for _ in 0..s {
            match sys.step(h) {
                Ok(st) => out.cg_total += u64::from(st.cg_iterations),
                Err(_) => {
                    out.diverged = true;
                    out.error = Real::INFINITY;
                    return out;
                }
            }
            out.substeps_total += 1;
        }
        match reference {
            Some(r) => {
                for (a, b) in sys.positions().iter().zip(&r[k]) {
                    out.error = out.error.max((*a - *b).length());
                }
            }
            None => frames.push(sys.positions().to_vec()),
        }
    }
    out
}

fn load(case: &Case, budget: Real) -> Result<Scene, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(case.scene);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let text = format!("{text}\n[accuracy]\nposition = {budget:e}\n");
    Scene::from_bytes(&path, text.as_bytes()).map_err(|e| e.to_string())
}

fn cloth(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut csv = String::from("scene,budget,integrator,substeps,error,cost,meets,front,chosen\n");
    for case in &CASES {
        // The reference and the grid do not depend on the budget: run them once per scene.
        let scene = match load(case, case.budgets[0]) {
            Ok(s) => s,
            Err(e) => {
                rows.check_true(format!("{}: scene loads ({e})", case.scene), false)
                    .oracle();
                continue;
            }
        };
        let world = World::new(&scene).expect("shipped scene builds");
        let sys = world
            .spring_system(case.system)
            .expect("a spring system")
            .clone();
        let dt = scene.dt;
        let r_sub = case.reference;
        // One set of unit costs (counted work) for every cost compared in this scene.
        let units = counted_units(&sys);
        let units = &units;
        let mut frames = Vec::new();
        run(
            &sys,
            Integrator::SymplecticEuler,
            case.reference,
            dt,
            case.steps,
            None,
            &mut frames,
        );
        let half = run(
            &sys,
            Integrator::SymplecticEuler,
            case.reference / 2,
            dt,
            case.steps,
            Some(&frames),
            &mut Vec::new(),
        );
        // The reference's own error is about |ref(s/2) - ref(s)| (first order: the s run's
        // error equals the difference); it must be a tenth of the tightest budget.
        rows.check(
            format!(
                "{}: reference error, symplectic x{r_sub} vs x{} [m]",
                case.scene,
                case.reference / 2
            ),
            half.error,
            0.1 * case.budgets[1],
            Check::AtMost,
        )
        .converged(&format!(
            "symplectic Euler, dt/{r_sub} vs dt/{}",
            case.reference / 2
        ));
        // The grid: every integrator at every substep count up to the reference's; a
        // method's sweep stops at the first substeps meeting the tightest budget (cost grows
        // with the substeps, so nothing further can be the cheapest for any budget).
        let mut grid: Vec<(Integrator, u32, Outcome)> = Vec::new();
        for spec in &METHODS {
            for &s in SUBSTEPS.iter().filter(|&&s| s < case.reference) {
                let o = run(
                    &sys,
                    spec.integrator,
                    s,
                    dt,
                    case.steps,
                    Some(&frames),
                    &mut Vec::new(),
                );
                grid.push((spec.integrator, s, o));
                if o.error <= case.budgets[1] {
                    break;
                }
            }
        }
        for &budget in &case.budgets {
            let scene = load(case, budget).expect("loaded once already");
            let mut world = World::new(&scene).expect("shipped scene builds");
            // The planner prices counted work with the same units as the grid below (its
            // default; given explicitly so the comparison says so).
            let given = vsim_sim_runner::plan::Units {
                springs: vec![(case.system, units.clone())],
                ..Default::default()
            };
            let plan = vsim_sim_runner::plan::plan_with(&scene, &world, case.steps, Some(&given));
            let Some(p) = plan.springs.first() else {
                rows.check_true(format!("{}: the system is planned", case.scene), false)
                    .oracle();
                continue;
            };
            plan.apply(&mut world).expect("a plan of this world");
            let (integrator, s) = p.chosen;
            let chosen = run(
                &sys,
                integrator,
                s,
                dt,
                case.steps,
                Some(&frames),
                &mut Vec::new(),
            );
            let label = format!("{} budget {budget:e} m", case.scene);
            rows.check(
                format!(
                    "{label}: planned {} x{s}, largest position error [m] <= budget",
                    integrator.name()
                ),
                chosen.error,
                budget,
                Check::AtMost,
            )
            .converged(&format!("symplectic Euler, dt/{r_sub}"));
            let cheapest = grid
                .iter()
                .filter(|(_, _, o)| o.error <= budget && !o.diverged)
                .min_by(|a, b| a.2.cost(units, a.0).total_cmp(&b.2.cost(units, b.0)));
            let Some(&(ci, cs, co)) = cheapest else {
                rows.check_true(format!("{label}: some grid point meets the budget"), false)
                    .oracle();
                continue;
            };
            let ratio = chosen.cost(units, integrator) / co.cost(units, ci);
            rows.record(
                format!("{label}: planned run's cost [work units counted by the system]"),
                chosen.cost(units, integrator),
            );
            rows.record(
                format!(
                    "{label}: cheapest on the grid, {} x{cs} [work units]",
                    ci.name()
                ),
                co.cost(units, ci),
            );
            if case.ratio_checked {
                rows.check(
                    format!(
                        "{label}: cost ratio planned / brute-force cheapest [work units counted by the systems; machine-independent]"
                    ),
                    ratio,
                    COST_RATIO,
                    Check::AtMost,
                )
                .oracle();
            } else {
                rows.record(
                    format!(
                        "{label}: cost ratio planned / brute-force cheapest (not yet within {COST_RATIO}: \
                         linear error growth is pessimistic for undamped symplectic motion)"
                    ),
                    ratio,
                );
            }
            rows.record(
                format!("{label}: planner's probes' work / the planned run's work"),
                p.probe_work / chosen.cost(units, integrator),
            );
            for &(gi, gs, go) in &grid {
                let front = gi == ci && gs == cs;
                let _ = writeln!(
                    csv,
                    "{},{budget:e},{},{gs},{:e},{:e},{},{},{}",
                    case.scene,
                    gi.name(),
                    if go.error.is_finite() { go.error } else { -1.0 },
                    go.cost(units, gi),
                    u8::from(go.error <= budget),
                    u8::from(front),
                    u8::from(gi == integrator && gs == s),
                );
            }
        }
    }
    let ok = super::write_atomic(&dir.join("plan_cloth.csv"), csv.as_bytes()).is_ok();
    rows.wrote("plan_cloth.csv written", ok);
    rows
}
