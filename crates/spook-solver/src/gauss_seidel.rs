use vsim_math::Real;

use crate::row::row_diag;
use crate::{Bodies, Row, SolveStats, StopReason};

/// Order in which a Gauss–Seidel sweep visits the rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SweepOrder {
    /// Rows `0, 1, ..., n-1` every sweep (the report's listing, docs/physics.md#gauss-seidel).
    #[default]
    Forward,
    /// Rows `n-1, ..., 0` every sweep.
    Backward,
    /// Forward and backward sweeps alternating (symmetric Gauss–Seidel); each counts as one
    /// iteration.
    Symmetric,
}

/// Settings of the Gauss–Seidel solve.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GsSettings {
    /// Largest number of sweeps.
    pub max_iterations: u32,
    /// Stop when the monitored residual `sqrt(xi)` of a sweep is at most this (velocity units,
    /// m/s for distance rows). 0 runs to the cap.
    pub tolerance: Real,
    /// Sweep order.
    pub order: SweepOrder,
    /// Start from each row's `lambda` (the previous step's) instead of 0.
    pub warm_start: bool,
}

impl Default for GsSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-10,
            order: SweepOrder::Forward,
            warm_start: true,
        }
    }
}

/// Projected Gauss–Seidel on the Schur complement, in the velocity form of the report's listing
/// (docs/physics.md#gauss-seidel, Lacoursière's "Using Gauss–Seidel for multibody problems").
///
/// `bodies.v` holds `M^-1 p` on entry. With `D_kk = sum_b G_kb M_bb^-1 G_kb^T + Sigma_kk`,
/// each visit of row `k` computes the local residual from scratch and updates
///
/// ```text
/// r_k      = G_k v + Sigma_kk lambda_k - q_k
/// lambda_k <- clamp(lambda_k - r_k / D_kk, lo_k, hi_k)     (accumulated lambda is clamped)
/// z        = lambda_k(new) - lambda_k(old)
/// v_b      <- v_b + M_bb^-1 G_kb^T z                         (bodies of row k)
/// ```
///
/// so that `v = M^-1 (G^T lambda + p)` holds throughout. The error monitored per sweep is
/// `xi = sum_k (D_kk z_k)^2`, which for an unclamped row is the local residual `r_k^2` the
/// listing accumulates, and for a clamped row the projected residual; it is zero exactly at a
/// fixed point (the solution of the linear or mixed complementarity problem). The solve stops
/// when `sqrt(xi) <= tolerance` ([`StopReason::Converged`]) or after `max_iterations` sweeps
/// ([`StopReason::IterationCap`]). `diag` is scratch of length `rows.len()`.
pub(crate) fn solve(
    rows: &mut [Row],
    bodies: &mut Bodies<'_>,
    s: &GsSettings,
    diag: &mut [Real],
) -> SolveStats {
    let ang = bodies.angular();
    let n = rows.len();
    for (k, row) in rows.iter_mut().enumerate() {
        diag[k] = row_diag(row, bodies.inv_mass, bodies.inv_inertia);
        if s.warm_start {
            row.lambda = row.lambda.clamp(row.lo, row.hi);
            if row.lambda != 0.0 {
                bodies.apply_row(row, row.lambda, ang);
            }
        } else {
            row.lambda = 0.0;
        }
    }
    let mut stats = SolveStats {
        iterations: 0,
        residual: 0.0,
        stop: StopReason::IterationCap,
    };
    if n == 0 {
        stats.stop = StopReason::Converged;
        return stats;
    }
    for it in 0..s.max_iterations {
        let backward = match s.order {
            SweepOrder::Forward => false,
            SweepOrder::Backward => true,
            SweepOrder::Symmetric => it % 2 == 1,
        };
        let mut xi = 0.0;
        for j in 0..n {
            let k = if backward { n - 1 - j } else { j };
            let row = &mut rows[k];
            let dkk = diag[k];
            if dkk <= 0.0 {
                continue;
            }
            let r = bodies.row_vel(row, ang) + row.sigma * row.lambda - row.q;
            let new = (row.lambda - r / dkk).clamp(row.lo, row.hi);
            let z = new - row.lambda;
            row.lambda = new;
            bodies.apply_row(row, z, ang);
            let e = dkk * z;
            xi += e * e;
        }
        stats.iterations = it + 1;
        stats.residual = xi.sqrt();
        if stats.residual <= s.tolerance {
            stats.stop = StopReason::Converged;
            break;
        }
    }
    stats
}

/// The true residual `sqrt(sum_k r_k^2)`, `r_k = G_k v + Sigma_kk lambda_k - q_k`, of the current
/// velocities and multipliers (the listing's initial `xi`), for equality rows. For bounded rows
/// use [`projected_residual`].
#[must_use]
pub fn residual(rows: &[Row], bodies: &Bodies<'_>) -> Real {
    let ang = bodies.angular();
    rows.iter()
        .map(|r| {
            let e = bodies.row_vel(r, ang) + r.sigma * r.lambda - r.q;
            e * e
        })
        .sum::<Real>()
        .sqrt()
}

/// The natural residual of the mixed complementarity problem,
/// `sqrt(sum_k (lambda_k - clamp(lambda_k - r_k, lo_k, hi_k))^2)`: zero exactly when every row
/// satisfies `lo <= lambda <= hi` with `r >= 0` at `lambda = lo`, `r <= 0` at `lambda = hi`
/// and `r = 0` strictly between.
#[must_use]
pub fn projected_residual(rows: &[Row], bodies: &Bodies<'_>) -> Real {
    let ang = bodies.angular();
    rows.iter()
        .map(|row| {
            let r = bodies.row_vel(row, ang) + row.sigma * row.lambda - row.q;
            let e = row.lambda - (row.lambda - r).clamp(row.lo, row.hi);
            e * e
        })
        .sum::<Real>()
        .sqrt()
}
