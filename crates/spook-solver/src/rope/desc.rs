use vsim_math::{Real, Vec3, is_finite_vec};

use crate::{GsSettings, Relaxation, SolverKind, SpookError};

use super::Rope;

/// How a rope step is taken. The fields combine; the default is plain SPOOK (one velocity solve
/// per step, then `x += h v`).
///
/// The remedies for stiff, heavily loaded chains (docs/physics.md#rope-remedies):
/// - `substeps`: `n` SPOOK steps of `h/n` per step (more when the stability rule of
///   `max_auto_substeps` asks for them);
/// - `projection_iterations`: after each (sub)step, Gauss–Newton iterations of a position
///   projection: solve `G M^-1 G^T dl = -g(x)`, move `x += M^-1 G^T dl`, repeat (velocities
///   untouched), until the largest relative violation is below `newton_tolerance`;
/// - `geometric_stiffness`: Andrews, Teichmann & Kry (2017): the velocity solve uses
///   `M~ = M + h^2 K~`, `K~` the diagonal bound `K~_ii = sum_k 2 |lambda_k| / (h |x_k - x_{k+1}|)`
///   of the constraint forces' geometric stiffness `(lambda/h) d^2 g / dx^2`, from the previous
///   step's impulses `lambda`. It damps the transverse modes the linearised constraint misses;
///   `geometric_stiffness` scales `K~` (0 = off, 1 = the paper's bound);
/// - `implicit_iterations > 0` replaces the velocity solve by an implicit position step: predict
///   `x~ = x + h v + h^2 g`, then Newton iterations on `g(x) + (eps/h^2) lambda = 0`,
///   `x = x~ + M^-1 sum_j G(x_j)^T dl_j` (each a direct O(n) chain solve with the Jacobian at the
///   current iterate: Gauss–Newton / Goldenthal et al. 2007's fast projection, XPBD's compliance
///   term), and set `v = (x - x_old) / h`;
/// - `implicit_newton > 0`: the same implicit step solved by full Newton iterations on the KKT
///   system of positions and multipliers, including the geometric stiffness of the constraint
///   forces (each iteration a banded O(n) `L D Lᵀ`; see `Rope::step`);
/// - `implicit_midpoint > 0`: the implicit midpoint rule with discrete-gradient constraints,
///   solved the same way: it conserves the energy of an inextensible rope to the Newton
///   tolerance instead of damping it (backward-Euler-like steps above lose most of a heavy
///   swing's energy).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RopeMethod {
    /// SPOOK substeps per step (at least 1).
    pub substeps: u32,
    /// Position-projection iterations after each substep (0 = none).
    pub projection_iterations: u32,
    /// Scale of the geometric-stiffness mass term (0 = off).
    pub geometric_stiffness: Real,
    /// Newton iterations of the implicit position step (0 = SPOOK velocity step).
    pub implicit_iterations: u32,
    /// Newton iterations of the nonlinear implicit step on the full KKT system (with the
    /// constraints' geometric stiffness; each a banded O(n) solve). 0 = off; takes precedence
    /// over `implicit_iterations`.
    pub implicit_newton: u32,
    /// Newton iterations of the energy-conserving implicit midpoint step with discrete-gradient
    /// constraints (see `Rope::step`; each a banded O(n) solve). 0 = off; takes precedence over
    /// `implicit_newton` and `implicit_iterations`.
    pub implicit_midpoint: u32,
    /// Newton iterations of the BDF2 implicit step (second-order backward differentiation,
    /// the first step backward Euler; each a banded O(n) solve). 0 = off; after
    /// `implicit_midpoint`, before `implicit_newton`.
    pub implicit_bdf2: u32,
    /// Relative violation at which projection / Newton iterations stop early.
    pub newton_tolerance: Real,
    /// Trust region of the SPOOK stabilisation term in the direct velocity solve: the
    /// violation-correcting part of the impulses moves no particle by more than this fraction
    /// of the shortest link per (sub)step (see `Rope::step`); `INFINITY` = no limit.
    pub stabilisation_trust: Real,
    /// Largest substep count the stability rule may choose for the plain SPOOK step with the
    /// direct solver (see `Rope::step`): each step takes
    /// `s = clamp(ceil(h omega_G / sqrt 2), substeps, max_auto_substeps)` substeps, `omega_G`
    /// the Gershgorin bound of the fastest transverse mode from the last solve's tensions.
    /// At most `substeps` (e.g. 0) = off: always `substeps`.
    pub max_auto_substeps: u32,
}

impl Default for RopeMethod {
    fn default() -> Self {
        Self {
            substeps: 1,
            projection_iterations: 0,
            geometric_stiffness: 0.0,
            implicit_iterations: 0,
            implicit_newton: 0,
            implicit_midpoint: 0,
            implicit_bdf2: 0,
            newton_tolerance: 1e-10,
            stabilisation_trust: 0.1,
            max_auto_substeps: 8,
        }
    }
}

/// Description of a rope: particles, masses, pins, rest lengths, gravity, SPOOK parameters and
/// solver. Plain data (serde with the `serde` feature); [`RopeDesc::build`] checks it.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RopeDesc {
    /// Initial particle positions (at least 2).
    pub positions: Vec<Vec3>,
    /// Initial velocities (empty = at rest).
    pub velocities: Vec<Vec3>,
    /// Particle masses (> 0; the mass of a pinned particle is ignored).
    pub masses: Vec<Real>,
    /// Indices of pinned particles (infinite mass, inverse mass 0, never move).
    pub pinned: Vec<usize>,
    /// Link rest lengths `l_k` (empty = the initial distances).
    pub rest_lengths: Vec<Real>,
    /// Gravitational acceleration.
    pub gravity: Vec3,
    /// Compliance `eps = 1/k` of every link (0 = inextensible).
    pub compliance: Real,
    /// Viscous drag rate `c` [1/s] on every particle: the unconstrained velocity of a step is
    /// `v* = v / (1 + h c) + h g` (implicit drag; 0 = none). Statics (positions and tensions at
    /// rest) are unaffected.
    pub damping: Real,
    /// SPOOK softness of the links (docs/physics.md#spook-parameters): a relaxation time in
    /// seconds ([`Relaxation::Time`], whatever the substeps, configured or taken by the
    /// substep rule) or `d` counted in substeps ([`Relaxation::Substeps`]).
    pub relaxation: Relaxation,
    /// Linear solver.
    pub solver: SolverKind,
    /// Gauss–Seidel settings (used when the solver is Gauss–Seidel).
    pub gauss_seidel: GsSettings,
    /// Step method and remedies.
    pub method: RopeMethod,
}

impl RopeDesc {
    /// `n >= 2` particles of mass `mass` evenly spaced on the segment `start..end`, the first one
    /// pinned, gravity `-9.81 y`, `eps = 0`, relaxation 4 substeps, automatic solver, plain SPOOK.
    #[must_use]
    pub fn straight(n: usize, start: Vec3, end: Vec3, mass: Real) -> Self {
        let n = n.max(2);
        let positions = (0..n)
            .map(|i| start.lerp(end, i as Real / (n - 1) as Real))
            .collect();
        Self {
            positions,
            velocities: Vec::new(),
            masses: vec![mass; n],
            pinned: vec![0],
            rest_lengths: Vec::new(),
            gravity: Vec3::new(0.0, -9.81, 0.0),
            compliance: 0.0,
            damping: 0.0,
            relaxation: Relaxation::Substeps(4.0),
            solver: SolverKind::Auto,
            gauss_seidel: GsSettings::default(),
            method: RopeMethod::default(),
        }
    }

    /// Checks the description and builds the rope (allocating every buffer a step needs).
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] naming the field: fewer than 2 particles, mismatched lengths,
    /// non-finite values, a mass `<= 0`, a pin out of range, a rest length `<= 0`, a zero-length
    /// link, `substeps == 0`, negative compliance, relaxation or geometric-stiffness scale.
    pub fn build(&self) -> Result<Rope, SpookError> {
        let n = self.positions.len();
        let bad =
            |field: &'static str, reason: String| Err(SpookError::InvalidInput { field, reason });
        if n < 2 {
            return bad("rope.positions", format!("{n} particles (need at least 2)"));
        }
        if self.masses.len() != n {
            return bad(
                "rope.masses",
                format!("{} masses for {n} particles", self.masses.len()),
            );
        }
        if !self.velocities.is_empty() && self.velocities.len() != n {
            return bad(
                "rope.velocities",
                format!("{} velocities for {n} particles", self.velocities.len()),
            );
        }
        if let Some(i) = self.positions.iter().position(|p| !is_finite_vec(*p)) {
            return bad("rope.positions", format!("particle {i} is not finite"));
        }
        if let Some(i) = self.velocities.iter().position(|p| !is_finite_vec(*p)) {
            return bad("rope.velocities", format!("particle {i} is not finite"));
        }
        if let Some(i) = self
            .masses
            .iter()
            .position(|m| !(m.is_finite() && *m > 0.0))
        {
            return bad(
                "rope.masses",
                format!("particle {i}: {} (must be finite and > 0)", self.masses[i]),
            );
        }
        if let Some(&p) = self.pinned.iter().find(|&&p| p >= n) {
            return bad("rope.pinned", format!("index {p} >= {n} particles"));
        }
        if !self.rest_lengths.is_empty() && self.rest_lengths.len() != n - 1 {
            return bad(
                "rope.rest_lengths",
                format!("{} lengths for {} links", self.rest_lengths.len(), n - 1),
            );
        }
        if let Some(i) = self
            .rest_lengths
            .iter()
            .position(|l| !(l.is_finite() && *l > 0.0))
        {
            return bad(
                "rope.rest_lengths",
                format!("link {i}: {} (must be > 0)", self.rest_lengths[i]),
            );
        }
        for k in 0..n - 1 {
            if (self.positions[k] - self.positions[k + 1]).length() <= 0.0 {
                return bad(
                    "rope.positions",
                    format!("particles {k} and {} coincide", k + 1),
                );
            }
        }
        if !is_finite_vec(self.gravity) {
            return bad("rope.gravity", "not finite".into());
        }
        if !(self.compliance.is_finite() && self.compliance >= 0.0) {
            return bad(
                "rope.compliance",
                format!("{} (must be >= 0)", self.compliance),
            );
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return bad("rope.damping", format!("{} (must be >= 0)", self.damping));
        }
        self.relaxation.validate("rope.relaxation")?;
        let m = &self.method;
        if m.substeps == 0 {
            return bad("rope.method.substeps", "0 (must be >= 1)".into());
        }
        if !(m.geometric_stiffness.is_finite() && m.geometric_stiffness >= 0.0) {
            return bad(
                "rope.method.geometric_stiffness",
                format!("{} (must be >= 0)", m.geometric_stiffness),
            );
        }
        if m.stabilisation_trust.is_nan() || m.stabilisation_trust <= 0.0 {
            return bad(
                "rope.method.stabilisation_trust",
                format!("{} (must be > 0; infinity = off)", m.stabilisation_trust),
            );
        }
        if !(m.newton_tolerance.is_finite() && m.newton_tolerance >= 0.0) {
            return bad(
                "rope.method.newton_tolerance",
                format!("{} (must be >= 0)", m.newton_tolerance),
            );
        }
        Rope::from_desc(self)
    }
}
