//! The search shared by the constraint planners ([`super::contacts`], [`super::ropes`]): a
//! method × substeps × sweeps grid, an error measure that falls as [`SubstepModel`] says in the
//! substeps (`s^-2` or `s^-1`) and
//! (for an iterative method) at least as `1/k` in the sweeps, one probe per method at
//! `(1, k0)`, and a confirming probe of the choice that moves one grid point up while the
//! monitored error is over the target.
//!
//! Why `s^-2` or `s^-1` ([`SubstepModel`], docs/physics.md#planner-relaxation): both
//! constraint systems solve SPOOK velocity steps; what a substep of `h_s` leaves unresolved
//! (a turning link stretching by `h_s^2 |v_perp|^2 / (2 l)`, inertia closing a gap) is
//! `delta = c h_s^2` in position, while the stabilisation restores the fraction
//! `4 gamma_s = 4 / (1 + 4 d_s)` of the violation per substep. The violation settles where
//! the two balance, `g* = delta / (4 gamma_s) = c h_s^2 (1 + 4 d_s) / 4`: with `d` counted in
//! substeps (`Relaxation::Substeps`) that is `s^-2`; with a relaxation time `tau`
//! (`Relaxation::Time`, `d_s = tau / h_s`) it is `c h_s (h_s + 4 tau) / 4`, `s^-1` once
//! `h_s << 4 tau`. Why `1/k`: projected Gauss–Seidel on a loaded stack or a
//! long chain is in its slow linear regime, where the residual after `k` sweeps falls at least
//! as fast as `1/k` from a warm start (measured: a five-sphere stack at 5, 10, 20, 40 sweeps
//! penetrates 2.28, 1.07, 0.49, 0.22 of the radius).
//!
//! **The cost model** ([`run_cost`]): an output step at `s` substeps and `k` sweeps costs
//! `s (base + k sweep)` work units with the method's unit costs ([`UnitCost`]: `base` per
//! substep, `cg` per sweep) counted from the system once, before the search
//! ([`super::contacts::counted`]: bodies, contact rows built and swept, direct factors'
//! nonzeros; [`super::ropes::counted`]: particles, link rows, the chain's solve; see
//! [`super::work`]), or given by the caller. The verification prices the brute-force grid's
//! whole runs by the work the systems count step by step ([`super::work::rigid_step`],
//! [`super::work::rope_step`]), so its cost ratio depends on the scene only, not on the
//! machine or its load.
//!
//! **The search is best first and its own work is priced by the same model**: every pending
//! probe is keyed by the predicted cost of the run at its setting (a method's first probe by
//! its lower bound, the run at one substep and the fewest sweeps) and the cheapest runs next;
//! the search ends when the cheapest pending probe costs as much as the best confirmed choice.
//! A method whose lower bound already costs more than the choice is rejected without a probe
//! ([`Rejection::CostlierAtLimit`]), a confirmation climbing past the choice's cost is not run,
//! and every probe but the confirming hits is priced below the choice: the probes' work is at
//! most (probes) × (probe steps / run steps) × the run's. A plan never runs on an unconfirmed
//! prediction.
use super::{Rejection, UnitCost};
use std::time::Instant;
use vsim_math::Real;
use vsim_spook_solver::Relaxation;

/// How a constraint system's steady violation falls with the substeps `s` of an output step
/// `h` (docs/physics.md#planner-relaxation): the violation settles at
/// `g*(s) = c h_s^2 (1 + 4 d_s) / 4`, `h_s = h / s`, `d_s` the relaxation counted in
/// substeps (`d` for `Relaxation::Substeps(d)`, `tau / h_s` for `Relaxation::Time(tau)`).
/// [`SubstepModel::factor`] is `g*(s) / g*(1)`: `s^-2` for the first,
/// `(1 + 4 d_1 s) / ((1 + 4 d_1) s^2)` with `d_1 = tau / h` for the second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubstepModel {
    /// The system's relaxation.
    pub relaxation: Relaxation,
    /// The output step, s.
    pub h: Real,
}

impl SubstepModel {
    /// The model of a system with `relaxation` stepped at the output step `h`.
    #[must_use]
    pub fn new(relaxation: Relaxation, h: Real) -> Self {
        Self { relaxation, h }
    }

    /// The predicted error at `s` substeps relative to one substep, `g*(s) / g*(1)`.
    #[must_use]
    pub fn factor(&self, s: u32) -> Real {
        let s = s.max(1);
        let d1 = self.relaxation.substep_steps(self.h, 1);
        let ds = self.relaxation.substep_steps(self.h, s);
        // Mutant `plan_relaxation_model_s2`: the `s^-2` model whatever the relaxation (the
        // held-out check of plan/relaxation_model must catch it).
        #[cfg(feature = "mutation")]
        if vsim_math::mutation::is("plan_relaxation_model_s2") {
            return 1.0 / (Real::from(s) * Real::from(s));
        }
        (1.0 + 4.0 * ds) / ((1.0 + 4.0 * d1) * Real::from(s) * Real::from(s))
    }
}

/// Substeps per output step on the grid.
/// Up to 64: with a relaxation time the error falls as `s^-1` ([`SubstepModel`]), and a
/// decade of it takes ten times the substeps.
pub const SUBSTEPS: [u32; 12] = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64];

/// Gauss–Seidel sweeps per substep on the grid (neighbours at most 4/3 apart above 4).
pub const SWEEPS: [u32; 26] = [
    1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 192, 256, 320, 384,
    512, 640,
];

/// A first probe's error above this (relative: of the smallest radius, of a link's length) is
/// outside the substep model's regime (a small steady violation); the reference probe then
/// moves up [`REFERENCE_SUBSTEPS`] until one is inside it.
pub const REGIME: Real = 0.1;

/// The substeps a reference probe moves up through when the first is outside [`REGIME`].
pub const REFERENCE_SUBSTEPS: [u32; 3] = [2, 4, 8];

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
    /// Predicted cost of the run, work units ([`super::work`]).
    pub predicted_work: Option<f64>,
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
    /// The choice's predicted cost, work units ([`super::work`]).
    pub work: Option<f64>,
    /// Confirming probes run.
    pub confirmations: u32,
    /// Unit costs per probed method (`base` per substep, `cg` per sweep).
    pub units: Vec<(M, UnitCost)>,
    /// The probes' counted work, work units.
    pub probe_work: f64,
    /// Wall time of the search, s.
    pub seconds_spent: f64,
}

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
    /// How the error falls with the substeps (from the system's relaxation).
    pub model: SubstepModel,
}

/// What the search knows about one method.
struct MethodState<M> {
    method: M,
    unit: UnitCost,
    iterative: bool,
    /// The first probe's error, once run (`Some(None)`: it diverged).
    p0: Option<Option<Real>>,
    /// The coordinate the confirmation does not move (substeps of an iterative method, else
    /// sweeps), and the predicted setting.
    fixed: u32,
    predicted: Option<(u32, u32, Real)>,
    /// Index of the last miss along the confirmation's line (`-1`: none), the first hit.
    lo: isize,
    hi: Option<(usize, Real)>,
    stride: usize,
    probes: u32,
    diverged: bool,
    /// A confirming probe is pending (the search stopped before it when it ends).
    pending: bool,
}

impl<M: Copy> MethodState<M> {
    /// The line the confirmation moves along: sweeps of an iterative method, else substeps.
    fn vals(&self) -> &'static [u32] {
        if self.iterative { &SWEEPS } else { &SUBSTEPS }
    }

    fn at(&self, i: usize) -> (u32, u32) {
        let v = self.vals()[i];
        if self.iterative {
            (self.fixed, v)
        } else {
            (v, self.fixed)
        }
    }
}

impl<M: Copy + PartialEq> Search<'_, M> {
    /// Runs the search, best first: every pending action (a method's first probe at its lower
    /// bound, a confirming probe at its setting's predicted run cost) is taken cheapest first,
    /// and the search ends when the cheapest pending action costs at least the best confirmed
    /// choice (every remaining action is a lower bound for what its method could achieve).
    /// The probes run are then all priced below the choice, except the confirming hits.
    #[must_use]
    #[allow(clippy::too_many_lines)]
    pub fn run(&self) -> GridOutcome<M> {
        let t0 = Instant::now();
        let mut out = GridOutcome {
            candidates: Vec::new(),
            chosen: None,
            measured: None,
            work: None,
            confirmations: 0,
            units: self.units.to_vec(),
            probe_work: 0.0,
            seconds_spent: 0.0,
        };
        let n = self.total as f64;
        let k0 = self.k0;
        let steps = self.probe_steps as f64;
        let mut states: Vec<MethodState<M>> = Vec::new();
        // Pending actions: (predicted run cost, method index, confirmation index or None for
        // the first probe).
        let mut pending: Vec<(f64, usize, Option<usize>)> = Vec::new();
        for &m in self.methods {
            let Some(unit) = self.units.iter().find(|(x, _)| *x == m).map(|(_, u)| *u) else {
                continue;
            };
            let iterative = (self.iterative)(m);
            let kmin = if iterative { SWEEPS[0] } else { k0 };
            pending.push((run_cost(unit, n, 1, kmin), states.len(), None));
            states.push(MethodState {
                method: m,
                unit,
                iterative,
                p0: None,
                fixed: 1,
                predicted: None,
                lo: -1,
                hi: None,
                stride: 1,
                probes: 0,
                diverged: false,
                pending: false,
            });
        }
        // The best confirmed: (cost, method index, s, k, measured).
        let mut done: Option<(f64, usize, u32, u32, Real)> = None;
        let mut spent = 0.0f64;
        // The cheapest pending action next (ties: the method first in probe order).
        while let Some(pos) = (0..pending.len()).min_by(|&a, &b| {
            pending[a]
                .0
                .total_cmp(&pending[b].0)
                .then(pending[a].1.cmp(&pending[b].1))
        }) {
            let (cost, mi, action) = pending[pos];
            if let Some((best, ..)) = done
                && cost >= best * (1.0 - super::springs::TIE)
            {
                break;
            }
            pending.swap_remove(pos);
            let st = &mut states[mi];
            st.pending = false;
            let m = st.method;
            let unit = st.unit;
            let Some(idx) = action else {
                // The first probe, at (1, k0).
                spent += run_cost(unit, steps, 1, k0);
                let p0 = (self.probe)(m, 1, k0);
                st.p0 = Some(p0);
                let Some(p0) = p0 else {
                    st.diverged = true;
                    continue;
                };
                let iterative = st.iterative;
                let model = self.model;
                // The model is of a small steady violation: a first probe above [`REGIME`]
                // (an unstable step, a rope stretched by a tenth) scales nothing, and the
                // reference moves up the substeps until one is inside it.
                let (mut s_ref, mut p_ref) = (1, p0);
                for &s in &REFERENCE_SUBSTEPS {
                    if p_ref <= REGIME {
                        break;
                    }
                    spent += run_cost(unit, steps, s, k0);
                    out.confirmations += 1;
                    match (self.probe)(m, s, k0) {
                        Some(p) => (s_ref, p_ref) = (s, p),
                        None => break,
                    }
                }
                let predict = |s: u32, k: u32| {
                    let sweeps = if iterative {
                        Real::from(k0) / Real::from(k)
                    } else {
                        1.0
                    };
                    if s < s_ref {
                        return Real::INFINITY;
                    }
                    p_ref * sweeps * model.factor(s) / model.factor(s_ref)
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
                // Predicted to miss everywhere: the model is a bound, not a measurement, so
                // the confirming probes decide, from the grid's most substeps.
                let (_, s, k) = cheapest.unwrap_or_else(|| {
                    let s = SUBSTEPS[SUBSTEPS.len() - 1];
                    (run_cost(unit, n, s, k0), s, k0)
                });
                st.predicted = Some((s, k, predict(s, k)));
                st.fixed = if iterative { s } else { k };
                let vals = st.vals();
                let Some(start) = vals
                    .iter()
                    .position(|&v| v == if iterative { k } else { s })
                else {
                    continue;
                };
                // Known failing below: the first probe when it missed and lies on the line.
                if p0 > self.target
                    && let Some(x) = (0..vals.len()).find(|&i| st.at(i) == (1, k0))
                {
                    st.lo = x as isize;
                }
                let next = start.max(usize::try_from(st.lo + 1).unwrap_or(0));
                if next < vals.len() {
                    let (s, k) = st.at(next);
                    pending.push((run_cost(unit, n, s, k), mi, Some(next)));
                    st.pending = true;
                }
                continue;
            };
            // A confirming probe at the line's index `idx`.
            let (s, k) = st.at(idx);
            st.probes += 1;
            let p = if (s, k) == (1, k0) {
                st.p0.flatten()
            } else {
                spent += run_cost(unit, steps, s, k);
                out.confirmations += 1;
                (self.probe)(m, s, k)
            };
            let len = st.vals().len();
            match p {
                Some(p) if p <= self.target => {
                    st.hi = Some((idx, p));
                    if done.is_none_or(|(b, ..)| cost < b) {
                        done = Some((cost, mi, s, k, p));
                    }
                }
                r => {
                    st.diverged |= r.is_none();
                    st.lo = idx as isize;
                }
            }
            // The next probe of this method: bisection below a hit, else up the line.
            let next = match st.hi {
                Some((h, _)) if h as isize - st.lo > 1 => {
                    Some(usize::try_from((st.lo + h as isize) / 2).unwrap_or(0))
                }
                Some(_) => None,
                None if idx + 1 < len => {
                    let i = (idx + st.stride).min(len - 1);
                    st.stride *= 2;
                    Some(i)
                }
                None => None,
            };
            if let Some(i) = next
                && st.probes < CONFIRMATIONS
            {
                let (s, k) = st.at(i);
                pending.push((run_cost(unit, n, s, k), mi, Some(i)));
                st.pending = true;
            }
        }
        out.probe_work = spent;
        for (mi, st) in states.iter().enumerate() {
            let m = st.method;
            let lower = {
                let kmin = if st.iterative { SWEEPS[0] } else { k0 };
                run_cost(st.unit, n, 1, kmin)
            };
            let cand = match (st.p0, st.hi, st.predicted) {
                (None, ..) => GridCandidate {
                    method: m,
                    settings: None,
                    predicted_error: None,
                    predicted_work: Some(lower),
                    rejection: Some(Rejection::CostlierAtLimit),
                },
                (Some(None), ..) => GridCandidate {
                    method: m,
                    settings: Some((1, k0)),
                    predicted_error: None,
                    predicted_work: None,
                    rejection: Some(Rejection::ProbeDiverged),
                },
                (Some(Some(_)), Some((h, p)), _) => {
                    let (s, k) = st.at(h);
                    GridCandidate {
                        method: m,
                        settings: Some((s, k)),
                        predicted_error: Some(p),
                        predicted_work: Some(run_cost(st.unit, n, s, k)),
                        rejection: if done.is_some_and(|d| d.1 == mi) {
                            None
                        } else {
                            Some(Rejection::Costlier)
                        },
                    }
                }
                (Some(Some(_)), None, pred) => {
                    let (s, k, e) = pred.unwrap_or((1, k0, Real::NAN));
                    GridCandidate {
                        method: m,
                        settings: Some((s, k)),
                        predicted_error: Some(e),
                        predicted_work: Some(run_cost(st.unit, n, s, k)),
                        rejection: Some(if st.pending {
                            // Its next confirmation costs more than the choice.
                            Rejection::UnconfirmedCostlier
                        } else if st.diverged {
                            Rejection::ProbeDiverged
                        } else {
                            Rejection::TooInaccurate
                        }),
                    }
                }
            };
            out.candidates.push(cand);
        }
        if let Some((cost, mi, s, k, p)) = done {
            // Mutant `plan_substeps_doubled`: a wrong planner, twice the substeps it chose
            // (the verification's cost ratio must catch it).
            #[cfg(feature = "mutation")]
            let s = if vsim_math::mutation::is("plan_substeps_doubled") {
                2 * s
            } else {
                s
            };
            out.chosen = Some((states[mi].method, s, k));
            out.measured = Some(p);
            out.work = Some(cost);
        }
        out.seconds_spent = t0.elapsed().as_secs_f64();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// Three methods whose error follows the search's own model exactly
    /// (`a (k0 / k) / s^2` for the iterative ones, `a / s^2` for the direct one): the search
    /// must find the brute-force cheapest setting over the whole grid, and never probe a
    /// method whose lower bound costs more than that.
    #[test]
    fn best_first_finds_the_brute_force_cheapest_and_skips_what_the_cost_model_rules_out() {
        #[derive(Clone, Copy, PartialEq, Debug)]
        enum M {
            Cheap,
            Mid,
            Dear,
        }
        let a = |m: M| match m {
            M::Cheap => 4.0,
            M::Mid => 0.5,
            M::Dear => 1e-3,
        };
        let iterative = |m: M| m != M::Mid;
        let k0 = 5;
        let err = |m: M, s: u32, k: u32| {
            let sweeps = if iterative(m) {
                Real::from(k0) / Real::from(k)
            } else {
                1.0
            };
            a(m) * sweeps / Real::from(s * s)
        };
        let units = [
            (M::Cheap, UnitCost { base: 1.0, cg: 0.2 }),
            (M::Mid, UnitCost { base: 3.0, cg: 0.0 }),
            // Its lower bound (one substep, one sweep) is far above the others' optimum.
            (
                M::Dear,
                UnitCost {
                    base: 500.0,
                    cg: 1.0,
                },
            ),
        ];
        let probes = [Cell::new(0u32), Cell::new(0), Cell::new(0)];
        let slot = |m: M| match m {
            M::Cheap => 0,
            M::Mid => 1,
            M::Dear => 2,
        };
        let probe = |m: M, s: u32, k: u32| {
            probes[slot(m)].set(probes[slot(m)].get() + 1);
            Some(err(m, s, k))
        };
        let target = 0.01;
        let total = 100;
        let g = Search {
            methods: &[M::Cheap, M::Mid, M::Dear],
            iterative: &iterative,
            k0,
            probe_steps: 10,
            total,
            target,
            probe: &probe,
            units: &units,
            model: SubstepModel::new(Relaxation::Substeps(4.0), 0.02),
        }
        .run();
        // Brute force over the grid (the direct method at k0 only).
        let mut best: Option<(f64, M, u32, u32)> = None;
        for &(m, u) in &units {
            let ks: Vec<u32> = if iterative(m) {
                SWEEPS.to_vec()
            } else {
                vec![k0]
            };
            for &s in &SUBSTEPS {
                for &k in &ks {
                    let c = run_cost(u, total as f64, s, k);
                    if err(m, s, k) <= target && best.is_none_or(|b| c < b.0) {
                        best = Some((c, m, s, k));
                    }
                }
            }
        }
        let (c, m, s, k) = best.expect("a feasible point");
        let (gm, gs, gk) = g.chosen.expect("a choice");
        let gc = run_cost(units[slot(gm)].1, total as f64, gs, gk);
        assert!(
            gc <= c * (1.0 + TIE_CHECK),
            "{:?} vs {:?}",
            (gm, gs, gk, gc),
            (m, s, k, c)
        );
        assert_eq!(probes[2].get(), 0, "the dear method was probed");
        assert_eq!(
            g.candidates[2].rejection,
            Some(Rejection::CostlierAtLimit),
            "{:?}",
            g.candidates
        );
    }

    /// The substep model's closed forms (docs/physics.md#planner-relaxation): a relaxation
    /// counted in substeps gives `s^-2` exactly; a time gives `(1 + 4 d_1 s) / ((1 + 4 d_1) s^2)`
    /// (at `d_1 = 4`: 33/68 at 2 substeps), which tends to `s^-1 4 d_1 / (1 + 4 d_1)`.
    #[test]
    fn the_substep_model_is_s2_for_substeps_and_s1_for_a_time() {
        let h = 0.02;
        let sub = SubstepModel::new(Relaxation::Substeps(4.0), h);
        for s in [1, 2, 3, 8, 64] {
            let want = 1.0 / Real::from(s * s);
            assert!((sub.factor(s) - want).abs() <= 1e-15 * want, "{s}");
        }
        let time = SubstepModel::new(Relaxation::Time(4.0 * h), h);
        assert!((time.factor(1) - 1.0).abs() < 1e-15);
        assert!((time.factor(2) - 33.0 / 68.0).abs() < 1e-12);
        let s = 1_000_000;
        let tail = time.factor(s) * Real::from(s);
        assert!((tail - 16.0 / 17.0).abs() < 1e-5, "{tail}");
    }

    /// The search's tie allowance: a choice within it of the brute-force cheapest is one.
    const TIE_CHECK: f64 = super::super::springs::TIE;
}
