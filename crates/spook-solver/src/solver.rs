use vsim_math::{Real, Vec3};

use crate::chain::ChainLdl;
use crate::gauss_seidel::{self, GsSettings};
use crate::graph::{self, GraphShape};
use crate::row::check_rows;
use crate::tree::TreeLdl;
use crate::{Bodies, Row, SpookError};

/// Which linear solver a system uses for the Schur complement system (docs/physics.md#schur-complement).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum SolverKind {
    /// Projected Gauss–Seidel ([`GsSettings`]); handles bounded rows.
    GaussSeidel,
    /// Sparse `L D L^T` (exact to rounding; O(n) on chains and trees, with fill-in on loops).
    /// Equality rows only.
    Direct,
    /// Direct where the graph is a chain or tree and no row is bounded, else Gauss–Seidel.
    #[default]
    Auto,
}

/// Why a solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum StopReason {
    /// Gauss–Seidel's monitored residual reached the tolerance.
    Converged,
    /// Gauss–Seidel ran `max_iterations` sweeps without reaching the tolerance.
    IterationCap,
    /// A direct solve (exact to rounding).
    Direct,
}

/// What one solve measured.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolveStats {
    /// Gauss–Seidel sweeps (0 for a direct solve).
    pub iterations: u32,
    /// Gauss–Seidel: the last sweep's monitored `sqrt(xi)`; direct: the true residual
    /// `|G v + Sigma lambda - q|`.
    pub residual: Real,
    /// Why the solve stopped.
    pub stop: StopReason,
}

/// A constraint solver built for a fixed row structure (which bodies each row touches and which
/// of them are pinned): the graph's shape is detected once, and the direct solver's pattern and
/// scratch are allocated once; each [`Solver::solve`] only fills numbers.
///
/// ```
/// use vsim_math::Vec3;
/// use vsim_spook_solver::{Block, Bodies, GsSettings, Row, Solver, SolverKind, StopReason};
/// // A particle of mass 2 hanging from a pinned one by a rigid link along y.
/// let inv_mass = [0.0, 0.5];
/// let u = Vec3::Y;
/// let mut rows = [Row::new(Block::linear(0, -u), Some(Block::linear(1, u)))];
/// let mut solver = Solver::new(&rows, &inv_mass, SolverKind::Auto, GsSettings::default())?;
/// let mut v = [Vec3::ZERO, Vec3::new(0.0, -0.1, 0.0)]; // falling at 0.1 m/s
/// let stats = solver.solve(&mut rows, &mut Bodies { inv_mass: &inv_mass, inv_inertia: &[], v: &mut v, w: &mut [] })?;
/// assert_eq!(stats.stop, StopReason::Direct);
/// assert!(v[1].length() < 1e-15); // the link stops it (q = 0)
/// assert!((rows[0].lambda - 0.2).abs() < 1e-15); // impulse m * dv
/// # Ok::<(), vsim_spook_solver::SpookError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Solver {
    shape: GraphShape,
    kind: SolverKind,
    gs: GsSettings,
    tree: Option<TreeLdl>,
    /// The fused tridiagonal solve of a chain (linear rows), used in place of `tree`.
    chain: Option<ChainLdl>,
    /// Use `tree` even where `chain` exists (the reference path; [`Solver::set_generic_direct`]).
    generic: bool,
    /// Compute the direct solve's true residual ([`Solver::set_direct_residual`]).
    direct_residual: bool,
    /// The last direct solve went through `chain`.
    last_chain: bool,
    n_rows: usize,
    n_bodies: usize,
    diag: Vec<Real>,
    rhs: Vec<Real>,
}

impl Solver {
    /// Builds a solver for `rows` over bodies with inverse masses `inv_mass` (zero = pinned; a
    /// pinned body does not connect the rows that touch it).
    ///
    /// # Errors
    /// [`SpookError::BodyOutOfRange`] or [`SpookError::InvalidInput`] for bad rows or masses;
    /// [`SpookError::BoundedRowInDirectSolve`] when `kind` is [`SolverKind::Direct`] and a row
    /// is bounded.
    pub fn new(
        rows: &[Row],
        inv_mass: &[Real],
        kind: SolverKind,
        gs: GsSettings,
    ) -> Result<Self, SpookError> {
        Self::with_dynamic_mask(rows, inv_mass, &[], kind, gs)
    }

    /// As [`Solver::new`], with `dynamic[b]` marking bodies that move through their inertia even
    /// when `inv_mass[b] == 0` (6-DOF bodies); may be empty.
    ///
    /// # Errors
    /// As [`Solver::new`].
    pub fn with_dynamic_mask(
        rows: &[Row],
        inv_mass: &[Real],
        dynamic: &[bool],
        kind: SolverKind,
        gs: GsSettings,
    ) -> Result<Self, SpookError> {
        check_rows(rows, inv_mass.len())?;
        if let Some(i) = inv_mass.iter().position(|m| !(m.is_finite() && *m >= 0.0)) {
            return Err(SpookError::InvalidInput {
                field: "inverse mass",
                reason: format!("body {i}: {}", inv_mass[i]),
            });
        }
        if gs.tolerance.is_nan() || gs.tolerance < 0.0 {
            return Err(SpookError::InvalidInput {
                field: "Gauss-Seidel tolerance",
                reason: format!("{} (must be >= 0)", gs.tolerance),
            });
        }
        let an = graph::analyse(rows, inv_mass, dynamic);
        let bounded = rows.iter().position(Row::is_bounded);
        let resolved = match kind {
            SolverKind::Direct => {
                if let Some(k) = bounded {
                    return Err(SpookError::BoundedRowInDirectSolve {
                        row: k,
                        lo: rows[k].lo,
                        hi: rows[k].hi,
                    });
                }
                SolverKind::Direct
            }
            SolverKind::GaussSeidel => SolverKind::GaussSeidel,
            SolverKind::Auto => {
                if bounded.is_none() && matches!(an.shape, GraphShape::Chain | GraphShape::Tree) {
                    SolverKind::Direct
                } else {
                    SolverKind::GaussSeidel
                }
            }
        };
        let tree = (resolved == SolverKind::Direct).then(|| TreeLdl::build(rows, &an));
        let chain = (resolved == SolverKind::Direct && an.shape == GraphShape::Chain)
            .then(|| ChainLdl::build(rows, &an))
            .flatten();
        Ok(Self {
            shape: an.shape,
            kind: resolved,
            gs,
            tree,
            chain,
            generic: false,
            direct_residual: true,
            last_chain: false,
            n_rows: rows.len(),
            n_bodies: inv_mass.len(),
            diag: vec![0.0; rows.len()],
            rhs: vec![0.0; rows.len()],
        })
    }

    /// The constraint graph's shape, detected at build time.
    #[must_use]
    pub fn shape(&self) -> GraphShape {
        self.shape
    }

    /// The solver in use: [`SolverKind::Direct`] or [`SolverKind::GaussSeidel`] (never `Auto`).
    #[must_use]
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// Entries the direct factor has beyond those of `D` (0 on chains and trees).
    #[must_use]
    pub fn fill_in(&self) -> usize {
        self.tree.as_ref().map_or(0, |t| t.fill_in)
    }

    /// Rows the last direct factorisation found dependent on others (zero pivots: a singular
    /// `D`, e.g. a chain laid straight between two pins); 0 for Gauss–Seidel.
    #[must_use]
    pub fn dependent_rows(&self) -> usize {
        match (&self.chain, &self.tree) {
            (Some(c), _) if self.last_chain => c.null_count(),
            (_, Some(t)) => t.null_count(),
            _ => 0,
        }
    }

    /// Whether a direct solve computes its true residual `|G v + Sigma lambda - q|` (one more
    /// pass over the rows and bodies) for [`SolveStats::residual`]; default `true`. Without it
    /// the direct solve reports `residual = NaN` (not computed).
    pub fn set_direct_residual(&mut self, on: bool) {
        self.direct_residual = on;
    }

    /// Whether the direct solve of a chain goes through the generic tree factor instead of the
    /// fused chain solve (the reference path, for tests and benchmarks; default `false`).
    #[doc(hidden)]
    pub fn set_generic_direct(&mut self, on: bool) {
        self.generic = on;
    }

    /// Whether this solver has the fused chain path (a [`GraphShape::Chain`] of two-body rows
    /// solved directly): see the crate docs' direct solve.
    #[must_use]
    pub fn has_chain_path(&self) -> bool {
        self.chain.is_some()
    }

    /// Solves `D x = rhs` (row numbering) with the factor of the last direct [`Solver::solve`],
    /// in place; `false` (and `rhs` untouched) when the solver is Gauss–Seidel. For a second
    /// right-hand side at the cost of one back-substitution (the rope's stabilisation limiter).
    pub fn resolve(&mut self, rhs: &mut [Real]) -> bool {
        if rhs.len() == self.n_rows && self.last_chain {
            if let Some(chain) = &mut self.chain {
                chain.solve(rhs);
                return true;
            }
        }
        match (&mut self.tree, self.kind) {
            (Some(tree), SolverKind::Direct) if rhs.len() == self.n_rows => {
                tree.solve(rhs);
                true
            }
            _ => false,
        }
    }

    /// The Gauss–Seidel settings.
    #[must_use]
    pub fn gs_settings(&self) -> GsSettings {
        self.gs
    }

    /// Replaces the Gauss–Seidel settings (iteration cap, tolerance, order, warm start).
    pub fn set_gs_settings(&mut self, gs: GsSettings) {
        self.gs = gs;
    }

    /// Solves `D lambda = q - G M^-1 p` (docs/physics.md#schur-complement) for the rows' `lambda` and sets
    /// `bodies.v` (and `w`) from `M^-1 p` on entry to `M^-1 (G^T lambda + p)`.
    ///
    /// The direct path forms `b_k = q_k - G_k v`, factors `D` (see the crate docs) and applies
    /// `v += M^-1 G^T lambda`; the Gauss–Seidel path is [`GsSettings`]' projected sweep.
    ///
    /// # Errors
    /// [`SpookError::StructureMismatch`] if the row count differs from build time;
    /// [`SpookError::InvalidInput`] for inconsistent body slices;
    /// [`SpookError::NotPositiveDefinite`] if the direct factorisation meets a negative or
    /// non-finite pivot (a singular `D` is not an error: dependent rows get the minimum-norm
    /// least-squares multipliers, see [`Solver::dependent_rows`]).
    pub fn solve(
        &mut self,
        rows: &mut [Row],
        bodies: &mut Bodies<'_>,
    ) -> Result<SolveStats, SpookError> {
        if rows.len() != self.n_rows || bodies.inv_mass.len() != self.n_bodies {
            return Err(SpookError::StructureMismatch {
                expected: self.n_rows,
                bodies: self.n_bodies,
                got: rows.len(),
            });
        }
        if bodies.v.len() != self.n_bodies
            || bodies.w.len() != bodies.inv_inertia.len()
            || !(bodies.w.is_empty() || bodies.w.len() == self.n_bodies)
        {
            return Err(SpookError::InvalidInput {
                field: "bodies",
                reason: format!(
                    "v: {}, w: {}, inv_inertia: {} for {} bodies",
                    bodies.v.len(),
                    bodies.w.len(),
                    bodies.inv_inertia.len(),
                    self.n_bodies
                ),
            });
        }
        let ang = bodies.angular();
        if let (Some(chain), SolverKind::Direct, false) = (&mut self.chain, self.kind, self.generic)
        {
            // The fused chain path reads linear blocks only.
            if !ang
                || rows.iter().all(|r| {
                    r.a.angular == Vec3::ZERO && r.b.is_none_or(|b| b.angular == Vec3::ZERO)
                })
            {
                chain.solve_rows(rows, bodies.inv_mass, bodies.v)?;
                self.last_chain = true;
                return Ok(self.direct_stats(rows, bodies));
            }
        }
        match (&mut self.tree, self.kind) {
            (Some(tree), SolverKind::Direct) => {
                for (k, row) in rows.iter().enumerate() {
                    self.rhs[k] = row.q - bodies.row_vel(row, ang);
                }
                tree.factor(rows, bodies.inv_mass, bodies.inv_inertia)?;
                tree.solve(&mut self.rhs);
                for (k, row) in rows.iter_mut().enumerate() {
                    row.lambda = self.rhs[k];
                    bodies.apply_row(row, row.lambda, ang);
                }
                self.last_chain = false;
                Ok(self.direct_stats(rows, bodies))
            }
            _ => Ok(gauss_seidel::solve(rows, bodies, &self.gs, &mut self.diag)),
        }
    }

    fn direct_stats(&self, rows: &[Row], bodies: &Bodies<'_>) -> SolveStats {
        SolveStats {
            iterations: 0,
            residual: if self.direct_residual {
                gauss_seidel::residual(rows, bodies)
            } else {
                Real::NAN
            },
            stop: StopReason::Direct,
        }
    }
}
