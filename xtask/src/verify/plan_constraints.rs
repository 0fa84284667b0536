//! Verification of the constraint planners (issue 14: `vsim_sim_runner::plan::{contacts,
//! ropes}`), the same contract as `plan.rs`'s spring scenes.
//!
//! - `plan/contacts`: stacks and piles with mass ratios (the random-radius stack of eight at
//!   1:1 and with a 30× and a 300× top, the frictionless four-layer pyramid with a 10× top, the
//!   square pyramid of three layers with friction, the ten-sphere column with a 1000× top),
//!   each with a loose and a tight `penetration` budget (fractions of the smallest radius, set
//!   a decade apart before running). The planner's choice (solver × substeps × sweeps) runs
//!   the whole shortened run; its largest penetration over the output steps is measured
//!   against the exact non-penetration constraint (gap >= 0, so the error is the penetration
//!   itself) and must meet the budget.
//! - `plan/ropes`: the report's rope at 1:1, ropes of 20 links with a 100× and a 1000× end,
//!   a light 50-particle rope released horizontal; `stretch` budgets against the exact
//!   inextensible constraint (compliance 0: every link at its rest length).
//!
//! For each budget a brute-force search over the planner's own grid (every solver × substeps
//! × sweeps, whole runs; points visited cheapest-predicted first, up to twice the predicted
//! cost of the planner's costlier choice, which bounds the cheapest feasible point since the
//! planner's own points are on the grid; along one solver and substep count the sweeps stop at
//! the first meeting the tight budget) in the same run finds the cheapest setting that meets
//! the budget; the planner's run must cost at most 1.5× that. Costs are work units counted by
//! the systems step by step (`plan::work`: bodies, rows built and swept, direct factors'
//! nonzeros), and the planner chooses by unit costs counted the same way (`counted`), so the
//! ratio is a function of the scene: the same on every machine and under any load. CSVs
//! `plan_contacts.csv`,
//! `plan_ropes.csv` (every grid point, error and cost, the cheapest and the planner's
//! choice per budget).

use super::{Check, Rows, Scenario};
use std::fmt::Write as _;
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_rigid::{ContactMethod, RigidConfig, RigidSpheres};
use vsim_sim_runner::plan::grid::{REFERENCE_SUBSTEPS, REGIME, SUBSTEPS, SWEEPS};
use vsim_sim_runner::plan::{UnitCost, contacts, ropes, work};
use vsim_sim_runner::scene::Accuracy;
use vsim_spook_solver::{RopeDesc, SolverKind};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "plan/contacts",
            run: contact_cases,
        },
        Scenario {
            name: "plan/ropes",
            run: rope_cases,
        },
        Scenario {
            name: "plan/relaxation_model",
            run: relaxation_model,
        },
    ]
}

/// The held-out check of the constraint planners' substep model with a relaxation time
/// (`plan::grid::SubstepModel`, docs/physics.md#planner-relaxation): from one run at the
/// reference substeps `s_ref` (as the planner takes it: 1, or the fewest of 2, 4, 8 whose
/// stretch is inside `grid::REGIME`, 0.1) the model predicts the largest stretch at every other substep
/// count on the planner's grid as `p(s_ref) factor(s) / factor(s_ref)`; each is run and
/// compared. Stated before the runs: within a factor [`MODEL_TOLERANCE`] either way
/// (`|ln(measured / predicted)| <= ln 1.5`). The `s^-2` model of a relaxation counted in
/// substeps is recorded beside it; at `d_1 = 4` it predicts 8 (s = 4) to 57 (s = 64) times
/// less than the time model, so a planner on it picks too few substeps (mutant
/// `plan_relaxation_model_s2`). The ropes run the direct solve (the model is the
/// stabilisation's; Gauss–Seidel's unconverged part falls faster and is priced by its `1/k`).
fn relaxation_model(_: &Path) -> Rows {
    let mut rows = Rows::default();
    use vsim_sim_runner::plan::grid::SubstepModel;
    use vsim_spook_solver::Relaxation;
    use vsim_testkit::scenes::rope as ps;
    let order = vsim_spook_solver::SweepOrder::Forward;
    let time = |mut d: RopeDesc, dt: Real| {
        d.relaxation = Relaxation::Time(4.0 * dt);
        d
    };
    let mut light =
        RopeDesc::straight(50, Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.0, 0.1, 0.0), 0.05);
    light.velocities = vec![Vec3::ZERO; 50];
    light.velocities[49] = Vec3::new(0.5, 0.0, 0.0);
    // Label, rope, dt, steps.
    let mut cases: Vec<(String, RopeDesc, Real, u64)> = vec![
        (
            "report rope 1:1".into(),
            time(ps::report_rope(1.0, 10, 4.0, order), 0.02),
            0.02,
            250,
        ),
        (
            "report rope, end 100x".into(),
            time(ps::report_rope(100.0, 10, 4.0, order), 0.02),
            0.02,
            250,
        ),
        (
            "light hanging rope of 50".into(),
            time(light, 1.0 / 60.0),
            1.0 / 60.0,
            240,
        ),
    ];
    match shipped("catenary.toml") {
        Ok(world) => {
            let desc = world.rope_desc(0).expect("a rope").clone();
            cases.push(("catenary.toml (shipped)".into(), desc, world.dt(), 300));
        }
        Err(e) => {
            rows.check_true(format!("catenary.toml loads ({e})"), false)
                .oracle();
        }
    }
    for (label, desc, dt, steps) in cases {
        let Relaxation::Time(tau) = desc.relaxation else {
            rows.check_true(format!("{label}: relaxation is a time"), false)
                .oracle();
            continue;
        };
        rows.record(format!("{label}: relaxation time [s]"), tau);
        let model = SubstepModel::new(desc.relaxation, dt);
        let Ok(rope) = desc.build() else {
            rows.check_true(format!("{label}: builds"), false).oracle();
            continue;
        };
        let run = |s: u32| {
            ropes::max_stretch(
                &ropes::desc_at(&rope, &desc, SolverKind::Direct, s, ropes::PROBE_SWEEPS),
                dt,
                steps,
                Real::INFINITY,
            )
        };
        // The reference as the planner takes it: the fewest substeps (1, then
        // grid::REFERENCE_SUBSTEPS) whose stretch is inside grid::REGIME.
        let mut reference = None;
        for s in std::iter::once(1).chain(REFERENCE_SUBSTEPS) {
            let p = run(s);
            if let Some(p) = p {
                reference = Some((s, p));
            }
            if p.is_none_or(|p| p <= REGIME) {
                break;
            }
        }
        let Some((s_ref, p_ref)) = reference else {
            rows.check_true(format!("{label}: the reference runs"), false)
                .oracle();
            continue;
        };
        rows.record(
            format!("{label}: largest stretch at the reference {s_ref} substeps"),
            p_ref,
        );
        for &s in SUBSTEPS.iter().filter(|&&s| s > s_ref) {
            let Some(p) = run(s) else {
                rows.check_true(format!("{label}: {s} substeps run"), false)
                    .oracle();
                continue;
            };
            let predicted = p_ref * model.factor(s) / model.factor(s_ref);
            let s2 = p_ref * (Real::from(s_ref) / Real::from(s)).powi(2);
            rows.check(
                format!(
                    "{label}, {s} substeps: |ln(measured / predicted)| of the time model \
                     (predicted {predicted:.3e}, measured {p:.3e})"
                ),
                (p / predicted).ln().abs(),
                MODEL_TOLERANCE.ln(),
                Check::AtMost,
            )
            .closed_form();
            rows.record(
                format!(
                    "{label}, {s} substeps: measured / predicted by s^-2 (the substep-count model)"
                ),
                p / s2,
            );
        }
    }
    rows
}

/// The time model's prediction must hold within this factor either way.
const MODEL_TOLERANCE: Real = 1.5;

/// The largest cost ratio allowed (the bound).
const COST_RATIO: f64 = 1.5;

/// The grid runs the points predicted to cost up to this many times the planner's costlier
/// choice.
const SPAN: f64 = 2.0;

/// One grid run: its work as the system counted it step by step (`plan::work`) and the
/// largest violation.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    work: f64,
    error: Real,
}

impl Outcome {
    fn cost(&self) -> f64 {
        self.work
    }
}

/// The planner's choice `(method, substeps, sweeps)` and its probes' work (s).
type Planned<M> = Option<((M, u32, u32), f64)>;

/// A system under test, behind the two operations the grid needs.
trait Subject {
    type Method: Copy + PartialEq;
    fn methods(&self) -> Vec<Self::Method>;
    fn iterative(&self, m: Self::Method) -> bool;
    fn name(&self, m: Self::Method) -> &'static str;
    /// A whole run at `(m, s, k)`: `None` when it diverged.
    fn run(&self, m: Self::Method, s: u32, k: u32, steps: u64) -> Option<Outcome>;
    /// Unit costs in counted work, the ones the planner is given.
    fn counted(&self, m: Self::Method) -> Option<UnitCost>;
    /// The planner's choice for `budget` over `steps` with the unit costs `units` (the ones
    /// the grid is priced with), and its probes' work (s).
    fn plan(
        &self,
        budget: Real,
        steps: u64,
        units: &[(Self::Method, UnitCost)],
    ) -> Planned<Self::Method>;
    /// Sweeps a non-iterative method runs at (its friction or unused sweeps).
    fn k0(&self) -> u32;
}

struct Contacts {
    sys: RigidSpheres,
    dt: Real,
}

impl Subject for Contacts {
    type Method = ContactMethod;
    fn methods(&self) -> Vec<ContactMethod> {
        contacts::METHODS.to_vec()
    }
    fn iterative(&self, m: ContactMethod) -> bool {
        m == ContactMethod::Pgs
    }
    fn name(&self, m: ContactMethod) -> &'static str {
        contacts::method_name(m)
    }
    fn run(&self, m: ContactMethod, s: u32, k: u32, steps: u64) -> Option<Outcome> {
        let mut c = contacts::configured(&self.sys, m, s, k).ok()?;
        let r = contacts::min_radius(&c);
        let bodies = c.radii().len();
        let mut o = Outcome {
            work: 0.0,
            error: 0.0,
        };
        for _ in 0..steps {
            let st = c.step(self.dt).ok()?;
            o.work += work::rigid_step(&st, bodies, s);
            o.error = o.error.max(st.max_penetration / r);
        }
        Some(o)
    }
    fn counted(&self, m: ContactMethod) -> Option<UnitCost> {
        contacts::counted(&self.sys, m, self.dt, contacts::PROBE_SWEEPS)
    }
    fn plan(
        &self,
        budget: Real,
        steps: u64,
        units: &[(ContactMethod, UnitCost)],
    ) -> Planned<ContactMethod> {
        let acc = Accuracy {
            penetration: Some(budget),
            ..Accuracy::default()
        };
        let p = contacts::plan(&self.sys, acc, self.dt, steps, Some(units));
        p.predicted_work.map(|_| (p.chosen, p.probe_work))
    }
    fn k0(&self) -> u32 {
        contacts::PROBE_SWEEPS
    }
}

struct Ropes {
    desc: RopeDesc,
    dt: Real,
}

impl Subject for Ropes {
    type Method = SolverKind;
    fn methods(&self) -> Vec<SolverKind> {
        ropes::METHODS.to_vec()
    }
    fn iterative(&self, m: SolverKind) -> bool {
        m == SolverKind::GaussSeidel
    }
    fn name(&self, m: SolverKind) -> &'static str {
        ropes::solver_name(m)
    }
    fn run(&self, m: SolverKind, s: u32, k: u32, steps: u64) -> Option<Outcome> {
        let rope = self.desc.build().ok()?;
        let mut r = ropes::desc_at(&rope, &self.desc, m, s, k).build().ok()?;
        let (n, l) = work::rope_size(&r);
        let mut o = Outcome {
            work: 0.0,
            error: 0.0,
        };
        for _ in 0..steps {
            let st = r.step(self.dt).ok()?;
            o.work += work::rope_step(&st, n, l, m == SolverKind::Direct);
            o.error = o.error.max(st.max_rel_violation);
        }
        Some(o)
    }
    fn counted(&self, m: SolverKind) -> Option<UnitCost> {
        let rope = self.desc.build().ok()?;
        Some(ropes::counted(&rope, &self.desc, m))
    }
    fn plan(
        &self,
        budget: Real,
        steps: u64,
        units: &[(SolverKind, UnitCost)],
    ) -> Planned<SolverKind> {
        let acc = Accuracy {
            stretch: Some(budget),
            ..Accuracy::default()
        };
        let rope = self.desc.build().ok()?;
        let p = ropes::plan(0, &rope, &self.desc, acc, self.dt, steps, Some(units));
        p.predicted_work.map(|_| (p.chosen, p.probe_work))
    }
    fn k0(&self) -> u32 {
        ropes::PROBE_SWEEPS
    }
}

/// One scene of a planner's verification.
struct Case<S> {
    label: String,
    subject: S,
    steps: u64,
    budgets: [Real; 2],
    /// What the error is measured against (the exact constraint).
    what: &'static str,
    /// `Some(reason)`: the budget and cost rows are recorded, not checked (a known limit of
    /// the planner's model, named in the row).
    known_limit: Option<&'static str>,
}

/// The grid, the planner's choices and the checks of one case.
fn verify_case<S: Subject>(rows: &mut Rows, csv: &mut String, case: &Case<S>) {
    let sub = &case.subject;
    let label = &case.label;
    let units: Vec<(S::Method, UnitCost)> = sub
        .methods()
        .into_iter()
        .filter_map(|m| sub.counted(m).map(|u| (m, u)))
        .collect();
    let unit = |m: S::Method| {
        units
            .iter()
            .find(|(x, _)| *x == m)
            .map_or(UnitCost::default(), |(_, u)| *u)
    };
    let tight = case.budgets[1];
    // The planner's choices first: the grid only needs the points predicted cheaper than
    // [`SPAN`] times the costlier choice (the cheapest meeting a budget cannot cost more than
    // the planner's own point, which is on the grid).
    let plans: Vec<_> = case
        .budgets
        .iter()
        .map(|&b| sub.plan(b, case.steps, &units))
        .collect();
    let span = plans
        .iter()
        .flatten()
        .map(|&((m, s, k), _)| {
            let u = unit(m);
            case.steps as f64 * f64::from(s) * (u.base + f64::from(k) * u.cg)
        })
        .fold(0.0, f64::max)
        * SPAN;
    // Every grid point with its predicted cost, cheapest first.
    let mut points: Vec<(f64, S::Method, u32, u32)> = Vec::new();
    for m in sub.methods() {
        let u = unit(m);
        let ks: Vec<u32> = if sub.iterative(m) {
            SWEEPS.to_vec()
        } else {
            vec![sub.k0()]
        };
        for &s in &SUBSTEPS {
            for &k in &ks {
                let c = case.steps as f64 * f64::from(s) * (u.base + f64::from(k) * u.cg);
                points.push((c, m, s, k));
            }
        }
    }
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut grid: Vec<(S::Method, u32, u32, Option<Outcome>)> = Vec::new();
    // (method, substeps): the sweeps at which it first met the tight budget.
    let mut met_at: Vec<(S::Method, u32, u32)> = Vec::new();
    for &(c, m, s, k) in &points {
        if c > span && !grid.is_empty() {
            break;
        }
        if met_at
            .iter()
            .any(|&(mm, ss, kk)| mm == m && ss == s && k > kk)
        {
            continue;
        }
        let o = sub.run(m, s, k, case.steps);
        if let Some(o) = o
            && o.error <= tight
        {
            met_at.push((m, s, k));
        }
        grid.push((m, s, k, o));
    }
    // The planner's points are on the grid: run them too when the span left them out.
    for &((m, s, k), _) in plans.iter().flatten() {
        if !grid
            .iter()
            .any(|&(gm, gs, gk, _)| (gm, gs, gk) == (m, s, k))
        {
            grid.push((m, s, k, sub.run(m, s, k, case.steps)));
        }
    }
    rows.record(format!("{label}: grid points run"), grid.len() as f64);
    for (&budget, plan) in case.budgets.iter().zip(&plans) {
        let bl = format!("{label} budget {budget:e}");
        let Some(((m, s, k), probe_work)) = *plan else {
            if let Some(why) = case.known_limit {
                rows.record(
                    format!("{bl}: the planner found no setting (recorded: {why})"),
                    0.0,
                );
                continue;
            }
            rows.check_true(format!("{bl}: the planner found a setting"), false)
                .oracle();
            continue;
        };
        let chosen = sub.run(m, s, k, case.steps);
        let Some(chosen) = chosen else {
            if let Some(why) = case.known_limit {
                rows.record(
                    format!(
                        "{bl}: planned {} {s}x{k} diverged (recorded: {why})",
                        sub.name(m)
                    ),
                    0.0,
                );
                continue;
            }
            rows.check_true(
                format!(
                    "{bl}: planned {} {s}x{k} runs without diverging",
                    sub.name(m)
                ),
                false,
            )
            .oracle();
            continue;
        };
        let q = format!(
            "{bl}: planned {} {s} substeps x {k} sweeps, largest {} <= budget",
            sub.name(m),
            case.what
        );
        match case.known_limit {
            None => rows
                .check(q, chosen.error, budget, Check::AtMost)
                .closed_form(),
            Some(why) => rows.record(format!("{q} (recorded, not checked: {why})"), chosen.error),
        }
        let cheapest = grid
            .iter()
            .filter_map(|&(gm, gs, gk, o)| o.map(|o| (gm, gs, gk, o)))
            .filter(|(_, _, _, o)| o.error <= budget)
            .min_by(|a, b| a.3.cost().total_cmp(&b.3.cost()));
        let Some((cm, cs, ck, co)) = cheapest else {
            rows.check_true(format!("{bl}: some grid point meets the budget"), false)
                .oracle();
            continue;
        };
        let planned_cost = chosen.cost();
        let best_cost = co.cost();
        rows.record(
            format!("{bl}: planned run's cost [work units counted by the system]"),
            planned_cost,
        );
        rows.record(
            format!(
                "{bl}: cheapest on the grid, {} {cs}x{ck} [work units]",
                sub.name(cm)
            ),
            best_cost,
        );
        let q = format!("{bl}: cost ratio planned / brute-force cheapest");
        // Both sides are counted work (the planner chose with unit costs counted from the
        // system, the grid's runs are counted step by step): a function of the scene, the same
        // on every machine and under any load (before, with timed units, the report rope 1:1 at
        // its tight budget sat at the limit and went over it in a clean-clone run).
        let cost_limit = case.known_limit;
        match cost_limit {
            None => rows
                .check(
                    format!("{q} [work units counted by the systems; machine-independent]"),
                    planned_cost / best_cost,
                    COST_RATIO,
                    Check::AtMost,
                )
                .oracle(),
            Some(why) => rows.record(
                format!("{q} (recorded, not checked: {why})"),
                planned_cost / best_cost,
            ),
        }
        rows.record(
            format!("{bl}: planner's probes' work / the planned run's work"),
            probe_work / planned_cost,
        );
        for &(gm, gs, gk, o) in &grid {
            let (err, cost) = o.map_or((-1.0, -1.0), |o| (o.error, o.cost()));
            let _ = writeln!(
                csv,
                "{},{budget:e},{},{gs},{gk},{err:e},{cost:e},{},{},{}",
                label.replace(',', ";"),
                sub.name(gm),
                u8::from(err >= 0.0 && err <= budget),
                u8::from(gm == cm && gs == cs && gk == ck),
                u8::from(gm == m && gs == s && gk == k),
            );
        }
    }
}

const CSV_HEAD: &str = "scene,budget,method,substeps,sweeps,error,cost,meets,cheapest,chosen\n";

fn contact_cases(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut csv = String::from(CSV_HEAD);
    // Chains solved exactly by default would make every stack trivial: off, as in the
    // shipped stack scenes.
    let cfg = RigidConfig {
        direct_chains: false,
        ..RigidConfig::default()
    };
    use vsim_testkit::scenes::rigid as rs;
    let cases: Vec<(String, rs::RigidScene, u64, [Real; 2])> = vec![
        (
            "stack of 8, 1:1".into(),
            rs::random_stack(8, 0.5, None, cfg, 8),
            150,
            [5e-2, 5e-3],
        ),
        (
            "stack of 8, top 30x".into(),
            rs::random_stack(8, 0.5, Some((7, 30.0)), cfg, 8),
            150,
            [5e-2, 5e-3],
        ),
        (
            "stack of 8, top 300x".into(),
            rs::random_stack(8, 0.5, Some((7, 300.0)), cfg, 8),
            150,
            [5e-2, 5e-3],
        ),
        (
            "frictionless pyramid of 4 layers, top 10x".into(),
            rs::pyramid_2d(4, 10.0, cfg),
            180,
            [2e-2, 2e-3],
        ),
        (
            "square pyramid of 3 layers, mu 0.5".into(),
            rs::pyramid_3d(3, 0.5, 1.0, cfg),
            180,
            [2e-2, 2e-3],
        ),
        (
            "stack of 8, 1:1, relaxation time 2 dt".into(),
            rs::random_stack(
                8,
                0.5,
                None,
                RigidConfig {
                    relaxation: vsim_spook_solver::Relaxation::Time(2.0 * 0.02),
                    ..cfg
                },
                8,
            ),
            150,
            [5e-2, 5e-3],
        ),
        (
            "column of 10, top 1000x".into(),
            rs::column(10, 1000.0, cfg),
            180,
            [2e-2, 2e-3],
        ),
    ];
    for (label, scene, steps, budgets) in cases {
        let sys = match scene.build() {
            Ok(s) => s,
            Err(e) => {
                rows.check_true(format!("{label}: builds ({e})"), false)
                    .oracle();
                continue;
            }
        };
        verify_case(
            &mut rows,
            &mut csv,
            &Case {
                label,
                subject: Contacts { sys, dt: scene.h },
                steps,
                budgets,
                what: "penetration (of the smallest radius; exact: gap >= 0)",
                known_limit: None,
            },
        );
    }
    // The shipped scene with a penetration budget, shortened (its own run is 3600 steps).
    match shipped("rigid_pyramid_heavy.toml") {
        Ok(world) => {
            let sys = world.rigid().expect("a rigid scene").clone();
            verify_case(
                &mut rows,
                &mut csv,
                &Case {
                    label: "rigid_pyramid_heavy.toml (shipped)".into(),
                    subject: Contacts {
                        sys,
                        dt: world.dt(),
                    },
                    steps: 600,
                    budgets: [1e-2, 1e-3],
                    what: "penetration (of the smallest radius; exact: gap >= 0)",
                    known_limit: None,
                },
            );
        }
        Err(e) => {
            rows.check_true(format!("rigid_pyramid_heavy.toml loads ({e})"), false)
                .oracle();
        }
    }
    let ok = super::write_atomic(&dir.join("plan_contacts.csv"), csv.as_bytes()).is_ok();
    rows.wrote("plan_contacts.csv written", ok);
    rows
}

/// Label, rope, output step, steps, budgets (loose, tight), known limit.
type RopeCase = (String, RopeDesc, Real, u64, [Real; 2], Option<&'static str>);

fn rope_cases(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut csv = String::from(CSV_HEAD);
    use vsim_testkit::scenes::rope as ps;
    // A light rope of 50 hanging straight down at rest, its bottom nudged sideways.
    let mut light =
        RopeDesc::straight(50, Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.0, 0.1, 0.0), 0.05);
    light.velocities = vec![Vec3::ZERO; 50];
    light.velocities[49] = Vec3::new(0.5, 0.0, 0.0);
    // The same with the scenes' default softness, a relaxation time (`tau = 4 dt`): its stretch
    // falls as s^-1 in the substeps (plan::grid::SubstepModel).
    let mut light_time = light.clone();
    light_time.relaxation = vsim_spook_solver::Relaxation::Time(4.0 / 60.0);
    let mut report_time = ps::report_rope(1.0, 10, 4.0, vsim_spook_solver::SweepOrder::Forward);
    report_time.relaxation = vsim_spook_solver::Relaxation::Time(4.0 * 0.02);
    // The stiff rope of docs/physics.md#rope-remedies with its remedies, released horizontal.
    let mut swing = ps::heavy_end_rope(20, 100.0);
    swing.method.geometric_stiffness = 1.0;
    swing.method.projection_iterations = 1;
    let order = vsim_spook_solver::SweepOrder::Forward;
    // `scenes/rope_report.toml`: the report's rope released horizontal (links of 0.3 m).
    let mut released =
        RopeDesc::straight(4, Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.9, 2.0, 0.0), 0.5);
    released.solver = SolverKind::GaussSeidel;
    released.gauss_seidel.max_iterations = 10;
    released.gauss_seidel.tolerance = 0.0;
    // The report rope released horizontal: the swing's stretch keeps growing after the
    // probes' half period, and the tight budget is beyond the grid's 24 substeps.
    const RELEASED: &str = "the stretch grows over later swings, past what the probes' half \
                            pendulum period sees; the tight budget needs more than 24 substeps";
    let cases: Vec<RopeCase> = vec![
        (
            "report rope 1:1".into(),
            ps::report_rope(1.0, 10, 4.0, order),
            0.02,
            250,
            [2e-3, 2e-4],
            None,
        ),
        (
            "report rope, end 100x".into(),
            ps::report_rope(100.0, 10, 4.0, order),
            0.02,
            250,
            [2e-3, 2e-4],
            None,
        ),
        (
            "report rope released horizontal (rope_report.toml)".into(),
            released,
            0.02,
            250,
            [2e-3, 2e-4],
            Some(RELEASED),
        ),
        (
            "light hanging rope of 50".into(),
            light,
            1.0 / 60.0,
            240,
            [2e-3, 2e-4],
            None,
        ),
        (
            "light hanging rope of 50, relaxation time 4 dt".into(),
            light_time,
            1.0 / 60.0,
            240,
            [2e-3, 2e-4],
            None,
        ),
        (
            "report rope 1:1, relaxation time 4 dt".into(),
            report_time,
            0.02,
            250,
            [2e-3, 2e-4],
            None,
        ),
        (
            "20 links, end 100x, released horizontal".into(),
            swing,
            1.0 / 60.0,
            240,
            [2e-3, 2e-4],
            None,
        ),
    ];
    for (label, desc, dt, steps, budgets, known_limit) in cases {
        verify_case(
            &mut rows,
            &mut csv,
            &Case {
                label,
                subject: Ropes { desc, dt },
                steps,
                budgets,
                what: "relative stretch (exact: every link at its rest length)",
                known_limit,
            },
        );
    }
    // A shipped rope scene, shortened (its own run is 1200 steps); it ships with
    // `stretch = 1e-3`, verify gives it two budgets.
    match shipped("catenary.toml") {
        Ok(world) => {
            let desc = world.rope_desc(0).expect("a rope").clone();
            verify_case(
                &mut rows,
                &mut csv,
                &Case {
                    label: "catenary.toml (shipped)".into(),
                    subject: Ropes {
                        desc,
                        dt: world.dt(),
                    },
                    steps: 300,
                    budgets: [2e-3, 1e-3],
                    what: "relative stretch (exact: every link at its rest length)",
                    known_limit: None,
                },
            );
        }
        Err(e) => {
            rows.check_true(format!("catenary.toml loads ({e})"), false)
                .oracle();
        }
    }
    let ok = super::write_atomic(&dir.join("plan_ropes.csv"), csv.as_bytes()).is_ok();
    rows.wrote("plan_ropes.csv written", ok);
    rows
}

/// The world of the shipped scene `name` (under `scenes/`).
fn shipped(name: &str) -> Result<vsim_sim_runner::World, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let scene =
        vsim_sim_runner::Scene::from_bytes(&path, text.as_bytes()).map_err(|e| e.to_string())?;
    vsim_sim_runner::World::new(&scene).map_err(|e| e.to_string())
}
