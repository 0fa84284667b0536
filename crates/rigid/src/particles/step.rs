//! One time step: broad phase on swept spheres, time-ordered impact events, resting pass.

// `!(x < y)` is deliberate throughout: it is also true for NaN, which must not schedule or
// apply anything.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use vsim_math::{PhaseClock, Real, Sphere, Vec3};
use vsim_octree::CoherentPairs;

use super::StepStats;
use super::events::{Event, STATIC};
use super::impulse::{newton_coulomb, pair_friction, pair_restitution};
use super::rest;
use super::system::Scratch;
use super::toi::{box_toi, free_flight, pair_toi, plane_toi, swept_sphere};
use crate::statics::{Wall, wall_contact};
use crate::{ParticleSystem, RigidError};

/// Everything the event loop reads and writes, borrowed apart from the system.
pub(crate) struct Ctx<'a> {
    pub x: &'a mut [Vec3],
    pub v: &'a mut [Vec3],
    pub w: &'a [Real],
    pub r: &'a [Real],
    pub e: &'a [Real],
    pub mu: &'a [Real],
    pub walls: &'a [Wall],
    pub tree: &'a CoherentPairs,
    pub s: &'a mut Scratch,
    pub g: Vec3,
    pub h: Real,
    pub rest_speed: Real,
    pub touch: Real,
    pub margin: Real,
    pub cap: u32,
    pub stats: StepStats,
}

impl ParticleSystem {
    /// Advances the system by `h` seconds.
    ///
    /// 1. Broad phase: the octree over each sphere's [`swept_sphere`](super::swept_sphere) over
    ///    `[0, h]` gives the candidate pairs; it is frame-coherent (reused while the swept
    ///    spheres stay within [`broad_phase_margin`](crate::ParticleConfig::broad_phase_margin),
    ///    the same pair set as a rebuild).
    /// 2. Event loop: exact free flight `x += v t + g t^2/2`, `v += g t` between impacts; each
    ///    impact at its time of impact (a quadratic root for sphere pairs and planes) gets the
    ///    Newton–Coulomb impulse ([`newton_coulomb`](super::newton_coulomb), docs/physics.md#impulse-law) with
    ///    `e = 0` if the normal approach speed is below
    ///    [`rest_speed`](crate::ParticleConfig::rest_speed); only the events of the bodies
    ///    involved are recomputed.
    /// 3. Resting pass on touching or penetrating contacts at `t = h`: projected Gauss–Seidel
    ///    impulses with Coulomb friction, then inverse-mass-weighted position projection.
    ///
    /// # Errors
    /// [`RigidError::InvalidStep`] if `h` is not finite and `> 0` (the state is untouched);
    /// [`RigidError::Diverged`] naming the step, the quantity and the first body if a
    /// position or velocity became non-finite (the state is then not usable).
    pub fn step(&mut self, h: Real) -> Result<StepStats, RigidError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RigidError::InvalidStep { h });
        }
        let n = self.b.len();
        let g = self.config.gravity;
        let mut clock = PhaseClock::start(self.timings);
        let s = &mut self.s;
        // 1. Broad phase over the swept spheres.
        for i in 0..n {
            s.swept[i] = swept_sphere(self.b.x[i], self.b.v[i], g, self.b.r[i], h);
        }
        let rebuilt = self.tree.pairs(&s.swept, &mut s.pairs);
        build_adjacency(n, &s.pairs, &mut s.offsets, &mut s.adj);
        s.tb.fill(0.0);
        s.count.fill(0);
        s.escaped.fill(false);
        s.escaped_list.clear();
        s.heap.clear();

        let mut ctx = Ctx {
            x: &mut self.b.x,
            v: &mut self.b.v,
            w: &self.b.w,
            r: &self.b.r,
            e: &self.b.e,
            mu: &self.b.mu,
            walls: &self.walls,
            tree: &self.tree,
            s,
            g,
            h,
            rest_speed: self.config.rest_speed(h),
            touch: self.config.touch_tolerance,
            margin: self.config.contact_margin,
            cap: self.config.max_events_per_body,
            stats: StepStats::default(),
        };
        ctx.stats.candidate_pairs = ctx.s.pairs.len();
        ctx.stats.broad_phase_rebuilt = rebuilt;
        ctx.stats.phases.broad = clock.lap();

        // 2. Event loop.
        for k in 0..ctx.s.pairs.len() {
            let [i, j] = ctx.s.pairs[k];
            ctx.schedule_pair(i as usize, j as usize, 0.0);
        }
        for i in 0..n {
            ctx.schedule_walls(i, 0.0);
        }
        while let Some(ev) = ctx.s.heap.pop() {
            ctx.process(ev);
        }
        ctx.stats.phases.narrow = clock.lap();
        for i in 0..n {
            ctx.advance(i, h);
        }
        ctx.stats.phases.integrate = clock.lap();

        // 3. Resting contacts.
        rest::resolve(
            &mut ctx,
            self.config.contact_iterations,
            self.config.projection_iterations,
        );
        ctx.stats.phases.solve = clock.lap();
        let stats = ctx.stats;

        self.steps += 1;
        self.time += h;
        self.b.check_finite(self.steps)?;
        Ok(stats)
    }
}

/// Compressed adjacency of the candidate pairs (counting sort by body, so the neighbour order is
/// the pair order: deterministic).
fn build_adjacency(n: usize, pairs: &[[u32; 2]], offsets: &mut Vec<u32>, adj: &mut Vec<u32>) {
    offsets.clear();
    offsets.resize(n + 1, 0);
    for &[i, j] in pairs {
        offsets[i as usize + 1] += 1;
        offsets[j as usize + 1] += 1;
    }
    for k in 0..n {
        offsets[k + 1] += offsets[k];
    }
    adj.clear();
    adj.resize(2 * pairs.len(), 0);
    // Fill using offsets[k] as a cursor, then shift back.
    for &[i, j] in pairs {
        let (i, j) = (i as usize, j as usize);
        adj[offsets[i] as usize] = j as u32;
        offsets[i] += 1;
        adj[offsets[j] as usize] = i as u32;
        offsets[j] += 1;
    }
    for k in (1..=n).rev() {
        offsets[k] = offsets[k - 1];
    }
    offsets[0] = 0;
}

impl Ctx<'_> {
    /// State of body `j` at step time `t` by exact free flight from its stored state.
    #[inline]
    fn state(&self, j: usize, t: Real) -> (Vec3, Vec3) {
        free_flight(self.x[j], self.v[j], self.g, t - self.s.tb[j])
    }

    /// Commits body `j`'s free flight up to step time `t`.
    #[inline]
    pub(crate) fn advance(&mut self, j: usize, t: Real) {
        let dt = t - self.s.tb[j];
        if dt != 0.0 {
            let (x, v) = free_flight(self.x[j], self.v[j], self.g, dt);
            self.x[j] = x;
            self.v[j] = v;
            self.s.tb[j] = t;
        }
    }

    fn schedule_pair(&mut self, i: usize, j: usize, t: Real) {
        if self.s.count[i] >= self.cap || self.s.count[j] >= self.cap {
            return;
        }
        let (a, b) = if i < j { (i, j) } else { (j, i) };
        let (xa, va) = self.state(a, t);
        let (xb, vb) = self.state(b, t);
        let tol = self.touch * self.r[a].min(self.r[b]);
        if let Some(dt) = pair_toi(
            xb - xa,
            vb - va,
            self.r[a] + self.r[b],
            tol,
            self.rest_speed,
            self.h - t,
        ) {
            self.s.heap.push(Event {
                t: (t + dt).min(self.h),
                a: a as u32,
                b: b as u32,
                wall: 0,
                stamp_a: self.s.stamp[a],
                stamp_b: self.s.stamp[b],
            });
        }
    }

    fn schedule_walls(&mut self, i: usize, t: Real) {
        if self.s.count[i] >= self.cap {
            return;
        }
        let (x, v) = self.state(i, t);
        let r = self.r[i];
        let tol = self.touch * r;
        let t_max = self.h - t;
        for (k, wall) in self.walls.iter().enumerate() {
            let dt = match *wall {
                Wall::Plane { n, offset } => plane_toi(
                    n.dot(x) - offset - r,
                    n.dot(v),
                    n.dot(self.g),
                    tol,
                    self.rest_speed,
                    t_max,
                ),
                Wall::Solid(b) => box_toi(&b, x, v, self.g, r, tol, self.rest_speed, t_max),
            };
            if let Some(dt) = dt {
                self.s.heap.push(Event {
                    t: (t + dt).min(self.h),
                    a: i as u32,
                    b: STATIC,
                    wall: k as u32,
                    stamp_a: self.s.stamp[i],
                    stamp_b: 0,
                });
            }
        }
    }

    /// Fills `s.cand` with every body whose current path may touch body `i`'s.
    ///
    /// A body that never escaped has its path inside its broad-phase sphere; an escaped body's
    /// path is inside `esc_sphere`. So the partners of a non-escaped `i` are its non-escaped
    /// broad-phase neighbours plus the escaped bodies whose sphere overlaps `i`'s; those of an
    /// escaped `i` are the non-escaped bodies an octree query with its new sphere returns plus
    /// the overlapping escaped ones. Either way no partner is missed.
    fn candidates(&mut self, i: usize) {
        let s = &mut *self.s;
        s.cand.clear();
        let me = if s.escaped[i] {
            let me = s.esc_sphere[i];
            self.tree.query_sphere(&s.swept, &me, &mut s.query);
            for &j in &s.query {
                if j as usize != i && !s.escaped[j as usize] {
                    s.cand.push(j);
                }
            }
            me
        } else {
            let (lo, hi) = (s.offsets[i] as usize, s.offsets[i + 1] as usize);
            for &j in &s.adj[lo..hi] {
                if !s.escaped[j as usize] {
                    s.cand.push(j);
                }
            }
            s.swept[i]
        };
        for &k in &s.escaped_list {
            if k as usize != i && s.esc_sphere[k as usize].overlaps(&me) {
                s.cand.push(k);
            }
        }
    }

    /// Recomputes the events of body `i` from step time `t` (skipping partner `skip`).
    fn schedule_body(&mut self, i: usize, t: Real, skip: Option<usize>) {
        self.candidates(i);
        let cand = std::mem::take(&mut self.s.cand);
        for &j in &cand {
            if Some(j as usize) != skip {
                self.schedule_pair(i, j as usize, t);
            }
        }
        self.s.cand = cand;
        self.schedule_walls(i, t);
    }

    /// Bookkeeping after body `i` took an impulse at step time `t`: stamp, count, escape test.
    fn after_impulse(&mut self, i: usize, t: Real) {
        let s = &mut *self.s;
        s.stamp[i] = s.stamp[i].wrapping_add(1);
        s.count[i] += 1;
        if s.count[i] == self.cap {
            self.stats.capped_bodies += 1;
        }
        let path = swept_sphere(self.x[i], self.v[i], self.g, self.r[i], self.h - t);
        let holder = if s.escaped[i] {
            s.esc_sphere[i]
        } else {
            s.swept[i]
        };
        if path.centre.distance(holder.centre) + path.radius > holder.radius {
            if !s.escaped[i] {
                s.escaped[i] = true;
                s.escaped_list.push(i as u32);
                self.stats.escaped_bodies += 1;
            }
            s.esc_sphere[i] = path;
        }
    }

    fn process(&mut self, ev: Event) {
        let a = ev.a as usize;
        let t = ev.t;
        if ev.b == STATIC {
            if self.s.stamp[a] != ev.stamp_a {
                self.stats.stale_events += 1;
                return;
            }
            self.advance(a, t);
            let wall = &self.walls[ev.wall as usize];
            let (n, _) = wall_contact(wall, self.x[a], self.r[a]);
            let u = self.v[a];
            let e = if -u.dot(n) >= self.rest_speed {
                self.e[a]
            } else {
                0.0
            };
            let Some(j) = newton_coulomb(u, n, 1.0 / self.w[a], e, self.mu[a]) else {
                return;
            };
            self.v[a] += j.impulse * self.w[a];
            self.stats.impacts += 1;
            self.after_impulse(a, t);
            self.schedule_body(a, t, None);
            return;
        }
        let b = ev.b as usize;
        if self.s.stamp[a] != ev.stamp_a || self.s.stamp[b] != ev.stamp_b {
            self.stats.stale_events += 1;
            return;
        }
        self.advance(a, t);
        self.advance(b, t);
        let d = self.x[b] - self.x[a];
        let dist = d.length();
        if !(dist > 0.0) {
            return;
        }
        let n = d / dist;
        let u = self.v[b] - self.v[a];
        let e = if -u.dot(n) >= self.rest_speed {
            pair_restitution(self.e[a], self.e[b])
        } else {
            0.0
        };
        let mu = pair_friction(self.mu[a], self.mu[b]);
        let Some(j) = newton_coulomb(u, n, 1.0 / (self.w[a] + self.w[b]), e, mu) else {
            return;
        };
        self.v[a] -= j.impulse * self.w[a];
        self.v[b] += j.impulse * self.w[b];
        self.stats.impacts += 1;
        self.after_impulse(a, t);
        self.after_impulse(b, t);
        self.schedule_body(a, t, None);
        self.schedule_body(b, t, Some(a));
    }

    /// Body `i`'s final sphere, for the resting pass's extra queries.
    pub(crate) fn final_sphere(&self, i: usize) -> Sphere {
        Sphere::new(self.x[i], self.r[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pit settling under gravity: at every step the frame-coherent candidate set equals
    /// brute force over that step's swept spheres, and once the pile rests the tree is reused.
    #[test]
    fn coherent_broad_phase_equals_brute_force_on_a_settling_pit() {
        // The test kit's pit, built by its own copy of this crate (a dev-dependency that
        // depends on the crate): its spheres carried over field by field, in the pit's box
        // (floor [-1, 1]^2 at y = 0; the ceiling, out of reach, at 10 m).
        let scene = vsim_testkit::scenes::particles::sphere_pit(300, 0.05, 0.15, 1.0, 3);
        let spheres: Vec<crate::SphereDesc> = scene
            .spheres
            .iter()
            .map(|s| crate::SphereDesc {
                position: s.position,
                velocity: s.velocity,
                mass: s.mass,
                radius: s.radius,
                restitution: s.restitution,
                friction: s.friction,
            })
            .collect();
        let statics = [crate::StaticShape::BoxInside(vsim_math::Aabb::new(
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 10.0, 1.0),
        ))];
        let mut sys = ParticleSystem::new(crate::ParticleConfig::default(), &spheres, &statics)
            .expect("scene");
        let (mut rebuilt, mut reused_late) = (0, 0);
        let mut want = Vec::new();
        for step in 0..240 {
            let st = sys.step(1.0 / 60.0).expect("step");
            vsim_octree::reference::brute_force_pairs(&sys.s.swept, &mut want);
            let mut got = sys.s.pairs.clone();
            got.sort_unstable();
            want.sort_unstable();
            assert_eq!(got, want, "step {step}");
            if st.broad_phase_rebuilt {
                rebuilt += 1;
            } else if step >= 180 {
                reused_late += 1;
            }
        }
        assert!(rebuilt >= 1);
        assert!(
            reused_late >= 30,
            "reused {reused_late} of the last 60 steps"
        );
    }

    #[test]
    fn adjacency_lists_both_ends() {
        let pairs = [[0, 2], [1, 2], [0, 3]];
        let mut off = Vec::new();
        let mut adj = Vec::new();
        build_adjacency(4, &pairs, &mut off, &mut adj);
        assert_eq!(off, vec![0, 2, 3, 5, 6]);
        assert_eq!(&adj[0..2], &[2, 3]);
        assert_eq!(&adj[2..3], &[2]);
        assert_eq!(&adj[3..5], &[0, 1]);
        assert_eq!(&adj[5..6], &[0]);
    }
}
