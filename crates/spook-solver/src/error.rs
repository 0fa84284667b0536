use vsim_math::{Divergence, Real};

/// Everything that can go wrong when building or stepping a constrained system.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SpookError {
    /// A description or input value is out of range (named, with the offending value).
    #[error("invalid {field}: {reason}")]
    InvalidInput {
        /// The field or argument.
        field: &'static str,
        /// What is wrong with it (with the offending value).
        reason: String,
    },
    /// A constraint row references a body index that does not exist.
    #[error("row {row} references body {body}, but there are only {bodies} bodies")]
    BodyOutOfRange {
        /// The row.
        row: usize,
        /// The body index it names.
        body: usize,
        /// How many bodies there are.
        bodies: usize,
    },
    /// The direct solver was asked to solve rows with finite bounds (use Gauss–Seidel).
    #[error("row {row} has bounds [{lo}, {hi}]: the direct solvers handle equality rows only")]
    BoundedRowInDirectSolve {
        /// The row.
        row: usize,
        /// Its lower bound.
        lo: Real,
        /// Its upper bound.
        hi: Real,
    },
    /// A pivot of an LDLᵀ factorisation was not positive: the Schur complement is singular
    /// (e.g. a row touching only pinned bodies with zero compliance, or duplicated rows).
    #[error("Schur complement not positive definite: pivot {pivot} at row {row}")]
    NotPositiveDefinite {
        /// The row (in the caller's numbering).
        row: usize,
        /// The pivot value.
        pivot: Real,
    },
    /// The rows passed to a solve differ in structure from those the solver was built for.
    #[error("solver built for {expected} rows over {bodies} bodies, called with {got} rows")]
    StructureMismatch {
        /// Rows at build time.
        expected: usize,
        /// Bodies at build time.
        bodies: usize,
        /// Rows at solve time.
        got: usize,
    },
    /// A simulation diverged: a particle's position or velocity became non-finite (the first
    /// particle with one, the value the vector's length), or the largest relative link
    /// stretch passed its bound. The step is counted from 1.
    #[error("{0}")]
    Diverged(Divergence),
}
