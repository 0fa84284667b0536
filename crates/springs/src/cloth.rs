//! Cloth builders: a rectangular particle grid with structural, shear and bend springs
//! (Provot 1995), and the report's preset.

use crate::{Integrator, Obstacle, Particle, Spring, SpringError, SpringSystem, SystemConfig};
use vsim_math::{Real, Vec3, is_finite_vec};

/// Which grid particles are pinned. Particle `(i, j)` has index `j * nu + i`; `i` runs along
/// the `u` axis, `j` along `v`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum PinSet {
    /// Nothing pinned (the report's falling cloth).
    #[default]
    None,
    /// The two corners of the first row, `(0, 0)` and `(nu - 1, 0)`.
    TwoCorners,
    /// The whole first row `j = 0`.
    Edge,
    /// The listed particle indices.
    Indices(Vec<u32>),
}

/// Builds a rectangular cloth grid.
///
/// Particle `(i, j)`, `0 <= i < nu`, `0 <= j < nv`, sits at
/// `origin + (i/(nu-1)) u_extent + (j/(nv-1)) v_extent`; its index is `j * nu + i` (the
/// report's loop order). Springs, each with rest length equal to its length at build time
/// (docs/physics.md#cloth): structural `(i,j)-(i+1,j)` and `(i,j)-(i,j+1)`; shear `(i,j)-(i+1,j+1)` and
/// `(i+1,j)-(i,j+1)` (optional); bend `(i,j)-(i+2,j)` and `(i,j)-(i,j+2)` (optional).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ClothBuilder {
    /// Particles along `u` (at least 2).
    pub nu: u32,
    /// Particles along `v` (at least 2).
    pub nv: u32,
    /// Position of particle `(0, 0)`.
    pub origin: Vec3,
    /// Vector from particle `(0, j)` to `(nu - 1, j)`.
    pub u_extent: Vec3,
    /// Vector from particle `(i, 0)` to `(i, nv - 1)`.
    pub v_extent: Vec3,
    /// Mass of every particle.
    pub particle_mass: Real,
    /// Stiffness of structural springs.
    pub structural_stiffness: Real,
    /// Stiffness of shear springs (`None`: no shear springs).
    pub shear_stiffness: Option<Real>,
    /// Stiffness of bend springs (`None`: no bend springs).
    pub bend_stiffness: Option<Real>,
    /// Axial damping of every spring.
    pub spring_damping: Real,
    /// Pinned particles.
    pub pins: PinSet,
    /// System settings (gravity, damping, integrator, limits).
    pub config: SystemConfig,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl ClothBuilder {
    /// A grid of `nu × nv` particles spanning `u_extent` and `v_extent` from `origin`, with
    /// the report's mass, stiffness, damping and gravity, structural and shear springs, no
    /// pins, symplectic Euler.
    #[must_use]
    pub fn grid(nu: u32, nv: u32, origin: Vec3, u_extent: Vec3, v_extent: Vec3) -> Self {
        Self {
            nu,
            nv,
            origin,
            u_extent,
            v_extent,
            particle_mass: 0.5,
            structural_stiffness: 0.5,
            shear_stiffness: Some(0.5),
            bend_stiffness: None,
            spring_damping: 0.0,
            pins: PinSet::None,
            config: SystemConfig::default(),
            obstacles: Vec::new(),
        }
    }

    /// The report's cloth (§2): 21×21 particles at `((i/20)*2, 5, (j/20)*4)`, mass 0.5,
    /// damping force `-0.0125 v`, gravity `(0, -0.00981, 0)`, structural and shear springs
    /// with k = 0.5, explicit Euler (use with `h = `[`REPORT_H`]), nothing pinned, no
    /// obstacle (add [`report_cuboid`] for the report's scene).
    #[must_use]
    pub fn report() -> Self {
        Self {
            config: SystemConfig::report(),
            ..Self::grid(
                21,
                21,
                Vec3::new(0.0, 5.0, 0.0),
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 4.0),
            )
        }
    }

    /// Sets the integrator.
    #[must_use]
    pub fn integrator(mut self, integrator: Integrator) -> Self {
        self.config.integrator = integrator;
        self
    }

    /// Sets the pinned particles.
    #[must_use]
    pub fn pins(mut self, pins: PinSet) -> Self {
        self.pins = pins;
        self
    }

    /// Adds an obstacle.
    #[must_use]
    pub fn obstacle(mut self, obstacle: Obstacle) -> Self {
        self.obstacles.push(obstacle);
        self
    }

    /// Sets the bend spring stiffness (`None`: no bend springs).
    #[must_use]
    pub fn bend(mut self, stiffness: Option<Real>) -> Self {
        self.bend_stiffness = stiffness;
        self
    }

    /// Multiplies the structural, shear and bend stiffness by `factor` (the report's "k×30").
    #[must_use]
    pub fn stiffness_factor(mut self, factor: Real) -> Self {
        self.structural_stiffness *= factor;
        self.shear_stiffness = self.shear_stiffness.map(|k| k * factor);
        self.bend_stiffness = self.bend_stiffness.map(|k| k * factor);
        self
    }

    /// Index of grid particle `(i, j)`.
    #[must_use]
    pub fn index(&self, i: u32, j: u32) -> u32 {
        j * self.nu + i
    }

    /// Builds the system, with the grid's triangles (two per cell, `[a, b, d]` and `[a, d, c]`
    /// for corners `a = (i,j)`, `b = (i+1,j)`, `c = (i,j+1)`, `d = (i+1,j+1)`).
    ///
    /// # Errors
    /// [`SpringError::InvalidConfig`] for a grid smaller than 2×2 or over `u32::MAX` particles,
    /// non-finite geometry, a pin index out of range, a bad stiffness; anything
    /// [`SpringSystem::new`] or [`SpringSystem::add_obstacle`] rejects.
    pub fn build(&self) -> Result<SpringSystem, SpringError> {
        let bad = |field, reason| Err(SpringError::InvalidConfig { field, reason });
        if self.nu < 2 || self.nv < 2 {
            return bad("grid size", "needs at least 2×2 particles");
        }
        let Some(count) = self.nu.checked_mul(self.nv) else {
            return bad("grid size", "more than u32::MAX particles");
        };
        if !(is_finite_vec(self.origin)
            && is_finite_vec(self.u_extent)
            && is_finite_vec(self.v_extent))
        {
            return bad("grid geometry", "origin and extents must be finite");
        }
        for k in [
            Some(self.structural_stiffness),
            self.shear_stiffness,
            self.bend_stiffness,
        ]
        .into_iter()
        .flatten()
        {
            if !(k.is_finite() && k >= 0.0) {
                return bad("stiffness", "must be finite and >= 0");
            }
        }
        let (nu, nv) = (self.nu, self.nv);
        let mut pinned = vec![false; count as usize];
        match &self.pins {
            PinSet::None => {}
            PinSet::TwoCorners => {
                pinned[0] = true;
                pinned[(nu - 1) as usize] = true;
            }
            PinSet::Edge => pinned[..nu as usize].fill(true),
            PinSet::Indices(ix) => {
                for &i in ix {
                    match pinned.get_mut(i as usize) {
                        Some(p) => *p = true,
                        None => return bad("pins", "particle index out of range"),
                    }
                }
            }
        }
        let du = self.u_extent / Real::from(nu - 1);
        let dv = self.v_extent / Real::from(nv - 1);
        let mut particles = Vec::with_capacity(count as usize);
        for j in 0..nv {
            for i in 0..nu {
                let p = self.origin + Real::from(i) * du + Real::from(j) * dv;
                particles.push(Particle {
                    position: p,
                    velocity: Vec3::ZERO,
                    mass: self.particle_mass,
                    pinned: pinned[(j * nu + i) as usize],
                });
            }
        }
        let mut springs = Vec::new();
        let mut add = |a: u32, b: u32, k: Real| {
            let l0 = (particles[a as usize].position - particles[b as usize].position).length();
            springs.push(Spring {
                a,
                b,
                rest_length: l0,
                stiffness: k,
                damping: self.spring_damping,
            });
        };
        let idx = |i: u32, j: u32| j * nu + i;
        for j in 0..nv {
            for i in 0..nu {
                if i + 1 < nu {
                    add(idx(i, j), idx(i + 1, j), self.structural_stiffness);
                }
                if j + 1 < nv {
                    add(idx(i, j), idx(i, j + 1), self.structural_stiffness);
                }
                if let Some(k) = self.shear_stiffness
                    && i + 1 < nu
                    && j + 1 < nv
                {
                    add(idx(i, j), idx(i + 1, j + 1), k);
                    add(idx(i + 1, j), idx(i, j + 1), k);
                }
                if let Some(k) = self.bend_stiffness {
                    if i + 2 < nu {
                        add(idx(i, j), idx(i + 2, j), k);
                    }
                    if j + 2 < nv {
                        add(idx(i, j), idx(i, j + 2), k);
                    }
                }
            }
        }
        let mut sys = SpringSystem::new(&particles, &springs, self.config)?;
        let mut tris = Vec::with_capacity(2 * ((nu - 1) * (nv - 1)) as usize);
        for j in 0..nv - 1 {
            for i in 0..nu - 1 {
                let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1));
                tris.push([a, b, d]);
                tris.push([a, d, c]);
            }
        }
        sys.set_triangles(tris)?;
        sys.add_obstacles(&self.obstacles)?;
        Ok(sys)
    }
}

/// The report's time step, `h = 0.0166` (60 frames per second).
pub const REPORT_H: Real = 0.0166;

/// The cuboid this crate uses for the report's scene (the report gives no size): centre
/// `(1, 3.5, 2)`, half extents `(0.5, 0.5, 0.8)`, friction 0.5, i.e. under the middle of the
/// cloth, whose particles start 1 above its top face.
#[must_use]
pub fn report_cuboid() -> Obstacle {
    Obstacle::Cuboid(crate::Cuboid::new(
        Vec3::new(1.0, 3.5, 2.0),
        Vec3::new(0.5, 0.5, 0.8),
        0.5,
    ))
}
