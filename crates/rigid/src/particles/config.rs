use vsim_math::{Real, Vec3};
use vsim_octree::OctreeConfig;

use crate::RigidError;
use crate::config::{bad, check_world, non_negative, positive};

/// Parameters of a [`ParticleSystem`](crate::ParticleSystem).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct ParticleConfig {
    /// Constant gravitational acceleration `g` \[m/s²\]; default `(0, -9.81, 0)`.
    pub gravity: Vec3,
    /// Broad-phase parameters.
    pub octree: OctreeConfig,
    /// Rest speed as a multiple of `|g| h`: an impact whose normal approach speed is below
    /// `v_rest = max(rest_speed_factor |g| h, rest_speed_min)` is treated as resting
    /// (`e = 0`). This cuts the infinite (Zeno) cascade of a settling ball. Default 2.
    pub rest_speed_factor: Real,
    /// Lower bound of the rest speed \[m/s\], used when gravity is zero. Default `1e-6`.
    pub rest_speed_min: Real,
    /// Largest number of impulses one body takes part in within one event loop; beyond it the
    /// body flies free for the rest of the step and the resting pass resolves what remains.
    /// Default 32.
    pub max_events_per_body: u32,
    /// Gauss–Seidel sweeps of the resting-contact velocity pass. Default 20.
    pub contact_iterations: u32,
    /// Gauss–Seidel sweeps of the position projection. Default 8.
    pub projection_iterations: u32,
    /// Gap, relative to the smaller radius, under which two surfaces count as touching at the
    /// start of an event search (then only an approach faster than the rest speed is an
    /// impact). Default `1e-9`.
    pub touch_tolerance: Real,
    /// Gap, relative to the smaller radius, within which a non-touching pair at the end of the
    /// step is still watched by the position projection (so that pushing one overlap apart
    /// cannot silently create another). Default 0.1.
    pub contact_margin: Real,
    /// Frame coherence of the broad phase, relative to the smallest radius: the octree is
    /// built over the swept spheres grown by `broad_phase_margin * r_min` and reused while no
    /// swept sphere drifts further than that (see [`vsim_octree::CoherentPairs`]); the
    /// candidate pairs are the same set either way. 0 rebuilds whenever anything moved.
    /// Default 0.25.
    pub broad_phase_margin: Real,
}

impl Default for ParticleConfig {
    fn default() -> Self {
        Self {
            gravity: Vec3::new(0.0, -9.81, 0.0),
            octree: OctreeConfig::default(),
            rest_speed_factor: 2.0,
            rest_speed_min: 1e-6,
            max_events_per_body: 32,
            contact_iterations: 20,
            projection_iterations: 8,
            touch_tolerance: 1e-9,
            contact_margin: 0.1,
            broad_phase_margin: 0.25,
        }
    }
}

impl ParticleConfig {
    /// The rest speed `v_rest = max(rest_speed_factor |g| h, rest_speed_min)` for step `h`.
    #[must_use]
    pub fn rest_speed(&self, h: Real) -> Real {
        (self.rest_speed_factor * self.gravity.length() * h).max(self.rest_speed_min)
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), RigidError> {
        check_world(self.gravity, &self.octree)?;
        non_negative("rest_speed_factor", self.rest_speed_factor)?;
        positive("rest_speed_min", self.rest_speed_min)?;
        if self.max_events_per_body == 0 {
            return bad("max_events_per_body", "must be >= 1");
        }
        non_negative("touch_tolerance", self.touch_tolerance)?;
        non_negative("contact_margin", self.contact_margin)?;
        non_negative("broad_phase_margin", self.broad_phase_margin)
    }
}
