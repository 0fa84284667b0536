//! Spatial ordering of the input before the build: a stable radix sort of the sphere centres by
//! their 30-bit Morton (Z-order) code on a 1024^3 grid over the root cube.
//!
//! Only a memory-layout step: the tree's shape and answers do not depend on it, but with the
//! spheres stored in Z order the top-down build reads nearly contiguous memory at every level
//! instead of jumping through the input.

/// Spreads the low 10 bits of `v` to every third bit.
#[inline]
fn spread3(v: u32) -> u64 {
    let mut x = u64::from(v & 0x3ff);
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

/// The Morton code of grid cell `(x, y, z)`, each in `0..1024`.
#[inline]
pub(crate) fn morton(x: u32, y: u32, z: u32) -> u64 {
    spread3(x) | (spread3(y) << 1) | (spread3(z) << 2)
}

/// Sorts `keys` (`morton << 32 | id`) by the Morton code, stably, so equal codes keep id
/// order; `tmp` is scratch of any length. Deterministic.
pub(crate) fn sort_keys(keys: &mut Vec<u64>, tmp: &mut Vec<u64>) {
    if keys.len() < 256 {
        // Keys are unique (ids are), so an unstable sort gives the stable order.
        keys.sort_unstable();
        return;
    }
    tmp.clear();
    tmp.resize(keys.len(), 0);
    for pass in 0..3 {
        let shift = 32 + 10 * pass;
        let mut counts = [0u32; 1024];
        for &k in keys.iter() {
            counts[((k >> shift) & 0x3ff) as usize] += 1;
        }
        let mut acc = 0u32;
        for c in &mut counts {
            let n = *c;
            *c = acc;
            acc += n;
        }
        for &k in keys.iter() {
            let b = ((k >> shift) & 0x3ff) as usize;
            tmp[counts[b] as usize] = k;
            counts[b] += 1;
        }
        std::mem::swap(keys, tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_bits() {
        assert_eq!(morton(1, 0, 0), 1);
        assert_eq!(morton(0, 1, 0), 2);
        assert_eq!(morton(0, 0, 1), 4);
        assert_eq!(morton(1023, 1023, 1023), (1 << 30) - 1);
        assert_eq!(morton(2, 0, 0), 8);
    }

    #[test]
    fn radix_sort_is_stable_and_sorted() {
        let mut rng = vsim_math::SplitMix64::new(9);
        let mut keys: Vec<u64> = (0..5000u64)
            .map(|id| ((rng.next_u64() % 50) << 32) | id)
            .collect();
        let mut want = keys.clone();
        want.sort_unstable();
        let mut tmp = Vec::new();
        sort_keys(&mut keys, &mut tmp);
        assert_eq!(keys, want);
    }
}
