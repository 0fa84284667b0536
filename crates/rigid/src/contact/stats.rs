use vsim_math::Real;
use vsim_spook_solver::ContactStats;

/// What one [`RigidSpheres::step`](crate::RigidSpheres::step) did: counters, and the phases'
/// times when [`RigidSpheres::set_timings`](crate::RigidSpheres::set_timings) is on.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// Candidate pairs from the broad phase.
    pub candidate_pairs: usize,
    /// Contact rows (sphere pairs plus sphere–wall) of the last substep.
    pub contacts: usize,
    /// Contacts of the last substep that found last substep's impulse (warm started).
    pub warm_started: usize,
    /// Gauss–Seidel sweeps run in the step (all substeps).
    pub iterations: u32,
    /// Normal rows solved exactly (direct islands) in the last substep.
    pub direct_rows: usize,
    /// What the contact solver did in the last substep: islands, which were solved directly,
    /// symbolic analyses, factorisations, dependent rows, fallbacks.
    pub solve: ContactStats,
    /// Symbolic analyses of directly solved islands in the step (all substeps): an island
    /// whose contact pattern is new to its cached factor. The one place a step may allocate
    /// after the build (the factor's fill depends on the pattern; see
    /// `ContactSolver::reserve`).
    pub analyses: usize,
    /// `sqrt(sum_k (D_kk dlambda_k)^2)` over the normal rows of the Gauss–Seidel islands in
    /// the last sweep of the last substep (zero at a fixed point of the projected map).
    pub residual: Real,
    /// Impact groups resolved at their time of impact in the step (all substeps): each the
    /// contacts that meet at one instant, solved together (module `impacts`).
    pub impacts: usize,
    /// Of those, groups whose simultaneous solution would have added kinetic energy, so only
    /// their first contact was resolved (alone, then the rest found again).
    pub impacts_alone: usize,
    /// Contacts the impacts added (a body sent beyond its speculative margin; module
    /// `impacts`), all substeps.
    pub impact_contacts: usize,
    /// Impacts left to the solve's restitution target at the start of the step because the
    /// substep's budget of `4 K + 16` groups (`K` contacts) was spent.
    pub impacts_deferred: usize,
    /// Largest penetration (`-gap`, \[m\]) seen by the narrow phase of the last substep.
    pub max_penetration: Real,
    /// Time of each phase over the step's substeps (zero unless
    /// [`set_timings`](crate::RigidSpheres::set_timings) is on): `broad` the octree's
    /// candidate pairs, `narrow` the exact gaps and contacts, `solve` the gravity kick, the
    /// rows and the contact solver, `integrate` positions and orientations.
    pub phases: vsim_math::PhaseTimes,
}
