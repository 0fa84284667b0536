#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod build;
mod coherent;
mod order;
mod pairs;
#[cfg(feature = "parallel")]
mod parallel;
mod query;
pub mod reference;
mod sort;

pub use coherent::CoherentPairs;
pub use sort::PairSort;
pub use vsim_math::{Aabb, Real, Sphere, Vec3};

/// Largest `max_depth` the tree accepts; [`Octree::new`] clamps larger values to it.
///
/// At depth 32 a cell is `2^-32` of the root's side, far below any useful resolution; the limit
/// also bounds the fixed-size traversal stack of the queries.
pub const MAX_DEPTH_LIMIT: u32 = 32;

/// Largest magnitude of a centre coordinate or a radius the tree indexes.
///
/// Beyond it `|c_a - c_b|^2` or `(r_a + r_b)^2` could overflow to infinity, where
/// [`Sphere::overlaps`] stops being a geometric test; such spheres are skipped (see
/// [`is_indexable`]).
pub const MAX_COORDINATE: Real = 1e150;

/// `true` when the octree (and the [`mod@reference`] functions) index sphere `s`: its centre and
/// radius are finite, `0 <= radius`, and every `|centre_k|` and the radius are at most
/// [`MAX_COORDINATE`].
///
/// Spheres failing this are skipped: never stored, never reported in a pair or a query, never a
/// panic. They still count in [`Octree::len`] (ids stay the input indices) and are counted in
/// [`OctreeStats::skipped`].
#[inline]
#[must_use]
pub fn is_indexable(s: &Sphere) -> bool {
    let c = s.centre;
    // NaN fails every comparison, so this also rejects NaN.
    c.x.abs() <= MAX_COORDINATE
        && c.y.abs() <= MAX_COORDINATE
        && c.z.abs() <= MAX_COORDINATE
        && s.radius >= 0.0
        && s.radius <= MAX_COORDINATE
}

/// Smallest padding of a stored box, absolute: below about `1e-154` the squares in
/// [`Sphere::overlaps`] underflow (to subnormals or 0, where e.g. `0 <= 0` makes two distinct
/// points "overlap"); an absolute pad of `1e-150` keeps every pair the float predicate can accept
/// among the candidates at any scale.
pub const MIN_PADDING: Real = 1e-150;

/// The box the tree stores for an indexable sphere: its bounding box grown on every side by
/// `m = max((max_k |c_k| + r) * 2^-40, MIN_PADDING)`.
///
/// The relative part (about 8000 units of rounding) absorbs the rounding of `c ± r` and of the
/// closed tests [`Sphere::overlaps`] / [`Sphere::overlaps_aabb`], and [`MIN_PADDING`] their
/// underflow, so that whenever the float predicate says "overlap" the float boxes overlap too.
/// That makes the octree's candidate set a superset of the predicate's true set, and the final
/// answer bit-identical to a brute-force oracle.
#[inline]
#[must_use]
pub fn padded_aabb(s: &Sphere) -> Aabb {
    let c = s.centre;
    let m = ((c.abs().max_element() + s.radius) * (1.0 / (1u64 << 40) as Real)).max(MIN_PADDING);
    let h = Vec3::splat(s.radius + m);
    Aabb::new(c - h, c + h)
}

/// Build parameters of an [`Octree`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct OctreeConfig {
    /// A node splits into eight children when it holds more than this many spheres (entries,
    /// counting a sphere once per node it overlaps). At least 1.
    pub split_threshold: usize,
    /// Depth limit: the root has depth 0, and nodes at `max_depth` never split. At most
    /// [`MAX_DEPTH_LIMIT`].
    pub max_depth: u32,
}

impl Default for OctreeConfig {
    /// `split_threshold = 64`, `max_depth = 20`: the fastest threshold of the
    /// `broad_phase` benchmark (see the crate README); depth 20 resolves `10^-6` of the root.
    fn default() -> Self {
        Self {
            split_threshold: 64,
            max_depth: 20,
        }
    }
}

impl OctreeConfig {
    /// Checks the configuration.
    ///
    /// # Errors
    /// [`OctreeError::ZeroSplitThreshold`] when `split_threshold == 0`;
    /// [`OctreeError::DepthTooLarge`] when `max_depth > MAX_DEPTH_LIMIT`.
    pub fn validate(&self) -> Result<(), OctreeError> {
        if self.split_threshold == 0 {
            return Err(OctreeError::ZeroSplitThreshold);
        }
        if self.max_depth > MAX_DEPTH_LIMIT {
            return Err(OctreeError::DepthTooLarge {
                max_depth: self.max_depth,
            });
        }
        Ok(())
    }

    fn clamped(self) -> Self {
        Self {
            split_threshold: self.split_threshold.max(1),
            max_depth: self.max_depth.min(MAX_DEPTH_LIMIT),
        }
    }
}

/// Errors of this crate.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OctreeError {
    /// `split_threshold` was 0 (a node could never hold a sphere without splitting).
    #[error("octree split_threshold must be at least 1")]
    ZeroSplitThreshold,
    /// `max_depth` exceeded [`MAX_DEPTH_LIMIT`].
    #[error("octree max_depth {max_depth} exceeds the limit {MAX_DEPTH_LIMIT}")]
    DepthTooLarge {
        /// The rejected value.
        max_depth: u32,
    },
}

/// Shape and work figures of an [`Octree`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct OctreeStats {
    /// Nodes (internal and leaves).
    pub nodes: usize,
    /// Leaves (including empty ones).
    pub leaves: usize,
    /// Deepest leaf's depth (root = 0).
    pub depth: u32,
    /// Sphere entries stored in leaves, with duplicates (a sphere straddling cell boundaries is
    /// stored in every leaf its padded box overlaps).
    pub entries: usize,
    /// Entries of the fullest leaf.
    pub max_leaf_entries: usize,
    /// Input spheres skipped by [`is_indexable`].
    pub skipped: usize,
    /// Exact sphere–sphere tests ([`Sphere::overlaps`]) done by the last [`Octree::pairs`]
    /// call (0 before the first call after a build).
    pub narrow_tests: usize,
}

/// One node. Internal nodes have eight children at `first_child..first_child + 8`, child `k`
/// taking the high half on axis `a` when bit `a` of `k` is set; leaves own the entry range
/// `start..start + len` of the leaf arrays.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Node {
    /// Cell corner (lowest); the cell is `[lo, hi)` on each axis, closed at the root's top.
    pub lo: Vec3,
    /// Cell corner (highest).
    pub hi: Vec3,
    /// `NO_CHILD` for a leaf.
    pub first_child: u32,
    /// Leaf: first entry.
    pub start: u32,
    /// Leaf: entry count.
    pub len: u32,
}

/// A leaf's entry classes for the pair loop: class `k` (entries whose mask is `k`) occupies
/// `start..ends[0]` for `k = 0` and `ends[k - 1]..ends[k]` otherwise.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Leaf {
    pub start: u32,
    pub ends: [u32; 8],
}

pub(crate) const NO_CHILD: u32 = u32::MAX;

/// Octree broad phase over spheres: every overlapping pair exactly once, plus sphere and box
/// overlap queries. See the crate documentation for the method and the contract.
#[derive(Clone, Debug)]
pub struct Octree {
    pub(crate) config: OctreeConfig,
    /// Number of input spheres of the last build.
    pub(crate) n_input: usize,
    pub(crate) skipped: usize,
    pub(crate) depth_reached: u32,
    pub(crate) narrow_tests: usize,
    /// Union of the padded boxes of the indexed spheres.
    pub(crate) bounds: Aabb,
    pub(crate) nodes: Vec<Node>,
    /// Build scratch: `morton << 32 | id` of the indexed spheres, and the radix sort's buffer.
    pub(crate) keys: Vec<u64>,
    pub(crate) keys_tmp: Vec<u64>,
    /// Padded boxes of the indexed spheres in Z order (indexed by "sorted index").
    pub(crate) boxes: Vec<Aabb>,
    /// The indexed spheres in Z order, and their ids.
    pub(crate) sorted_spheres: Vec<Sphere>,
    pub(crate) sorted_ids: Vec<u32>,
    /// Leaf entries, grouped by leaf, within a leaf by mask class: sphere copy, id, and the
    /// 3-bit mask "padded box min >= leaf lo" per axis.
    pub(crate) leaf_spheres: Vec<Sphere>,
    pub(crate) leaf_ids: Vec<u32>,
    pub(crate) leaf_masks: Vec<u8>,
    /// Non-empty leaves with at least two entries, in depth-first order.
    pub(crate) leaves: Vec<Leaf>,
    /// Build scratch: sorted indices of the entries of the nodes on the current root-to-node
    /// path.
    pub(crate) scratch_ids: Vec<u32>,
    /// Build scratch: per-entry child bits, parallel to `scratch_ids`.
    pub(crate) scratch_bits: Vec<u8>,
    /// Threads on for [`Octree::pairs`] (feature `parallel`).
    #[cfg(feature = "parallel")]
    pub(crate) parallel: bool,
    /// Per-task pair buffers of the threaded pair loop, kept between calls.
    #[cfg(feature = "parallel")]
    pub(crate) task_pairs: Vec<Vec<[u32; 2]>>,
}

impl Default for Octree {
    fn default() -> Self {
        Self::new(OctreeConfig::default())
    }
}

impl Octree {
    /// An empty octree with the given configuration.
    ///
    /// Out-of-range values are clamped (`split_threshold` 0 becomes 1, `max_depth` above
    /// [`MAX_DEPTH_LIMIT`] becomes the limit); use [`Octree::try_new`] to reject them instead.
    #[must_use]
    pub fn new(config: OctreeConfig) -> Self {
        Self {
            config: config.clamped(),
            n_input: 0,
            skipped: 0,
            depth_reached: 0,
            narrow_tests: 0,
            bounds: Aabb::EMPTY,
            nodes: Vec::new(),
            keys: Vec::new(),
            keys_tmp: Vec::new(),
            boxes: Vec::new(),
            sorted_spheres: Vec::new(),
            sorted_ids: Vec::new(),
            leaf_spheres: Vec::new(),
            leaf_ids: Vec::new(),
            leaf_masks: Vec::new(),
            leaves: Vec::new(),
            scratch_ids: Vec::new(),
            scratch_bits: Vec::new(),
            #[cfg(feature = "parallel")]
            parallel: false,
            #[cfg(feature = "parallel")]
            task_pairs: Vec::new(),
        }
    }

    /// Runs [`Octree::pairs`] on rayon's current thread pool (feature `parallel`): the same
    /// pairs in the same order as one thread, at any thread count. Off by default.
    #[cfg(feature = "parallel")]
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// Room for builds over up to `n` spheres, reserved once (for a system that builds its
    /// tree every step and must not allocate inside a step):
    /// - exactly the worst case of the per-sphere buffers (keys, boxes, the Z-ordered copies)
    ///   and of the leaf entries (at most `6 n + 4096`, the build's entry budget);
    /// - a stated bound of the rest, which a build beyond it grows: `8 s + 1` nodes and
    ///   `7 s + 1` leaves for `s = 4 ceil(n / (split_threshold + 1)) + 8` splits (a tree whose leaves
    ///   are a quarter full), and `3 n + 8 (max_depth + 1)` build scratch entries (the path's
    ///   children at a duplication of 2).
    ///
    /// [`Octree::pairs`]' output is the caller's buffer and is not reserved here.
    pub fn reserve(&mut self, n: usize) {
        let entries = crate::build::entry_budget(n);
        let splits = 4 * n.div_ceil(self.config.split_threshold + 1) + 8;
        let scratch = 3 * n + 8 * (self.config.max_depth as usize + 1);
        self.keys.reserve(n);
        self.keys_tmp.reserve(n);
        self.boxes.reserve(n);
        self.sorted_spheres.reserve(n);
        self.sorted_ids.reserve(n);
        self.leaf_spheres.reserve(entries);
        self.leaf_ids.reserve(entries);
        self.leaf_masks.reserve(entries);
        self.nodes.reserve(8 * splits + 1);
        self.leaves.reserve(7 * splits + 1);
        self.scratch_ids.reserve(scratch);
        self.scratch_bits.reserve(scratch);
    }

    /// An empty octree, rejecting an invalid configuration.
    ///
    /// # Errors
    /// See [`OctreeConfig::validate`].
    pub fn try_new(config: OctreeConfig) -> Result<Self, OctreeError> {
        config.validate()?;
        Ok(Self::new(config))
    }

    /// The configuration in use (after clamping, see [`Octree::new`]).
    #[must_use]
    pub fn config(&self) -> OctreeConfig {
        self.config
    }

    /// Number of spheres of the last build (including skipped ones; ids are `0..len()`).
    #[must_use]
    pub fn len(&self) -> usize {
        self.n_input
    }

    /// `true` when the last build had no spheres (or there was no build yet).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.n_input == 0
    }

    /// Bytes of heap memory reserved by the tree's buffers (capacities, not lengths).
    ///
    /// Buffers only grow: a build and pairs call over a set no larger (in spheres, entries and
    /// nodes) than an earlier one leaves this unchanged, which is how the tests check that
    /// repeated builds allocate nothing.
    #[must_use]
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.nodes.capacity() * size_of::<Node>()
            + (self.keys.capacity() + self.keys_tmp.capacity()) * size_of::<u64>()
            + self.boxes.capacity() * size_of::<Aabb>()
            + (self.sorted_spheres.capacity() + self.leaf_spheres.capacity()) * size_of::<Sphere>()
            + (self.sorted_ids.capacity() + self.leaf_ids.capacity() + self.scratch_ids.capacity())
                * size_of::<u32>()
            + self.leaf_masks.capacity()
            + self.scratch_bits.capacity()
            + self.leaves.capacity() * size_of::<Leaf>()
            + self.task_pair_bytes()
    }

    #[cfg(feature = "parallel")]
    fn task_pair_bytes(&self) -> usize {
        self.task_pairs.capacity() * std::mem::size_of::<Vec<[u32; 2]>>()
            + self
                .task_pairs
                .iter()
                .map(|b| b.capacity() * std::mem::size_of::<[u32; 2]>())
                .sum::<usize>()
    }

    #[cfg(not(feature = "parallel"))]
    fn task_pair_bytes(&self) -> usize {
        0
    }

    /// Shape and work figures of the current tree.
    #[must_use]
    pub fn stats(&self) -> OctreeStats {
        let mut leaves = 0;
        let mut max_leaf = 0;
        for n in &self.nodes {
            if n.first_child == NO_CHILD {
                leaves += 1;
                max_leaf = max_leaf.max(n.len as usize);
            }
        }
        OctreeStats {
            nodes: self.nodes.len(),
            leaves,
            depth: self.depth_reached,
            entries: self.leaf_ids.len(),
            max_leaf_entries: max_leaf,
            skipped: self.skipped,
            narrow_tests: self.narrow_tests,
        }
    }
}
