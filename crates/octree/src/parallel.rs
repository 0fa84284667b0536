//! Threads (feature `parallel`): the pair loop over leaves on rayon, the same pairs in the
//! same order as one thread.
//!
//! Leaves are cut into fixed runs of [`LEAVES_PER_TASK`] (so the split never depends on the
//! thread count); each run writes its pairs, in leaf order, to its own kept buffer; the
//! buffers are then appended in run order. The serial loop emits exactly that sequence, so the
//! output is identical at any thread count (tested at 1, 2, 4 and 8). The build stays serial.

use crate::Octree;
use rayon::prelude::*;

/// Leaves per task.
pub(crate) const LEAVES_PER_TASK: usize = 64;

/// The pair loop on threads; appends to `out` (already cleared) and returns the exact tests.
pub(crate) fn pairs(tree: &mut Octree, out: &mut Vec<[u32; 2]>) -> usize {
    let tasks = tree.leaves.len().div_ceil(LEAVES_PER_TASK);
    let mut bufs = std::mem::take(&mut tree.task_pairs);
    if bufs.len() < tasks {
        bufs.resize_with(tasks, Vec::new);
    }
    let t: &Octree = tree;
    let tests: usize = bufs[..tasks]
        .par_iter_mut()
        .zip(t.leaves.par_chunks(LEAVES_PER_TASK))
        .map(|(buf, leaves)| {
            buf.clear();
            leaves
                .iter()
                .map(|leaf| t.leaf_pairs(leaf, buf))
                .sum::<usize>()
        })
        .sum();
    for b in &bufs[..tasks] {
        out.extend_from_slice(b);
    }
    tree.task_pairs = bufs;
    tests
}
