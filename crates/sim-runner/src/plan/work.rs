//! Counted work: what a step of each planned system does, counted by the system itself (its
//! step statistics and sizes), priced at fixed prices per kind of operation. The planners
//! choose by it and the verification judges their choice by it, so a plan and its cost ratio
//! against the brute-force cheapest are functions of the scene alone: the same on every
//! machine and under any load, and a planned scene is as deterministic as an unplanned one.
//!
//! **Work units.** One unit is one constraint row (or one spring) touched once by a loop of
//! the solver: a Gauss–Seidel row update, one row built, one body integrated, one spring
//! force evaluated, one nonzero of a factor used once. These operations are each a few tens
//! of flops; the prices below weigh them against each other ([`BODY`], [`ROW_BUILT`],
//! [`ROW_SWEPT`], [`FACTOR_NNZ`], [`SOLVE_NNZ`], [`SPRING`], [`SPRING_JACOBIAN`]). Per system:
//!
//! - **Rigid contacts** ([`rigid_step`]): per substep `B` bodies integrated and `R` contact
//!   rows built (the narrow phase's rows: normal and friction disc); per Gauss–Seidel sweep
//!   `R` rows updated (the direct islands' friction rows included); per factorisation of the
//!   direct islands' factors (`nnz` nonzeros over `r` rows) `nnz · max(1, nnz / r)` (each
//!   nonzero updated once per nonzero of a mean column), and per projected-Newton round (one
//!   solve with the factor) `nnz`. `R` and the factor are the last substep's, counted
//!   for every substep of the step.
//! - **A rope** ([`rope_step`]): per substep `n` particles integrated and `L` link rows built;
//!   per Gauss–Seidel sweep `L` rows; a direct velocity solve of the chain (`L D Lᵀ` without
//!   fill) `L` factor nonzeros factored and used once; a projection or Newton iteration one
//!   more such solve.
//! - **A spring system** ([`spring_substep`]): per substep `P` particles updated and `S`
//!   springs evaluated (the implicit method also assembles each spring's Jacobian block); per
//!   conjugate-gradient iteration one product with the stiffness (`S` springs) and `P`
//!   particles' vector updates.
//!
//! Seconds are not the currency: a plan reports the seconds its probes took per work unit
//! (measured on the running machine) beside its predicted work, as a reading of speed, and
//! the choice never depends on it.

/// One body (particle, sphere) integrated in one substep.
pub const BODY: f64 = 1.0;
/// One constraint row built in one substep (a contact's normal and friction disc, a link).
pub const ROW_BUILT: f64 = 1.0;
/// One row updated in one Gauss–Seidel sweep.
pub const ROW_SWEPT: f64 = 1.0;
/// One update of a factor's nonzero in a numeric factorisation.
pub const FACTOR_NNZ: f64 = 1.0;
/// One nonzero of a factor in one solve with it (forward and back substitution).
pub const SOLVE_NNZ: f64 = 1.0;
/// One spring's force evaluated in one substep.
pub const SPRING: f64 = 1.0;
/// One spring's force and its 3×3 Jacobian block assembled in one implicit substep.
pub const SPRING_JACOBIAN: f64 = 2.0;

/// The counted work of one step of the rigid spheres from its statistics: `s` substeps of
/// `bodies` bodies, the last substep's contact rows and direct factors counted for each.
#[must_use]
pub fn rigid_step(stats: &vsim_rigid::contact::StepStats, bodies: usize, substeps: u32) -> f64 {
    let s = f64::from(substeps.max(1));
    let rows = stats.contacts as f64;
    let nnz = stats.solve.factor_nnz as f64;
    // A factorisation updates each nonzero once per nonzero of its column: `nnz` times the
    // mean column count `nnz / rows` (exact for a chain's factor, one or two per column).
    let per_column = nnz / (stats.solve.direct_rows.max(1) as f64);
    let factor = stats.solve.factorisations as f64 * nnz * per_column.max(1.0) * FACTOR_NNZ
        + stats.solve.rounds as f64 * nnz * SOLVE_NNZ;
    s * (bodies as f64 * BODY + rows * ROW_BUILT + factor)
        + f64::from(stats.iterations) * rows * ROW_SWEPT
}

/// The counted work of one step of a rope of `particles` particles and `links` links with
/// the solver `direct` or Gauss–Seidel, from its statistics.
#[must_use]
pub fn rope_step(
    stats: &vsim_spook_solver::rope::StepStats,
    particles: usize,
    links: usize,
    direct: bool,
) -> f64 {
    let s = f64::from(stats.substeps.max(1));
    let l = links as f64;
    let chain_solve = l * (FACTOR_NNZ + SOLVE_NNZ);
    let velocity = if direct {
        s * chain_solve
    } else {
        f64::from(stats.iterations) * l * ROW_SWEPT
    };
    s * (particles as f64 * BODY + l * ROW_BUILT)
        + velocity
        + f64::from(stats.newton_iterations) * chain_solve
}

/// The counted work of one substep of a spring system of `particles` particles and `springs`
/// springs (`implicit`: with the Jacobian assembly) and of one of its CG iterations.
#[must_use]
pub fn spring_substep(particles: usize, springs: usize, implicit: bool) -> (f64, f64) {
    let p = particles as f64;
    let s = springs as f64;
    if implicit {
        (p * BODY + s * SPRING_JACOBIAN, p * BODY + s * SPRING)
    } else {
        (p * BODY + s * SPRING, 0.0)
    }
}

/// Seconds per work unit measured by a search: its wall time over the work it counted
/// (`None` when it counted none).
#[must_use]
pub fn seconds_per_unit(seconds: f64, work: f64) -> Option<f64> {
    (work > 0.0 && seconds.is_finite()).then(|| seconds / work)
}

/// A rope's particles and links.
#[must_use]
pub fn rope_size(rope: &vsim_spook_solver::Rope) -> (usize, usize) {
    (rope.positions().len(), rope.rest_lengths().len())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The counted work of a Gauss–Seidel rope step against the count by hand: 2 substeps of
    /// 5 particles and 4 links, 12 sweeps in all, no projection.
    #[test]
    fn a_rope_steps_work_counts_its_rows() {
        let stats = vsim_spook_solver::rope::StepStats {
            iterations: 12,
            residual: 0.0,
            stop: vsim_spook_solver::StopReason::IterationCap,
            newton_iterations: 0,
            max_rel_violation: 0.0,
            kinetic_energy: 0.0,
            stabilisation_limited: 0,
            substeps: 2,
        };
        assert_eq!(
            rope_step(&stats, 5, 4, false),
            2.0 * (5.0 + 4.0) + 12.0 * 4.0
        );
        // Direct: each substep's velocity solve factors and uses 4 nonzeros.
        assert_eq!(rope_step(&stats, 5, 4, true), 2.0 * (5.0 + 4.0) + 2.0 * 8.0);
    }
}
