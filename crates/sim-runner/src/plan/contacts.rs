//! The planner of the rigid spheres' contacts: solver (projected Gauss–Seidel, the auto rule,
//! the direct island solve), Gauss–Seidel sweeps and substeps per output step from a
//! `penetration` budget (a fraction of the smallest radius).
//!
//! The search is [`super::grid::Search`]:
//! 1. **Error model.** A resting contact under SPOOK penetrates by what one solve leaves
//!    unresolved: gravity closes `g h^2` per step and the stabilisation gives back a fixed
//!    fraction `4 / (1 + 4 d_s)` of the gap per substep, so the steady penetration scales as
//!    `s^-2` in the substeps `s` with the relaxation counted in substeps and as `s^-1` with a
//!    relaxation time ([`super::grid::SubstepModel`], docs/physics.md#planner-relaxation;
//!    written `1/s^2` below for the first). A Gauss–Seidel solve
//!    stopped after `k` sweeps leaves a residual that, in the slowly converging regime of a
//!    loaded stack, falls at least as `1/k`, so projected Gauss–Seidel
//!    is predicted at `p(s, k) = p0 (k0 / k) / s^2` from a probe at `(1, k0)`. The direct
//!    method and the auto rule solve the normal rows of their direct islands exactly; their
//!    sweeps serve friction (and auto's iterative islands) and stay at [`PROBE_SWEEPS`]:
//!    `p(s) = p0 / s^2` (with one friction sweep a frictional pyramid under a 1000x top
//!    slides apart after the probes: 0.9 of a radius over 3600 steps).
//! 2. **Probe.** A method's first probe runs a clone of the system from its current state
//!    for `P` output steps (`N / 75`, at least [`MIN_PROBE_STEPS`]: a stack reaches its
//!    steady penetration within a few relaxation times) at one substep and `k0` sweeps; its
//!    largest penetration over the output steps is `p0`. A divergent probe rejects the method.
//! 3. **Cost.** Counted work ([`super::work`]) from one step of each solver at `k0` sweeps
//!    ([`counted_units`], or given by the caller): per substep `base` (bodies, contact rows
//!    built, the direct islands' factorisations and solves), per sweep `sweep` (the contact
//!    rows); a run costs `N s (base + k sweep)` work units ([`super::grid::run_cost`]), the
//!    same on every machine.
//! 4. **Choice and the monitored stop.** Best first ([`super::grid::Search`]): the pending
//!    probe whose setting's run is predicted cheapest runs next (a method's first probe at
//!    its lower bound, one substep and one sweep); a confirming probe at the setting
//!    predicted within the budget divided by [`super::grid::MARGIN`] moves up the grid
//!    (sweeps for an iterative method, substeps for the direct one) until the monitored
//!    penetration is within the target, then bisects down; planning ends when the cheapest
//!    pending probe costs the best confirmed choice. Sweeps thus stop on the monitored
//!    penetration, not a fixed count, and a solver whose lower bound costs more than the
//!    choice is never probed.
//!
//! Pile-ups later in a run than the probes see (spheres dropped from high up) are not
//! foreseen; the plan says what it saw.

use super::UnitCost;
use super::grid::{GridCandidate, MARGIN, Search, SubstepModel};
use crate::scene::Accuracy;
use std::time::Instant;
use vsim_math::Real;
use vsim_rigid::{ContactMethod, RigidSpheres};

/// The solvers the planner may choose, in probe order.
pub const METHODS: [ContactMethod; 3] = [
    ContactMethod::Pgs,
    ContactMethod::Auto,
    ContactMethod::Direct,
];

/// Shortest probe, output steps.
pub const MIN_PROBE_STEPS: u64 = 10;

/// A probe runs `1 / PROBE_FRACTION` of the run's output steps (at least [`MIN_PROBE_STEPS`]:
/// a stack reaches its steady penetration within a few relaxation times).
pub const PROBE_FRACTION: u64 = 75;

/// Sweeps of the first probe of each solver (and of a direct solve's friction sweeps).
pub const PROBE_SWEEPS: u32 = 5;

/// The plan of the rigid spheres' contacts.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactPlan {
    /// The budgets that apply.
    pub accuracy: Accuracy,
    /// The penetration budget, fraction of the smallest radius.
    pub budget: Option<Real>,
    /// Output steps of each probe.
    pub probe_steps: u64,
    /// Every solver considered (the error is the largest penetration, fraction of the
    /// smallest radius).
    pub candidates: Vec<GridCandidate<ContactMethod>>,
    /// What runs: solver, substeps, sweeps.
    pub chosen: (ContactMethod, u32, u32),
    /// Its penetration measured by the confirming probe, fraction of the smallest radius.
    pub predicted_penetration: Option<Real>,
    /// Its predicted cost, work units.
    pub predicted_work: Option<f64>,
    /// Confirmation probes run.
    pub confirmations: u32,
    /// Wall time of the planning, s.
    pub probe_seconds: f64,
    /// The probes' counted work, work units.
    pub probe_work: f64,
    /// Unit costs per solver (`base` per substep, `cg` per sweep), work units.
    pub units: Vec<(ContactMethod, UnitCost)>,
    /// Wall time of counting the unit costs, s (0 when the caller gave the units).
    pub calibration_seconds: f64,
    /// Notes (budgets not planned, fallbacks).
    pub notes: Vec<String>,
}

/// The name of a contact method as a scene writes it.
#[must_use]
pub fn method_name(m: ContactMethod) -> &'static str {
    match m {
        ContactMethod::Auto => "auto",
        ContactMethod::Direct => "direct",
        ContactMethod::PgsDirectChains => "pgs+direct_chains",
        _ => "pgs",
    }
}

/// `sys` with `method`, `substeps`, `sweeps` (the configuration's other fields kept).
///
/// # Errors
/// The system's refusal of the configuration.
pub fn configured(
    sys: &RigidSpheres,
    method: ContactMethod,
    substeps: u32,
    sweeps: u32,
) -> Result<RigidSpheres, vsim_rigid::RigidError> {
    let mut c = sys.clone();
    let mut cfg = *c.config();
    cfg.solver = method;
    cfg.substeps = substeps;
    cfg.iterations = sweeps;
    c.set_config(cfg)?;
    Ok(c)
}

/// The smallest radius of `sys`, m.
#[must_use]
pub fn min_radius(sys: &RigidSpheres) -> Real {
    sys.radii().iter().copied().fold(Real::INFINITY, Real::min)
}

/// A probe whose energy grows by more than this fraction of the system's energy scale
/// ([`RigidSpheres::energy_growth`]: the potential energy the spheres could release plus the
/// kinetic) counts as diverged. Contacts only dissipate, so a gain is the solver pumping
/// energy in: a projected Gauss–Seidel solve stopped after a few sweeps on a pyramid under a
/// 1000x heavier top collapses it and gains 5 % of the scale within 48 steps, then trips the
/// run's divergence check (growth 1) at step 534, while the exact solve stays within 1e-6.
/// At 1 % it is a hundredth of that check's limit.
pub const PROBE_ENERGY_GROWTH: Real = 0.01;

/// Runs `sys` for `steps` output steps of `dt`: the largest penetration over the output steps
/// (fraction of the smallest radius), or `None` when it diverged or its energy grew by more
/// than [`PROBE_ENERGY_GROWTH`] of its scale. Stops early once the penetration exceeds
/// `stop_above` (a confirming probe that already missed its target).
#[must_use]
pub fn max_penetration(
    mut sys: RigidSpheres,
    dt: Real,
    steps: u64,
    stop_above: Real,
) -> Option<Real> {
    let r = min_radius(&sys);
    let mut p: Real = 0.0;
    for _ in 0..steps {
        let s = sys.step(dt).ok()?;
        let growth = sys.energy_growth();
        // NaN (a non-finite energy) counts as a gain too.
        if growth.is_nan() || growth > PROBE_ENERGY_GROWTH {
            return None;
        }
        p = p.max(s.max_penetration / r);
        if p > stop_above {
            break;
        }
    }
    Some(p)
}

/// The unit costs of every method of [`METHODS`] from `sys`'s state, in counted work
/// ([`counted`] at [`PROBE_SWEEPS`]); a method that cannot step is left out.
#[must_use]
pub fn counted_units(sys: &RigidSpheres, dt: Real) -> Vec<(ContactMethod, UnitCost)> {
    METHODS
        .iter()
        .filter_map(|&m| counted(sys, m, dt, PROBE_SWEEPS).map(|u| (m, u)))
        .collect()
}

/// Steps of a count ([`counted`]): the last is counted, so that a direct island's symbolic
/// analysis and first factorisation, which later steps of an unchanged pattern reuse, are
/// not charged to every step.
pub const COUNT_STEPS: u32 = 2;

/// Unit costs of `method` in counted work ([`super::work::rigid_step`]) from the last of
/// [`COUNT_STEPS`] steps of `sys`'s current state at one substep and `k0` sweeps: per substep
/// its bodies, contact rows built and direct factors' work; per sweep its contact rows.
#[must_use]
pub fn counted(sys: &RigidSpheres, method: ContactMethod, dt: Real, k0: u32) -> Option<UnitCost> {
    let mut c = configured(sys, method, 1, k0).ok()?;
    let mut st = c.step(dt).ok()?;
    for _ in 1..COUNT_STEPS {
        st = c.step(dt).ok()?;
    }
    let swept = super::work::rigid_step(
        &vsim_rigid::contact::StepStats {
            iterations: 0,
            ..st
        },
        sys.radii().len(),
        1,
    );
    Some(UnitCost {
        base: swept,
        cg: st.contacts as f64 * super::work::ROW_SWEPT,
    })
}

/// Plans the rigid spheres for `total` output steps of `dt` under `accuracy` (without a
/// penetration budget they run as configured). `units`: the unit costs to price counted work
/// with (counted once by the caller); `None` counts them here ([`counted_units`]).
#[must_use]
pub fn plan(
    sys: &RigidSpheres,
    accuracy: Accuracy,
    dt: Real,
    total: u64,
    units: Option<&[(ContactMethod, UnitCost)]>,
) -> ContactPlan {
    let t0 = Instant::now();
    let cfg = *sys.config();
    let mut out = ContactPlan {
        accuracy,
        budget: None,
        probe_steps: 0,
        candidates: Vec::new(),
        chosen: (cfg.solver, cfg.substeps, cfg.iterations),
        predicted_penetration: None,
        predicted_work: None,
        confirmations: 0,
        probe_seconds: 0.0,
        probe_work: 0.0,
        units: Vec::new(),
        calibration_seconds: 0.0,
        notes: Vec::new(),
    };
    out.notes = super::unplanned_notes(&accuracy, "penetration", "for the rigid spheres");
    let Some(budget) = accuracy.penetration else {
        out.notes
            .push("no penetration budget: runs as configured".into());
        out.probe_seconds = t0.elapsed().as_secs_f64();
        return out;
    };
    out.budget = Some(budget);
    let steps = total
        .div_ceil(PROBE_FRACTION)
        .max(MIN_PROBE_STEPS)
        .min(total.max(1));
    out.probe_steps = steps;
    let k0 = PROBE_SWEEPS;
    let target = budget / MARGIN;
    // The first probe at (1, k0) runs whole (its error scales the prediction); a confirming
    // probe stops once it misses the target.
    let probe = |m: ContactMethod, s: u32, k: u32| {
        let stop = if (s, k) == (1, k0) {
            Real::INFINITY
        } else {
            target
        };
        max_penetration(configured(sys, m, s, k).ok()?, dt, steps, stop)
    };
    let t_cal = Instant::now();
    let owned;
    let units = match units {
        Some(u) => u,
        None => {
            owned = counted_units(sys, dt);
            &owned[..]
        }
    };
    out.calibration_seconds = t_cal.elapsed().as_secs_f64();
    let iterative = |m: ContactMethod| m == ContactMethod::Pgs;
    let g = Search {
        methods: &METHODS,
        iterative: &iterative,
        k0,
        probe_steps: steps,
        total,
        target,
        probe: &probe,
        units,
        model: SubstepModel::new(cfg.relaxation, dt),
    }
    .run();

    out.candidates = g.candidates;
    out.units = g.units;
    out.confirmations = g.confirmations;
    out.probe_work = g.probe_work;
    match g.chosen {
        Some(c) => {
            out.chosen = c;
            out.predicted_penetration = g.measured;
            out.predicted_work = g.work;
        }
        None => out.notes.push(format!(
            "no solver on the grid met the penetration budget of {budget:.3e} in its probes; runs as configured"
        )),
    }
    out.probe_seconds = t0.elapsed().as_secs_f64();
    out
}
