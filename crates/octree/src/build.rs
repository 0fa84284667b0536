//! Top-down build: every sphere's padded box is inserted into each child cell it overlaps
//! (half-open cells), depth first, with guards against degenerate splits.

use crate::order::{morton, sort_keys};
use crate::{Aabb, Leaf, NO_CHILD, Node, Octree, Sphere, Vec3, is_indexable, padded_aabb};

/// A split is refused when the children would hold more than `DUP_LIMIT_X4 / 4` (= 2) times
/// the parent's entries in total (spheres as large as the cells straddle everything: splitting
/// further only copies them). 2 was the fastest of 2, 2.5 and 3 in the benchmark.
const DUP_LIMIT_X4: usize = 8;

/// The whole tree stores at most `ENTRY_BUDGET * n + ENTRY_SLACK` entries; a split that would
/// exceed it is refused. Bounds memory on adversarial inputs (many large spheres among many
/// small ones).
const ENTRY_BUDGET: usize = 6;
const ENTRY_SLACK: usize = 4096;

/// The most entries a tree over `n` indexed spheres stores: `6 n + 4096`.
pub(crate) fn entry_budget(n: usize) -> usize {
    ENTRY_BUDGET.saturating_mul(n).saturating_add(ENTRY_SLACK)
}

/// `CHILD_SET[bits]`: the set (bit `k` = child `k`) of children a box overlaps, where bit `a` of
/// `bits` says "box min < mid on axis a" (overlaps the low half) and bit `3 + a` says
/// "box max >= mid on axis a" (overlaps the high half).
pub(crate) const CHILD_SET: [u8; 64] = child_sets();

const fn child_sets() -> [u8; 64] {
    let mut t = [0u8; 64];
    let mut bits = 0;
    while bits < 64 {
        let mut set = 0u8;
        let mut k = 0;
        while k < 8 {
            let mut ok = true;
            let mut a = 0;
            while a < 3 {
                let high = (k >> a) & 1 == 1;
                let need = if high { 3 + a } else { a };
                if (bits >> need) & 1 == 0 {
                    ok = false;
                }
                a += 1;
            }
            if ok {
                set |= 1 << k;
            }
            k += 1;
        }
        t[bits] = set;
        bits += 1;
    }
    t
}

/// The 6-bit overlap code of box `b` against split point `mid` (see [`CHILD_SET`]).
#[inline]
pub(crate) fn split_bits(b: &Aabb, mid: Vec3) -> usize {
    (b.min.cmplt(mid).bitmask() | (b.max.cmpge(mid).bitmask() << 3)) as usize
}

impl Octree {
    /// (Re)builds the tree over `spheres`; sphere `i` has id `i`.
    ///
    /// Method: the root is the cube with corner at the lowest corner of all padded boxes (see
    /// [`padded_aabb`]) and side their largest extent. A node holding more than
    /// `split_threshold` entries, above `max_depth`, splits at its centre `m` into eight cells,
    /// half-open `[lo, m)` / `[m, hi)` per axis (closed at the root's top); each entry goes to
    /// every child its box overlaps (`min < m` for the low half, `max >= m` for the high half).
    /// A split is refused (the node stays a leaf) when it would separate nothing (one child gets
    /// every entry while others get copies), when the children would hold more than 2 times the
    /// parent's entries, when the total would exceed `6 n + 4096` entries, or when the cell can
    /// no longer be halved in floating point. So memory stays `O(n)` on any input, e.g. all
    /// spheres at one point, or one sphere enclosing all others.
    ///
    /// Spheres failing [`is_indexable`] (non-finite, negative radius, huge) are skipped, as are
    /// ids beyond `u32::MAX - 1`; no input panics.
    ///
    /// Allocation: every buffer (boxes, nodes, leaf arrays, build scratch) is kept between calls
    /// and only cleared, so a build over a set of the same size and shape as an earlier one
    /// allocates nothing.
    pub fn build(&mut self, spheres: &[Sphere]) {
        self.n_input = spheres.len();
        self.narrow_tests = 0;
        self.depth_reached = 0;
        self.nodes.clear();
        self.keys.clear();
        self.boxes.clear();
        self.sorted_spheres.clear();
        self.sorted_ids.clear();
        self.leaf_spheres.clear();
        self.leaf_ids.clear();
        self.leaf_masks.clear();
        self.leaves.clear();
        self.scratch_ids.clear();
        self.scratch_bits.clear();

        let mut bounds = Aabb::EMPTY;
        for (i, s) in spheres.iter().enumerate().take(u32::MAX as usize) {
            if is_indexable(s) {
                bounds = bounds.union(&padded_aabb(s));
                self.keys.push(i as u64);
            }
        }
        let n = self.keys.len();
        self.skipped = spheres.len() - n;
        self.bounds = bounds;
        if n == 0 {
            return;
        }
        let side = (bounds.max - bounds.min).max_element();
        let lo = bounds.min;

        // Z-order the spheres (memory layout only; see `order`).
        let scale = if side > 0.0 { 1024.0 / side } else { 0.0 };
        for k in &mut self.keys {
            let c = (spheres[*k as usize].centre - lo) * scale;
            let q = |x: f64| (x as u32).min(1023);
            *k |= morton(q(c.x), q(c.y), q(c.z)) << 32;
        }
        sort_keys(&mut self.keys, &mut self.keys_tmp);
        for (s_idx, &k) in self.keys.iter().enumerate() {
            let id = k as u32;
            let s = spheres[id as usize];
            self.boxes.push(padded_aabb(&s));
            self.sorted_spheres.push(s);
            self.sorted_ids.push(id);
            self.scratch_ids.push(s_idx as u32);
        }

        self.nodes.push(Node {
            lo,
            hi: lo + Vec3::splat(side),
            first_child: NO_CHILD,
            start: 0,
            len: 0,
        });
        self.scratch_bits.resize(n, 0);
        let mut total = n;
        let budget = entry_budget(n);
        self.build_node(0, 0, 0, n, &mut total, budget);
    }

    /// Builds node `node` (depth `depth`) whose entries are `scratch_ids[start..end]`.
    #[allow(clippy::too_many_arguments)]
    fn build_node(
        &mut self,
        node: usize,
        depth: u32,
        start: usize,
        end: usize,
        total: &mut usize,
        budget: usize,
    ) {
        let count = end - start;
        let Node { lo, hi, .. } = self.nodes[node];
        let mid = (lo + hi) * 0.5;
        let splittable = count > self.config.split_threshold
            && depth < self.config.max_depth
            && lo.cmplt(mid).all()
            && mid.cmplt(hi).all();
        // Mutant `octree_no_split`: the root stays the one leaf (every pair a candidate, the
        // pairs still exact).
        #[cfg(feature = "mutation")]
        let splittable = splittable && !vsim_math::mutation::is("octree_no_split");
        if splittable {
            // Histogram of the 6-bit overlap codes (branch-free), then child counts from it.
            let mut hist = [0usize; 64];
            for k in start..end {
                let b = &self.boxes[self.scratch_ids[k] as usize];
                let bits = split_bits(b, mid);
                self.scratch_bits[k] = bits as u8;
                hist[bits] += 1;
            }
            let mut counts = [0usize; 8];
            for (code, &h) in hist.iter().enumerate() {
                if h != 0 {
                    let set = CHILD_SET[code];
                    for (c, n) in counts.iter_mut().enumerate() {
                        if set & (1 << c) != 0 {
                            *n += h;
                        }
                    }
                }
            }
            let child_sum: usize = counts.iter().sum();
            let max_child = counts.iter().copied().max().unwrap_or(0);
            let separates = !(max_child == count && child_sum > count);
            let within = 4 * child_sum <= DUP_LIMIT_X4 * count
                && (*total - count).saturating_add(child_sum) <= budget
                && self.nodes.len() + 8 < NO_CHILD as usize;
            if separates && within {
                *total = *total - count + child_sum;
                self.split(node, depth, start, end, mid, &counts, total, budget);
                return;
            }
        }
        self.make_leaf(node, depth, start, end);
    }

    #[allow(clippy::too_many_arguments)]
    fn split(
        &mut self,
        node: usize,
        depth: u32,
        start: usize,
        end: usize,
        mid: Vec3,
        counts: &[usize; 8],
        total: &mut usize,
        budget: usize,
    ) {
        let Node { lo, hi, .. } = self.nodes[node];
        let first = self.nodes.len();
        self.nodes[node].first_child = first as u32;
        for k in 0..8u32 {
            let high = vsim_math::glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0);
            self.nodes.push(Node {
                lo: Vec3::select(high, mid, lo),
                hi: Vec3::select(high, hi, mid),
                first_child: NO_CHILD,
                start: 0,
                len: 0,
            });
        }
        // Child regions get one slot of slack each, so the branch-free scatter below may write
        // every entry to all eight regions and advance only the cursors of its children.
        let base = self.scratch_ids.len();
        let child_sum: usize = counts.iter().sum();
        let mut offsets = [0usize; 8];
        let mut acc = base;
        for (o, c) in offsets.iter_mut().zip(counts) {
            *o = acc;
            acc += c + 1;
        }
        let ranges = offsets;
        self.scratch_ids.resize(base + child_sum + 8, 0);
        self.scratch_bits.resize(base + child_sum + 8, 0);
        for k in start..end {
            let id = self.scratch_ids[k];
            let set = CHILD_SET[self.scratch_bits[k] as usize];
            for (c, o) in offsets.iter_mut().enumerate() {
                self.scratch_ids[*o] = id;
                *o += usize::from((set >> c) & 1);
            }
        }
        for c in 0..8 {
            self.build_node(
                first + c,
                depth + 1,
                ranges[c],
                ranges[c] + counts[c],
                total,
                budget,
            );
        }
        self.scratch_ids.truncate(base);
        self.scratch_bits.truncate(base);
    }

    /// Stores the entries `scratch_ids[start..end]` as leaf `node`, grouped by mask class.
    fn make_leaf(&mut self, node: usize, depth: u32, start: usize, end: usize) {
        let lo = self.nodes[node].lo;
        let first = self.leaf_ids.len();
        let count = end - start;
        self.nodes[node].start = first as u32;
        self.nodes[node].len = count as u32;
        self.depth_reached = self.depth_reached.max(depth);
        if count == 0 {
            return;
        }
        let mut counts = [0usize; 8];
        for k in start..end {
            let b = &self.boxes[self.scratch_ids[k] as usize];
            let m = b.min.cmpge(lo).bitmask() as u8;
            self.scratch_bits[k] = m;
            counts[m as usize] += 1;
        }
        let mut ends = [0u32; 8];
        let mut offsets = [0usize; 8];
        let mut acc = first;
        for c in 0..8 {
            offsets[c] = acc;
            acc += counts[c];
            ends[c] = acc as u32;
        }
        let filler = Sphere::new(Vec3::ZERO, 0.0);
        self.leaf_spheres.resize(acc, filler);
        self.leaf_ids.resize(acc, 0);
        self.leaf_masks.resize(acc, 0);
        for k in start..end {
            let s_idx = self.scratch_ids[k] as usize;
            let m = self.scratch_bits[k];
            let at = offsets[m as usize];
            offsets[m as usize] += 1;
            self.leaf_spheres[at] = self.sorted_spheres[s_idx];
            self.leaf_ids[at] = self.sorted_ids[s_idx];
            self.leaf_masks[at] = m;
        }
        if count >= 2 {
            self.leaves.push(Leaf {
                start: first as u32,
                ends,
            });
        }
    }
}
