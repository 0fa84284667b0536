//! Reference broad phases the octree is tested and benchmarked against.
//!
//! Both follow the octree's contract exactly: spheres failing [`is_indexable`] are skipped,
//! every pair `[i, j]` (`i < j`) with `spheres[i].overlaps(&spheres[j])` is reported once, in an
//! order that is deterministic but not sorted. Compare sorted lists.

use crate::{Real, Sphere, is_indexable, padded_aabb};

/// Brute force: tests all `n (n - 1) / 2` pairs. `O(n^2)`; the oracle of the tests.
///
/// Order: by `i`, then `j`, so the output is sorted.
pub fn brute_force_pairs(spheres: &[Sphere], out: &mut Vec<[u32; 2]>) {
    out.clear();
    let n = spheres.len().min(u32::MAX as usize);
    for i in 0..n {
        let a = &spheres[i];
        if !is_indexable(a) {
            continue;
        }
        for (j, b) in spheres.iter().enumerate().take(n).skip(i + 1) {
            if is_indexable(b) && a.overlaps(b) {
                out.push([i as u32, j as u32]);
            }
        }
    }
}

/// One sweep-and-prune entry: the sphere's padded box on the sweep axis, the sphere, its id.
#[derive(Clone, Copy, Debug)]
struct SapEntry {
    min_x: Real,
    max_x: Real,
    sphere: Sphere,
    id: u32,
}

/// Sort-and-sweep (sweep and prune) on the x axis, with reusable buffers.
///
/// Each call sorts the padded boxes ([`crate::padded_aabb`], so that no overlapping pair is lost
/// to rounding) by `min.x` with `sort_unstable_by` (ties by id, so the order is deterministic),
/// then sweeps: for each entry `i`, the following entries `j` are tested with
/// [`Sphere::overlaps`] while `min_x[j] <= max_x[i]` (early exit on x). Entries are stored
/// sorted with their sphere copy, so the sweep reads memory sequentially.
///
/// Cost: `O(n log n)` for the sort plus `O(n k)` for the sweep, `k` the number of boxes
/// overlapping on x alone; for `n` spheres uniform in a cube of side `L`, `k ~ n d / L`, so the
/// sweep grows like `n^(5/3)` at fixed volume fraction. This is the honest baseline the octree is
/// benchmarked against.
#[derive(Clone, Debug, Default)]
pub struct SweepAndPrune {
    entries: Vec<SapEntry>,
    narrow_tests: usize,
}

impl SweepAndPrune {
    /// Empty buffers.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Exact sphere tests done by the last [`SweepAndPrune::pairs`] call.
    #[must_use]
    pub fn narrow_tests(&self) -> usize {
        self.narrow_tests
    }

    /// Clears `out` and writes every overlapping pair `[i, j]`, `i < j`, once.
    pub fn pairs(&mut self, spheres: &[Sphere], out: &mut Vec<[u32; 2]>) {
        out.clear();
        self.entries.clear();
        for (i, s) in spheres.iter().enumerate().take(u32::MAX as usize) {
            if is_indexable(s) {
                let b = padded_aabb(s);
                self.entries.push(SapEntry {
                    min_x: b.min.x,
                    max_x: b.max.x,
                    sphere: *s,
                    id: i as u32,
                });
            }
        }
        self.entries
            .sort_unstable_by(|a, b| a.min_x.total_cmp(&b.min_x).then(a.id.cmp(&b.id)));
        let mut tests = 0;
        let e = &self.entries;
        for (k, a) in e.iter().enumerate() {
            for b in &e[k + 1..] {
                if b.min_x > a.max_x {
                    break;
                }
                tests += 1;
                if a.sphere.overlaps(&b.sphere) {
                    out.push(if a.id < b.id {
                        [a.id, b.id]
                    } else {
                        [b.id, a.id]
                    });
                }
            }
        }
        self.narrow_tests = tests;
    }
}

/// [`SweepAndPrune::pairs`] with fresh buffers (allocates; keep a [`SweepAndPrune`] to reuse
/// them).
pub fn sweep_and_prune_pairs(spheres: &[Sphere], out: &mut Vec<[u32; 2]>) {
    SweepAndPrune::new().pairs(spheres, out);
}
