use vsim_math::Real;

/// What one [`ParticleSystem::step`](crate::ParticleSystem::step) did and measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// Candidate pairs of the broad phase over the swept spheres.
    pub candidate_pairs: usize,
    /// `true` when the broad phase rebuilt its octree this step, `false` when it reused the
    /// previous one (frame coherence, see
    /// [`broad_phase_margin`](crate::ParticleConfig::broad_phase_margin)).
    pub broad_phase_rebuilt: bool,
    /// Contacts (touching or penetrating sphere–sphere and sphere–static pairs) handled by the
    /// resting-contact pass at the end of the step.
    pub contacts: usize,
    /// Impulses applied by the event loop (time-of-impact events), elastic or resting.
    pub impacts: usize,
    /// Events popped but dropped because a body's trajectory had changed since.
    pub stale_events: usize,
    /// Bodies that reached `max_events_per_body` in this step.
    pub capped_bodies: usize,
    /// Bodies whose path after an impulse left their broad-phase sphere (their partners were
    /// then found by extra octree queries).
    pub escaped_bodies: usize,
    /// Largest penetration depth \[m\] among the contacts, after the position projection (the
    /// state the step returns).
    pub max_penetration: Real,
    /// Largest penetration depth \[m\] among the contacts before the position projection (what
    /// the event loop and the resting impulses left).
    pub max_penetration_before_projection: Real,
    /// Largest penetration divided by the smaller radius of its contact.
    pub max_penetration_ratio: Real,
    /// Each phase's time in this step (zero unless
    /// [`set_timings`](crate::ParticleSystem::set_timings) is on): `broad` the swept spheres
    /// and the octree's pairs, `narrow` the impact events and their impulses, `integrate` the
    /// free flight to the end of the step, `solve` the resting pass.
    pub phases: vsim_math::PhaseTimes,
}
