//! Impacts within a substep, resolved in time order before the contact solve.
//!
//! The free motion of a substep `h` is `x + t v*` (`v* = v + h g`). An **impact** is a contact
//! whose surfaces meet at some `t in [0, h]` approaching along the normal at `u` faster than
//! `restitution_threshold` (the approach the step starts with, before gravity's kick):
//!
//! 1. Every contact's next impact is found from the current motion: pairs by the smaller root
//!    of `|d + w t| = r_a + r_b` (`d` the centre offset, `w = v_b - v_a`), walls by
//!    `gap / u`; a contact touching (or penetrating) at the current time and approaching is
//!    an impact now.
//! 2. The earliest impacts, all those at the same instant `t*` (a **group**: a ball hitting
//!    two touching balls symmetrically is one group of two), are solved together at `t*`:
//!    each contact's normal velocity `G v >= e u` (Newton's law, `u` its approach at `t*`) with
//!    `lambda_n >= 0` and complementarity, friction in the Coulomb disc
//!    `|lambda_t| <= mu lambda_n` (projected Gauss–Seidel to convergence; the levers are the
//!    radii, the surfaces touch). Contacts that touch but do not approach are not in the
//!    group: they become impacts next, at the same `t*`, if the group sends their bodies into
//!    each other (Newton's cradle: the impulse runs down the row, the last ball leaves with
//!    `v0`, the others stop).
//! 3. **Never an energy gain.** The simultaneous Newton law can add kinetic energy to some
//!    multi-contact groups. When the group's kinetic energy after is above its energy before
//!    (by more than `1e-12` of it, rounding), the group is undone and only its first contact
//!    is resolved, alone; a single contact with `e <= 1` and friction in the disc never adds
//!    energy (normal and tangential impulses decouple for spheres:
//!    `dKE = -(1 - e^2) u^2 / (2 K_n) - (s - s^2 / 2) |u_t|^2 / K_t`, `s` in `[0, 1]`).
//! 4. A body whose velocity changed by `dv` at `t*` has moved with the old velocity until
//!    then, so its position is corrected by `-t* dv` (the step's `x += h v` then gives the
//!    exact piecewise motion), and the next impacts of its contacts are found again.
//!
//! A body that an impact sends faster than it moved when the narrow phase made its contacts
//! may reach a sphere or a wall beyond its speculative margin: the spheres whose broad-phase
//! spheres (inflated by the distance each can move in the step) its remaining sweep touches,
//! and the walls within it, become contacts of the substep (`StepStats::impact_contacts`).
//!
//! At most `4 K + 16` groups per substep (`K` contacts): what approaches after that is left to
//! the solve's restitution target at the start of the step (`RigidConfig::restitution_iterations`),
//! counted in `StepStats::impacts_deferred`. Finally the contacts of every body that moved get
//! their gap, normal, levers and normal velocity from the corrected positions and the new
//! velocities, so the rows see the motion the integration will produce.

use vsim_math::{Real, Sphere, Vec3};

use super::contacts::{Contact, key};
use super::narrow::{length, lever};
use crate::RigidSpheres;
use crate::spheres::Spheres;
use crate::statics::{Wall, wall_contact};

/// A contact's next impact in the substep: time (`INFINITY`: none), normal and approach.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Event {
    pub t: Real,
    pub n: Vec3,
    pub u: Real,
}

const NONE: Event = Event {
    t: Real::INFINITY,
    n: Vec3::ZERO,
    u: 0.0,
};

/// One contact of an impact group, solved at the group's instant.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct ImpactRow {
    pub a: u32,
    pub b: u32,
    pub n: Vec3,
    pub ra: Real,
    pub rb: Real,
    /// Newton's target `e u` for the normal velocity after.
    pub q: Real,
    pub mu: Real,
    pub ln: Real,
    pub lt: Vec3,
}

/// A body of the current group and its velocities before it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Saved {
    pub i: u32,
    pub v: Vec3,
    pub w: Vec3,
}

/// Gauss–Seidel sweeps at most per group (a group converges in a few; a single contact in
/// one).
const GROUP_SWEEPS: u32 = 200;

/// Whether a touching e = 0 impact gets its target (the mutant `inelastic_target_off` drops
/// it, here and in the rows).
#[inline]
fn inelastic_target() -> bool {
    super::solve::inelastic_target()
}

/// The restitution coefficient used (the mutant `restitution_squared` squares it).
#[inline]
pub(crate) fn restitution(e: Real) -> Real {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("restitution_squared") {
        return e * e;
    }
    e
}

/// Whether an impulse at `t*` moves the positions by `-t* dv` (the mutant `impact_time_off`:
/// it acts at the start of the step).
#[inline]
fn at_impact_time() -> bool {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("impact_time_off") {
        return false;
    }
    true
}

/// Wall index of a (sphere, wall) contact key.
#[inline]
fn wall_of(c: &Contact, n: usize) -> usize {
    (c.key & 0xffff_ffff) as usize - n
}

/// The next impact of contact `c` at or after `t0` within `h` under the current motion
/// `x + t v` (see the module docs); `gh = h g` turns the approach into the one before gravity's
/// kick for the threshold (walls; it cancels for pairs).
#[allow(clippy::too_many_arguments)]
fn next_impact(
    c: &Contact,
    b: &Spheres,
    walls: &[Wall],
    n: usize,
    t0: Real,
    h: Real,
    thr: Real,
    gh: Vec3,
) -> Event {
    let (ia, ib) = (c.a as usize, c.b as usize);
    let xb = b.x[ib] + t0 * b.v[ib];
    // Approach speeds below this are the rounding of a resolved contact.
    let floor = |s: Real| thr.max(1e-12 * s);
    if ia >= n {
        let (nrm, gap) = wall_contact(&walls[wall_of(c, n)], xb, b.r[ib]);
        let u = -nrm.dot(b.v[ib]);
        if !(u > 0.0 && u + nrm.dot(gh) > floor(b.v[ib].length())) {
            return NONE;
        }
        if gap <= 0.0 && c.e == 0.0 && !inelastic_target() {
            return NONE;
        }
        let t = if gap <= 0.0 { t0 } else { t0 + gap / u };
        return if t <= h { Event { t, n: nrm, u } } else { NONE };
    }
    let xa = b.x[ia] + t0 * b.v[ia];
    let (d, w) = (xb - xa, b.v[ib] - b.v[ia]);
    let big_r = b.r[ia] + b.r[ib];
    let dist = length(d);
    if dist <= 0.0 {
        return NONE;
    }
    let gap = dist - big_r;
    let speed = b.v[ia].length() + b.v[ib].length();
    if gap <= 0.0 {
        let nrm = d / dist;
        let u = -nrm.dot(w);
        if c.e == 0.0 && !inelastic_target() {
            return NONE;
        }
        return if u > floor(speed) {
            Event { t: t0, n: nrm, u }
        } else {
            NONE
        };
    }
    // `t = C / (-B + sqrt(B^2 - A C))`, `A = w·w`, `B = d·w`, `C = gap (|d| + R)` (no
    // cancellation for a small gap).
    let (qa, qb) = (w.dot(w), d.dot(w));
    if qb >= 0.0 {
        return NONE;
    }
    let qc = gap * (dist + big_r);
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return NONE;
    }
    let tau = qc / (-qb + disc.sqrt());
    let t = t0 + tau;
    if !(tau >= 0.0 && t <= h) {
        return NONE;
    }
    let dc = d + w * tau;
    let len = length(dc);
    if len <= 0.0 {
        return NONE;
    }
    let nrm = dc / len;
    let u = -nrm.dot(w);
    if u > floor(speed) {
        Event { t, n: nrm, u }
    } else {
        NONE
    }
}

impl RigidSpheres {
    /// The impacts of a substep of length `h` in time order (module docs); `self.b.v` holds
    /// `v* = v + h g`. Positions are corrected for the impulses' times and the contacts of the
    /// bodies that moved are refreshed.
    pub(crate) fn impacts(&mut self, h: Real) {
        let n = self.len();
        let thr = self.config.restitution_threshold;
        let gh = h * self.config.gravity;
        let rot = self.config.rotation;
        let margin = self.config.margin;
        let b = &mut self.b;
        let walls = &self.walls[..];
        let tree = &self.tree;
        let s = &mut self.s;
        let k = s.contacts.len();
        s.speed.clear();
        s.speed.extend(b.v.iter().map(|v| v.length()));
        s.events.clear();
        s.events.extend(
            s.contacts
                .iter()
                .map(|c| next_impact(c, b, walls, n, 0.0, h, thr, gh)),
        );
        s.hit.clear();
        s.hit.resize(k, false);
        s.stamp.clear();
        s.stamp.resize(n + 1, 0);
        s.moved.clear();
        s.moved.resize(n + 1, false);
        s.t_last.clear();
        s.t_last.resize(n + 1, 0.0);
        let cap = 4 * k + 16;
        let mut groups = 0;
        loop {
            let t = s.events.iter().map(|e| e.t).fold(Real::INFINITY, Real::min);
            if t.is_nan() || t > h {
                break;
            }
            if groups >= cap {
                s.stats.impacts_deferred += s.events.iter().filter(|e| e.t <= h).count();
                break;
            }
            groups += 1;
            let gid = groups as u32;
            // The group: every impact at `t`, in contact order; its bodies, saved.
            s.group.clear();
            s.saved.clear();
            for (j, ev) in s.events.iter().enumerate() {
                if ev.t != t {
                    continue;
                }
                let c = &s.contacts[j];
                s.hit[j] = true;
                let (ia, ib) = (c.a as usize, c.b as usize);
                s.group.push(ImpactRow {
                    a: c.a,
                    b: c.b,
                    n: ev.n,
                    ra: if ia < n { b.r[ia] } else { 0.0 },
                    rb: b.r[ib],
                    q: restitution(c.e) * ev.u,
                    mu: c.mu,
                    ln: 0.0,
                    lt: Vec3::ZERO,
                });
                for i in [ia, ib] {
                    if i < n && s.stamp[i] != gid {
                        s.stamp[i] = gid;
                        let w = if rot { b.omega[i] } else { Vec3::ZERO };
                        s.saved.push(Saved {
                            i: i as u32,
                            v: b.v[i],
                            w,
                        });
                    }
                }
            }
            let ke = |b: &Spheres, saved: &[Saved]| {
                saved
                    .iter()
                    .map(|sv| {
                        let i = sv.i as usize;
                        let lin = 0.5 * b.m[i] * b.v[i].length_squared();
                        if rot {
                            lin + 0.5 / b.inv_inertia[i] * b.omega[i].length_squared()
                        } else {
                            lin
                        }
                    })
                    .sum::<Real>()
            };
            let before = ke(b, &s.saved);
            // Mutant `impact_group_split`: only the first contact of a group (one at a time,
            // in contact order, instead of together).
            #[cfg(feature = "mutation")]
            if vsim_math::mutation::is("impact_group_split") {
                s.group.truncate(1);
            }
            solve_group(b, &mut s.group, rot);
            if s.group.len() > 1 && ke(b, &s.saved) > before * (1.0 + 1e-12) {
                // The simultaneous law added energy: undo, and resolve the first contact alone.
                for sv in &s.saved {
                    let i = sv.i as usize;
                    b.v[i] = sv.v;
                    if rot {
                        b.omega[i] = sv.w;
                    }
                }
                s.group.truncate(1);
                s.group[0].ln = 0.0;
                s.group[0].lt = Vec3::ZERO;
                solve_group(b, &mut s.group, rot);
                s.stats.impacts_alone += 1;
            }
            s.stats.impacts += 1;
            for sv in &s.saved {
                let i = sv.i as usize;
                if at_impact_time() {
                    b.x[i] -= t * (b.v[i] - sv.v);
                }
                s.moved[i] = true;
                s.t_last[i] = t;
            }
            // A body sent faster than it moved when the narrow phase gave it its contacts may
            // reach a sphere or wall beyond its speculative margin within the substep: the
            // broad phase's tree (each sphere inflated by the distance it can move in the step)
            // gives the spheres its remaining sweep can touch; the new pairs become contacts.
            for si in 0..s.saved.len() {
                let i = s.saved[si].i as usize;
                let sp = b.v[i].length();
                if sp <= s.speed[i] {
                    continue;
                }
                s.speed[i] = sp;
                let rest = h - t;
                let xi = b.x[i] + t * b.v[i];
                let reach = margin * b.r[i] + rest * sp;
                let q = Sphere::new(
                    xi + (0.5 * rest) * b.v[i],
                    b.r[i] + margin * b.r[i] + 0.5 * rest * sp,
                );
                tree.query_sphere(&q, &mut s.found);
                for fj in 0..s.found.len() {
                    let j = s.found[fj] as usize;
                    if j == i {
                        continue;
                    }
                    let (lo, hi) = (i.min(j), i.max(j));
                    let kk = key(lo as u32, hi as u32);
                    if known(&s.contacts, k, kk) {
                        continue;
                    }
                    s.contacts.push(Contact {
                        key: kk,
                        a: lo as u32,
                        b: hi as u32,
                        mu: (b.mu[lo] * b.mu[hi]).sqrt(),
                        e: b.e[lo].max(b.e[hi]),
                        ..Contact::default()
                    });
                    s.events.push(NONE);
                    s.hit.push(false);
                    s.stats.impact_contacts += 1;
                }
                for (w, wall) in walls.iter().enumerate() {
                    let kk = key(i as u32, (n + w) as u32);
                    if known(&s.contacts, k, kk) || wall_contact(wall, xi, b.r[i]).1 >= reach {
                        continue;
                    }
                    s.contacts.push(Contact {
                        key: kk,
                        a: n as u32,
                        b: i as u32,
                        mu: b.mu[i],
                        e: b.e[i],
                        ..Contact::default()
                    });
                    s.events.push(NONE);
                    s.hit.push(false);
                    s.stats.impact_contacts += 1;
                }
            }
            // Mutant `impact_rescan_off`: the contacts of the group's bodies are not examined
            // again (a cradle's impulse stops at the first ball).
            #[cfg(feature = "mutation")]
            let rescan = !vsim_math::mutation::is("impact_rescan_off");
            #[cfg(not(feature = "mutation"))]
            let rescan = true;
            for (j, c) in s.contacts.iter().enumerate() {
                let (ia, ib) = (c.a as usize, c.b as usize);
                if !rescan && !s.hit[j] {
                    continue;
                }
                if s.stamp[ib] == gid || (ia < n && s.stamp[ia] == gid) {
                    s.events[j] = next_impact(c, b, walls, n, t, h, thr, gh);
                }
            }
        }
        if groups == 0 {
            return;
        }
        // The rows see the motion the integration will produce. A contact of a body that moved
        // gets its geometry at the time `T` of the pair's last impact (its real gap there: a
        // row is touching only if the surfaces touch then) and `spec = gap - T G v`, the gap
        // at the start of the substep of the corrected motion (`x_end = x + h v` from the
        // corrected `x`). A contact that had an impact keeps its normal velocity after it as
        // `G v0`; the others keep theirs before gravity's kick (walls; it cancels for pairs).
        for (j, c) in s.contacts.iter_mut().enumerate() {
            let (ia, ib) = (c.a as usize, c.b as usize);
            if !(s.moved[ib] || (ia < n && s.moved[ia])) {
                continue;
            }
            let t = if ia < n {
                s.t_last[ia].max(s.t_last[ib])
            } else {
                s.t_last[ib]
            };
            let xb = b.x[ib] + t * b.v[ib];
            if ia >= n {
                let (nrm, gap) = wall_contact(&walls[wall_of(c, n)], xb, b.r[ib]);
                c.n = nrm;
                c.gap = gap;
                c.spec = gap - t * nrm.dot(b.v[ib]);
                let kick = if s.hit[j] { Vec3::ZERO } else { gh };
                c.vn0 = nrm.dot(b.v[ib] - kick);
            } else {
                let d = xb - (b.x[ia] + t * b.v[ia]);
                let dist = length(d);
                let gap = dist - b.r[ia] - b.r[ib];
                if dist > 0.0 {
                    c.n = d / dist;
                }
                c.gap = gap;
                c.ra = lever(b.r[ia], gap);
                c.rb = lever(b.r[ib], gap);
                c.vn0 = c.n.dot(b.v[ib] - b.v[ia]);
                c.spec = gap - t * c.vn0;
            }
            c.lambda_t -= c.n * c.n.dot(c.lambda_t);
        }
        if s.contacts.len() > k {
            s.contacts.sort_unstable_by_key(|c| c.key);
            s.stats.contacts = s.contacts.len();
        }
    }
}

/// Whether a contact with key `key` exists: `contacts[..sorted]` is sorted by key (the narrow
/// phase's), the rest was found by the impacts.
fn known(contacts: &[Contact], sorted: usize, key: u64) -> bool {
    contacts[..sorted]
        .binary_search_by_key(&key, |c| c.key)
        .is_ok()
        || contacts[sorted..].iter().any(|c| c.key == key)
}

/// Projected Gauss–Seidel on one impact group to convergence (module docs, step 2): normal
/// `G v >= q`, `lambda_n >= 0`, friction in the disc; stops when no sweep changes a velocity
/// by more than `1e-14` of the largest target (or after [`GROUP_SWEEPS`]).
fn solve_group(b: &mut Spheres, group: &mut [ImpactRow], rot: bool) {
    let scale = group.iter().map(|r| r.q.abs()).fold(0.0, Real::max);
    for _ in 0..GROUP_SWEEPS {
        let mut change: Real = 0.0;
        for r in group.iter_mut() {
            let (a, bi) = (r.a as usize, r.b as usize);
            let (wa, wb) = (b.w[a], b.w[bi]);
            let kn = wa + wb;
            let vn = r.n.dot(b.v[bi] - b.v[a]);
            let ln = (r.ln + (r.q - vn) / kn).max(0.0);
            let d = ln - r.ln;
            r.ln = ln;
            b.v[bi] += (wb * d) * r.n;
            b.v[a] -= (wa * d) * r.n;
            change = change.max((d * kn).abs());
            if r.mu <= 0.0 {
                continue;
            }
            let (pa, pb) = (r.ra * r.n, -r.rb * r.n);
            let mut u = b.v[bi] - b.v[a];
            let mut kt = kn;
            if rot {
                u += b.omega[bi].cross(pb) - b.omega[a].cross(pa);
                kt += b.inv_inertia[a] * r.ra * r.ra + b.inv_inertia[bi] * r.rb * r.rb;
            }
            let ut = u - r.n * r.n.dot(u);
            let target = r.lt - ut / kt;
            let lim = r.mu * r.ln;
            let len = target.length();
            let lt = if len > lim {
                target * (lim / len)
            } else {
                target
            };
            let j = lt - r.lt;
            r.lt = lt;
            b.v[bi] += wb * j;
            b.v[a] -= wa * j;
            if rot {
                b.omega[bi] += b.inv_inertia[bi] * pb.cross(j);
                b.omega[a] -= b.inv_inertia[a] * pa.cross(j);
            }
            change = change.max(j.length() * kt);
        }
        if change <= 1e-14 * scale {
            break;
        }
    }
}
