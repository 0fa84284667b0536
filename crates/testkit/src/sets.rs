//! Benchmark set-ups shared by the criterion benches and `cargo xtask bench`, so both time the
//! same scenes.

use vsim_math::{Real, Sphere, SplitMix64, Vec3};
use vsim_spook_solver::{GsSettings, Rope, RopeDesc, SolverKind, SweepOrder};
use vsim_springs::{ClothBuilder, DivergenceLimits, Integrator, PinSet, SpringSystem};

/// The broad-phase set of `n` spheres: radii uniform in `[0.05, 0.15]`, centres uniform in a
/// cube sized for a 30 % volume fraction (sum of sphere volumes / cube volume = 0.3; the mean
/// of `r^3` over the radii is `(hi^4 - lo^4) / (4 (hi - lo))`), SplitMix64 seed 1.
#[must_use]
pub fn octree_set(n: usize) -> Vec<Sphere> {
    let (lo, hi, fraction): (Real, Real, Real) = (0.05, 0.15, 0.3);
    let mean_r3 = (hi.powi(4) - lo.powi(4)) / (4.0 * (hi - lo));
    let volume = n as Real * 4.0 / 3.0 * std::f64::consts::PI * mean_r3 / fraction;
    let half = 0.5 * volume.cbrt();
    let mut rng = SplitMix64::new(1);
    (0..n)
        .map(|_| {
            let c = rng.uniform_vec(Vec3::splat(-half), Vec3::splat(half));
            Sphere::new(c, rng.uniform(lo, hi))
        })
        .collect()
}

/// The report's cloth (2 × 4 m, mass 0.5, `k = 0.5 × factor`) as an `n × n` grid hung
/// vertically by its top edge, with `integrator` and no divergence limits (a benchmark times
/// steps, whatever they do).
///
/// # Panics
/// If `n < 2` or `factor` is not finite and `> 0` (the builder rejects the grid).
#[must_use]
pub fn cloth_grid(n: u32, integrator: Integrator, factor: Real) -> SpringSystem {
    let mut sys = ClothBuilder::grid(
        n,
        n,
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, -4.0, 0.0),
    )
    .stiffness_factor(factor)
    .pins(PinSet::Edge)
    .integrator(integrator)
    .build()
    .expect("valid cloth");
    sys.set_limits(DivergenceLimits {
        max_strain: Real::INFINITY,
        max_kinetic_energy: Real::INFINITY,
    })
    .expect("valid limits");
    sys
}

/// A rope of `n` particles (links of 0.1 m, mass 0.5 each) hanging from a pin, tilted 10
/// degrees and swinging, solved by `solver` (Gauss–Seidel to a tolerance of `1e-6`, forward,
/// warm-started), geometric stiffness on (it keeps long ropes stable at `h = 1/60`), after 20
/// warm-up steps of `1/60` s.
///
/// # Panics
/// If `n < 2` or a warm-up step fails.
#[must_use]
pub fn swinging_rope(n: usize, solver: SolverKind) -> Rope {
    let len = 0.1 * (n - 1) as Real;
    let th = (10.0 as Real).to_radians();
    let mut d = RopeDesc::straight(
        n,
        Vec3::ZERO,
        Vec3::new(len * th.sin(), -len * th.cos(), 0.0),
        0.5,
    );
    d.solver = solver;
    d.gauss_seidel = GsSettings {
        max_iterations: 1_000_000,
        tolerance: 1e-6,
        order: SweepOrder::Forward,
        warm_start: true,
    };
    d.method.geometric_stiffness = 1.0;
    let mut r = d.build().expect("scene");
    for _ in 0..20 {
        r.step(1.0 / 60.0).expect("warm-up");
    }
    r
}
