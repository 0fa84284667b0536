//! Checks of a validated scene's initial geometry: warnings for what will run but badly
//! (spheres that start outside their walls or inside a solid, heavy overlaps, boxes too thin
//! for the spheres), and refusals where the broad phase would grow as n²: overlaps past a
//! budget of pairs at t = 0, and a `dt` at which the particle system's swept spheres of the
//! first step pair past the same budget. Both counts stop at the budget, so the checks stay
//! linear in the number of spheres.
//!
//! "Heavy" is a penetration deeper than [`HEAVY`] of the (smaller) radius: the solver then
//! pushes the spheres apart at the first step, far faster than anything in the scene moves.

use super::particles::field_of;
use super::validate::{Check, Invalid, num, vec};
use super::{BoxKind, Scene};
use vsim_math::{Real, Sphere, Vec3};
use vsim_octree::{Octree, OctreeConfig};
use vsim_rigid::SphereDesc;

/// A penetration deeper than this fraction of the radius is heavy.
pub const HEAVY: Real = 0.1;

/// Overlapping pairs allowed at t = 0 per sphere (plus [`OVERLAP_PAIRS_FLOOR`]); past it the
/// scene is refused (the count stops there, so the check itself stays linear).
pub const OVERLAP_PAIRS_PER_SPHERE: usize = 64;

/// Overlapping pairs allowed at t = 0 whatever the count of spheres.
pub const OVERLAP_PAIRS_FLOOR: usize = 1 << 16;

/// The warnings for `scene`, each one line; or the refusal of overlaps past the budget.
///
/// # Errors
/// [`Invalid`] at the first sphere past the budget of overlapping pairs.
pub fn inspect(scene: &Scene) -> Check<Vec<String>> {
    let mut warnings = Vec::new();
    let mut groups: Vec<(&str, &[SphereDesc], &[usize])> = Vec::new();
    if let Some(p) = &scene.particles {
        groups.push(("particles", &p.spheres, &p.block_starts));
    }
    if let Some(r) = &scene.rigid {
        groups.push(("rigid", &r.spheres, &r.block_starts));
    }
    let mut r_min = Real::INFINITY;
    for &(section, spheres, starts) in &groups {
        let field = |i| field_of(section, starts, i);
        statics(scene, section, spheres, &field, &mut warnings);
        overlaps(section, spheres, &field, &mut warnings)?;
        if section == "particles" {
            sweeps(scene, spheres)?;
        }
        r_min = spheres.iter().map(|s| s.radius).fold(r_min, Real::min);
    }
    if r_min.is_finite() {
        for (k, (b, kind)) in scene.obstacles.boxes.iter().enumerate() {
            let size = b.max - b.min;
            for axis in 0..3 {
                let thin = match kind {
                    BoxKind::Walls => size[axis] < 2.0 * r_min,
                    BoxKind::Solid => size[axis] < HEAVY * r_min,
                };
                if thin {
                    warnings.push(format!(
                        "obstacles.boxes[{k}] is {} m thick along axis {axis}, {} the smallest sphere (radius {} m): {}",
                        num(size[axis]),
                        if *kind == BoxKind::Walls { "too narrow for" } else { "much thinner than" },
                        num(r_min),
                        if *kind == BoxKind::Walls {
                            "no sphere fits between its walls"
                        } else {
                            "spheres may pass through it"
                        }
                    ));
                    break;
                }
            }
        }
    }
    Ok(warnings)
}

/// Spheres that start behind a plane, outside their walls or inside a solid box or sphere.
fn statics(
    scene: &Scene,
    section: &str,
    spheres: &[SphereDesc],
    field: &dyn Fn(usize) -> String,
    warnings: &mut Vec<String>,
) {
    let o = &scene.obstacles;
    let mut report = |what: String, hits: usize, first: Option<usize>| {
        if let Some(i) = first {
            warnings.push(format!(
                "{hits} sphere(s) of [{section}] start {what} by more than {} % of their radius (first: {} at {})",
                100.0 * HEAVY,
                field(i),
                vec(spheres[i].position)
            ));
        }
    };
    for (k, &(n, offset)) in o.planes.iter().enumerate() {
        let (mut hits, mut first) = (0, None);
        for (i, s) in spheres.iter().enumerate() {
            if s.radius - (n.dot(s.position) - offset) > HEAVY * s.radius {
                hits += 1;
                first.get_or_insert(i);
            }
        }
        report(format!("behind obstacles.planes[{k}]"), hits, first);
    }
    for (k, (b, kind)) in o.boxes.iter().enumerate() {
        let (mut hits, mut first) = (0, None);
        for (i, s) in spheres.iter().enumerate() {
            let (x, r) = (s.position, s.radius);
            let depth = match kind {
                BoxKind::Walls => (b.min - (x - Vec3::splat(r)))
                    .max((x + Vec3::splat(r)) - b.max)
                    .max_element(),
                BoxKind::Solid => r - (x.clamp(b.min, b.max) - x).length(),
            };
            if depth > HEAVY * r {
                hits += 1;
                first.get_or_insert(i);
            }
        }
        let what = match kind {
            BoxKind::Walls => format!("outside the walls of obstacles.boxes[{k}]"),
            BoxKind::Solid => format!("inside the solid obstacles.boxes[{k}]"),
        };
        report(what, hits, first);
    }
    for (k, ob) in o.spheres.iter().enumerate() {
        let (mut hits, mut first) = (0, None);
        for (i, s) in spheres.iter().enumerate() {
            let depth = ob.radius + s.radius - ob.centre.distance(s.position);
            if depth > HEAVY * s.radius {
                hits += 1;
                first.get_or_insert(i);
            }
        }
        report(format!("inside obstacles.spheres[{k}]"), hits, first);
    }
}

/// The particle system's broad phase pairs the spheres swept over each step (exact free
/// flight: `r + |x(h) - x(0)| / 2 + |g| h^2 / 8` around the chord's midpoint). When the first
/// step's swept spheres already pair past the budget, `dt` is too long for the scene: refused
/// at `world.dt` before a step runs (counting stops at the budget, so this check is linear).
fn sweeps(scene: &Scene, spheres: &[SphereDesc]) -> Check {
    let swept: Vec<Sphere> = spheres
        .iter()
        .map(|s| {
            vsim_rigid::particles::swept_sphere(
                s.position,
                s.velocity,
                scene.gravity,
                s.radius,
                scene.dt,
            )
        })
        .collect();
    let budget = budget(swept.len());
    if let Some(i) = count_pairs(&swept, budget, |_, _, _| ()) {
        let s = &spheres[i];
        return Err(Invalid {
            field: "world.dt".into(),
            message: format!(
                "at dt = {} s the spheres of [particles] sweep so far in one step ({} at {} sweeps {} m, {} times its radius) that more than {budget} pairs would be tested ({OVERLAP_PAIRS_PER_SPHERE} per sphere): the work grows as n²; reduce dt",
                num(scene.dt),
                field_of(
                    "particles",
                    scene
                        .particles
                        .as_ref()
                        .map_or(&[][..], |p| &p.block_starts[..]),
                    i
                ),
                vec(s.position),
                num(swept[i].radius - s.radius),
                num((swept[i].radius - s.radius) / s.radius),
            ),
        });
    }
    Ok(())
}

/// The pair budget of `n` spheres.
fn budget(n: usize) -> usize {
    OVERLAP_PAIRS_PER_SPHERE
        .saturating_mul(n)
        .saturating_add(OVERLAP_PAIRS_FLOOR)
}

/// Calls `f(i, j, depth)` for every overlapping pair `i < j` of `balls`; stops and returns the
/// sphere at which the count passed `budget`.
fn count_pairs(
    balls: &[Sphere],
    budget: usize,
    mut f: impl FnMut(usize, usize, Real),
) -> Option<usize> {
    let mut tree = Octree::new(OctreeConfig::default());
    tree.build(balls);
    let mut pairs = 0usize;
    let mut found = Vec::new();
    for (i, a) in balls.iter().enumerate() {
        tree.query_sphere(a, &mut found);
        for &j in &found {
            let j = j as usize;
            if j > i {
                pairs += 1;
                let b = &balls[j];
                f(i, j, a.radius + b.radius - a.centre.distance(b.centre));
            }
        }
        if pairs > budget {
            return Some(i);
        }
    }
    None
}

/// Counts overlapping pairs (octree queries, stopping past the budget) and warns of heavy ones.
fn overlaps(
    section: &str,
    spheres: &[SphereDesc],
    field: &dyn Fn(usize) -> String,
    warnings: &mut Vec<String>,
) -> Check {
    let balls: Vec<Sphere> = spheres
        .iter()
        .map(|s| Sphere::new(s.position, s.radius))
        .collect();
    let budget = budget(balls.len());
    let (mut heavy, mut first) = (0usize, None);
    let past = count_pairs(&balls, budget, |i, j, depth| {
        if depth > HEAVY * balls[i].radius.min(balls[j].radius) {
            heavy += 1;
            first.get_or_insert((i, j, depth));
        }
    });
    if let Some(i) = past {
        return Err(Invalid {
            field: if field(i).contains(".spheres[") {
                format!("{}.position", field(i))
            } else {
                field(i)
            },
            message: format!(
                "the spheres of [{section}] overlap in more than {budget} pairs at t = 0 ({OVERLAP_PAIRS_PER_SPHERE} per sphere): the contacts would grow as n²; place them apart"
            ),
        });
    }
    if let Some((i, j, depth)) = first {
        warnings.push(format!(
            "{heavy} pair(s) of [{section}] spheres overlap by more than {} % of the smaller radius at t = 0 (first: {} and {}, {} m deep)",
            100.0 * HEAVY,
            field(i),
            field(j),
            num(depth)
        ));
    }
    Ok(())
}
