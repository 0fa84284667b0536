//! Frame-coherent broad phase: an [`Octree`] over *fat* spheres (radius grown by a margin),
//! rebuilt only when some sphere has moved out of its fat sphere; between rebuilds the pairs
//! are the cached fat pairs filtered by the exact test (a Verlet list).

use crate::{MIN_PADDING, Octree, OctreeConfig, Real, Sphere, Vec3, is_indexable};

/// Broad phase that reuses its tree while the spheres stay near where they were at the last
/// build: every overlapping pair exactly once, as [`Octree::pairs`], and bit-identical sets
/// (the order is that of the cached candidates, deterministic but not a rebuild's order).
///
/// # Method
/// At a build, each indexable sphere `s_i = (a_i, r_i)` is stored as its anchor and the tree is
/// built over the fat spheres `F_i = (a_i, r_i + δ + p_i)`, with `δ` the margin and
/// `p_i = max((max_k |a_ik| + r_i + δ) 2^-40, 1e-150)` a rounding pad; the fat pairs become the
/// candidates. A later call may reuse them when, for every sphere, the same indexability holds
/// and the computed drift `d_i = |c_i - a_i| + max(0, r_i - r_{a,i}) <= δ`. Then any current
/// overlap `|c_i - c_j| <= r_i + r_j` gives, by the triangle inequality,
/// `|a_i - a_j| <= r_i + r_j + d_i + d_j <= (r_{a,i} + δ) + (r_{a,j} + δ)`: the fat spheres
/// overlap, so the pair is a candidate; the pads (about 8000 units of rounding of the scale)
/// absorb the rounding of every computed distance, as [`crate::padded_aabb`] does for the tree.
/// Each candidate then gets the exact test [`Sphere::overlaps`] on the current spheres, so the
/// reported set is exactly the brute-force set. Otherwise (a sphere drifted further, the count
/// changed, a non-finite value) the tree is rebuilt over the current spheres. A set holding a
/// sphere too large to grow by `δ` (near [`crate::MAX_COORDINATE`]) is rebuilt every call.
///
/// Cost: a reuse is `O(n)` drift checks plus one exact test per candidate (about the pair
/// count when `δ` is small against the radii), against a rebuild's sort, splits and about 40
/// tests per sphere (see the crate README). A larger `δ` means fewer rebuilds and more
/// candidates.
///
/// Allocation: every buffer is kept, as in [`Octree`].
#[derive(Clone, Debug)]
pub struct CoherentPairs {
    tree: Octree,
    margin: Real,
    anchors: Vec<Sphere>,
    indexable: Vec<bool>,
    fat: Vec<Sphere>,
    candidates: Vec<[u32; 2]>,
    built: bool,
    rebuilds: u64,
    reuses: u64,
}

impl CoherentPairs {
    /// An empty broad phase with the tree's configuration and margin `δ` (m).
    ///
    /// A margin that is not finite and `>= 0` is taken as 0 (every call with any motion then
    /// rebuilds).
    #[must_use]
    pub fn new(config: OctreeConfig, margin: Real) -> Self {
        Self {
            tree: Octree::new(config),
            margin: if margin.is_finite() && margin >= 0.0 {
                margin
            } else {
                0.0
            },
            anchors: Vec::new(),
            indexable: Vec::new(),
            fat: Vec::new(),
            candidates: Vec::new(),
            built: false,
            rebuilds: 0,
            reuses: 0,
        }
    }

    /// The margin `δ` in use.
    #[must_use]
    pub fn margin(&self) -> Real {
        self.margin
    }

    /// The tree of the last build (over the fat spheres).
    #[must_use]
    pub fn tree(&self) -> &Octree {
        &self.tree
    }

    /// Rebuilds and reuses so far.
    #[must_use]
    pub fn counts(&self) -> (u64, u64) {
        (self.rebuilds, self.reuses)
    }

    /// Forgets the cache: the next call rebuilds.
    pub fn invalidate(&mut self) {
        self.built = false;
    }

    /// The spheres of the last build while the cache may be reused, `None` when the next call
    /// rebuilds: what a saved state needs to give the same candidates in the same order after
    /// [`Self::restore`] (a rebuild's order differs from a reused cache's).
    #[must_use]
    pub fn anchors(&self) -> Option<&[Sphere]> {
        self.built.then_some(self.anchors.as_slice())
    }

    /// Sets the cache to what [`Self::anchors`] returned: `Some(a)` builds the tree over `a`
    /// exactly as the call to [`Self::pairs`] that stored them did (same fat spheres, same
    /// candidates in the same order), `None` forgets it. The rebuild and reuse counts are
    /// left as they are.
    pub fn restore(&mut self, anchors: Option<&[Sphere]>) {
        match anchors {
            Some(a) => {
                let counts = (self.rebuilds, self.reuses);
                self.rebuild(a);
                (self.rebuilds, self.reuses) = counts;
            }
            None => self.built = false,
        }
    }

    /// `true` when the cached candidates cover `spheres` (see the type's documentation).
    #[must_use]
    pub fn covers(&self, spheres: &[Sphere]) -> bool {
        if !self.built || spheres.len() != self.anchors.len() {
            return false;
        }
        let m = self.margin;
        spheres
            .iter()
            .zip(&self.anchors)
            .zip(&self.indexable)
            .all(|((s, a), &ok)| {
                if is_indexable(s) != ok {
                    return false;
                }
                if !ok {
                    return true;
                }
                let d = s.centre.distance(a.centre) + (s.radius - a.radius).max(0.0);
                // `!(d > m)` would accept NaN; `d <= m` does not.
                d <= m
            })
    }

    /// Clears `out` and writes every pair `[i, j]` (`i < j`) with
    /// `spheres[i].overlaps(&spheres[j])`, both indexable, exactly once. Returns `true` when
    /// the tree was rebuilt, `false` when the cached candidates were reused.
    pub fn pairs(&mut self, spheres: &[Sphere], out: &mut Vec<[u32; 2]>) -> bool {
        let rebuilt = if self.covers(spheres) {
            self.reuses += 1;
            false
        } else {
            self.rebuild(spheres);
            true
        };
        out.clear();
        out.extend(self.candidates.iter().copied().filter(|&[i, j]| {
            let (a, b) = (&spheres[i as usize], &spheres[j as usize]);
            a.overlaps(b)
        }));
        rebuilt
    }

    /// Ids of the indexable spheres of `spheres` overlapping `q` (closed), each once, in a
    /// deterministic order; `spheres` must be covered by the cache (call [`Self::pairs`] with
    /// them first). Nothing is found when `q` is not indexable.
    ///
    /// A cache that does not cover `spheres` is a caller error: debug builds assert, release
    /// builds may return a subset.
    pub fn query_sphere(&self, spheres: &[Sphere], q: &Sphere, out: &mut Vec<u32>) {
        debug_assert!(self.covers(spheres), "query_sphere on stale cache");
        // The fat sphere of `q` covers every current sphere that overlaps `q`.
        out.clear();
        if !is_indexable(q) {
            return;
        }
        let fat_q = Sphere::new(q.centre, q.radius + self.margin + pad(q, self.margin));
        if is_indexable(&fat_q) {
            self.tree.query_sphere(&fat_q, out);
            out.retain(|&i| q.overlaps(&spheres[i as usize]));
        } else {
            // A query near the coordinate limit: a linear scan, still exact.
            out.extend(
                (0..spheres.len() as u32)
                    .filter(|&i| self.indexable[i as usize] && q.overlaps(&spheres[i as usize])),
            );
        }
    }

    /// Room for calls over up to `n` spheres with up to `pairs` candidate pairs (the tree as
    /// [`Octree::reserve`]; the candidates' and the caller's pair buffers are as large as the
    /// pairs reported, which only the caller can bound).
    pub fn reserve(&mut self, n: usize, pairs: usize) {
        self.tree.reserve(n);
        self.anchors.reserve(n);
        self.indexable.reserve(n);
        self.fat.reserve(n);
        self.candidates.reserve(pairs);
    }

    fn rebuild(&mut self, spheres: &[Sphere]) {
        self.rebuilds += 1;
        self.anchors.clear();
        self.anchors.extend_from_slice(spheres);
        self.indexable.clear();
        self.indexable.extend(spheres.iter().map(is_indexable));
        self.fat.clear();
        let m = self.margin;
        let mut reusable = true;
        for s in spheres {
            let fat = Sphere::new(s.centre, s.radius + m + pad(s, m));
            if !is_indexable(s) {
                // Skipped by the tree, as by `Octree`.
                self.fat.push(*s);
            } else if is_indexable(&fat) {
                self.fat.push(fat);
            } else {
                // Too large to grow (near the coordinate limit): exact as a plain octree over
                // the sphere itself, and the cache is not reused.
                self.fat.push(*s);
                reusable = false;
            }
        }
        self.tree.build(&self.fat);
        self.tree.pairs(&mut self.candidates);
        self.built = reusable;
    }
}

/// The rounding pad of a fat sphere: `max((max_k |c_k| + r + δ) 2^-40, 1e-150)`.
fn pad(s: &Sphere, margin: Real) -> Real {
    let c: Vec3 = s.centre;
    ((c.abs().max_element() + s.radius + margin) * (1.0 / (1u64 << 40) as Real)).max(MIN_PADDING)
}
