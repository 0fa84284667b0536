//! The planner of a mass–spring system (the cloth, the general `[springs]`): integrator and
//! substeps per output step from a position budget.
//!
//! 1. **Stability, from the stiffness and the horizon.** `w_max` is estimated by power iteration on
//!    `M^-1 K` (the axial stiffness at the current positions, [`power_iteration_omega_max`]),
//!    raised by [`OMEGA_MARGIN`] because the Rayleigh quotient converges from below, and
//!    capped by the Gershgorin bound ([`gershgorin_omega_max`]), which holds always. Each
//!    method's growth rate of its fastest mode at step `h` (`r` the smallest damping rate
//!    `c/m` over the free particles, the worst case) gives the fewest substeps `s0` at which
//!    that mode grows by at most [`GROWTH_LIMIT`] (10 %) over the whole run (explicit Euler, unstable
//!    at every step undamped, may serve a short run at a small step).
//! 2. **Error, by step doubling.** From the scene's state a probe runs the first `P` output
//!    steps (`N / 200`, at least 2) twice, with `s0` and `2 s0` substeps, in lockstep. For a
//!    method of order `p` the difference `d_k` of the two at output step `k` estimates the
//!    error of the `s0` run as `e_k = d_k 2^p / (2^p - 1)` (Richardson). The global error of a
//!    stable, non-expansive flow is at most the sum of the local errors, so it grows at most
//!    linearly in time: `e(s0) = max_k e_k · N / P` over the run's `N` output steps, and
//!    `e(s) = e(s0) (s0 / s)^p` for other substeps. (Pessimistic where the motion settles, as a
//!    cloth coming to rest; wrong where the flow is expansive, which the verification would
//!    show.)
//! 3. **Cost, from counted work** ([`super::work::spring_substep`], [`counted_units`]). A
//!    substep costs `base` work units (the particles and a force pass over the springs; the
//!    force + Jacobian pass for the implicit method) plus `I(h) cg` (CG iterations, implicit
//!    only: a stiffness product each). `I(h)` per substep is a power law through the two probe
//!    points. The predicted cost of a run is `N s (base + I(dt/s) cg)`, the same on every
//!    machine ([`calibrate`] still times unit costs in seconds, for comparisons of speed).
//! 4. **Choice.** The cheapest (method, substeps) on the grid with `s >= s0` and
//!    `e(s) <= budget` (a cost within [`TIE`] of a method earlier in [`METHODS`] is a tie,
//!    won by the earlier). Methods are probed in [`METHODS`] order; a method whose cost at its
//!    stability limit (at least one force pass per substep, at the cheapest substep measured)
//!    already exceeds the best found is rejected without a probe.
//!
//! A new integrator is one more [`MethodSpec`] in [`METHODS`]. Velocity Verlet and BDF2
//! (order 2, in `vsim-springs` since this planner was written) are not in it yet: added, the
//! probe under-predicted Verlet's error on the undamped spring pendulum (free fall is exact
//! for Verlet, so a short probe from rest sees almost none of it) and the tight budget of
//! `cargo xtask verify --only plan/` was missed (1.13e-3 m against 1e-3 m); the error model
//! needs a probe that sees the oscillation first.

use super::{Candidate, Rejection, SpringPlan, UnitCost};
use crate::scene::Accuracy;
use std::time::Instant;
use vsim_math::{Real, Vec3};
use vsim_springs::stability::{
    explicit_euler_growth_rate, gershgorin_omega_max, power_iteration_omega_max,
    symplectic_euler_max_omega,
};
use vsim_springs::{Integrator, SpringSystem};

/// One integrator the planner may choose, with what it needs to know about it.
#[derive(Clone, Copy, Debug)]
pub struct MethodSpec {
    /// The integrator.
    pub integrator: Integrator,
    /// Its order of accuracy `p` (global error `O(h^p)`).
    pub order: i32,
    /// The amplitude growth rate per unit time, 1/s, of its fastest mode (frequency `w`,
    /// damping rate `r`) at step `h`: `<= 0` where stable, `Real::INFINITY` where a mode grows
    /// without bound within a few steps.
    pub growth_rate: fn(h: Real, omega: Real, damping_rate: Real) -> Real,
}

/// Explicit Euler: `ln(1 - h r + h^2 w^2) / (2 h)` (see `vsim_springs::stability`), which
/// increases with `w`, so the fastest mode grows fastest.
fn explicit_growth(h: Real, omega: Real, r: Real) -> Real {
    explicit_euler_growth_rate(h, omega, r)
}

/// Symplectic Euler: stable while `h w < 2 sqrt(1 - h r/2)`; past it a mode grows by a factor
/// of more than one per step (unbounded for the planner's purpose).
fn symplectic_growth(h: Real, omega: Real, r: Real) -> Real {
    if omega < symplectic_euler_max_omega(h, r) {
        0.0
    } else {
        Real::INFINITY
    }
}

/// Unconditionally stable.
fn unconditional(_: Real, _: Real, _: Real) -> Real {
    0.0
}

/// The method grid, in probe order (cheap per step first).
pub const METHODS: [MethodSpec; 3] = [
    MethodSpec {
        integrator: Integrator::SymplecticEuler,
        order: 1,
        growth_rate: symplectic_growth,
    },
    MethodSpec {
        integrator: Integrator::ExplicitEuler,
        order: 1,
        growth_rate: explicit_growth,
    },
    MethodSpec {
        integrator: Integrator::ImplicitEuler,
        order: 1,
        growth_rate: unconditional,
    },
];

/// Predicted costs within this fraction of each other count as a tie, won by the method first
/// in [`METHODS`] (so that timing noise between methods of equal work, such as the two
/// explicit ones, does not flip the plan).
pub const TIE: f64 = 0.05;

/// A linearly unstable mode may grow by at most this factor over the whole run: a method
/// whose fastest mode grows more at some substeps is not considered there (explicit Euler is
/// unstable at every step without damping, yet accurate over a short run at a small step).
/// At 1.1 the exponential growth `e^{sigma t}` stays within 5 % of the linear growth the
/// error model assumes (`e^x - 1 <= 1.05 x` for `x <= ln 1.1`).
pub const GROWTH_LIMIT: Real = 1.1;

/// Substeps per output step the planner may choose: `{4, 5, 6, 8} × 2^k` above 3, so that
/// neighbours differ by at most 4/3 (a choice one grid point too fine costs at most that much
/// more).
pub const SUBSTEPS: [u32; 28] = [
    1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 192, 256, 320, 384,
    512, 640, 768, 1024,
];

/// The power iteration's estimate of `w_max` is raised by this factor (it converges from
/// below), then capped by the Gershgorin bound.
pub const OMEGA_MARGIN: Real = 1.1;

/// Power iterations for `w_max`.
pub const POWER_ITERATIONS: u32 = 100;

/// What the probe of one method measured.
#[derive(Clone, Copy, Debug)]
pub struct Probe {
    /// Substeps of the coarse run (`s0`; the fine run has `2 s0`).
    pub substeps: u32,
    /// Output steps probed.
    pub steps: u64,
    /// Richardson estimate of the coarse run's error at the end of the probe, m.
    pub error: Real,
    /// CG iterations per substep, coarse and fine run.
    pub cg_per_substep: [Real; 2],
    /// Wall time of the probe, s.
    pub seconds: f64,
}

/// The size of a system: the diagonal of its bounding box, m.
fn size(sys: &SpringSystem) -> Real {
    let mut lo = Vec3::splat(Real::INFINITY);
    let mut hi = Vec3::splat(Real::NEG_INFINITY);
    for &p in sys.positions() {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    if sys.positions().is_empty() {
        0.0
    } else {
        (hi - lo).length()
    }
}

/// The smallest damping rate `c/m` over the free particles (explicit Euler's worst case).
fn damping_rate(sys: &SpringSystem) -> Real {
    let c = sys.config().damping;
    let mut r = Real::INFINITY;
    for (i, &m) in sys.masses().iter().enumerate() {
        if sys.is_pinned(i) == Some(false) {
            r = r.min(c / m);
        }
    }
    if r.is_finite() { r } else { 0.0 }
}

/// Unit costs from two timings `(seconds, CG iterations)` per substep at different step
/// sizes: an explicit method's `base` is the faster; the implicit one's `base` and `cg` solve
/// `t = base + iterations cg` for both. When the two iteration counts are too close to
/// separate the parts (or noise makes a part negative), the whole substep is charged per
/// iteration-plus-one.
#[must_use]
pub fn unit_cost(timings: [(f64, f64); 2]) -> UnitCost {
    let [(t1, i1), (t2, i2)] = timings;
    if i1 == 0.0 && i2 == 0.0 {
        return UnitCost {
            base: t1.min(t2),
            cg: 0.0,
        };
    }
    let ((ta, ia), (tb, ib)) = if i1 >= i2 {
        ((t1, i1), (t2, i2))
    } else {
        ((t2, i2), (t1, i1))
    };
    if ia - ib >= 1.0 && ta > tb {
        let cg = (ta - tb) / (ia - ib);
        let base = tb - ib * cg;
        if base > 0.0 {
            return UnitCost { base, cg };
        }
    }
    let per = (ta / (ia + 1.0)).min(tb / (ib + 1.0));
    UnitCost { base: per, cg: per }
}

/// Repeats of each calibration timing (the fastest kept: the minimum is the least disturbed
/// by other load).
pub const CALIBRATION_REPEATS: u32 = 5;

/// Substeps per calibration timing.
pub const CALIBRATION_SUBSTEPS: u32 = 4;

/// The fastest of [`CALIBRATION_REPEATS`] timings of [`CALIBRATION_SUBSTEPS`] substeps of `h`
/// from `sys`'s state with `integrator`: (seconds, CG iterations) per substep.
fn time_substeps(sys: &SpringSystem, integrator: Integrator, h: Real) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    let mut c = sys.clone();
    c.set_integrator(integrator);
    for _ in 0..CALIBRATION_REPEATS {
        let mut iters = 0u64;
        let t0 = Instant::now();
        for _ in 0..CALIBRATION_SUBSTEPS {
            match c.step(h) {
                Ok(s) => iters += u64::from(s.cg_iterations),
                Err(_) => break,
            }
        }
        let t = t0.elapsed().as_secs_f64() / f64::from(CALIBRATION_SUBSTEPS);
        if t < best.0 {
            best = (t, iters as f64 / f64::from(CALIBRATION_SUBSTEPS));
        }
    }
    best
}

/// A timed calibration of every method of [`METHODS`] from `sys`'s state, seconds per substep
/// and per CG iteration on this machine (for readings of speed; the planner chooses by counted
/// work, [`counted_units`]): timings at `dt` and `dt / 16`.
#[must_use]
pub fn calibrate(sys: &SpringSystem, dt: Real) -> Vec<(Integrator, UnitCost)> {
    METHODS
        .iter()
        .map(|spec| {
            let a = time_substeps(sys, spec.integrator, dt);
            let b = time_substeps(sys, spec.integrator, dt / 16.0);
            (spec.integrator, unit_cost([a, b]))
        })
        .collect()
}

/// The unit costs of every method of [`METHODS`] for `sys` in counted work
/// ([`super::work::spring_substep`]): per substep its particles and springs (the implicit
/// method's Jacobian assembly included), per CG iteration one stiffness product.
#[must_use]
pub fn counted_units(sys: &SpringSystem) -> Vec<(Integrator, UnitCost)> {
    let (p, s) = (sys.positions().len(), sys.springs().len());
    METHODS
        .iter()
        .map(|spec| {
            let (base, cg) = super::work::spring_substep(p, s, spec.integrator.is_implicit());
            (spec.integrator, UnitCost { base, cg })
        })
        .collect()
}

/// The unit cost of `integrator` in `units` (zero when absent).
#[must_use]
pub fn unit_of(units: &[(Integrator, UnitCost)], integrator: Integrator) -> UnitCost {
    units
        .iter()
        .find(|(i, _)| *i == integrator)
        .map_or(UnitCost::default(), |(_, u)| *u)
}

/// Runs the probe of `spec` at `s0` and `2 s0` substeps for `steps` output steps of `dt`.
/// `None` when either run diverged.
fn probe(sys: &SpringSystem, spec: &MethodSpec, s0: u32, dt: Real, steps: u64) -> Option<Probe> {
    let mut runs = [sys.clone(), sys.clone()];
    let subs = [s0, 2 * s0];
    for r in &mut runs {
        r.set_integrator(spec.integrator);
    }
    let mut seconds = [0.0f64; 2];
    let mut cg = [0u64; 2];
    let mut error: Real = 0.0;
    let richardson = {
        let f = Real::powi(2.0, spec.order);
        f / (f - 1.0)
    };
    for _ in 0..steps {
        for j in 0..2 {
            let h = dt / Real::from(subs[j]);
            let t0 = Instant::now();
            let mut iters = 0u64;
            for _ in 0..subs[j] {
                let s = runs[j].step(h).ok()?;
                iters += u64::from(s.cg_iterations);
            }
            let t = t0.elapsed().as_secs_f64();
            seconds[j] += t;
            cg[j] += iters;
        }
        let mut d: Real = 0.0;
        for (a, b) in runs[0].positions().iter().zip(runs[1].positions()) {
            d = d.max((*a - *b).length());
        }
        error = error.max(d * richardson);
    }
    let n = [
        steps as f64 * f64::from(subs[0]),
        steps as f64 * f64::from(subs[1]),
    ];
    let i = [cg[0] as f64, cg[1] as f64];
    Some(Probe {
        substeps: s0,
        steps,
        error,
        cg_per_substep: [i[0] / n[0], i[1] / n[1]],
        seconds: seconds[0] + seconds[1],
    })
}

impl Probe {
    /// The probe's counted work (substeps and CG iterations of both runs) priced at `unit`, s.
    #[must_use]
    pub fn work(&self, unit: UnitCost) -> f64 {
        let n = self.steps as f64 * f64::from(self.substeps);
        let [a, b] = self.cg_per_substep;
        unit.base * 3.0 * n + unit.cg * (a * n + b * 2.0 * n)
    }

    /// Predicted error of a run of `total` output steps at `s` substeps, m.
    #[must_use]
    pub fn predicted_error(&self, order: i32, s: u32, total: u64) -> Real {
        let horizon = (total as Real / self.steps as Real).max(1.0);
        let e0 = self.error * horizon;
        e0 * (Real::from(self.substeps) / Real::from(s)).powi(order)
    }

    /// Predicted CG iterations per substep at `s` substeps (a power law through the two probe
    /// points; 0 for the explicit methods).
    #[must_use]
    pub fn cg_per_substep(&self, s: u32) -> Real {
        let [a, b] = self.cg_per_substep;
        if !(a > 0.0 && b > 0.0) {
            return a.max(b);
        }
        let slope = (a / b).log2().max(0.0);
        (a * (Real::from(self.substeps) / Real::from(s)).powf(slope)).max(1.0)
    }
}

/// Plans the spring system `name` for a run of `total` output steps of `dt` under `accuracy`.
/// `configured` is what the scene wrote (kept when there is no position budget). `units`:
/// unit costs to price counted work with; `None` counts them ([`counted_units`]).
#[must_use]
pub fn plan(
    name: &'static str,
    sys: &SpringSystem,
    accuracy: Accuracy,
    dt: Real,
    total: u64,
    configured: (Integrator, u32),
    units: Option<&[(Integrator, UnitCost)]>,
) -> SpringPlan {
    let t0 = Instant::now();
    let owned;
    let units = match units {
        Some(u) => u,
        None => {
            owned = counted_units(sys);
            &owned[..]
        }
    };
    let size = size(sys);
    let mut out = SpringPlan {
        system: name,
        accuracy,
        size,
        budget: None,
        omega_power: 0.0,
        omega_gershgorin: 0.0,
        omega_used: 0.0,
        damping_rate: 0.0,
        probe_steps: 0,
        candidates: Vec::new(),
        chosen: configured,
        predicted_error: None,
        predicted_work: None,
        probe_seconds: 0.0,
        probe_work: 0.0,
        units: Vec::new(),
        notes: Vec::new(),
    };
    out.notes = super::unplanned_notes(&accuracy, "position", "for a spring system yet");
    let Some(budget) = accuracy.position.map(|p| p.metres(size)) else {
        out.notes
            .push("no position budget: runs as configured".into());
        out.probe_seconds = t0.elapsed().as_secs_f64();
        return out;
    };
    out.budget = Some(budget);
    let power = power_iteration_omega_max(sys, POWER_ITERATIONS, 0x5eed);
    let gersh = gershgorin_omega_max(sys);
    let omega = (power * OMEGA_MARGIN).min(gersh);
    let r = damping_rate(sys);
    out.omega_power = power;
    out.omega_gershgorin = gersh;
    out.omega_used = omega;
    out.damping_rate = r;
    let probe_steps = (total.div_ceil(200)).clamp(2, total.max(2));
    out.probe_steps = probe_steps;
    let mut best: Option<(f64, Integrator, u32, Real)> = None;
    // The cheapest substep measured so far: every method's substep does at least one force
    // pass, so it bounds the cost of a method not yet probed from below.
    let mut base_lower: f64 = 0.0;
    for spec in &METHODS {
        let duration = total as Real * dt;
        let growth = |s: u32| (spec.growth_rate)(dt / Real::from(s), omega, r) * duration;
        let s0 = SUBSTEPS
            .iter()
            .copied()
            .find(|&s| growth(s) <= GROWTH_LIMIT.ln());
        let Some(s0) = s0 else {
            let most = SUBSTEPS[SUBSTEPS.len() - 1];
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: None,
                predicted_error: None,
                predicted_work: None,
                rejection: Some(Rejection::Unstable {
                    substeps: most,
                    growth: growth(most).exp(),
                }),
            });
            continue;
        };
        let lower = total as f64 * f64::from(s0) * base_lower;
        if let Some((c, ..)) = best
            && lower >= c
        {
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: Some(s0),
                predicted_error: None,
                predicted_work: Some(lower),
                rejection: Some(Rejection::CostlierAtLimit),
            });
            continue;
        }
        let Some(p) = probe(sys, spec, s0, dt, probe_steps) else {
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: Some(s0),
                predicted_error: None,
                predicted_work: None,
                rejection: Some(Rejection::ProbeDiverged),
            });
            continue;
        };
        let unit = unit_of(units, spec.integrator);
        out.probe_work += p.work(unit);
        out.units.push((spec.integrator, unit));
        if base_lower == 0.0 || unit.base < base_lower {
            base_lower = unit.base;
        }
        let cost =
            |s: u32| total as f64 * f64::from(s) * (unit.base + p.cg_per_substep(s) * unit.cg);
        let feasible = SUBSTEPS
            .iter()
            .copied()
            .filter(|&s| s >= s0)
            .find(|&s| p.predicted_error(spec.order, s, total) <= budget);
        match feasible {
            Some(s) => {
                let e = p.predicted_error(spec.order, s, total);
                let c = cost(s);
                out.candidates.push(Candidate {
                    integrator: spec.integrator,
                    substeps: Some(s),
                    predicted_error: Some(e),
                    predicted_work: Some(c),
                    rejection: None,
                });
                if best.is_none_or(|(b, ..)| c < b * (1.0 - TIE)) {
                    best = Some((c, spec.integrator, s, e));
                }
            }
            None => {
                let s = *SUBSTEPS.last().unwrap_or(&1);
                out.candidates.push(Candidate {
                    integrator: spec.integrator,
                    substeps: Some(s),
                    predicted_error: Some(p.predicted_error(spec.order, s, total)),
                    predicted_work: Some(cost(s)),
                    rejection: Some(Rejection::TooInaccurate),
                });
            }
        }
    }
    if let Some((c, integrator, s, e)) = best {
        out.chosen = (integrator, s);
        out.predicted_error = Some(e);
        out.predicted_work = Some(c);
        for cand in &mut out.candidates {
            if cand.rejection.is_none() && (cand.integrator, cand.substeps) != (integrator, Some(s))
            {
                cand.rejection = Some(Rejection::Costlier);
            }
        }
    } else {
        out.notes.push(format!(
            "no method on the grid meets the budget of {budget:.3e} m; runs as configured"
        ));
    }
    out.probe_seconds = t0.elapsed().as_secs_f64();
    out
}
