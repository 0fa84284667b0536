//! Broad and narrow phase: octree candidates, exact sphere–sphere and sphere–wall gaps.

use vsim_math::{Real, Sphere};

use super::contacts::{Contact, key, warm_merge};
use super::statics::wall_contact;
use crate::RigidSpheres;

impl RigidSpheres {
    /// Broad phase of a step of length `h`: the octree over every sphere inflated by
    /// `2 (margin r + (|v| + |g| h) h)` (twice the distance it can close on its own within the
    /// step, plus the speculative margin) returns the candidate pairs, once per step.
    ///
    /// [`step`](Self::step) is exactly `broad_phase(h)` followed by `substeps` times
    /// [`narrow_phase`](Self::narrow_phase) and [`solve_phase`](Self::solve_phase) with
    /// `h / substeps`; the three are public so a benchmark can time them apart.
    pub fn broad_phase(&mut self, h: Real) {
        let n = self.len();
        let g = self.config.gravity.length();
        let m = self.config.margin;
        let s = &mut self.s;
        for i in 0..n {
            let r = self.b.r[i];
            let pad = 2.0 * (m * r + (self.b.v[i].length() + g * h) * h);
            s.inflated[i] = Sphere::new(self.b.x[i], r + pad);
        }
        self.tree.build(&s.inflated);
        self.tree.pairs(&mut s.pairs);
        s.stats.candidate_pairs = s.pairs.len();
        s.h = h;
    }

    /// Narrow phase of a substep of length `h`: every candidate pair and every (sphere, wall)
    /// whose signed gap is below `margin (r_a + r_b) + (|v_a| + |v_b| + 2 |g| h) h` becomes a
    /// contact (normal from `a` to `b`, gap, material `mu = sqrt(mu_a mu_b)`,
    /// `e = max(e_a, e_b)`; a wall contact uses the sphere's own), sorted by key; the impulses
    /// of the previous substep's contacts with the same key are copied over (scaled by the
    /// ratio of substep lengths) for warm starting.
    pub fn narrow_phase(&mut self, h: Real) {
        let n = self.len();
        let anchor = n as u32;
        let g = self.config.gravity.length();
        let m = self.config.margin;
        let b = &self.b;
        let s = &mut self.s;
        std::mem::swap(&mut s.contacts, &mut s.prev);
        s.contacts.clear();
        let mut max_pen: Real = 0.0;
        for &[i, j] in &s.pairs {
            let (iu, ju) = (i as usize, j as usize);
            let d = b.x[ju] - b.x[iu];
            let dist = d.length();
            let (ri, rj) = (b.r[iu], b.r[ju]);
            let gap = dist - ri - rj;
            let tol = m * (ri + rj) + (b.v[iu].length() + b.v[ju].length() + 2.0 * g * h) * h;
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
                ra: ri,
                rb: rj,
                vn0: nrm.dot(b.v[ju] - b.v[iu]),
                mu: (b.mu[iu] * b.mu[ju]).sqrt(),
                e: b.e[iu].max(b.e[ju]),
                ..Contact::default()
            });
        }
        for i in 0..n {
            let (x, r, v) = (b.x[i], b.r[i], b.v[i]);
            let tol = m * r + (v.length() + 2.0 * g * h) * h;
            for (k, wall) in self.walls.iter().enumerate() {
                let (nrm, gap) = wall_contact(wall, x, r);
                if gap >= tol {
                    continue;
                }
                max_pen = max_pen.max(-gap);
                s.contacts.push(Contact {
                    key: key(i as u32, anchor + k as u32),
                    a: anchor,
                    b: i as u32,
                    n: nrm,
                    gap,
                    ra: 0.0,
                    rb: r,
                    vn0: nrm.dot(v),
                    mu: b.mu[i],
                    e: b.e[i],
                    ..Contact::default()
                });
            }
        }
        s.contacts.sort_unstable_by_key(|c| c.key);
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
