//! The rope scenes of docs/physics.md#report-rope-claims and #rope-remedies, written once for
//! the tests, the criterion benches, `cargo xtask verify` and the Rapier peer.

use vsim_math::{Real, Vec3};

use vsim_spook_solver::{GsSettings, Relaxation, RopeDesc, SolverKind, SpookError, SweepOrder};

/// The report's rope (§3): 4 particles of mass 0.5, links of 0.1 m, the top one pinned,
/// hanging straight down at rest, the bottom particle `heavy` times heavier and nudged sideways
/// at 0.1 m/s; fixed-count Gauss–Seidel (`iterations` sweeps, no tolerance, warm started, as
/// the report's listing with `lambda = lambda^(0)`), relaxation `d`.
#[must_use]
pub fn report_rope(heavy: Real, iterations: u32, d: Real, order: SweepOrder) -> RopeDesc {
    let mut desc = RopeDesc::straight(4, Vec3::ZERO, Vec3::new(0.0, -0.3, 0.0), 0.5);
    desc.masses[3] = 0.5 * heavy;
    desc.velocities = vec![Vec3::ZERO; 4];
    desc.velocities[3] = Vec3::new(0.1, 0.0, 0.0);
    desc.relaxation = Relaxation::Substeps(d);
    desc.solver = SolverKind::GaussSeidel;
    desc.gauss_seidel = GsSettings {
        max_iterations: iterations,
        tolerance: 0.0,
        order,
        warm_start: true,
    };
    desc
}

/// The stiff rope of docs/physics.md#rope-remedies: `n` particles 0.1 m apart released horizontal, the first
/// pinned, masses 1 and the free end `ratio` times heavier.
#[must_use]
pub fn heavy_end_rope(n: usize, ratio: Real) -> RopeDesc {
    let n = n.max(2);
    let mut desc = RopeDesc::straight(
        n,
        Vec3::ZERO,
        Vec3::new(0.1 * (n - 1) as Real, 0.0, 0.0),
        1.0,
    );
    desc.masses[n - 1] = ratio;
    desc
}

/// What [`hold_test`] measured: "the rope holds" as numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoldStats {
    /// Largest relative link violation over the second half of the run.
    pub max_violation: Real,
    /// Kinetic energy at the end of the run (J).
    pub final_kinetic: Real,
    /// Largest total energy over the second half of the run minus the initial total energy,
    /// relative to the initial kinetic energy (> 0: the solve injected energy).
    pub energy_growth: Real,
    /// Largest relative violation over the last quarter divided by that over the third quarter
    /// (> 1: growing).
    pub violation_trend: Real,
    /// Step at which the run diverged (counted from 1), if it did.
    pub diverged_at: Option<u64>,
}

impl HoldStats {
    /// The criterion: no divergence, largest relative violation at most 1 % and total energy
    /// never more than 10 % of the initial kinetic energy above its initial value.
    #[must_use]
    pub fn holds(&self) -> bool {
        self.diverged_at.is_none() && self.max_violation <= 0.01 && self.energy_growth <= 0.1
    }
}

/// Runs `desc` for `steps` steps of `h` and measures [`HoldStats`].
///
/// # Errors
/// Errors of [`RopeDesc::build`] (a divergence is recorded in the stats, not returned).
pub fn hold_test(desc: &RopeDesc, h: Real, steps: u64) -> Result<HoldStats, SpookError> {
    let mut rope = desc.build()?;
    let e0 = rope.kinetic_energy() + rope.potential_energy();
    let k0 = rope.kinetic_energy().max(Real::MIN_POSITIVE);
    let mut s = HoldStats {
        max_violation: 0.0,
        final_kinetic: 0.0,
        energy_growth: Real::NEG_INFINITY,
        violation_trend: 0.0,
        diverged_at: None,
    };
    let (mut q3, mut q4): (Real, Real) = (0.0, 0.0);
    for step in 0..steps {
        match rope.step(h) {
            Ok(st) => {
                if 2 * step >= steps {
                    s.max_violation = s.max_violation.max(st.max_rel_violation);
                    let e = st.kinetic_energy + rope.potential_energy();
                    s.energy_growth = s.energy_growth.max((e - e0) / k0);
                    if 4 * step >= 3 * steps {
                        q4 = q4.max(st.max_rel_violation);
                    } else {
                        q3 = q3.max(st.max_rel_violation);
                    }
                }
            }
            Err(SpookError::Diverged(d)) => {
                s.diverged_at = Some(d.step);
                s.max_violation = Real::INFINITY;
                s.energy_growth = Real::INFINITY;
                return Ok(s);
            }
            Err(e) => return Err(e),
        }
    }
    s.final_kinetic = rope.kinetic_energy();
    s.violation_trend = if q3 > 0.0 { q4 / q3 } else { 1.0 };
    Ok(s)
}

/// The discrete catenary, from the statics of `links` massless links of length `l` with point
/// masses `m` at the interior nodes and the ends pinned at `(0, 0)` and `(span, 0)`: the
/// horizontal tension `H` is the same in every link and the vertical tension steps by `m g` per
/// node, so link `k` has direction `(H, V_k) / sqrt(H^2 + V_k^2)` with
/// `V_k = m g (k - (links - 1)/2)`; `H` is found by bisection on the span. Independent of the
/// solver: the reference a settled chain is checked against.
#[must_use]
pub fn discrete_catenary(links: usize, l: Real, span: Real, m: Real, g: Real) -> Vec<Vec3> {
    let vert = |k: usize| m * g * (k as Real - (links as Real - 1.0) / 2.0);
    let span_of = |hz: Real| {
        (0..links)
            .map(|k| l * hz / (hz * hz + vert(k) * vert(k)).sqrt())
            .sum::<Real>()
    };
    let (mut lo, mut hi): (Real, Real) = (1e-12, 1e12);
    for _ in 0..300 {
        let mid = (lo * hi).sqrt();
        if span_of(mid) < span {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let hz = 0.5 * (lo + hi);
    let mut p = vec![Vec3::ZERO];
    for k in 0..links {
        let t = (hz * hz + vert(k) * vert(k)).sqrt();
        let last = p[k];
        p.push(last + Vec3::new(l * hz / t, l * vert(k) / t, 0.0));
    }
    p
}

/// The slack chain of issue 11: `links` links of length `l` laid straight (spacing
/// `span / links < l`) between two pins at `(0, 0)` and `(span, 0)`, masses `m`, drag `damping`,
/// automatic solver, default method. At rest its `D` is singular (every row along one line) and
/// the right-hand side is not in its range; it must sag onto [`discrete_catenary`].
#[must_use]
pub fn slack_chain(links: usize, l: Real, span: Real, m: Real, damping: Real) -> RopeDesc {
    let links = links.max(2);
    let mut desc = RopeDesc::straight(links + 1, Vec3::ZERO, Vec3::new(span, 0.0, 0.0), m);
    desc.rest_lengths = vec![l; links];
    desc.pinned = vec![0, links];
    desc.damping = damping;
    desc
}

/// Two balls of mass `ratio` joined by a chain of `links` links of 0.1 m (link particles of
/// mass 1), laid straight along x and thrown: the whole chain translates at `throw` and spins
/// at `spin` rad/s about z around the centre (a rigid motion, so the initial velocities satisfy
/// the constraints), no pins, gravity `-9.81 y`.
#[must_use]
pub fn two_ball_chain(links: usize, ratio: Real, throw: Vec3, spin: Real) -> RopeDesc {
    let links = links.max(1);
    let len = 0.1 * links as Real;
    let mut desc = RopeDesc::straight(
        links + 1,
        Vec3::new(-0.5 * len, 0.0, 0.0),
        Vec3::new(0.5 * len, 0.0, 0.0),
        1.0,
    );
    desc.masses[0] = ratio;
    desc.masses[links] = ratio;
    desc.pinned = Vec::new();
    let w = Vec3::new(0.0, 0.0, spin);
    desc.velocities = desc.positions.iter().map(|x| throw + w.cross(*x)).collect();
    desc
}
