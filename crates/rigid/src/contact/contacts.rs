//! Persistent contacts: one record per touching (or speculatively close) pair, keyed by the
//! pair so that the impulses of the last (sub)step warm-start the next solve.

use vsim_math::{Real, Vec3};

/// One contact: a non-penetration row and a two-row friction block.
///
/// Body `a` may be the static anchor (index `n`, inverse mass 0). The normal `n` points from
/// `a` to `b`; the normal row is `G v = n·(v_b - v_a)` (spheres: the angular parts of the
/// normal row vanish, `(r n) × n = 0`), the friction block is the tangential part of the
/// relative velocity at the contact point,
/// `u = v_b + w_b × (-r_b n) - v_a - w_a × (r_a n)`, `u_t = u - (u·n) n`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Contact {
    /// `(low id) << 32 | high id`, static walls numbered after the bodies.
    pub key: u64,
    pub a: u32,
    pub b: u32,
    pub n: Vec3,
    /// Signed gap `|x_b - x_a| - r_a - r_b` (walls: distance - r) at the start of the substep.
    pub gap: Real,
    /// The gap a speculative row keeps from closing, `gap` but for a contact whose bodies an
    /// impact of the substep moved: `gap - T G v`, the gap at the start of the substep of the
    /// motion the integration will produce (`gap` is then the gap at the time `T` of the pair's
    /// last impact).
    pub spec: Real,
    /// Lever lengths (contact point at `r_a n` from `a`, `-r_b n` from `b`).
    pub ra: Real,
    pub rb: Real,
    /// Normal relative velocity `G v0` at the start of the substep.
    pub vn0: Real,
    pub mu: Real,
    pub e: Real,
    /// Accumulated normal impulse `lambda_n >= 0` \[N s\].
    pub lambda_n: Real,
    /// Accumulated friction impulse (in the tangent plane), `|lambda_t| <= mu lambda_n`.
    pub lambda_t: Vec3,
}

/// The key of a pair or a (body, wall) contact.
#[inline]
pub(crate) fn key(lo: u32, hi: u32) -> u64 {
    (u64::from(lo) << 32) | u64::from(hi)
}

/// Copies the impulses of `prev` (sorted by key) into the matching contacts of `cur` (sorted by
/// key), scaled by `scale` (the ratio of the new substep to the old one), by a merge join.
/// Returns the number of contacts that found their previous impulse.
pub(crate) fn warm_merge(prev: &[Contact], cur: &mut [Contact], scale: Real) -> usize {
    let mut i = 0;
    let mut hits = 0;
    for c in cur.iter_mut() {
        while i < prev.len() && prev[i].key < c.key {
            i += 1;
        }
        if i < prev.len() && prev[i].key == c.key {
            c.lambda_n = prev[i].lambda_n * scale;
            // Keep only the part of the old friction impulse in the new tangent plane.
            let t = prev[i].lambda_t * scale;
            c.lambda_t = t - c.n * c.n.dot(t);
            hits += 1;
        }
    }
    hits
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_copies_matching_keys_only() {
        let mk = |k: u64, l: Real| Contact {
            key: k,
            lambda_n: l,
            n: Vec3::Y,
            lambda_t: Vec3::new(l, l, 0.0),
            ..Contact::default()
        };
        let prev = [mk(1, 1.0), mk(3, 3.0), mk(7, 7.0)];
        let mut cur = [mk(0, 0.0), mk(3, 0.0), mk(5, 0.0), mk(7, 0.0)];
        assert_eq!(warm_merge(&prev, &mut cur, 0.5), 2);
        assert_eq!(cur[0].lambda_n, 0.0);
        assert_eq!(cur[1].lambda_n, 1.5);
        assert_eq!(cur[1].lambda_t, Vec3::new(1.5, 0.0, 0.0));
        assert_eq!(cur[2].lambda_n, 0.0);
        assert_eq!(cur[3].lambda_n, 3.5);
    }
}
