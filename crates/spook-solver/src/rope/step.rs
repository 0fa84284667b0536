use vsim_math::{Divergence, PhaseClock, PhaseTimes, Real, Vec3, is_finite_vec};

use crate::{
    Block, Bodies, GraphShape, Relaxation, Row, SolveStats, Solver, SolverKind, SpookError,
    SpookParams, StopReason,
};

use super::implicit::{KktLayout, Scheme};
use super::{RopeDesc, RopeMethod};

/// Relative link stretch beyond which a step is reported as diverged (1000 %).
const DIVERGED_STRETCH: Real = 10.0;

/// What one [`Rope::step`] measured.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// Gauss–Seidel sweeps summed over the step's velocity solves (0 for direct solves).
    pub iterations: u32,
    /// Residual of the last velocity solve (see [`SolveStats::residual`]); NaN after a direct
    /// solve unless asked for with `Rope::solver_mut().set_direct_residual(true)`.
    pub residual: Real,
    /// Why the last velocity solve stopped.
    pub stop: StopReason,
    /// Projection or implicit-Newton iterations taken in the step (linear solves each).
    pub newton_iterations: u32,
    /// Largest relative violation `max_k |g_k| / l_k` after the step.
    pub max_rel_violation: Real,
    /// Kinetic energy `sum_i m_i |v_i|^2 / 2` after the step.
    pub kinetic_energy: Real,
    /// Substeps in which the stabilisation limiter cut the correction (see [`Rope::step`]).
    pub stabilisation_limited: u32,
    /// Substeps taken (`RopeMethod::substeps`, or more by the stability rule).
    pub substeps: u32,
    /// Each phase's time in this step (zero unless [`Rope::set_timings`] is on): `solve` the
    /// substep rule, the rows and the velocity solves (with the limiter, the projection, or
    /// the implicit methods' Newton iterations, which include their integration),
    /// `integrate` the SPOOK step's `x += h v`; `broad` and `narrow` stay zero.
    pub phases: PhaseTimes,
}

/// A rope: particle state (SoA), its constraint rows and its solver. Built by
/// [`RopeDesc::build`]; every buffer a step needs is allocated there.
#[derive(Clone, Debug)]
pub struct Rope {
    pub(super) x: Vec<Vec3>,
    pub(super) v: Vec<Vec3>,
    pub(super) mass: Vec<Real>,
    pub(super) inv_mass: Vec<Real>,
    pub(super) rest: Vec<Real>,
    pub(super) gravity: Vec3,
    pub(super) compliance: Real,
    pub(super) damping: Real,
    pub(super) relaxation: Relaxation,
    pub(super) method: RopeMethod,
    pub(super) rows: Vec<Row>,
    pub(super) proj_rows: Vec<Row>,
    pub(super) solver: Solver,
    // scratch
    pub(super) w_eff: Vec<Real>,
    pub(super) dx: Vec<Vec3>,
    pub(super) x_old: Vec<Vec3>,
    pub(super) lambda_acc: Vec<Real>,
    pub(super) kkt: KktLayout,
    pub(super) stab_rhs: Vec<Real>,
    pub(super) stab_dv: Vec<Vec3>,
    pub(super) x_prev: Vec<Vec3>,
    pub(super) v_prev: Vec<Vec3>,
    pub(super) has_prev: bool,
    pub(super) steps: u64,
    /// The body the last particle is joined to ([`Rope::attach_end`]), if any.
    pub(super) attach: Option<Box<super::attach::Attachment>>,
    /// Substep length of the last velocity solve (0 before the first): the multipliers'
    /// impulses over it give the tensions of the stability rule.
    pub(super) last_hs: Real,
    /// Whether a step times its phases ([`Rope::set_timings`]).
    pub(super) timings: bool,
}

impl Rope {
    pub(super) fn from_desc(d: &RopeDesc) -> Result<Self, SpookError> {
        let n = d.positions.len();
        let mut inv_mass: Vec<Real> = d.masses.iter().map(|m| 1.0 / m).collect();
        for &p in &d.pinned {
            inv_mass[p] = 0.0;
        }
        let rest = if d.rest_lengths.is_empty() {
            (0..n - 1)
                .map(|k| (d.positions[k] - d.positions[k + 1]).length())
                .collect()
        } else {
            d.rest_lengths.clone()
        };
        let rows: Vec<Row> = (0..n - 1)
            .map(|k| {
                Row::new(
                    Block::linear(k as u32, Vec3::X),
                    Some(Block::linear(k as u32 + 1, -Vec3::X)),
                )
            })
            .collect();
        for (k, w) in inv_mass.windows(2).enumerate() {
            if w[0] == 0.0 && w[1] == 0.0 && d.compliance == 0.0 {
                return Err(SpookError::InvalidInput {
                    field: "rope.pinned",
                    reason: format!("link {k} joins two pinned particles"),
                });
            }
        }
        let mut solver = Solver::new(&rows, &inv_mass, d.solver, d.gauss_seidel)?;
        // A step does not need the direct solve's residual (one more pass over the rope):
        // `Rope::solver_mut().set_direct_residual(true)` asks for it.
        solver.set_direct_residual(false);
        let inv_mass_kkt = inv_mass.clone();
        let v = if d.velocities.is_empty() {
            vec![Vec3::ZERO; n]
        } else {
            d.velocities.clone()
        };
        let mut rope = Self {
            x: d.positions.clone(),
            v,
            mass: d.masses.clone(),
            inv_mass: inv_mass.clone(),
            rest,
            gravity: d.gravity,
            compliance: d.compliance,
            damping: d.damping,
            relaxation: d.relaxation,
            method: d.method,
            proj_rows: rows.clone(),
            rows,
            solver,
            w_eff: inv_mass,
            dx: vec![Vec3::ZERO; n],
            x_old: vec![Vec3::ZERO; n],
            lambda_acc: vec![0.0; n - 1],
            kkt: KktLayout::new(&inv_mass_kkt),
            stab_rhs: vec![0.0; n - 1],
            stab_dv: vec![Vec3::ZERO; n],
            x_prev: vec![Vec3::ZERO; n],
            v_prev: vec![Vec3::ZERO; n],
            has_prev: false,
            steps: 0,
            attach: None,
            last_hs: 0.0,
            timings: false,
        };
        for i in 0..n {
            if rope.inv_mass[i] == 0.0 {
                rope.v[i] = Vec3::ZERO;
            }
        }
        Ok(rope)
    }

    /// Particle positions.
    #[must_use]
    pub fn positions(&self) -> &[Vec3] {
        &self.x
    }

    /// Particle velocities.
    #[must_use]
    pub fn velocities(&self) -> &[Vec3] {
        &self.v
    }

    /// Particle masses as described (pinned particles have infinite effective mass).
    #[must_use]
    pub fn masses(&self) -> &[Real] {
        &self.mass
    }

    /// Inverse masses (0 for pinned particles).
    #[must_use]
    pub fn inverse_masses(&self) -> &[Real] {
        &self.inv_mass
    }

    /// Sets the velocity of free particle `i` between steps (interactive dragging); the next
    /// step's constraint solve keeps the links, as for any other state.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when `i` is out of range or pinned, or `v` is not finite.
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), SpookError> {
        let bad = |detail: String| {
            Err(SpookError::InvalidInput {
                field: "rope.velocity",
                reason: detail,
            })
        };
        match self.inv_mass.get(i) {
            None => bad(format!("particle {i} of {} does not exist", self.x.len())),
            Some(0.0) => bad(format!("particle {i} is pinned")),
            Some(_) if !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()) => {
                bad(format!("velocity of particle {i} must be finite"))
            }
            Some(_) => {
                self.v[i] = v;
                Ok(())
            }
        }
    }

    /// Applies a velocity change `dv` that a contact solved after this rope's step gave free
    /// particle `i` for the step of length `h` just taken: `v += dv`, `x += h dv` (as the
    /// SPOOK step's `x += h v` would have moved it with the changed velocity).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when `i` is out of range or pinned, or `dv` or `h` is not
    /// finite.
    pub fn apply_velocity_change(&mut self, i: usize, dv: Vec3, h: Real) -> Result<(), SpookError> {
        let bad = |detail: String| {
            Err(SpookError::InvalidInput {
                field: "rope.velocity",
                reason: detail,
            })
        };
        match self.inv_mass.get(i) {
            None => bad(format!("particle {i} of {} does not exist", self.x.len())),
            Some(0.0) => bad(format!("particle {i} is pinned")),
            Some(_) if !(dv.is_finite() && h.is_finite()) => {
                bad(format!("velocity change of particle {i} must be finite"))
            }
            Some(_) => {
                self.v[i] += dv;
                self.x[i] += h * dv;
                Ok(())
            }
        }
    }

    /// Link rest lengths.
    #[must_use]
    pub fn rest_lengths(&self) -> &[Real] {
        &self.rest
    }

    /// Link multipliers of the last velocity solve (impulses over the last substep; the link
    /// tension is `-lambda / h_sub`, positive when pulling).
    #[must_use]
    pub fn lambdas(&self) -> impl ExactSizeIterator<Item = Real> + '_ {
        self.rows.iter().map(|r| r.lambda)
    }

    /// Steps taken since the rope was built.
    #[must_use]
    pub fn step_count(&self) -> u64 {
        self.steps
    }

    /// The solver in use ([`SolverKind::Direct`] or [`SolverKind::GaussSeidel`]).
    #[must_use]
    pub fn solver_kind(&self) -> SolverKind {
        self.solver.kind()
    }

    /// The constraint graph's shape ([`GraphShape::Chain`] for a rope).
    #[must_use]
    pub fn shape(&self) -> GraphShape {
        self.solver.shape()
    }

    /// Mutable access to the solver (e.g. to change Gauss–Seidel settings between steps).
    pub fn solver_mut(&mut self) -> &mut Solver {
        &mut self.solver
    }

    /// Whether each step times its phases into [`StepStats::phases`] (`std::time::Instant`).
    /// Off by default: a step then reads no clock. Timings never change the physics: the same
    /// bits either way.
    pub fn set_timings(&mut self, on: bool) {
        self.timings = on;
    }

    /// The step method.
    #[must_use]
    pub fn method(&self) -> RopeMethod {
        self.method
    }

    /// Kinetic energy `sum_i m_i |v_i|^2 / 2` over particles of finite mass.
    #[must_use]
    pub fn kinetic_energy(&self) -> Real {
        (0..self.x.len())
            .filter(|&i| self.inv_mass[i] > 0.0)
            .map(|i| 0.5 * self.mass[i] * self.v[i].length_squared())
            .sum()
    }

    /// Gravitational potential energy `-sum_i m_i g . x_i` over particles of finite mass.
    #[must_use]
    pub fn potential_energy(&self) -> Real {
        (0..self.x.len())
            .filter(|&i| self.inv_mass[i] > 0.0)
            .map(|i| -self.mass[i] * self.gravity.dot(self.x[i]))
            .sum()
    }

    /// Largest relative violation `max_k | |x_k - x_{k+1}| - l_k | / l_k`.
    #[must_use]
    pub fn max_rel_violation(&self) -> Real {
        max_rel_violation(&self.x, &self.rest)
    }

    /// Advances the rope by `h`: per substep of `h_s = h / substeps`, either the SPOOK velocity
    /// step (rows `g_k = |x_k - x_{k+1}| - l_k`, `G_k = [u_k, -u_k]`, `u_k` the unit link
    /// direction; `q_k = -a g_k + b G_k v0`; `v* = v0 + h_s g`; solve `D lambda = q - G v*`;
    /// `v = v* + M^-1 G^T lambda`; `x += h_s v`; then the optional position projection) or the
    /// implicit position step ([`RopeMethod`]).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] for `h` not finite and positive; [`SpookError::Diverged`] naming
    /// the step (counted from 1) and the quantity when a position or velocity becomes non-finite or a link
    /// stretches beyond 1000 %; [`SpookError::NotPositiveDefinite`] from the direct solver.
    pub fn step(&mut self, h: Real) -> Result<StepStats, SpookError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SpookError::InvalidInput {
                field: "time step h",
                reason: format!("{h} (must be finite and > 0)"),
            });
        }
        if self.attach.is_some() {
            return Err(SpookError::InvalidInput {
                field: "rope attachment",
                reason: "the rope's end is attached to a body: step it with Rope::step_attached"
                    .into(),
            });
        }
        let mut clock = PhaseClock::start(self.timings);
        let substeps = self.stable_substeps(h);
        let hs = h / Real::from(substeps);
        let p = SpookParams::substep(h, substeps, self.compliance, self.relaxation)?;
        let mut phases = PhaseTimes::default();
        let mut stats = StepStats {
            iterations: 0,
            residual: 0.0,
            stop: StopReason::Converged,
            newton_iterations: 0,
            max_rel_violation: 0.0,
            kinetic_energy: 0.0,
            stabilisation_limited: 0,
            substeps,
            phases: PhaseTimes::default(),
        };
        for _ in 0..substeps {
            if self.method.implicit_midpoint > 0 {
                stats.newton_iterations += self.newton_substep(hs, Scheme::Midpoint)?;
            } else if self.method.implicit_bdf2 > 0 {
                stats.newton_iterations += self.newton_substep(hs, Scheme::Bdf2)?;
            } else if self.method.implicit_newton > 0 {
                stats.newton_iterations += self.newton_substep(hs, Scheme::BackwardEuler)?;
            } else if self.method.implicit_iterations > 0 {
                stats.newton_iterations += self.implicit_substep(hs)?;
            } else {
                let (s, limited) = self.spook_substep(hs, &p, &mut clock, &mut phases)?;
                stats.stabilisation_limited += u32::from(limited);
                stats.iterations += s.iterations;
                stats.residual = s.residual;
                stats.stop = s.stop;
                if self.method.projection_iterations > 0 {
                    stats.newton_iterations +=
                        self.project(self.method.projection_iterations, 0.0, false)?;
                }
            }
            phases.solve += clock.lap();
        }
        stats.phases = phases;
        self.finish_step(stats)
    }

    /// The end of every step: the count, the stretch and energy figures, the divergence checks.
    pub(super) fn finish_step(&mut self, mut stats: StepStats) -> Result<StepStats, SpookError> {
        self.steps += 1;
        let step = self.steps;
        stats.max_rel_violation = self.max_rel_violation();
        stats.kinetic_energy = self.kinetic_energy();
        let diverged = |d| Err(SpookError::Diverged(d));
        if let Some(i) = self.x.iter().position(|p| !is_finite_vec(*p)) {
            return diverged(Divergence::non_finite(
                step,
                "position",
                Some(i),
                self.x[i].length(),
            ));
        }
        if let Some(i) = self.v.iter().position(|p| !is_finite_vec(*p)) {
            return diverged(Divergence::non_finite(
                step,
                "velocity",
                Some(i),
                self.v[i].length(),
            ));
        }
        if stats.max_rel_violation.is_nan() || stats.max_rel_violation > DIVERGED_STRETCH {
            return diverged(Divergence::past_limit(
                step,
                "relative link stretch",
                None,
                stats.max_rel_violation,
                "largest relative link stretch above 10 (1000 %)",
            ));
        }
        Ok(stats)
    }

    /// The substep count of the stability rule (docs/physics.md#rope-substep-rule).
    ///
    /// The SPOOK velocity step takes the constraint directions at the start of the step, so
    /// the tension's transverse (geometric) stiffness `K = sum_k (T_k / l_k)(I - u_k u_kᵀ)` acts
    /// explicitly: each transverse mode of frequency `omega` is advanced by symplectic Euler,
    /// which turns it by `theta = 2 asin(h omega / 2)` a step. Linear stability ends at
    /// `h omega = 2`; before that the map meets the strong resonances 1:4 (`theta = pi/2`,
    /// `h omega = sqrt 2`) and 1:3 (`h omega = sqrt 3`), where the constraint's nonlinearity
    /// (each step stretches a turning link by `h^2 |v_perp|^2 / (2 l)`, the stabilisation pulls it
    /// back) can feed a finite oscillation: the period-4 limit cycle of the slack chain, whose
    /// tension near the pins puts `h omega` at 1.36-1.80. The rule keeps the fastest mode below
    /// the first resonance: `omega_G^2 = max_i sum_{k at i} 2 T_k / (l_k m_i)` (Gershgorin's
    /// bound of `M⁻¹ K`, so never below the true `omega_max^2`), `T_k = |lambda_k| / h_s` from
    /// the last solve, and `s = ceil(h omega_G / sqrt 2)` clamped to
    /// `[substeps, max_auto_substeps]`. Only for the plain SPOOK velocity step with the direct
    /// solver (Gauss–Seidel's iteration count interacts with the step, and the implicit steps
    /// treat the geometric stiffness implicitly).
    fn stable_substeps(&self, h: Real) -> u32 {
        let m = &self.method;
        let base = m.substeps;
        // Mutant `substep_rule_off`: always the configured substeps.
        #[cfg(feature = "mutation")]
        if vsim_math::mutation::is("substep_rule_off") {
            return base;
        }
        let plain = m.implicit_iterations == 0
            && m.implicit_newton == 0
            && m.implicit_midpoint == 0
            && m.implicit_bdf2 == 0;
        if m.max_auto_substeps <= base
            || !plain
            || self.solver.kind() != SolverKind::Direct
            || self.last_hs <= 0.0
        {
            return base;
        }
        let n = self.x.len();
        let mut worst: Real = 0.0;
        for i in 0..n {
            if self.inv_mass[i] == 0.0 {
                continue;
            }
            let mut k_sum = 0.0;
            if i > 0 {
                k_sum += self.rows[i - 1].lambda.abs() / self.rest[i - 1];
            }
            if i + 1 < n {
                k_sum += self.rows[i].lambda.abs() / self.rest[i];
            }
            worst = worst.max(2.0 * k_sum * self.inv_mass[i]);
        }
        let h_omega = h * (worst / self.last_hs).sqrt();
        let s = (h_omega / (2.0 as Real).sqrt()).ceil();
        if s.is_nan() {
            return base;
        }
        (s.min(Real::from(m.max_auto_substeps)) as u32).max(base)
    }

    /// One SPOOK velocity step of size `h` with the substep's parameters `p`
    /// (docs/physics.md#spook-parameters, #schur-complement).
    fn spook_substep(
        &mut self,
        h: Real,
        p: &SpookParams,
        clock: &mut PhaseClock,
        phases: &mut PhaseTimes,
    ) -> Result<(SolveStats, bool), SpookError> {
        let p = *p;
        let n = self.x.len();
        let gs = self.method.geometric_stiffness;
        if gs > 0.0 {
            for i in 0..n {
                self.w_eff[i] = 0.0;
            }
        }
        for k in 0..n - 1 {
            let r = self.x[k] - self.x[k + 1];
            let len = r.length();
            let u = r / len;
            let row = &mut self.rows[k];
            row.a.linear = u;
            row.b = Some(Block::linear(k as u32 + 1, -u));
            let gv0 = u.dot(self.v[k] - self.v[k + 1]);
            row.set_spook(&p, len - self.rest[k], gv0);
            self.stab_rhs[k] = -p.a * (len - self.rest[k]);
            if gs > 0.0 {
                // |lambda| / h is the link force; its geometric stiffness is |f| / len.
                let kg = gs * 2.0 * row.lambda.abs() / (h * len);
                self.w_eff[k] += kg;
                self.w_eff[k + 1] += kg;
            }
        }
        let drag = 1.0 / (1.0 + h * self.damping);
        for i in 0..n {
            if self.inv_mass[i] == 0.0 {
                self.v[i] = Vec3::ZERO;
                self.w_eff[i] = 0.0;
                continue;
            }
            let free = self.v[i] * drag + self.gravity * h;
            if gs > 0.0 {
                // M~ v* = M (v0 / (1 + h c) + h g)
                let m = self.mass[i];
                self.w_eff[i] = 1.0 / (m + h * h * self.w_eff[i]);
                self.v[i] = free * (m * self.w_eff[i]);
            } else {
                self.w_eff[i] = self.inv_mass[i];
                self.v[i] = free;
            }
        }
        let stats = self.solver.solve(
            &mut self.rows,
            &mut Bodies {
                inv_mass: &self.w_eff,
                inv_inertia: &[],
                v: &mut self.v,
                w: &mut [],
            },
        )?;
        let limited = self.limit_stabilisation(h);
        self.last_hs = h;
        phases.solve += clock.lap();
        for i in 0..n {
            self.x[i] += self.v[i] * h;
        }
        phases.integrate += clock.lap();
        Ok((stats, limited))
    }

    /// The stabilisation limiter of the direct velocity solve.
    ///
    /// The solve's multipliers split linearly as `lambda = lambda_v + lambda_g`, with
    /// `D lambda_g = -a g` the part that corrects the violation `g`. The velocity part
    /// `M^-1 G^T lambda_v` is an `M`-orthogonal projection of the velocity and never grows
    /// kinetic energy; the correction `dv_g = M^-1 G^T lambda_g` is bounded by the violation
    /// only while `D` is well conditioned. On a nearly degenerate chain (nearly straight
    /// between two pins with links longer than the span) `D` has an eigenvalue `~ theta^2`
    /// and `dv_g ~ a g / theta`: the linearised constraint asks for a jump its curvature does
    /// not allow. The limiter scales `lambda_g` (and `dv_g`) by `s = min(1, rho l_min / (h
    /// max_i |dv_g,i|))`, `rho` = [`RopeMethod::stabilisation_trust`], so the correction moves
    /// no particle by more than `rho` of the shortest link per step (the idea of Box2D v3's
    /// cap on the contact push-out speed). It costs one more back-substitution with the same
    /// factor. At `rho = 0.1` it engages on the slack chain (whose verify scenario sweeps
    /// `rho`) and on plain SPOOK steps that are failing anyway (the 1000x heavy-end rope, where
    /// it delays the divergence from step 76 to 102; `limiter_steps` in `rope_heavy_end.csv`),
    /// never on a rope test or verify method that holds its links.
    fn limit_stabilisation(&mut self, h: Real) -> bool {
        let n = self.x.len();
        if !self.method.stabilisation_trust.is_finite() || !self.solver.resolve(&mut self.stab_rhs)
        {
            return false;
        }
        self.stab_dv.fill(Vec3::ZERO);
        for k in 0..n - 1 {
            let u = self.rows[k].a.linear;
            let lg = self.stab_rhs[k];
            self.stab_dv[k] += u * (lg * self.w_eff[k]);
            self.stab_dv[k + 1] -= u * (lg * self.w_eff[k + 1]);
        }
        let worst = self.stab_dv.iter().map(|d| d.length()).fold(0.0, Real::max) * h;
        let lmin = self.rest.iter().copied().fold(Real::INFINITY, Real::min);
        let cap = self.method.stabilisation_trust * lmin;
        if worst.is_nan() || worst <= cap {
            return false;
        }
        let cut = 1.0 - cap / worst;
        for k in 0..n - 1 {
            self.rows[k].lambda -= cut * self.stab_rhs[k];
        }
        for i in 0..n {
            self.v[i] -= self.stab_dv[i] * cut;
        }
        true
    }

    /// Gauss–Newton projection onto `g(x) + sigma lambda_acc = 0` (sigma = `eps/h^2` when
    /// `compliant`, else 0): up to `iters` solves of `(G M^-1 G^T + sigma) dl = -g - sigma
    /// lambda_acc`, `x += M^-1 G^T dl`. Returns the iterations taken.
    fn project(&mut self, iters: u32, sigma: Real, compliant: bool) -> Result<u32, SpookError> {
        let n = self.x.len();
        let tol = self.method.newton_tolerance;
        if !compliant {
            self.lambda_acc.fill(0.0);
        }
        let mut taken = 0;
        for _ in 0..iters {
            let mut worst: Real = 0.0;
            for k in 0..n - 1 {
                let r = self.x[k] - self.x[k + 1];
                let len = r.length();
                let u = r / len;
                let g = len - self.rest[k];
                worst = worst.max(g.abs() / self.rest[k]);
                let row = &mut self.proj_rows[k];
                row.a.linear = u;
                row.b = Some(Block::linear(k as u32 + 1, -u));
                row.sigma = sigma;
                row.q = -g - sigma * self.lambda_acc[k];
                row.lambda = 0.0;
            }
            if worst <= tol && (!compliant || taken > 0) {
                break;
            }
            self.dx.fill(Vec3::ZERO);
            self.solver.solve(
                &mut self.proj_rows,
                &mut Bodies {
                    inv_mass: &self.inv_mass,
                    inv_inertia: &[],
                    v: &mut self.dx,
                    w: &mut [],
                },
            )?;
            for i in 0..n {
                self.x[i] += self.dx[i];
            }
            for k in 0..n - 1 {
                self.lambda_acc[k] += self.proj_rows[k].lambda;
            }
            taken += 1;
        }
        Ok(taken)
    }

    /// The implicit position step: `x~ = x + h v + h^2 g`, Newton on the constraints, then
    /// `v = (x - x_old)/h`. The velocity-solve rows keep the implied impulses `lambda_acc / h`
    /// ... reported through [`Rope::lambdas`] as `lambda_acc / h` impulses.
    fn implicit_substep(&mut self, h: Real) -> Result<u32, SpookError> {
        let n = self.x.len();
        for i in 0..n {
            self.x_old[i] = self.x[i];
            if self.inv_mass[i] > 0.0 {
                let drag = 1.0 / (1.0 + h * self.damping);
                self.x[i] += (self.v[i] * drag + self.gravity * h) * h;
            }
        }
        self.lambda_acc.fill(0.0);
        let sigma = self.compliance / (h * h);
        let taken = self.project(self.method.implicit_iterations, sigma, true)?;
        for i in 0..n {
            self.v[i] = if self.inv_mass[i] > 0.0 {
                (self.x[i] - self.x_old[i]) / h
            } else {
                Vec3::ZERO
            };
        }
        for k in 0..n - 1 {
            // position multiplier -> velocity impulse
            self.rows[k].lambda = self.lambda_acc[k] / h;
        }
        Ok(taken)
    }
}

/// `max_k | |x_k - x_{k+1}| - l_k | / l_k`.
#[must_use]
pub(crate) fn max_rel_violation(x: &[Vec3], rest: &[Real]) -> Real {
    rest.iter()
        .enumerate()
        .map(|(k, l)| (((x[k] - x[k + 1]).length() - l) / l).abs())
        .fold(0.0, Real::max)
}
