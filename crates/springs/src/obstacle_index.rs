//! Octree over the static obstacles, so that a scene with many obstacles costs
//! `O(particles × nearby obstacles)` per step instead of `O(particles × obstacles)`.
//!
//! # The rule that keeps the result bit-identical to the plain loop
//!
//! The plain loop resolves a particle against every obstacle `0, 1, …, N-1` in order, and an
//! obstacle can move the particle (and change its velocity) before the next one is tested.
//! [`Obstacle::resolve`] changes nothing and returns `None` unless the particle's current
//! position `p` lies in the obstacle's bounding sphere `S` (closed: a cuboid first tests
//! `|p - c|^2 > r^2` on its [`Cuboid::bounding_sphere`](crate::Cuboid::bounding_sphere), a
//! sphere needs `|p - c|^2 < r^2`). The octree query `query_sphere(Sphere::new(p, 0), …)` reports
//! exactly the ids with `|p - c|^2 <= (r + 0)^2`, the same float expression, so every obstacle
//! it leaves out would have been a no-op at `p`. Hence, per particle:
//!
//! 1. query the tree at the current `p`, keep the candidates with index `>= next` (initially
//!    0), add the unbounded obstacles (planes, and any obstacle the tree cannot index) with
//!    index `>= next`, sort ascending;
//! 2. resolve the candidates in that order; at the first one that reports a contact (and so may
//!    have moved `p`), set `next` to its index + 1 and go back to 1 (re-query at the new
//!    position);
//! 3. when a pass ends without a contact, the particle is done.
//!
//! Between two contacts `p` does not change, so the obstacles skipped are exactly those the
//! plain loop would have found no contact with: the sequence of contacts, and so every bit of
//! `p` and `v`, is the plain loop's, also when one obstacle pushes a particle into another
//! that was not a candidate at the particle's starting position. A position the tree cannot
//! query (non-finite, or a coordinate above `1e150`) falls back to the plain loop for the rest
//! of that particle's obstacles.
//!
//! Particles are independent here (a particle's contacts read and write only its own position
//! and velocity), so visiting particle by particle instead of obstacle by obstacle changes
//! nothing either.
//!
//! # Cost and memory
//!
//! One octree query per particle plus one per contact; the buffers (`hits`: one slot per
//! indexed obstacle, `candidates`: one per obstacle) are reserved when the index is built, so a
//! step allocates nothing.

use crate::collide::Obstacle;
use vsim_math::{Real, Sphere, Vec3};
use vsim_octree::{Octree, OctreeConfig, is_indexable};

/// Default of [`crate::SystemConfig::obstacle_octree_threshold`]: the octree is used when a
/// system holds more than this many bounded obstacles (cuboids and spheres).
pub const DEFAULT_OBSTACLE_OCTREE_THRESHOLD: usize = 8;

/// The octree over the bounded obstacles' bounding spheres and its query buffers.
#[derive(Clone, Debug)]
pub(crate) struct ObstacleIndex {
    /// `true` when the tree is built and [`crate::collide::resolve_all`] uses it.
    pub(crate) active: bool,
    tree: Octree,
    /// Tree id -> obstacle index.
    tree_to_obstacle: Vec<u32>,
    /// Obstacles always tested: planes, and bounded obstacles the tree cannot index.
    unbounded: Vec<u32>,
    /// Query output (tree ids).
    hits: Vec<u32>,
    /// Obstacle indices to resolve, ascending.
    candidates: Vec<u32>,
}

impl Default for ObstacleIndex {
    fn default() -> Self {
        Self {
            active: false,
            tree: Octree::new(OctreeConfig::default()),
            tree_to_obstacle: Vec::new(),
            unbounded: Vec::new(),
            hits: Vec::new(),
            candidates: Vec::new(),
        }
    }
}

/// The sphere that bounds every point where `o` can report a contact (`None` for a plane).
fn bounding_sphere(o: &Obstacle) -> Option<Sphere> {
    match *o {
        Obstacle::Cuboid(c) => Some(c.bounding_sphere()),
        Obstacle::Sphere { sphere, .. } => Some(sphere),
        Obstacle::Plane { .. } => None,
    }
}

impl ObstacleIndex {
    /// Rebuilds the index over `obstacles`: active when more than `threshold` of them are
    /// bounded and indexable. Allocates (called when obstacles are added, never in a step).
    pub(crate) fn rebuild(&mut self, obstacles: &[Obstacle], threshold: usize) {
        let mut spheres = Vec::new();
        self.tree_to_obstacle.clear();
        self.unbounded.clear();
        for (j, o) in obstacles.iter().enumerate() {
            // Obstacle counts are bounded by memory long before u32::MAX; the system checks
            // this on insertion.
            let j = j as u32;
            match bounding_sphere(o) {
                Some(s) if is_indexable(&s) => {
                    spheres.push(s);
                    self.tree_to_obstacle.push(j);
                }
                _ => self.unbounded.push(j),
            }
        }
        self.active = spheres.len() > threshold;
        if self.active {
            self.tree.build(&spheres);
        } else {
            self.tree.build(&[]);
            self.tree_to_obstacle.clear();
            self.unbounded.clear();
        }
        self.hits = Vec::with_capacity(self.tree_to_obstacle.len());
        self.candidates = Vec::with_capacity(obstacles.len());
    }

    /// Resolves one free particle against `obstacles` through the tree, with exactly the
    /// contacts (in the same order) as the plain loop; returns the contact count and raises
    /// `depth` to the largest depth resolved.
    pub(crate) fn resolve_particle(
        &mut self,
        obstacles: &[Obstacle],
        p: &mut Vec3,
        v: &mut Vec3,
        depth: &mut Real,
    ) -> u32 {
        let mut contacts = 0u32;
        // Lowest obstacle index not yet passed in the plain loop's order.
        let mut next = 0u32;
        loop {
            let query = Sphere::new(*p, 0.0);
            if !is_indexable(&query) {
                // The tree finds nothing for such a query: do the plain loop for the rest.
                for o in &obstacles[next as usize..] {
                    if let Some(d) = o.resolve(p, v) {
                        contacts += 1;
                        *depth = depth.max(d);
                    }
                }
                return contacts;
            }
            self.tree.query_sphere(&query, &mut self.hits);
            self.candidates.clear();
            for &t in &self.hits {
                let j = self.tree_to_obstacle[t as usize];
                if j >= next {
                    self.candidates.push(j);
                }
            }
            for &j in &self.unbounded {
                if j >= next {
                    self.candidates.push(j);
                }
            }
            self.candidates.sort_unstable();
            let mut moved = None;
            for &j in &self.candidates {
                if let Some(d) = obstacles[j as usize].resolve(p, v) {
                    contacts += 1;
                    *depth = depth.max(d);
                    moved = Some(j);
                    break;
                }
            }
            match moved {
                Some(j) => next = j + 1,
                None => return contacts,
            }
        }
    }
}
