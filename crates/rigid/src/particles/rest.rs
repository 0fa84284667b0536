//! The resting-contact pass at the end of a step.

use vsim_math::{Real, Vec3};
use vsim_spook_solver::{ContactBodies, ContactMethod, ContactRow, ContactSettings};

use super::impulse::{pair_friction, pair_restitution};
use super::step::Ctx;
use crate::statics::wall_contact;

/// A touching or penetrating contact at the end of the step. `wall == NO_WALL`: sphere pair
/// `a < b`, normal from `a` to `b`; otherwise sphere `a` against wall `wall`, normal out of
/// the wall.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Contact {
    pub(crate) a: u32,
    pub(crate) b: u32,
    pub(crate) wall: u32,
    /// Touching or penetrating when gathered (only those take velocity impulses; the others,
    /// within the margin, are watched by the position projection).
    active: bool,
    /// Touching with a resting target (`0`): its impulse acted over the whole step.
    resting: bool,
    n: Vec3,
    mu: Real,
    target: Real,
    jn: Real,
    jt: Vec3,
}

const NO_WALL: u32 = u32::MAX;

impl Contact {
    /// Identity of the contact across steps: `(a, b, NO_WALL)` or `(a, 0, wall)`.
    fn key(&self) -> [u32; 3] {
        [self.a, self.b, self.wall]
    }
}

/// Resting pass.
///
/// Contacts: every candidate pair and every (sphere, wall) whose gap at `t = h` is `<= 0`
/// (active), plus those within `contact_margin` times the smaller radius (watched: the
/// projection separates them if pushing others makes them overlap).
///
/// Velocities: projected Gauss–Seidel on accumulated impulses, by `vsim-spook-solver`'s
/// [`ContactSolver`](vsim_spook_solver::ContactSolver) (method `Pgs`, no compliance, no
/// rotation; see [`solve_velocities`]). Each contact's target normal velocity is `-e u_n0` if
/// it approaches faster than the rest speed (an impact the event loop did not take, e.g.
/// beyond the event cap), else 0. Per sweep and contact, with `m_eff = 1/(w_a + w_b)`:
/// `J_n <- max(J_n + m_eff (target - u_n), 0)`, then `J_t <- clamp(J_t - m_eff u_t, mu J_n)`
/// (Coulomb's disc on the accumulated impulse). Impulses are equal and opposite, so momentum
/// is conserved.
///
/// Watched contacts (gap in `(0, margin]`) that would reach contact slower than the rest speed
/// (in free flight: `u_n^2 + 2 max(0, -n·g) gap < v_rest^2`) become
/// speculative rows with target `u_n >= -gap/h` (they may close the gap within the next step
/// but not overshoot it), the habit of Box2D v3 and Bullet; faster ones are left to the next
/// step's event loop, which takes them exactly.
///
/// Warm start (Box2D's habit): each active contact starts from the accumulated impulses its
/// pair had at the end of the last step's velocity pass (stored per unit time, so a changed `h`
/// scales them), projected on the tangent plane and clamped to the friction disc; stacks then
/// converge over steps instead of within one.
///
/// Resting displacement: a contact that touched at the start of the step (both bodies took no
/// event impulse) and has a resting target exerted its force over the whole step, `J = F h`,
/// so its impulse also moves the bodies as a constant force would have in the free flight:
/// by `J_t w h/2` along the tangent and `J_n w h/2` along the normal, the latter at most the
/// contact's current depth (it never opens a contact). A sphere at rest on an incline thus
/// stays put instead of creeping `g sin(theta) h^2/2` per step, and a sliding one advances
/// `h (v_k + v_(k+1))/2`.
///
/// Positions: Gauss–Seidel sweeps that move each penetrating pair apart along its normal by the
/// depth `p`, body `a` by `-p w_a/(w_a + w_b)` and `b` by `+p w_b/(w_a + w_b)`, which leaves
/// the pair's centre of mass where it was (a wall moves only its sphere).
pub(crate) fn resolve(ctx: &mut Ctx<'_>, iterations: u32, projections: u32) {
    gather(ctx);
    let mut contacts = std::mem::take(&mut ctx.s.contacts);
    // Targets from the approach velocities before any resting impulse.
    let mut pre: Real = 0.0;
    for c in &mut contacts {
        let g = gap(ctx, c).0;
        pre = pre.max(-g);
        let un = rel_velocity(ctx, c).dot(c.n);
        let e = if c.wall == NO_WALL {
            pair_restitution(ctx.e[c.a as usize], ctx.e[c.b as usize])
        } else {
            ctx.e[c.a as usize]
        };
        // Approach speed it would reach at contact in free flight (gravity accelerates a
        // sphere toward a wall; it cancels between two spheres).
        let accel = if c.wall == NO_WALL {
            0.0
        } else {
            (-ctx.g.dot(c.n)).max(0.0)
        };
        let slow =
            -un < ctx.rest_speed && un * un + 2.0 * accel * g < ctx.rest_speed * ctx.rest_speed;
        if c.active {
            c.target = if -un >= ctx.rest_speed { -e * un } else { 0.0 };
            c.resting = c.target == 0.0 && touching_at_start(ctx, c);
        } else if slow {
            // Speculative: a slow approach may close the gap within the next step, no more.
            c.active = true;
            c.target = -g / ctx.h;
        }
    }
    // Warm start: last step's accumulated impulses (per unit time) of the same contacts, in
    // the tangent plane; the solver clamps them to the friction discs and applies them.
    for c in contacts.iter_mut().filter(|c| c.active) {
        if let Ok(k) = ctx.s.warm.binary_search_by_key(&c.key(), |w| w.0) {
            let (_, jn, jt) = ctx.s.warm[k];
            c.jn = jn * ctx.h;
            let t = jt * ctx.h;
            c.jt = t - c.n * t.dot(c.n);
        }
    }
    solve_velocities(ctx, &mut contacts, iterations);
    ctx.stats.contacts = contacts.iter().filter(|c| c.active).count();
    ctx.s.warm.clear();
    for c in contacts.iter().filter(|c| c.active && c.jn > 0.0) {
        ctx.s.warm.push((c.key(), c.jn / ctx.h, c.jt / ctx.h));
    }
    ctx.s.warm.sort_unstable_by_key(|w| w.0);
    // Resting displacement (see above): `J w h/2`, the normal part capped at the depth (a
    // landing sphere must not be lifted off its support).
    // Mutant `rest_displacement_off`: the resting impulse moves no body.
    #[cfg(feature = "mutation")]
    let resting = !vsim_math::mutation::is("rest_displacement_off");
    #[cfg(not(feature = "mutation"))]
    let resting = true;
    for c in contacts.iter().filter(|c| resting && c.resting) {
        let (depth, w) = {
            let a = c.a as usize;
            let w = ctx.w[a]
                + if c.wall == NO_WALL {
                    ctx.w[c.b as usize]
                } else {
                    0.0
                };
            (-gap(ctx, c).0, w)
        };
        let jn = (c.jn * 0.5 * ctx.h).min(depth.max(0.0) / w);
        displace(ctx, c, c.n * jn + c.jt * (0.5 * ctx.h));
    }
    for _ in 0..projections {
        for c in &contacts {
            project(ctx, c);
        }
    }
    let mut max_pen: Real = 0.0;
    let mut max_ratio: Real = 0.0;
    for c in &contacts {
        let (gap, rmin) = gap(ctx, c);
        if -gap > max_pen {
            max_pen = -gap;
        }
        max_ratio = max_ratio.max(-gap / rmin);
    }
    ctx.stats.max_penetration = max_pen;
    ctx.stats.max_penetration_before_projection = pre;
    ctx.stats.max_penetration_ratio = max_ratio;
    ctx.s.contacts = contacts;
}

/// The velocity pass: the active contacts become `vsim-spook-solver` contact rows and one
/// [`ContactSolver::solve`](vsim_spook_solver::ContactSolver::solve) runs `iterations`
/// projected Gauss–Seidel sweeps on them.
///
/// A sphere pair `a < b` is the row `(a, b)` with the contact's normal; a sphere against a
/// wall is the row `(s, i)` from a static solver body `s` (inverse mass 0, velocity 0) to the
/// sphere `i`, normal out of the wall. Each wall row has its own static body (`n + k` for the
/// `k`-th wall row), so that no two wall rows share a body and the sweep carries no false
/// dependency between them. Levers are 0 (particles do not rotate), `Sigma = 0` (hard
/// contacts), `q` the target normal velocity, no restitution sweeps (a restitution target is
/// already `q`). Then `D_kk = 1/m_eff`, `K_t = 1/m_eff` and the solver's update is the one
/// stated in [`resolve`].
fn solve_velocities(ctx: &mut Ctx<'_>, contacts: &mut [Contact], iterations: u32) {
    let n = ctx.x.len();
    let s = &mut *ctx.s;
    s.rows.clear();
    s.vbuf.clear();
    s.vbuf.extend_from_slice(ctx.v);
    s.wbuf.clear();
    s.wbuf.extend_from_slice(ctx.w);
    for c in contacts.iter().filter(|c| c.active) {
        let (a, b) = if c.wall == NO_WALL {
            (c.a, c.b)
        } else {
            let st = s.vbuf.len() as u32;
            s.vbuf.push(Vec3::ZERO);
            s.wbuf.push(0.0);
            (st, c.a)
        };
        s.rows.push(&ContactRow {
            a,
            b,
            n: c.n,
            ra: 0.0,
            rb: 0.0,
            q: c.target,
            sigma: 0.0,
            mu: c.mu,
            bounce: None,
            lambda_n: c.jn,
            lambda_t: c.jt,
        });
    }
    let mut bodies = ContactBodies {
        v: &mut s.vbuf,
        inv_mass: &s.wbuf,
        omega: &mut [],
        inv_inertia: &[],
    };
    let settings = ContactSettings {
        method: ContactMethod::Pgs,
        iterations,
        warm_start: true,
        restitution_iterations: 0,
        ..ContactSettings::default()
    };
    s.solver.solve(&mut s.rows, &mut bodies, &settings);
    ctx.v.copy_from_slice(&s.vbuf[..n]);
    for (c, k) in contacts.iter_mut().filter(|c| c.active).zip(0..) {
        c.jn = s.rows.lambda_n[k];
        c.jt = s.rows.lambda_t[k];
    }
}

#[inline]
fn rel_velocity(ctx: &Ctx<'_>, c: &Contact) -> Vec3 {
    if c.wall == NO_WALL {
        ctx.v[c.b as usize] - ctx.v[c.a as usize]
    } else {
        ctx.v[c.a as usize]
    }
}

/// Whether a contact's bodies touched at the start of the step (within the touch tolerance)
/// and took no impulse in its event loop: then both flew freely, `x(0) = x(h) - v(h) h +
/// g h^2/2` with the velocities before any resting impulse.
fn touching_at_start(ctx: &Ctx<'_>, c: &Contact) -> bool {
    let h = ctx.h;
    let start =
        |i: usize| (ctx.s.count[i] == 0).then(|| ctx.x[i] - ctx.v[i] * h + ctx.g * (0.5 * h * h));
    let a = c.a as usize;
    let Some(xa) = start(a) else {
        return false;
    };
    let (gap, rmin) = if c.wall == NO_WALL {
        let b = c.b as usize;
        let Some(xb) = start(b) else {
            return false;
        };
        (
            xb.distance(xa) - (ctx.r[a] + ctx.r[b]),
            ctx.r[a].min(ctx.r[b]),
        )
    } else {
        (
            wall_contact(&ctx.walls[c.wall as usize], xa, ctx.r[a]).1,
            ctx.r[a],
        )
    };
    gap <= ctx.touch * rmin
}

/// Moves `b` (or the sphere of a wall contact) by `d w_b` and `a` by `-d w_a`.
#[inline]
fn displace(ctx: &mut Ctx<'_>, c: &Contact, d: Vec3) {
    let a = c.a as usize;
    if c.wall == NO_WALL {
        let b = c.b as usize;
        ctx.x[a] -= d * ctx.w[a];
        ctx.x[b] += d * ctx.w[b];
    } else {
        ctx.x[a] += d * ctx.w[a];
    }
}

/// Current gap and the smaller radius of a contact.
fn gap(ctx: &Ctx<'_>, c: &Contact) -> (Real, Real) {
    let a = c.a as usize;
    if c.wall == NO_WALL {
        let b = c.b as usize;
        let d = ctx.x[b].distance(ctx.x[a]);
        (d - (ctx.r[a] + ctx.r[b]), ctx.r[a].min(ctx.r[b]))
    } else {
        let (_, gap) = wall_contact(&ctx.walls[c.wall as usize], ctx.x[a], ctx.r[a]);
        (gap, ctx.r[a])
    }
}

fn project(ctx: &mut Ctx<'_>, c: &Contact) {
    let a = c.a as usize;
    if c.wall == NO_WALL {
        let b = c.b as usize;
        let d = ctx.x[b] - ctx.x[a];
        let big_r = ctx.r[a] + ctx.r[b];
        // Clearly apart (by far more than rounding): `dist - big_r >= 0` below, skip the root.
        if d.length_squared() > big_r * big_r * (1.0 + 1e-12) {
            return;
        }
        let dist = d.length();
        let gap = dist - big_r;
        if gap < 0.0 {
            let n = if dist > 0.0 { d / dist } else { c.n };
            let (wa, wb) = (ctx.w[a], ctx.w[b]);
            let k = -gap / (wa + wb);
            ctx.x[a] -= n * (k * wa);
            ctx.x[b] += n * (k * wb);
        }
    } else {
        let (n, gap) = wall_contact(&ctx.walls[c.wall as usize], ctx.x[a], ctx.r[a]);
        if gap < 0.0 {
            ctx.x[a] += n * -gap;
        }
    }
}

fn pair_contact(ctx: &mut Ctx<'_>, a: usize, b: usize) {
    let (a, b) = if a < b { (a, b) } else { (b, a) };
    let d = ctx.x[b] - ctx.x[a];
    let big_r = ctx.r[a] + ctx.r[b];
    let d2 = d.length_squared();
    let reach = big_r + ctx.margin * ctx.r[a].min(ctx.r[b]);
    if d2 > reach * reach {
        return;
    }
    let dist = d2.sqrt();
    let n = if dist > 0.0 { d / dist } else { Vec3::Y };
    ctx.s.contacts.push(Contact {
        a: a as u32,
        b: b as u32,
        wall: NO_WALL,
        active: d2 <= big_r * big_r,
        resting: false,
        n,
        mu: pair_friction(ctx.mu[a], ctx.mu[b]),
        target: 0.0,
        jn: 0.0,
        jt: Vec3::ZERO,
    });
}

/// Collects the contacts at `t = h`. Pairs of non-escaped bodies come from the broad phase
/// (their final spheres lie inside their swept spheres); each escaped body queries the octree
/// with its final sphere for non-escaped partners and is tested against every later escaped
/// body, so every touching pair is listed exactly once.
fn gather(ctx: &mut Ctx<'_>) {
    ctx.s.contacts.clear();
    for k in 0..ctx.s.pairs.len() {
        let [i, j] = ctx.s.pairs[k];
        if !ctx.s.escaped[i as usize] && !ctx.s.escaped[j as usize] {
            pair_contact(ctx, i as usize, j as usize);
        }
    }
    for p in 0..ctx.s.escaped_list.len() {
        let i = ctx.s.escaped_list[p] as usize;
        let me = ctx.final_sphere(i);
        let mut query = std::mem::take(&mut ctx.s.query);
        ctx.tree.query_sphere(&ctx.s.swept, &me, &mut query);
        for &j in &query {
            let j = j as usize;
            if j != i && !ctx.s.escaped[j] {
                pair_contact(ctx, i, j);
            }
        }
        ctx.s.query = query;
        for q in p + 1..ctx.s.escaped_list.len() {
            let j = ctx.s.escaped_list[q] as usize;
            pair_contact(ctx, i, j);
        }
    }
    for i in 0..ctx.x.len() {
        for (k, wall) in ctx.walls.iter().enumerate() {
            let (n, gap) = wall_contact(wall, ctx.x[i], ctx.r[i]);
            if gap <= ctx.margin * ctx.r[i] {
                ctx.s.contacts.push(Contact {
                    a: i as u32,
                    b: 0,
                    wall: k as u32,
                    active: gap <= 0.0,
                    resting: false,
                    n,
                    mu: ctx.mu[i],
                    target: 0.0,
                    jn: 0.0,
                    jt: Vec3::ZERO,
                });
            }
        }
    }
}
