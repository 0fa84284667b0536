//! Rigid spheres: runs of a scene measured, and penetration depths relative to the radius.

use crate::scenes::rigid::RigidScene;
use vsim_math::{Real, Sphere};
use vsim_octree::Octree;
use vsim_rigid::{RigidError, RigidSpheres};

/// Penetration figures of the contacts of a state: every sphere pair and (sphere, wall) whose
/// gap is below 1 % of the smaller radius ("in contact"), each with the relative depth
/// `max(-gap, 0) / min(r_a, r_b)` (a wall contact: `/ r`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PenetrationStats {
    /// Contacts counted.
    pub contacts: usize,
    /// Median relative depth.
    pub median: Real,
    /// 99th percentile (nearest rank) of the relative depth.
    pub p99: Real,
    /// Largest relative depth.
    pub max: Real,
}

/// Penetration figures of the current state of `sys` (an exact recomputation with its own
/// octree, independent of the step's contact list; allocates).
#[must_use]
pub fn penetration_stats(sys: &RigidSpheres) -> PenetrationStats {
    let n = sys.len();
    let x = sys.positions();
    let r = sys.radii();
    let spheres: Vec<Sphere> = (0..n).map(|i| Sphere::new(x[i], r[i] * 1.01)).collect();
    let mut tree = Octree::new(sys.config().octree);
    tree.build(&spheres);
    let mut pairs = Vec::new();
    tree.pairs(&mut pairs);
    let mut depth = Vec::with_capacity(pairs.len() + n);
    for &[i, j] in &pairs {
        let (i, j) = (i as usize, j as usize);
        let rmin = r[i].min(r[j]);
        let gap = (x[j] - x[i]).length() - r[i] - r[j];
        if gap < 0.01 * rmin {
            depth.push((-gap).max(0.0) / rmin);
        }
    }
    for i in 0..n {
        for shape in sys.statics() {
            for gap in shape.gaps(x[i], r[i]) {
                if gap < 0.01 * r[i] {
                    depth.push((-gap).max(0.0) / r[i]);
                }
            }
        }
    }
    depth.sort_unstable_by(Real::total_cmp);
    let k = depth.len();
    if k == 0 {
        return PenetrationStats::default();
    }
    let rank = |p: Real| depth[((p * k as Real).ceil() as usize).clamp(1, k) - 1];
    PenetrationStats {
        contacts: k,
        median: rank(0.5),
        p99: rank(0.99),
        max: depth[k - 1],
    }
}

/// What a run of a scene did: the figures "stable" is defined by.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// Largest penetration seen by the narrow phase over the run, relative to the smallest
    /// radius of the scene.
    pub max_penetration: Real,
    /// Largest kinetic energy over the last 10 % of the run, relative to the scene's
    /// [`potential_scale`](RigidScene::potential_scale).
    pub settled_kinetic: Real,
    /// Largest downward displacement of the top sphere (largest `y` at `t = 0`) relative to its
    /// radius.
    pub top_sink: Real,
    /// The error that stopped the run, if any (divergence).
    pub error: Option<RigidError>,
}

impl RunOutcome {
    /// "Holds": no error, largest penetration below `pen` (relative) and settled kinetic
    /// energy below `ke` (relative).
    #[must_use]
    pub fn holds(&self, pen: Real, ke: Real) -> bool {
        self.error.is_none() && self.max_penetration < pen && self.settled_kinetic < ke
    }
}

/// Runs `scene` for `seconds` at its own step and measures the [`RunOutcome`].
///
/// # Errors
/// The build error of [`RigidScene::build`](RigidScene::build); a divergence
/// during the run is reported in [`RunOutcome::error`] instead.
pub fn run_scene(scene: &RigidScene, seconds: Real) -> Result<RunOutcome, RigidError> {
    let mut sys = scene.build()?;
    let steps = (seconds / scene.h).round().max(1.0) as usize;
    let rmin = scene
        .spheres
        .iter()
        .map(|s| s.radius)
        .fold(Real::INFINITY, Real::min);
    let top = (0..scene.spheres.len())
        .max_by(|&a, &b| {
            scene.spheres[a]
                .position
                .y
                .total_cmp(&scene.spheres[b].position.y)
        })
        .unwrap_or(0);
    let scale = scene.potential_scale().max(Real::MIN_POSITIVE);
    let mut out = RunOutcome {
        max_penetration: 0.0,
        settled_kinetic: 0.0,
        top_sink: 0.0,
        error: None,
    };
    let y0 = scene.spheres.get(top).map_or(0.0, |s| s.position.y);
    let r_top = scene.spheres.get(top).map_or(1.0, |s| s.radius);
    for k in 0..steps {
        match sys.step(scene.h) {
            Ok(st) => out.max_penetration = out.max_penetration.max(st.max_penetration / rmin),
            Err(e) => {
                out.error = Some(e);
                out.max_penetration = Real::INFINITY;
                out.settled_kinetic = Real::INFINITY;
                return Ok(out);
            }
        }
        if !sys.is_empty() {
            out.top_sink = out.top_sink.max((y0 - sys.positions()[top].y) / r_top);
        }
        if 10 * k >= 9 * steps {
            out.settled_kinetic = out.settled_kinetic.max(sys.kinetic_energy() / scale);
        }
    }
    Ok(out)
}
