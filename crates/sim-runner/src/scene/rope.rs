//! `[[ropes]]`: particles joined by SPOOK distance constraints (`vsim-spook-solver`).

use super::fixed::Fixed;
use super::validate::{self, Check, invalid};
use serde::Deserialize;
use vsim_math::Real;
use vsim_spook_solver::{RopeDesc, RopeMethod, SolverKind, SweepOrder};

/// Largest number of particles in one rope; checked before anything is allocated.
pub const MAX_ROPE_PARTICLES: u64 = 1_000_000;

/// One `[[ropes]]` entry as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RopeSection {
    /// Number of particles, `>= 2`.
    pub particles: u64,
    /// Position of the first particle, m.
    pub start: Fixed<3>,
    /// Position of the last particle, m; the others are evenly spaced between.
    pub end: Fixed<3>,
    /// A point the rope passes through between `start` and `end`, m: the particles are evenly
    /// spaced along the two segments `start -> via -> end` (a V that a chain pinned at both ends
    /// relaxes into a catenary).
    pub via: Option<Fixed<3>>,
    /// Mass of every particle, kg.
    pub mass: Real,
    /// Rest length of every link, m; default: the initial spacing. Longer than the spacing,
    /// a rope pinned at both ends sags (a catenary).
    pub link_length: Option<Real>,
    /// Mass of the last particle, kg (a heavy end); default: `mass`.
    pub end_mass: Option<Real>,
    /// Mass of the first particle, kg (with `end_mass`: two heavy ends); default: `mass`.
    pub start_mass: Option<Real>,
    /// Initial velocity of every particle, m/s; default 0.
    pub velocity: Option<Fixed<3>>,
    /// Initial angular velocity of the whole rope about its centre of mass, rad/s (a rigid
    /// spin added to `velocity`, so the links start neither stretching nor shrinking);
    /// default 0.
    pub spin: Option<Fixed<3>>,
    /// `"first"`, `"both"` or `"none"`; default `"first"`.
    #[serde(default = "d_pinned")]
    pub pinned: String,
    /// Compliance `eps = 1/k` of every link, m/N; 0 (default) is inextensible.
    #[serde(default)]
    pub compliance: Real,
    /// SPOOK relaxation in steps of `dt` (a time, `tau = d dt`, whatever the substeps);
    /// default 4 (`DEFAULT_RELAXATION`).
    pub relaxation: Option<Real>,
    /// SPOOK relaxation time, s (instead of `relaxation`).
    pub relaxation_time: Option<Real>,
    /// Viscous drag rate on every particle, 1/s; default 0.
    #[serde(default)]
    pub damping: Real,
    /// `"auto"` (default: direct on a chain), `"direct"` or `"gauss_seidel"`.
    #[serde(default = "d_solver")]
    pub solver: String,
    /// Gauss–Seidel iteration cap; default 100.
    #[serde(default = "d_iterations")]
    pub iterations: u32,
    /// Gauss–Seidel residual tolerance; default 1e-10.
    #[serde(default = "d_tolerance")]
    pub tolerance: Real,
    /// Gauss–Seidel sweep order: `"forward"` (default), `"backward"` or `"symmetric"`.
    #[serde(default = "d_sweep")]
    pub sweep: String,
    /// SPOOK substeps per step; default 1.
    #[serde(default = "d_one")]
    pub substeps: u32,
    /// Position-projection iterations after each substep; default 0.
    #[serde(default)]
    pub projection_iterations: u32,
    /// Geometric-stiffness scale (Andrews et al. 2017); default 0 (off).
    #[serde(default)]
    pub geometric_stiffness: Real,
    /// Newton iterations of the nonlinear implicit step; default 0 (plain SPOOK).
    #[serde(default)]
    pub implicit_newton: u32,
    /// Newton iterations of the BDF2 implicit step; default 0 (off).
    #[serde(default)]
    pub implicit_bdf2: u32,
    /// Newton iterations of the energy-conserving implicit midpoint step; default 0 (off).
    #[serde(default)]
    pub implicit_midpoint: u32,
    /// `[ropes.accuracy]`: this rope's budgets, overriding `[accuracy]` field by field.
    #[serde(default)]
    pub accuracy: Option<super::AccuracySection>,
}

fn d_pinned() -> String {
    "first".into()
}
fn d_solver() -> String {
    "auto".into()
}
fn d_iterations() -> u32 {
    100
}
fn d_tolerance() -> Real {
    1e-10
}
fn d_sweep() -> String {
    "forward".into()
}
fn d_one() -> u32 {
    1
}

/// A rope's SPOOK relaxation when the scene gives none, steps of `dt` (`tau = 4 dt`).
pub const DEFAULT_RELAXATION: Real = 4.0;

impl RopeSection {
    /// Validates entry `i` into a rope description (gravity is set by the world).
    pub(super) fn validate(&self, i: usize, dt: Real) -> Check<RopeDesc> {
        let f = |name: &str| format!("ropes[{i}].{name}");
        let n = validate::count(&f("particles"), self.particles, MAX_ROPE_PARTICLES)?;
        if n < 2 {
            return invalid(f("particles"), "must be at least 2");
        }
        let start = validate::finite_vec(&f("start"), self.start.0)?;
        let end = validate::finite_vec(&f("end"), self.end.0)?;
        let span = start.distance(end);
        if !span.is_finite() {
            return invalid(
                f("end"),
                format!(
                    "the distance from start {} overflows; bring the ends closer",
                    validate::vec(start)
                ),
            );
        }
        if span <= 0.0 {
            return invalid(f("end"), "must differ from start (links of zero length)");
        }
        let mass = validate::positive(&f("mass"), self.mass)?;
        let mut d = RopeDesc::straight(n, start, end, mass);
        if let Some(via) = self.via {
            let via = validate::finite_vec(&f("via"), via.0)?;
            let (l1, l2) = (start.distance(via), via.distance(end));
            if !(l1 + l2).is_finite() {
                return invalid(
                    f("via"),
                    format!(
                        "the path start -> via -> end is too long to represent (via {}); bring via closer",
                        validate::vec(via)
                    ),
                );
            }
            if l1 <= 0.0 || l2 <= 0.0 {
                return invalid(f("via"), "must differ from start and end");
            }
            let total = l1 + l2;
            for (i, x) in d.positions.iter_mut().enumerate() {
                let s = total * i as Real / (n - 1) as Real;
                *x = if s <= l1 {
                    start.lerp(via, s / l1)
                } else {
                    via.lerp(end, (s - l1) / l2)
                };
            }
        }
        if let Some(l) = self.link_length {
            d.rest_lengths = vec![validate::positive(&f("link_length"), l)?; n - 1];
        }
        if let Some(m) = self.end_mass {
            d.masses[n - 1] = validate::positive(&f("end_mass"), m)?;
        }
        if let Some(m) = self.start_mass {
            d.masses[0] = validate::positive(&f("start_mass"), m)?;
        }
        let v0 = match self.velocity {
            Some(v) => validate::finite_vec(&f("velocity"), v.0)?,
            None => vsim_math::Vec3::ZERO,
        };
        let spin = match self.spin {
            Some(w) => validate::finite_vec(&f("spin"), w.0)?,
            None => vsim_math::Vec3::ZERO,
        };
        if self.velocity.is_some() || self.spin.is_some() {
            let total: Real = d.masses.iter().sum();
            let centre = d
                .positions
                .iter()
                .zip(&d.masses)
                .fold(vsim_math::Vec3::ZERO, |c, (x, m)| c + *x * *m)
                / total;
            d.velocities = d
                .positions
                .iter()
                .map(|x| v0 + spin.cross(*x - centre))
                .collect();
        }
        d.pinned = match self.pinned.as_str() {
            "first" => vec![0],
            "both" => vec![0, n - 1],
            "none" => Vec::new(),
            other => {
                return invalid(
                    f("pinned"),
                    format!("unknown pin set `{other}`, expected one of `first`, `both`, `none`"),
                );
            }
        };
        d.compliance = validate::non_negative(&f("compliance"), self.compliance)?;
        d.relaxation = validate::relaxation(
            &format!("ropes[{i}]"),
            self.relaxation,
            self.relaxation_time,
            dt,
            DEFAULT_RELAXATION,
        )?;
        d.damping = validate::non_negative(&f("damping"), self.damping)?;
        d.solver = match self.solver.as_str() {
            "auto" => SolverKind::Auto,
            "direct" => SolverKind::Direct,
            "gauss_seidel" => SolverKind::GaussSeidel,
            other => {
                return invalid(
                    f("solver"),
                    format!(
                        "unknown solver `{other}`, expected one of `auto`, `direct`, `gauss_seidel`"
                    ),
                );
            }
        };
        if self.iterations == 0 {
            return invalid(f("iterations"), "must be at least 1");
        }
        d.gauss_seidel.max_iterations = self.iterations;
        d.gauss_seidel.tolerance = validate::non_negative(&f("tolerance"), self.tolerance)?;
        d.gauss_seidel.order = match self.sweep.as_str() {
            "forward" => SweepOrder::Forward,
            "backward" => SweepOrder::Backward,
            "symmetric" => SweepOrder::Symmetric,
            other => {
                return invalid(
                    f("sweep"),
                    format!(
                        "unknown sweep order `{other}`, expected one of `forward`, `backward`, `symmetric`"
                    ),
                );
            }
        };
        if self.substeps == 0 || self.substeps > 10_000 {
            return invalid(
                f("substeps"),
                format!("must be in 1..=10000 (got {})", self.substeps),
            );
        }
        d.method = RopeMethod {
            substeps: self.substeps,
            projection_iterations: self.projection_iterations,
            geometric_stiffness: validate::non_negative(
                &f("geometric_stiffness"),
                self.geometric_stiffness,
            )?,
            implicit_newton: self.implicit_newton,
            implicit_bdf2: self.implicit_bdf2,
            implicit_midpoint: self.implicit_midpoint,
            ..RopeMethod::default()
        };
        Ok(d)
    }
}
