//! The planner of a rope: its linear solver (projected Gauss–Seidel with a sweep cap, or the
//! direct `L D Lᵀ` of the chain, which on a chain or tree has no fill-in), the sweeps and the
//! substeps per output step, from a `stretch` budget (the largest relative link violation
//! `|l - l0| / l0` after any output step).
//!
//! The search is [`super::grid::Search`] (best first, priced by counted work at unit costs
//! counted once per plan, [`counted_units`], or given by the caller): a first probe per
//! solver from the rope's current state at one substep and [`PROBE_SWEEPS`] sweeps over
//! [`probe_steps`] output steps (`N / 75`, at least [`MIN_PROBE_STEPS`] and half the rope's
//! pendulum period), the violation predicted by [`super::grid::SubstepModel`] in the substeps (`s^-2` for a
//! relaxation counted in substeps, `s^-1` for a time) and `1/k` in the sweeps
//! for Gauss–Seidel (the direct solve's stretch depends on the substeps only), the cheapest
//! predicted setting confirmed by probes at its own settings, moving up the grid while the
//! monitored stretch is over the target (budget / [`super::grid::MARGIN`]).
//! Gauss–Seidel also stops on its own residual tolerance (the scene's) below the cap.
//! Unit costs are counted work ([`super::work::rope_step`]): the same on every machine. The rope's remedies
//! (projection, geometric stiffness, implicit steps) are kept as the scene sets them.

use super::UnitCost;
use super::grid::{GridCandidate, MARGIN, Search, SubstepModel};
use crate::scene::Accuracy;
use std::time::Instant;
use vsim_math::Real;
use vsim_spook_solver::{Rope, RopeDesc, SolverKind};

/// The solvers the planner may choose, in probe order.
pub const METHODS: [SolverKind; 2] = [SolverKind::GaussSeidel, SolverKind::Direct];

/// Shortest probe, output steps.
pub const MIN_PROBE_STEPS: u64 = 10;

/// A probe runs `1 / PROBE_FRACTION` of the run's output steps (at least [`MIN_PROBE_STEPS`]
/// and, for a released rope, half its swing).
pub const PROBE_FRACTION: u64 = 75;

/// Sweeps of each solver's first probe.
pub const PROBE_SWEEPS: u32 = 5;

/// The name of a rope solver as a scene writes it.
#[must_use]
pub fn solver_name(k: SolverKind) -> &'static str {
    match k {
        SolverKind::GaussSeidel => "gauss_seidel",
        SolverKind::Direct => "direct",
        SolverKind::Auto => "auto",
    }
}

/// The plan of one rope.
#[derive(Clone, Debug, PartialEq)]
pub struct RopePlan {
    /// Index of the rope in the scene.
    pub index: usize,
    /// The budgets that apply.
    pub accuracy: Accuracy,
    /// The stretch budget (relative).
    pub budget: Option<Real>,
    /// Output steps of each probe.
    pub probe_steps: u64,
    /// Every solver considered (the error is the largest relative stretch).
    pub candidates: Vec<GridCandidate<SolverKind>>,
    /// What runs: solver, substeps, sweep cap.
    pub chosen: (SolverKind, u32, u32),
    /// The stretch the confirming probe measured.
    pub predicted_stretch: Option<Real>,
    /// Predicted cost, work units.
    pub predicted_work: Option<f64>,
    /// Confirmation probes run.
    pub confirmations: u32,
    /// Wall time of the planning, s.
    pub probe_seconds: f64,
    /// The probes' counted work, work units.
    pub probe_work: f64,
    /// Unit costs per solver (`base` per substep, `cg` per sweep), work units.
    pub units: Vec<(SolverKind, UnitCost)>,
    /// Wall time of counting the unit costs, s (0 when the caller gave the units).
    pub calibration_seconds: f64,
    /// Notes.
    pub notes: Vec<String>,
}

/// `desc` (the rope as the scene describes it) at `rope`'s current state, with `solver`,
/// `substeps` and the sweep cap `sweeps`.
#[must_use]
pub fn desc_at(
    rope: &Rope,
    desc: &RopeDesc,
    solver: SolverKind,
    substeps: u32,
    sweeps: u32,
) -> RopeDesc {
    let mut d = desc.clone();
    d.positions = rope.positions().to_vec();
    d.velocities = rope.velocities().to_vec();
    d.rest_lengths = rope.rest_lengths().to_vec();
    d.solver = solver;
    d.method.substeps = substeps;
    // The plan's substeps are exact: the rope's own substep rule (docs/physics.md#rope-substep-rule)
    // would add substeps behind the plan's cost model.
    d.method.max_auto_substeps = 0;
    d.gauss_seidel.max_iterations = sweeps;
    d
}

/// Output steps of a probe: `N / 40`, at least [`MIN_PROBE_STEPS`], and, for a rope released
/// off its hanging shape ([`released`]), at least half the period `pi sqrt(L / g)` of its
/// slowest swing as a pendulum of its length `L` (it reaches its largest tension, at the
/// bottom of the swing, within it; a shorter probe missed the report rope's peak by a factor
/// of 20); at most the run.
#[must_use]
pub fn probe_steps(rope: &Rope, desc: &RopeDesc, dt: Real, total: u64) -> u64 {
    let length: Real = rope.rest_lengths().iter().sum();
    let g = desc.gravity.length();
    let swing = if g > 0.0 && released(rope, desc) {
        (std::f64::consts::PI * (length / g).sqrt() / dt).ceil()
    } else {
        0.0
    };
    // `as` saturates; a non-finite `swing` (no gravity) is 0 here.
    let swing = if swing.is_finite() { swing as u64 } else { 0 };
    total
        .div_ceil(PROBE_FRACTION)
        .max(MIN_PROBE_STEPS)
        .max(swing)
        .min(total.max(1))
}

/// Whether `rope`, pinned at one particle, is more than a tenth of its length away from
/// hanging straight down from that pin (particle `i` at the pin plus `g/|g|` times its arc
/// length from the pin): then it swings. An unpinned or doubly pinned rope is not a
/// pendulum: `false`.
#[must_use]
pub fn released(rope: &Rope, desc: &RopeDesc) -> bool {
    let [pin] = desc.pinned[..] else {
        return false;
    };
    let down = desc.gravity.normalize_or_zero();
    let x = rope.positions();
    let rest = rope.rest_lengths();
    let length: Real = rest.iter().sum();
    let Some(&top) = x.get(pin) else {
        return false;
    };
    let mut arc = vec![0.0; x.len()];
    for i in 1..x.len() {
        arc[i] = arc[i - 1] + rest[i - 1];
    }
    x.iter()
        .zip(&arc)
        .any(|(xi, a)| (*xi - (top + down * (a - arc[pin]).abs())).length() > 0.1 * length)
}

/// Runs a rope built from `desc` for `steps` output steps of `dt`: the largest relative
/// stretch after any output step, `None` when it diverged or was refused. Stops early once
/// the stretch exceeds `stop_above` (a confirming probe that already missed its target).
#[must_use]
pub fn max_stretch(desc: &RopeDesc, dt: Real, steps: u64, stop_above: Real) -> Option<Real> {
    let mut r = desc.build().ok()?;
    let mut p: Real = 0.0;
    for _ in 0..steps {
        let s = r.step(dt).ok()?;
        p = p.max(s.max_rel_violation);
        if p > stop_above {
            break;
        }
    }
    Some(p)
}

/// The unit costs of every solver of [`METHODS`] for `rope` as `desc` configures it, in
/// counted work ([`counted`]).
#[must_use]
pub fn counted_units(rope: &Rope, desc: &RopeDesc) -> Vec<(SolverKind, UnitCost)> {
    METHODS
        .iter()
        .map(|&k| (k, counted(rope, desc, k)))
        .collect()
}

/// Unit costs of `solver` in counted work ([`super::work::rope_step`]): per substep the
/// particles and link rows, the direct solve of the chain, and `desc`'s projection
/// iterations (each one more solve); per Gauss–Seidel sweep the link rows.
#[must_use]
pub fn counted(rope: &Rope, desc: &RopeDesc, solver: SolverKind) -> UnitCost {
    let (n, l) = super::work::rope_size(rope);
    let direct = solver == SolverKind::Direct;
    let one = vsim_spook_solver::rope::StepStats {
        iterations: 0,
        residual: 0.0,
        stop: vsim_spook_solver::StopReason::Direct,
        newton_iterations: desc.method.projection_iterations,
        max_rel_violation: 0.0,
        kinetic_energy: 0.0,
        stabilisation_limited: 0,
        substeps: 1,
        phases: vsim_math::PhaseTimes::default(),
    };
    UnitCost {
        base: super::work::rope_step(&one, n, l, direct),
        cg: if direct {
            0.0
        } else {
            l as f64 * super::work::ROW_SWEPT
        },
    }
}

/// Plans rope `index` (built as `rope` from the scene's `desc`) for `total` output steps of
/// `dt` under `accuracy`. `units`: the unit costs to price counted work with (counted once by
/// the caller); `None` counts them here ([`counted_units`]).
#[must_use]
pub fn plan(
    index: usize,
    rope: &Rope,
    desc: &RopeDesc,
    accuracy: Accuracy,
    dt: Real,
    total: u64,
    units: Option<&[(SolverKind, UnitCost)]>,
) -> RopePlan {
    let t0 = Instant::now();
    let mut out = RopePlan {
        index,
        accuracy,
        budget: None,
        probe_steps: 0,
        candidates: Vec::new(),
        chosen: (
            rope.solver_kind(),
            rope.method().substeps,
            desc.gauss_seidel.max_iterations,
        ),
        predicted_stretch: None,
        predicted_work: None,
        confirmations: 0,
        probe_seconds: 0.0,
        probe_work: 0.0,
        units: Vec::new(),
        calibration_seconds: 0.0,
        notes: Vec::new(),
    };
    out.notes = super::unplanned_notes(&accuracy, "stretch", "for a rope");
    let Some(budget) = accuracy.stretch else {
        out.notes
            .push("no stretch budget: runs as configured".into());
        out.probe_seconds = t0.elapsed().as_secs_f64();
        return out;
    };
    out.budget = Some(budget);
    let steps = probe_steps(rope, desc, dt, total);
    out.probe_steps = steps;
    let target = budget / MARGIN;
    // The first probe at (1, k0) runs whole (its error scales the prediction); a confirming
    // probe stops once it misses the target.
    let probe = |k: SolverKind, s: u32, sweeps: u32| {
        let stop = if (s, sweeps) == (1, PROBE_SWEEPS) {
            Real::INFINITY
        } else {
            target
        };
        max_stretch(&desc_at(rope, desc, k, s, sweeps), dt, steps, stop)
    };
    let t_cal = Instant::now();
    let owned;
    let units = match units {
        Some(u) => u,
        None => {
            owned = counted_units(rope, desc);
            &owned[..]
        }
    };
    out.calibration_seconds = t_cal.elapsed().as_secs_f64();
    let iterative = |k: SolverKind| k == SolverKind::GaussSeidel;
    let g = Search {
        methods: &METHODS,
        iterative: &iterative,
        k0: PROBE_SWEEPS,
        probe_steps: steps,
        total,
        target,
        probe: &probe,
        units,
        model: SubstepModel::new(desc.relaxation, dt),
    }
    .run();

    out.candidates = g.candidates;
    out.units = g.units;
    out.confirmations = g.confirmations;
    out.probe_work = g.probe_work;
    match g.chosen {
        Some(c) => {
            out.chosen = c;
            out.predicted_stretch = g.measured;
            out.predicted_work = g.work;
        }
        None => out.notes.push(format!(
            "no solver on the grid met the stretch budget of {budget:.3e} in its probes; runs as configured"
        )),
    }
    out.probe_seconds = t0.elapsed().as_secs_f64();
    out
}
