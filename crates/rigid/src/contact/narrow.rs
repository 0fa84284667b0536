//! Broad and narrow phase: octree candidates, exact sphere–sphere and sphere–wall gaps.

use vsim_math::{Real, Sphere};

use super::contacts::{Contact, key, warm_merge};
use crate::RigidSpheres;
use crate::statics::wall_contact;

/// Largest distance a sphere's speculative margin reaches for the motion within a step,
/// relative to its radius: the closing term `(|v| + |g| h) h` is capped at `MAX_REACH r`.
///
/// Without the cap the margin grows as `|g| h^2` and at `h = 10` every pair of a pit is a
/// candidate (n² rows). With it each sphere's inflated radius is at most
/// `(1 + 2 margin + 2 MAX_REACH) r`, so the candidates of non-overlapping spheres are bounded
/// by packing, whatever `h`. A sphere that moves further than its radius in one step is
/// beyond what a speculative row can hold anyway.
pub const MAX_REACH: Real = 1.0;

/// How far sphere `r` moving at speed `v` can close a gap within a step `h` under gravity
/// `g`, capped at [`MAX_REACH`]` r`.
#[inline]
fn reach(v: Real, g: Real, h: Real, r: Real) -> Real {
    ((v + g * h) * h).min(MAX_REACH * r)
}

/// Lever from a sphere's centre to the contact point, the midpoint of the two surface points.
#[inline]
pub(super) fn lever(r: Real, gap: Real) -> Real {
    // Mutant `contact_lever_surface`: each lever to its own surface point.
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("contact_lever_surface") {
        return r;
    }
    r + 0.5 * gap
}

/// `|d|` without underflow: for tiny vectors (radii of 1e-300) the squared length underflows
/// to 0 and every pair would look coincident; scaling by the largest component first keeps it.
#[inline]
pub(super) fn length(d: vsim_math::Vec3) -> Real {
    let l = d.length();
    if l >= 1e-150 {
        return l;
    }
    let s = d.abs().max_element();
    if s == 0.0 { 0.0 } else { s * (d / s).length() }
}

impl RigidSpheres {
    /// Broad phase of a step of length `h`: the octree over every sphere inflated by
    /// `2 (margin r + min((|v| + |g| h) h, MAX_REACH r))` (twice the distance it can close on
    /// its own within the step, capped by its size ([`MAX_REACH`]), plus the speculative
    /// margin) returns the candidate pairs, once per step.
    ///
    /// [`step`](Self::step) is exactly `broad_phase(h)` followed by `substeps` times
    /// [`narrow_phase`](Self::narrow_phase) and [`solve_phase`](Self::solve_phase) with
    /// `h / substeps` (their times: [`set_timings`](Self::set_timings)).
    pub(crate) fn broad_phase(&mut self, h: Real) {
        let n = self.len();
        let g = self.config.gravity.length();
        let m = self.config.margin;
        let s = &mut self.s;
        for i in 0..n {
            let r = self.b.r[i];
            let pad = 2.0 * (m * r + reach(self.b.v[i].length(), g, h, r));
            s.inflated[i] = Sphere::new(self.b.x[i], r + pad);
        }
        self.tree.build(&s.inflated);
        self.tree.pairs(&mut s.pairs);
        // In key order, so that the narrow phase writes its contacts sorted.
        s.pair_sort.sort(&mut s.pairs, n);
        s.stats.candidate_pairs = s.pairs.len();
        s.h = h;
    }

    /// Narrow phase of a substep of length `h`: every candidate pair whose signed gap is below
    /// `margin (r_a + r_b) + reach_a + reach_b`, `reach = min((|v| + |g| h) h, MAX_REACH r)`,
    /// and every (sphere, wall) whose gap is below `margin r + (|v| + 2 |g| h) h` becomes a
    /// contact (normal from `a` to `b`, gap, levers `r + gap/2` to the midpoint of the two
    /// surface points for a pair, material `mu = sqrt(mu_a mu_b)`,
    /// `e = max(e_a, e_b)`; a wall contact uses the sphere's own), in key order (the pairs are
    /// sorted, and each sphere's wall contacts follow its pairs with higher ids); the impulses
    /// of the previous substep's contacts with the same key are copied over (scaled by the
    /// ratio of substep lengths) for warm starting.
    pub(crate) fn narrow_phase(&mut self, h: Real) {
        let n = self.len();
        let anchor = n as u32;
        let g = self.config.gravity.length();
        let m = self.config.margin;
        let b = &self.b;
        let s = &mut self.s;
        std::mem::swap(&mut s.contacts, &mut s.prev);
        s.contacts.clear();
        let mut max_pen: Real = 0.0;
        let walls = &self.walls;
        // The wall contacts of sphere `i` (keys `(i, n + k)`, above every pair key of `i`).
        let wall_contacts = |i: usize, out: &mut Vec<Contact>, max_pen: &mut Real| {
            let (x, r, v) = (b.x[i], b.r[i], b.v[i]);
            let tol = m * r + (v.length() + 2.0 * g * h) * h;
            for (k, wall) in walls.iter().enumerate() {
                let (nrm, gap) = wall_contact(wall, x, r);
                if gap >= tol {
                    continue;
                }
                *max_pen = max_pen.max(-gap);
                out.push(Contact {
                    key: key(i as u32, anchor + k as u32),
                    a: anchor,
                    b: i as u32,
                    n: nrm,
                    gap,
                    spec: gap,
                    ra: 0.0,
                    rb: r,
                    vn0: nrm.dot(v),
                    mu: b.mu[i],
                    e: b.e[i],
                    ..Contact::default()
                });
            }
        };
        let mut walls_done = 0usize;
        for &[i, j] in &s.pairs {
            let (iu, ju) = (i as usize, j as usize);
            while walls_done < iu {
                wall_contacts(walls_done, &mut s.contacts, &mut max_pen);
                walls_done += 1;
            }
            let d = b.x[ju] - b.x[iu];
            let dist = length(d);
            let (ri, rj) = (b.r[iu], b.r[ju]);
            let gap = dist - ri - rj;
            let tol = m * (ri + rj)
                + reach(b.v[iu].length(), g, h, ri)
                + reach(b.v[ju].length(), g, h, rj);
            if gap >= tol {
                continue;
            }
            let nrm = if dist > 0.0 {
                d / dist
            } else {
                vsim_math::Vec3::Y
            };
            max_pen = max_pen.max(-gap);
            s.contacts.push(Contact {
                key: key(i, j),
                a: i,
                b: j,
                n: nrm,
                gap,
                spec: gap,
                // Both levers reach the midpoint of the two surface points, one contact point
                // for the equal and opposite friction impulses (`r_a n` and `-r_b n` meet only
                // at gap 0; otherwise they would change the angular momentum by `gap n × p`).
                ra: lever(ri, gap),
                rb: lever(rj, gap),
                vn0: nrm.dot(b.v[ju] - b.v[iu]),
                mu: (b.mu[iu] * b.mu[ju]).sqrt(),
                e: b.e[iu].max(b.e[ju]),
                ..Contact::default()
            });
        }
        for i in walls_done..n {
            wall_contacts(i, &mut s.contacts, &mut max_pen);
        }
        debug_assert!(s.contacts.is_sorted_by_key(|c| c.key));
        s.stats.contacts = s.contacts.len();
        s.stats.max_penetration = max_pen;
        s.stats.warm_started = if self.config.warm_start && s.prev_h > 0.0 {
            warm_merge(&s.prev, &mut s.contacts, h / s.prev_h)
        } else {
            0
        };
        s.prev_h = h;
    }
}
