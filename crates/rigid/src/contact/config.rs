use vsim_math::{Real, Vec3};
use vsim_octree::OctreeConfig;
use vsim_spook_solver::{ContactMethod, Relaxation};

use crate::RigidError;
use crate::config::{bad, check_world, non_negative, positive};

/// Parameters of a [`RigidSpheres`](crate::RigidSpheres) system.
///
/// The solver toggles compose: the report's plain projected Gauss–Seidel is
/// `warm_start = false, substeps = 1, solver = Pgs, direct_chains = false` at a fixed `iterations`
/// ([`RigidConfig::plain`]); the defaults are the best settings measured (see the crate README).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct RigidConfig {
    /// Constant gravitational acceleration `g` \[m/s²\]; default `(0, -9.81, 0)`.
    pub gravity: Vec3,
    /// Broad-phase parameters.
    pub octree: OctreeConfig,
    /// Whether the spheres rotate (inertia `2/5 m r^2`, angular velocity; friction then makes
    /// them roll). Without it no angular array is allocated and the friction rows act on the
    /// centres only. Default `false`.
    pub rotation: bool,
    /// Projected Gauss–Seidel sweeps per (sub)step. Default 20.
    pub iterations: u32,
    /// Substeps per step: the whole narrow phase + solve + integration runs `substeps` times
    /// with `h / substeps` (the broad phase once, with a margin covering the whole step).
    /// Default 1.
    pub substeps: u32,
    /// Start each solve from the impulses of the same contacts (keyed by pair) at the previous
    /// (sub)step. Default `true`.
    pub warm_start: bool,
    /// How each contact island is solved ([`ContactMethod`]): `Auto` (default) decides per
    /// island by its shape, size and mass ratio
    /// ([`AutoRule`](vsim_spook_solver::AutoRule)); `Pgs` is projected Gauss–Seidel
    /// everywhere (with `direct_chains`, chain islands exactly); `Direct` solves the normal
    /// rows of every island exactly (sparse `L D Lᵀ`, active set) with friction by
    /// Gauss–Seidel around them.
    pub solver: ContactMethod,
    /// With `solver = Pgs`: also solve the normal rows of chain islands (each body in at most
    /// two contacts, no cycle: a column) exactly. Ignored by the other methods. Default
    /// `true`.
    pub direct_chains: bool,
    /// SPOOK softness (docs/physics.md#spook-parameters), converted to each substep's
    /// coefficients by [`SpookParams::substep`](vsim_spook_solver::SpookParams::substep): a
    /// relaxation time in seconds ([`Relaxation::Time`]: `substeps` then does not change the
    /// physics) or `d` counted in substeps ([`Relaxation::Substeps`], `d = tau / h_s`).
    /// Default `Substeps(2)`.
    pub relaxation: Relaxation,
    /// SPOOK compliance `eps = 1/k` of the normal rows \[m/N\]; 0 is rigid. Default 0.
    pub compliance: Real,
    /// Restitution applies only to contacts approaching faster than this \[m/s\] (their normal
    /// velocity before gravity's kick of the substep). Default 1.
    pub restitution_threshold: Real,
    /// Sweeps of the restitution pass after the main solve. Impacts are resolved before it, at
    /// their times of impact (module `impacts`); these sweeps only serve what is left: impacts
    /// past the substep's budget of impact groups and rows the solve itself makes approach,
    /// whose target `-e u_n0` they apply (with 0 those end inelastic). Default 4.
    pub restitution_iterations: u32,
    /// Speculative margin relative to the radius: pairs closer than
    /// `margin (r_a + r_b) + reach_a + reach_b` get a row, where
    /// `reach = min((|v| + |g| h) h, MAX_REACH r)` is how far a sphere can close the gap within
    /// the step, capped by its size ([`MAX_REACH`](super::MAX_REACH)) so that a long step does
    /// not make every pair a candidate (a gap `> 0` row only keeps the gap from closing within
    /// the step). Default 0.05.
    pub margin: Real,
    /// A step whose total energy `E = KE + PE` exceeds the largest energy seen so far (at build
    /// time or after a setter) by more than `max_energy_growth` times the energy scale
    /// returns [`RigidError::Diverged`] with quantity `energy`. Default 1.
    pub max_energy_growth: Real,
}

impl Default for RigidConfig {
    fn default() -> Self {
        Self {
            gravity: Vec3::new(0.0, -9.81, 0.0),
            octree: OctreeConfig::default(),
            rotation: false,
            iterations: 20,
            substeps: 1,
            warm_start: true,
            solver: ContactMethod::Auto,
            direct_chains: true,
            relaxation: Relaxation::Substeps(2.0),
            compliance: 0.0,
            restitution_threshold: 1.0,
            restitution_iterations: 4,
            margin: 0.05,
            max_energy_growth: 1.0,
        }
    }
}

impl RigidConfig {
    /// The report's solver: cold-started projected Gauss–Seidel at `iterations` sweeps, one
    /// step, no direct solve.
    #[must_use]
    pub fn plain(iterations: u32) -> Self {
        Self {
            iterations,
            warm_start: false,
            substeps: 1,
            solver: ContactMethod::Pgs,
            direct_chains: false,
            ..Self::default()
        }
    }

    /// The method the contact solver is given: `solver`, with `Pgs` and `direct_chains`
    /// meaning [`ContactMethod::PgsDirectChains`].
    #[must_use]
    pub fn method(&self) -> ContactMethod {
        match self.solver {
            ContactMethod::Pgs if self.direct_chains => ContactMethod::PgsDirectChains,
            m => m,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`RigidError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), RigidError> {
        check_world(self.gravity, &self.octree)?;
        if self.substeps == 0 || self.substeps > 1000 {
            return bad("substeps", "must be in 1..=1000");
        }
        if self.relaxation.validate("relaxation").is_err() {
            return bad("relaxation", "must be finite and >= 0");
        }
        non_negative("compliance", self.compliance)?;
        non_negative("restitution_threshold", self.restitution_threshold)?;
        non_negative("margin", self.margin)?;
        positive("max_energy_growth", self.max_energy_growth)
    }
}
