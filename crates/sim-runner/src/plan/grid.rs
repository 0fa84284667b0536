//! The search shared by the constraint planners ([`super::contacts`], [`super::ropes`]): a
//! method × substeps × sweeps grid, an error measure that falls as `s^-2` in the substeps and
//! (for an iterative method) at least as `1/k` in the sweeps, one probe per method at
//! `(1, k0)`, and a confirming probe of the choice that moves one grid point up while the
//! monitored error is over the target.
//!
//! Why `s^-2`: both constraint systems solve SPOOK velocity steps; what a step leaves
//! unresolved (gravity and inertia closing a gap or stretching a link within the step) is
//! `O(h^2)` in position per step while the stabilisation restores a fixed fraction of the
//! violation per step, so the steady violation scales as `h^2`
//! (docs/physics.md#spook-parameters). Why `1/k`: projected Gauss–Seidel on a loaded stack or a
//! long chain is in its slow linear regime, where the residual after `k` sweeps falls at least
//! as fast as `1/k` from a warm start (measured: a five-sphere stack at 5, 10, 20, 40 sweeps
//! penetrates 2.28, 1.07, 0.49, 0.22 of the radius).
//!
//! **The cost model** ([`run_cost`]): an output step at `s` substeps and `k` sweeps is counted
//! as `s` substeps and `s k` sweeps (the sweeps the system reports running), and costs
//! `s (base + k sweep)` with the method's unit costs ([`UnitCost`]: `base` per substep,
//! `cg` per sweep) calibrated once, before the search ([`super::contacts::calibrate`],
//! [`super::ropes::calibrate`]), or given by the caller (the verification passes the units it
//! judges with, so planner and judge price the same counted work alike).
//!
//! **The search is lazy and its own work is priced by the same model**: methods are taken
//! cheapest lower bound first (the run at one substep and the fewest sweeps); a method whose
//! lower bound already costs more than a confirmed choice is rejected without a probe
//! ([`Rejection::CostlierAtLimit`]); and no probe runs that would take the probes' work past
//! [`PLAN_SHARE`] of the run's predicted cost (then the best confirmed choice stands, or, with
//! none, the cheapest prediction runs unconfirmed and the plan says so).
use super::{Rejection, UnitCost};
use std::time::Instant;
use vsim_math::Real;

/// Substeps per output step on the grid.
pub const SUBSTEPS: [u32; 9] = [1, 2, 3, 4, 6, 8, 12, 16, 24];

/// Gauss–Seidel sweeps per substep on the grid (neighbours at most 4/3 apart above 4).
pub const SWEEPS: [u32; 26] = [
    1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 192, 256, 320, 384,
    512, 640,
];

/// The plan aims at the budget divided by this: the probes see the start of the run only.
pub const MARGIN: Real = 1.5;

/// Confirming probes of one method at most: up along the grid (strides doubling) until the
/// target is met, then bisection between the last miss and the first hit.
pub const CONFIRMATIONS: u32 = 6;

/// One method considered, at the settings it would need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridCandidate<M> {
    /// The method.
    pub method: M,
    /// Substeps per output step and sweeps per substep (`None`: none on the grid).
    pub settings: Option<(u32, u32)>,
    /// Predicted (for the chosen one: measured by the confirming probe) largest error.
    pub predicted_error: Option<Real>,
    /// Predicted cost of the run, s on this machine.
    pub predicted_seconds: Option<f64>,
    /// `None` for the chosen one.
    pub rejection: Option<Rejection>,
}

/// The outcome of a search.
#[derive(Clone, Debug, PartialEq)]
pub struct GridOutcome<M> {
    /// Every method considered.
    pub candidates: Vec<GridCandidate<M>>,
    /// The choice: method, substeps, sweeps.
    pub chosen: Option<(M, u32, u32)>,
    /// The confirming probe's largest error at the choice.
    pub measured: Option<Real>,
    /// The choice's predicted cost, s.
    pub seconds: Option<f64>,
    /// Confirming probes run.
    pub confirmations: u32,
    /// Unit costs per probed method (`base` per substep, `cg` per sweep).
    pub units: Vec<(M, UnitCost)>,
    /// The probes' work in predicted-cost seconds.
    pub probe_work_seconds: f64,
    /// Wall time of the search, s.
    pub seconds_spent: f64,
    /// Whether the choice is a prediction the probe budget left unconfirmed.
    pub unconfirmed: bool,
    /// Whether the probe budget ([`PLAN_SHARE`]) stopped a probe.
    pub budget_stopped: bool,
}

/// The probes' predicted work may be at most this fraction of the planned run's predicted
/// work (the bound on the planner's own cost is 5 % of the run; the calibration takes
/// the rest).
pub const PLAN_SHARE: f64 = 0.03;

/// The predicted cost of `n` output steps at `s` substeps and `k` sweeps: `n s (base + k cg)`.
#[must_use]
pub fn run_cost(u: UnitCost, n: f64, s: u32, k: u32) -> f64 {
    n * f64::from(s) * (u.base + f64::from(k) * u.cg)
}

/// What a search needs to know about its system.
pub struct Search<'a, M> {
    /// Methods in probe order (ties go to the earlier).
    pub methods: &'a [M],
    /// Whether the method's error depends on the sweeps (else they stay at `k0`).
    pub iterative: &'a dyn Fn(M) -> bool,
    /// Sweeps of the first probe.
    pub k0: u32,
    /// Output steps of a probe.
    pub probe_steps: u64,
    /// Output steps of the run.
    pub total: u64,
    /// The error target (the budget / [`MARGIN`]).
    pub target: Real,
    /// Runs a probe at `(method, substeps, sweeps)` for `probe_steps`: the largest error over
    /// its output steps, `None` when it diverged.
    pub probe: &'a dyn Fn(M, u32, u32) -> Option<Real>,
    /// Unit costs per method, calibrated once (a method without one could not be stepped).
    pub units: &'a [(M, UnitCost)],
}

impl<M: Copy + PartialEq> Search<'_, M> {
    /// Runs the search.
    #[must_use]
    #[allow(clippy::too_many_lines)]
    pub fn run(&self) -> GridOutcome<M> {
        let t0 = Instant::now();
        let mut out = GridOutcome {
            candidates: Vec::new(),
            chosen: None,
            measured: None,
            seconds: None,
            confirmations: 0,
            units: self.units.to_vec(),
            probe_work_seconds: 0.0,
            seconds_spent: 0.0,
            unconfirmed: false,
            budget_stopped: false,
        };
        let n = self.total as f64;
        let k0 = self.k0;
        let steps = self.probe_steps as f64;
        let unit_of = |m: M| self.units.iter().find(|(x, _)| *x == m).map(|(_, u)| *u);
        // Lower bounds: one substep at the fewest sweeps on the grid.
        let mut order: Vec<(f64, usize, M, UnitCost)> = Vec::new();
        for (i, &m) in self.methods.iter().enumerate() {
            let Some(u) = unit_of(m) else {
                out.candidates.push(GridCandidate {
                    method: m,
                    settings: None,
                    predicted_error: None,
                    predicted_seconds: None,
                    rejection: Some(Rejection::ProbeDiverged),
                });
                continue;
            };
            let kmin = if (self.iterative)(m) { SWEEPS[0] } else { k0 };
            order.push((run_cost(u, n, 1, kmin), i, m, u));
        }
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        // The best confirmed: (cost, candidate index, s, k, measured).
        let mut done: Option<(f64, usize, u32, u32, Real)> = None;
        // The cheapest prediction not confirmed (the fallback when the probe budget ran out).
        let mut fallback: Option<(f64, usize, u32, u32, Real)> = None;
        let mut spent = 0.0f64;
        // The probes may spend PLAN_SHARE of the run's predicted cost: of the confirmed
        // choice, else of the cheapest prediction so far, else of the lower bound.
        let allowance = |done: &Option<(f64, usize, u32, u32, Real)>,
                         fallback: &Option<(f64, usize, u32, u32, Real)>,
                         lower: f64| {
            let run = done
                .map(|d| d.0)
                .or(fallback.map(|f| f.0))
                .unwrap_or(lower)
                .max(lower);
            PLAN_SHARE * run
        };
        for &(lower, _, m, unit) in &order {
            let idx = out.candidates.len();
            if let Some((best, ..)) = done
                && lower >= best * (1.0 - super::springs::TIE)
            {
                out.candidates.push(GridCandidate {
                    method: m,
                    settings: None,
                    predicted_error: None,
                    predicted_seconds: Some(lower),
                    rejection: Some(Rejection::CostlierAtLimit),
                });
                continue;
            }
            let first_cost = run_cost(unit, steps, 1, k0);
            if spent + first_cost > allowance(&done, &fallback, lower) && (done.is_some() || fallback.is_some()) {
                out.budget_stopped = true;
                out.candidates.push(GridCandidate {
                    method: m,
                    settings: None,
                    predicted_error: None,
                    predicted_seconds: Some(lower),
                    rejection: Some(Rejection::ProbeBudget),
                });
                continue;
            }
            spent += first_cost;
            let Some(p0) = (self.probe)(m, 1, k0) else {
                out.candidates.push(GridCandidate {
                    method: m,
                    settings: Some((1, k0)),
                    predicted_error: None,
                    predicted_seconds: None,
                    rejection: Some(Rejection::ProbeDiverged),
                });
                continue;
            };
            let iterative = (self.iterative)(m);
            let predict = |s: u32, k: u32| {
                let sweeps = if iterative {
                    Real::from(k0) / Real::from(k)
                } else {
                    1.0
                };
                p0 * sweeps / Real::from(s * s)
            };
            let grid: &[u32] = if iterative { &SWEEPS } else { &[k0] };
            let mut cheapest: Option<(f64, u32, u32)> = None;
            for &s in &SUBSTEPS {
                for &k in grid {
                    let c = run_cost(unit, n, s, k);
                    if predict(s, k) <= self.target && cheapest.is_none_or(|(b, ..)| c < b) {
                        cheapest = Some((c, s, k));
                    }
                }
            }
            // Predicted to miss everywhere: the model is a bound, not a measurement, so the
            // confirming probes decide, from the grid's most substeps.
            let (c, mut s, mut k) =
                cheapest.unwrap_or_else(|| {
                    let s = SUBSTEPS[SUBSTEPS.len() - 1];
                    (run_cost(unit, n, s, k0), s, k0)
                });
            out.candidates.push(GridCandidate {
                method: m,
                settings: Some((s, k)),
                predicted_error: Some(predict(s, k)),
                predicted_seconds: Some(c),
                rejection: None,
            });
            if let Some((best, ..)) = done
                && c >= best * (1.0 - super::springs::TIE)
            {
                out.candidates[idx].rejection = Some(Rejection::Costlier);
                continue;
            }
            if fallback.is_none_or(|(b, ..)| c < b) {
                fallback = Some((c, idx, s, k, predict(s, k)));
            }
            // Confirm: the dimension the confirmation moves along is the sweeps of an
            // iterative method, else the substeps; the other stays where the prediction put it.
            let vals: &[u32] = if iterative { &SWEEPS } else { &SUBSTEPS };
            let at = |i: usize| if iterative { (s, vals[i]) } else { (vals[i], k) };
            let Some(start) = vals
                .iter()
                .position(|&v| v == if iterative { k } else { s })
            else {
                continue;
            };
            // Known failing below: the first probe at (1, k0) when it missed the target.
            let first = (1, k0);
            let mut lo: isize = if p0 > self.target {
                vals.iter()
                    .position(|&v| (if iterative { (s, v) } else { (v, k) }) == first)
                    .map_or(-1, |x| x as isize)
            } else {
                -1
            };
            let mut hi: Option<(usize, Real)> = None;
            let mut probes = 0;
            let mut over_budget = false;
            let probe_at = |idx: usize, out: &mut GridOutcome<M>, spent: &mut f64| {
                let (ss, kk) = at(idx);
                let cost = run_cost(unit, steps, ss, kk);
                let run = run_cost(unit, n, ss, kk);
                let allowed = PLAN_SHARE * done.map_or(run, |d: (f64, usize, u32, u32, Real)| d.0.min(run).max(lower));
                if *spent + cost > allowed {
                    return Err(());
                }
                *spent += cost;
                out.confirmations += 1;
                Ok((self.probe)(m, ss, kk))
            };
            // Up (by doubling index strides) until the target is met.
            let mut i = start.max(usize::try_from(lo + 1).unwrap_or(0));
            let mut stride = 1;
            let mut diverged = false;
            while probes < CONFIRMATIONS {
                probes += 1;
                match probe_at(i, &mut out, &mut spent) {
                    Err(()) => {
                        over_budget = true;
                        break;
                    }
                    Ok(Some(p)) if p <= self.target => {
                        hi = Some((i, p));
                        break;
                    }
                    Ok(r) => {
                        diverged |= r.is_none();
                        lo = i as isize;
                        if i + 1 >= vals.len() {
                            break;
                        }
                        i = (i + stride).min(vals.len() - 1);
                        stride *= 2;
                    }
                }
            }
            // Then bisect between the last miss and the first hit.
            while let Some((h, _)) = hi
                && h as isize - lo > 1
                && probes < CONFIRMATIONS
                && !over_budget
            {
                probes += 1;
                let mid = usize::try_from((lo + h as isize) / 2).unwrap_or(0);
                match probe_at(mid, &mut out, &mut spent) {
                    Err(()) => over_budget = true,
                    Ok(Some(p)) if p <= self.target => hi = Some((mid, p)),
                    Ok(_) => lo = mid as isize,
                }
            }
            out.budget_stopped |= over_budget;
            let measured = hi.map(|(_, p)| p);
            if let Some((h, _)) = hi {
                (s, k) = at(h);
            } else if over_budget {
                // Not confirmed: the prediction stands as the fallback (set above).
                out.candidates[idx].rejection = Some(Rejection::ProbeBudget);
                continue;
            } else if diverged {
                out.candidates[idx].rejection = Some(Rejection::ProbeDiverged);
            }
            let cost = run_cost(unit, n, s, k);
            let cand = &mut out.candidates[idx];
            cand.settings = Some((s, k));
            cand.predicted_error = measured;
            cand.predicted_seconds = Some(cost);
            if fallback.is_some_and(|f| f.1 == idx) {
                fallback = None;
            }
            if let Some(p) = measured {
                if done.is_none_or(|(b, ..)| cost < b) {
                    done = Some((cost, idx, s, k, p));
                }
            } else if cand.rejection.is_none() {
                cand.rejection = Some(Rejection::TooInaccurate);
            }
        }
        out.probe_work_seconds = spent;
        // A confirmed choice wins; an unconfirmed prediction runs only when the budget stopped
        // every confirmation.
        let pick = match (done, fallback) {
            (Some(d), _) => Some((d, false)),
            (None, Some(f)) => Some((f, true)),
            (None, None) => None,
        };
        if let Some(((cost, i, s, k, p), unconfirmed)) = pick {
            out.chosen = Some((out.candidates[i].method, s, k));
            out.measured = Some(p);
            out.seconds = Some(cost);
            out.unconfirmed = unconfirmed;
            out.candidates[i].rejection = None;
            for (j, cand) in out.candidates.iter_mut().enumerate() {
                if j != i && cand.rejection.is_none() {
                    cand.rejection = Some(Rejection::Costlier);
                }
            }
        }
        out.seconds_spent = t0.elapsed().as_secs_f64();
        out
    }
}

/// Timing repeats of a calibration (the fastest kept: the least disturbed by other load).
pub const REPEATS: u32 = 2;

/// The fastest of [`REPEATS`] calls of `step` (one output step, returning the substeps and
/// the sweeps it ran, or `None` on failure): seconds and sweeps per substep.
pub fn time_fastest(mut step: impl FnMut() -> Option<(u32, u32)>) -> Option<(f64, f64)> {
    let mut best = (f64::INFINITY, 0.0);
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        let (subs, sweeps) = step()?;
        let subs = f64::from(subs.max(1));
        let t = t0.elapsed().as_secs_f64() / subs;
        if t < best.0 {
            best = (t, f64::from(sweeps) / subs);
        }
    }
    Some(best)
}
