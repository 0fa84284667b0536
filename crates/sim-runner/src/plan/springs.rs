//! The planner of a mass–spring system (the cloth, the general `[springs]`): integrator and
//! substeps per output step from a position budget.
//!
//! 1. **Stability, from the stiffness.** `w_max` is estimated by power iteration on
//!    `M^-1 K` (the axial stiffness at the current positions, [`power_iteration_omega_max`]),
//!    raised by [`OMEGA_MARGIN`] because the Rayleigh quotient converges from below, and
//!    capped by the Gershgorin bound ([`gershgorin_omega_max`]), which holds always. Each
//!    method's largest stable step `h_max(w_max, r)` (`r` the largest damping rate `c/m`'s
//!    smallest value over the free particles, the worst case) gives the fewest substeps `s0`.
//! 2. **Error, by step doubling.** From the scene's state a probe runs the first `P` output
//!    steps twice, with `s0` and `2 s0` substeps, in lockstep. For a method of order `p` the
//!    difference `d_k` of the two at output step `k` estimates the error of the `s0` run as
//!    `e_k = d_k 2^p / (2^p - 1)` (Richardson). With `e_P = max_{k <= P} e_k` and
//!    `e_{P/2}` the same over the first half, the growth exponent
//!    `q = log2(e_P / e_{P/2})`, clamped to `[1, 2]`, extrapolates to the run's `N` output
//!    steps: `e(s0) = e_P (N / P)^q`; then `e(s) = e(s0) (s0 / s)^p` for other substeps.
//! 3. **Cost, from counted work × calibrated unit costs.** A substep costs `t_base` (the force
//!    pass and the update; the force + Jacobian pass for the implicit method) plus `I(h) t_cg`
//!    (CG iterations, implicit only). The probe's two runs time themselves and count their
//!    substeps and CG iterations: `t_base` and `t_cg` are the solution of the two equations
//!    `T = S t_base + I t_cg`; `I(h)` per substep is interpolated as a power law between the
//!    two probe points. The predicted cost of a run is `N s (t_base + I(dt/s) t_cg)`.
//! 4. **Choice.** The cheapest (method, substeps) on the grid with `s >= s0` and
//!    `e(s) <= budget`. Methods are probed in [`METHODS`] order; a method whose cost at its
//!    stability limit already exceeds the best found is rejected without a probe.
//!
//! A new integrator is one more [`MethodSpec`] in [`METHODS`].

use super::{Candidate, Rejection, SpringPlan, UnitCost};
use crate::scene::Accuracy;
use std::time::Instant;
use vsim_math::{Real, Vec3};
use vsim_springs::stability::{gershgorin_omega_max, power_iteration_omega_max};
use vsim_springs::{Integrator, SpringSystem};

/// One integrator the planner may choose, with what it needs to know about it.
#[derive(Clone, Copy, Debug)]
pub struct MethodSpec {
    /// The integrator.
    pub integrator: Integrator,
    /// Its order of accuracy `p` (global error `O(h^p)`).
    pub order: i32,
    /// Its largest stable step for a mode of frequency `w` with damping rate `r`
    /// (`Real::INFINITY` when unconditionally stable).
    pub max_stable_h: fn(omega: Real, damping_rate: Real) -> Real,
}

/// Explicit Euler: `h w^2 < r` (see `vsim_springs::stability`).
fn explicit_h(omega: Real, r: Real) -> Real {
    if omega > 0.0 {
        r / (omega * omega)
    } else {
        Real::INFINITY
    }
}

/// Symplectic Euler: `h^2 w^2 < 4 - 2 h r`, i.e. `h < (sqrt(r^2 + 4 w^2) - r) / w^2`.
fn symplectic_h(omega: Real, r: Real) -> Real {
    if omega > 0.0 {
        ((r * r + 4.0 * omega * omega).sqrt() - r) / (omega * omega)
    } else {
        Real::INFINITY
    }
}

/// Unconditionally stable.
fn unconditional(_: Real, _: Real) -> Real {
    Real::INFINITY
}

/// The method grid, in probe order (cheap per step first).
pub const METHODS: [MethodSpec; 3] = [
    MethodSpec {
        integrator: Integrator::SymplecticEuler,
        order: 1,
        max_stable_h: symplectic_h,
    },
    MethodSpec {
        integrator: Integrator::ExplicitEuler,
        order: 1,
        max_stable_h: explicit_h,
    },
    MethodSpec {
        integrator: Integrator::ImplicitEuler,
        order: 1,
        max_stable_h: unconditional,
    },
];

/// Substeps per output step the planner may choose (ratio at most 1.5 between neighbours).
pub const SUBSTEPS: [u32; 20] = [
    1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024,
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
    /// The same over the first half of the probe.
    pub error_half: Real,
    /// CG iterations per substep, coarse and fine run.
    pub cg_per_substep: [Real; 2],
    /// Wall time of the probe, s.
    pub seconds: f64,
    /// Work of the probe in predicted-cost seconds (counted work × unit costs).
    pub work_seconds: f64,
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

/// Substeps timed per calibration measurement (each measured [`CALIBRATION_REPEATS`] times,
/// the fastest kept: the minimum is the least disturbed by other load).
pub const CALIBRATION_SUBSTEPS: u32 = 4;

/// Repeats of each calibration measurement.
pub const CALIBRATION_REPEATS: u32 = 3;

/// The fastest of [`CALIBRATION_REPEATS`] timings of [`CALIBRATION_SUBSTEPS`] substeps of `h`
/// from `sys`'s state with `integrator`: (seconds, CG iterations) per substep.
fn time_substeps(sys: &SpringSystem, integrator: Integrator, h: Real) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for _ in 0..CALIBRATION_REPEATS {
        let mut c = sys.clone();
        c.set_integrator(integrator);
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

/// The unit costs of every method of [`METHODS`] on this machine, measured from `sys`'s state:
/// an explicit method's cost per substep; the implicit one's `base` and `cg` from two step
/// sizes (`dt` and `dt / 16`, whose CG iteration counts differ), solving
/// `t = base + iterations cg` for both. When the two counts are too close to separate the
/// parts, the whole substep is charged per iteration-plus-one.
#[must_use]
pub fn calibrate(sys: &SpringSystem, dt: Real) -> Vec<(Integrator, UnitCost)> {
    let mut out = Vec::new();
    for spec in &METHODS {
        let (t1, i1) = time_substeps(sys, spec.integrator, dt);
        if i1 == 0.0 {
            out.push((spec.integrator, UnitCost { base: t1, cg: 0.0 }));
            continue;
        }
        let (t2, i2) = time_substeps(sys, spec.integrator, dt / 16.0);
        let unit = if i1 - i2 >= 2.0 && t1 > t2 {
            let cg = (t1 - t2) / (i1 - i2);
            let base = t1 - i1 * cg;
            if base > 0.0 {
                UnitCost { base, cg }
            } else {
                UnitCost {
                    base: t1 / (i1 + 1.0),
                    cg: t1 / (i1 + 1.0),
                }
            }
        } else {
            UnitCost {
                base: t1 / (i1 + 1.0),
                cg: t1 / (i1 + 1.0),
            }
        };
        out.push((spec.integrator, unit));
    }
    out
}

/// The calibrated unit cost of `integrator` in `units`.
#[must_use]
pub fn unit_of(units: &[(Integrator, UnitCost)], integrator: Integrator) -> UnitCost {
    units
        .iter()
        .find(|(i, _)| *i == integrator)
        .map_or(UnitCost::default(), |(_, u)| *u)
}

/// Runs the probe of `spec` at `s0` and `2 s0` substeps for `steps` output steps of `dt`.
/// `None` when either run diverged.
fn probe(
    sys: &SpringSystem,
    spec: &MethodSpec,
    s0: u32,
    dt: Real,
    steps: u64,
    unit: UnitCost,
) -> Option<Probe> {
    let mut runs = [sys.clone(), sys.clone()];
    let subs = [s0, 2 * s0];
    for r in &mut runs {
        r.set_integrator(spec.integrator);
    }
    let mut seconds = [0.0f64; 2];
    let mut cg = [0u64; 2];
    let mut error: Real = 0.0;
    let mut error_half: Real = 0.0;
    let richardson = {
        let f = Real::powi(2.0, spec.order);
        f / (f - 1.0)
    };
    for k in 1..=steps {
        for j in 0..2 {
            let h = dt / Real::from(subs[j]);
            let t0 = Instant::now();
            for _ in 0..subs[j] {
                let s = runs[j].step(h).ok()?;
                cg[j] += u64::from(s.cg_iterations);
            }
            seconds[j] += t0.elapsed().as_secs_f64();
        }
        let mut d: Real = 0.0;
        for (a, b) in runs[0].positions().iter().zip(runs[1].positions()) {
            d = d.max((*a - *b).length());
        }
        let e = d * richardson;
        error = error.max(e);
        if 2 * k <= steps.max(2) {
            error_half = error_half.max(e);
        }
    }
    let n = [
        steps as f64 * f64::from(subs[0]),
        steps as f64 * f64::from(subs[1]),
    ];
    let i = [cg[0] as f64, cg[1] as f64];
    let work_seconds = unit.base * (n[0] + n[1]) + unit.cg * (i[0] + i[1]);
    Some(Probe {
        substeps: s0,
        steps,
        error,
        error_half,
        cg_per_substep: [i[0] / n[0], i[1] / n[1]],
        seconds: seconds[0] + seconds[1],
        work_seconds,
    })
}

impl Probe {
    /// Predicted error of a run of `total` output steps at `s` substeps, m.
    #[must_use]
    pub fn predicted_error(&self, order: i32, s: u32, total: u64) -> Real {
        let growth = if self.error_half > 0.0 && self.error > 0.0 {
            (self.error / self.error_half).log2().clamp(1.0, 2.0)
        } else {
            1.0
        };
        let horizon = (total as Real / self.steps as Real).max(1.0);
        let e0 = self.error * horizon.powf(growth);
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
/// `configured` is what the scene wrote (kept when there is no position budget).
#[must_use]
pub fn plan(
    name: &'static str,
    sys: &SpringSystem,
    accuracy: Accuracy,
    dt: Real,
    total: u64,
    configured: (Integrator, u32),
) -> SpringPlan {
    let t0 = Instant::now();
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
        predicted_seconds: None,
        probe_seconds: 0.0,
        probe_work_seconds: 0.0,
        units: Vec::new(),
        notes: Vec::new(),
    };
    for (what, given) in [
        ("penetration", accuracy.penetration.is_some()),
        ("stretch", accuracy.stretch.is_some()),
        ("energy_drift", accuracy.energy_drift.is_some()),
    ] {
        if given {
            out.notes.push(format!(
                "`{what}` is not planned for a spring system yet (this planner plans `position`); ignored"
            ));
        }
    }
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
    out.units = calibrate(sys, dt);
    for (i, u) in &out.units {
        let runs = if *i == Integrator::ImplicitEuler { 2.0 } else { 1.0 };
        out.probe_work_seconds +=
            runs * f64::from(CALIBRATION_REPEATS * CALIBRATION_SUBSTEPS) * (u.base + u.cg);
    }
    let mut best: Option<(f64, Integrator, u32, Real)> = None;
    for spec in &METHODS {
        let unit = unit_of(&out.units, spec.integrator);
        let h_max = (spec.max_stable_h)(omega, r);
        let s0 = SUBSTEPS
            .iter()
            .copied()
            .find(|&s| dt / Real::from(s) < h_max);
        let Some(s0) = s0 else {
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: None,
                predicted_error: None,
                predicted_seconds: None,
                rejection: Some(Rejection::Unstable {
                    h_max,
                    needed: (dt / h_max).ceil(),
                }),
            });
            continue;
        };
        // A lower bound of the method's cost: its fewest stable substeps, one CG iteration
        // each when implicit.
        let lower = total as f64 * f64::from(s0) * (unit.base + unit.cg.min(unit.base));
        if let Some((c, ..)) = best
            && lower >= c
        {
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: Some(s0),
                predicted_error: None,
                predicted_seconds: Some(lower),
                rejection: Some(Rejection::CostlierAtLimit),
            });
            continue;
        }
        let Some(p) = probe(sys, spec, s0, dt, probe_steps, unit) else {
            out.candidates.push(Candidate {
                integrator: spec.integrator,
                substeps: Some(s0),
                predicted_error: None,
                predicted_seconds: None,
                rejection: Some(Rejection::ProbeDiverged),
            });
            continue;
        };
        out.probe_work_seconds += p.work_seconds;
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
                    predicted_seconds: Some(c),
                    rejection: None,
                });
                if best.is_none_or(|(b, ..)| c < b) {
                    best = Some((c, spec.integrator, s, e));
                }
            }
            None => {
                let s = *SUBSTEPS.last().unwrap_or(&1);
                out.candidates.push(Candidate {
                    integrator: spec.integrator,
                    substeps: Some(s),
                    predicted_error: Some(p.predicted_error(spec.order, s, total)),
                    predicted_seconds: Some(cost(s)),
                    rejection: Some(Rejection::TooInaccurate),
                });
            }
        }
    }
    if let Some((c, integrator, s, e)) = best {
        out.chosen = (integrator, s);
        out.predicted_error = Some(e);
        out.predicted_seconds = Some(c);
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
