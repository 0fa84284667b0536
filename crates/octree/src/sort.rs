//! Pairs in key order: a two-pass counting sort (by the second id, then stably by the first).

/// Sorts pairs `[i, j]` lexicographically (by `i`, ties by `j`) in `O(len + n)` with ids below
/// `n`: what a caller keyed by `(i << 32) | j` gets from a comparison sort of its records, for
/// the price of two passes over 8-byte pairs. Two counting passes, the second stable: by `j`,
/// then by `i`. The buffers are kept between calls (no allocation once they have grown).
///
/// ```
/// use vsim_octree::PairSort;
/// let mut p = vec![[2, 5], [0, 3], [2, 1], [0, 1]];
/// PairSort::default().sort(&mut p, 6);
/// assert_eq!(p, [[0, 1], [0, 3], [2, 1], [2, 5]]);
/// ```
#[derive(Clone, Debug, Default)]
pub struct PairSort {
    tmp: Vec<[u32; 2]>,
    counts: Vec<u32>,
}

impl PairSort {
    /// A sorter whose buffers already hold `pairs` pairs with ids below `n` (no allocation in
    /// a sort within those sizes).
    #[must_use]
    pub fn with_capacity(pairs: usize, n: usize) -> Self {
        Self {
            tmp: Vec::with_capacity(pairs),
            counts: Vec::with_capacity(n + 1),
        }
    }

    /// Sorts `pairs`, every id below `n`.
    ///
    /// # Panics
    /// If an id is `n` or more.
    pub fn sort(&mut self, pairs: &mut Vec<[u32; 2]>, n: usize) {
        if pairs.len() < 2 {
            return;
        }
        self.tmp.clear();
        self.tmp.resize(pairs.len(), [0; 2]);
        self.pass(pairs, n, 1);
        std::mem::swap(pairs, &mut self.tmp);
        self.pass(pairs, n, 0);
        std::mem::swap(pairs, &mut self.tmp);
    }

    /// Stable counting sort of `src` by component `c` into `self.tmp`.
    fn pass(&mut self, src: &[[u32; 2]], n: usize, c: usize) {
        self.counts.clear();
        self.counts.resize(n + 1, 0);
        for p in src {
            self.counts[p[c] as usize + 1] += 1;
        }
        for k in 1..=n {
            self.counts[k] += self.counts[k - 1];
        }
        for p in src {
            let at = &mut self.counts[p[c] as usize];
            self.tmp[*at as usize] = *p;
            *at += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsim_math::SplitMix64;

    #[test]
    fn matches_a_comparison_sort() {
        let mut rng = SplitMix64::new(3);
        let mut s = PairSort::default();
        for (len, n) in [(0usize, 1usize), (1, 1), (7, 3), (5000, 300), (20_000, 20)] {
            let mut p: Vec<[u32; 2]> = (0..len)
                .map(|_| {
                    let a = (rng.next_u64() % n as u64) as u32;
                    let b = (rng.next_u64() % n as u64) as u32;
                    [a, b]
                })
                .collect();
            let mut want = p.clone();
            want.sort_unstable();
            s.sort(&mut p, n);
            assert_eq!(p, want, "len {len} n {n}");
        }
    }
}
