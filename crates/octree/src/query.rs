//! Sphere and box overlap queries.

use crate::build::{CHILD_SET, split_bits};
use crate::pairs::HOME;
use crate::{Aabb, MAX_DEPTH_LIMIT, NO_CHILD, Octree, Sphere, is_indexable, padded_aabb};

/// Depth-first traversal stack: at most 7 pending siblings per level plus the eight children
/// of the deepest node.
const STACK: usize = 7 * MAX_DEPTH_LIMIT as usize + 9;

impl Octree {
    /// Clears `out` and writes, once each, the id of every indexed sphere `s` with
    /// `query.overlaps(s)` (closed test, [`Sphere::overlaps`]).
    ///
    /// An id appears once: it is reported only in the leaf whose cell contains the lowest
    /// corner of the intersection of the query's and the sphere's padded boxes (the rule of
    /// [`Octree::pairs`]). Order: depth-first leaf order, deterministic, not sorted.
    /// A query failing [`is_indexable`] finds nothing. No allocation beyond `out` growing.
    pub fn query_sphere(&self, query: &Sphere, out: &mut Vec<u32>) {
        out.clear();
        if !is_indexable(query) {
            return;
        }
        self.visit(&padded_aabb(query), out, |s| query.overlaps(s));
    }

    /// Clears `out` and writes, once each, the id of every indexed sphere `s` with
    /// `s.overlaps_aabb(query)` (closed box, [`Sphere::overlaps_aabb`]).
    ///
    /// The box may be unbounded (infinite corners) but must satisfy `min <= max` on every axis
    /// with no NaN; otherwise nothing is found. Uniqueness and order as for
    /// [`Octree::query_sphere`].
    pub fn query_aabb(&self, query: &Aabb, out: &mut Vec<u32>) {
        out.clear();
        if !query.min.cmple(query.max).all() {
            return;
        }
        self.visit(query, out, |s| s.overlaps_aabb(query));
    }

    /// Visits every leaf whose cell the box `q` overlaps (same half-open rule as the build),
    /// and pushes the ids of owned entries that pass `pred`.
    fn visit(&self, q: &Aabb, out: &mut Vec<u32>, pred: impl Fn(&Sphere) -> bool) {
        if self.nodes.is_empty() || !q.overlaps(&self.bounds) {
            return;
        }
        let mut stack = [0u32; STACK];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if node.first_child == NO_CHILD {
                let qmask = q.min.cmpge(node.lo).bitmask() as u8;
                let range = node.start as usize..(node.start + node.len) as usize;
                for ((s, &id), &m) in self.leaf_spheres[range.clone()]
                    .iter()
                    .zip(&self.leaf_ids[range.clone()])
                    .zip(&self.leaf_masks[range])
                {
                    if m | qmask == HOME && pred(s) {
                        out.push(id);
                    }
                }
            } else {
                let mid = (node.lo + node.hi) * 0.5;
                let mut set = CHILD_SET[split_bits(q, mid)];
                // Push high children first so children pop in increasing order.
                while set != 0 {
                    let c = 7 - set.leading_zeros() as usize;
                    stack[top] = node.first_child + c as u32;
                    top += 1;
                    set &= !(1 << c);
                }
            }
        }
    }
}
