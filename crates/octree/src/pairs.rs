//! All overlapping pairs, each reported in exactly one leaf.

use crate::{Leaf, Octree, Sphere};

/// Mask value of an entry whose box minimum lies in the leaf's cell on all three axes.
pub(crate) const HOME: u8 = 0b111;

/// Pairs of distinct non-home mask classes `(a, b)`, `a < b < 7`, with `a | b == 7`.
const CROSS: [(usize, usize); 6] = cross_classes();

const fn cross_classes() -> [(usize, usize); 6] {
    let mut t = [(0, 0); 6];
    let mut n = 0;
    let mut a = 0;
    while a < 7 {
        let mut b = a + 1;
        while b < 7 {
            if a | b == 7 {
                t[n] = (a, b);
                n += 1;
            }
            b += 1;
        }
        a += 1;
    }
    assert!(n == 6);
    t
}

/// Tests `a` (id `ia`) against every sphere of `bs` (ids `ibs`), pushing the overlapping pairs.
#[inline]
fn one_against(out: &mut Vec<[u32; 2]>, a: &Sphere, ia: u32, bs: &[Sphere], ibs: &[u32]) {
    for (b, &ib) in bs.iter().zip(ibs) {
        if a.overlaps(b) {
            out.push([ia.min(ib), ia.max(ib)]);
        }
    }
}

impl Octree {
    /// Clears `out` and writes every pair `[i, j]` (`i < j`) of indexed spheres with
    /// `spheres[i].overlaps(&spheres[j])` (closed: touching spheres overlap) exactly once.
    ///
    /// Ownership rule: a pair is reported only in the leaf whose half-open cell contains
    /// `p = max(min_i, min_j)`, the lowest corner of the intersection of the two padded boxes.
    /// Both spheres are stored in that leaf (each box contains `p`), and exactly one leaf
    /// contains `p`. Because every entry of a leaf has `min < hi` on each axis, `p` lies in the
    /// leaf `[lo, hi)` exactly when on every axis `min_i >= lo` or `min_j >= lo`, i.e. when the
    /// entries' 3-bit masks `m_i | m_j == 0b111`. Build groups each leaf's entries by mask, so
    /// the loop visits only owned candidates: home entries (`m = 0b111`) against all, and the
    /// nine complementary class couples. Each gets the exact test [`crate::Sphere::overlaps`],
    /// counted in [`crate::OctreeStats::narrow_tests`].
    ///
    /// Order: leaves in depth-first (Z) order, within a leaf by class couple; the same input
    /// gives the same order. The list is not sorted.
    ///
    /// Allocation: none beyond `out` growing (reuse `out` between calls); with threads on
    /// (feature `parallel`, `Octree::set_parallel`) the per-task buffers grow to their
    /// largest size once and are kept.
    pub fn pairs(&mut self, out: &mut Vec<[u32; 2]>) {
        out.clear();
        #[cfg(feature = "parallel")]
        if self.parallel {
            self.narrow_tests = crate::parallel::pairs(self, out);
            return;
        }
        let mut tests = 0usize;
        for leaf in &self.leaves {
            tests += self.leaf_pairs(leaf, out);
        }
        self.narrow_tests = tests;
    }

    /// The owned pairs of one leaf, appended to `out`; returns the exact tests done.
    pub(crate) fn leaf_pairs(&self, leaf: &Leaf, out: &mut Vec<[u32; 2]>) -> usize {
        let sph = &self.leaf_spheres;
        let ids = &self.leaf_ids;
        let mut tests = 0usize;
        let e = leaf.ends.map(|x| x as usize);
        let start = leaf.start as usize;
        let class_start = |k: usize| if k == 0 { start } else { e[k - 1] };
        // Home entries against each other and against every other entry of the leaf.
        let home = e[6]..e[7];
        let nh = home.len();
        tests += nh * (nh.saturating_sub(1)) / 2 + nh * (e[6] - start);
        for i in home {
            let (a, ia) = (&sph[i], ids[i]);
            one_against(out, a, ia, &sph[i + 1..e[7]], &ids[i + 1..e[7]]);
            one_against(out, a, ia, &sph[start..e[6]], &ids[start..e[6]]);
        }
        // Mutant `octree_no_ownership`: the entries straddling into this leaf are tested
        // among themselves too, so pairs are reported by every leaf they share.
        #[cfg(feature = "mutation")]
        if vsim_math::mutation::is("octree_no_ownership") {
            for i in start..e[6] {
                one_against(out, &sph[i], ids[i], &sph[i + 1..e[6]], &ids[i + 1..e[6]]);
            }
        }
        for &(ca, cb) in &CROSS {
            let ra = class_start(ca)..e[ca];
            let rb = class_start(cb)..e[cb];
            if ra.is_empty() || rb.is_empty() {
                continue;
            }
            tests += ra.len() * rb.len();
            let (bs, ibs) = (&sph[rb.clone()], &ids[rb]);
            for i in ra {
                one_against(out, &sph[i], ids[i], bs, ibs);
            }
        }
        tests
    }
}
