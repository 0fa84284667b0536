//! The contact solve of one substep: SPOOK rows, warm start, chain solve, projected
//! Gauss–Seidel, restitution, integration.

use vsim_math::{Quat, Real, Vec3};
use vsim_spook_solver::SpookParams;

use super::chain::solve_chains;
use super::contacts::Contact;
use crate::RigidSpheres;

/// The velocities and inverse masses the sweeps read and write.
struct Vel<'a> {
    v: &'a mut [Vec3],
    w: &'a [Real],
    omega: &'a mut [Vec3],
    inv_i: &'a [Real],
}

impl RigidSpheres {
    /// Solve phase of a substep of length `h` (after [`narrow_phase`](Self::narrow_phase)).
    ///
    /// 1. External impulse: `v* = v + h g` (`M^-1 p`, report eq. 3.9).
    /// 2. Rows (SPOOK, report eq. 3.8–3.11 as corrected in physics-notes §3–4): the normal row
    ///    of a touching or penetrating contact (`gap <= 0`) is `G v + Sigma lambda = q` with
    ///    `q = -a gap + b G v0` ([`SpookParams`] with `d = relaxation`,
    ///    `eps = compliance`), `lambda_n >= 0`; a speculative row (`gap > 0`) has
    ///    `q = -gap / h` (the gap may close within the step, not more). `D_kk = w_a + w_b +
    ///    Sigma` (the angular part of a sphere's normal row is zero). The friction block of a
    ///    contact is the tangential relative velocity `u_t = 0` with the impulse in the disc
    ///    `|lambda_t| <= mu lambda_n` (the two friction rows, with the Coulomb cone rather
    ///    than a box); its effective mass `K_t = w_a + w_b + r_a^2/I_a + r_b^2/I_b` is the
    ///    same along every tangent for spheres and the two rows are decoupled.
    /// 3. Warm start: the impulses copied by the narrow phase are applied (else zeroed).
    /// 4. Chains: with `direct_chains`, the normal rows of chain islands are solved exactly
    ///    (module `chain`).
    /// 5. `iterations` projected Gauss–Seidel sweeps over the contacts in key order: per
    ///    contact the normal row `lambda_n <- max(lambda_n - r / D_kk, 0)` (the accumulated
    ///    impulse is clamped, not the increment), then the friction block
    ///    `lambda_t <- clamp_|.|<=mu lambda_n(lambda_t - u_t / K_t)`; each change is applied to
    ///    the velocities at once (report §3.3 listing).
    /// 6. Restitution: contacts that approached faster than `restitution_threshold` and carry
    ///    an impulse get `restitution_iterations` sweeps toward `G v = -e G v0`.
    /// 7. Integration: `x += h v` (and the orientation, for display, when rotating).
    pub fn solve_phase(&mut self, h: Real) {
        let n = self.len();
        let cfg = self.config;
        let p = SpookParams::new(h, cfg.compliance, cfg.relaxation).unwrap_or(SpookParams {
            a: 0.0,
            b: 0.0,
            sigma: 0.0,
        });
        let g = cfg.gravity;
        for v in &mut self.b.v[..n] {
            *v += h * g;
        }
        let rot = cfg.rotation;
        let contacts = &mut self.s.contacts;
        let mut vel = Vel {
            v: &mut self.b.v,
            w: &self.b.w,
            omega: &mut self.b.omega,
            inv_i: &self.b.inv_inertia,
        };
        if rot {
            prepare::<true>(contacts, &vel, &p, h);
        } else {
            prepare::<false>(contacts, &vel, &p, h);
        }
        if cfg.warm_start {
            if rot {
                warm::<true>(contacts, &mut vel);
            } else {
                warm::<false>(contacts, &mut vel);
            }
        } else {
            for c in contacts.iter_mut() {
                c.lambda_n = 0.0;
                c.lambda_t = Vec3::ZERO;
            }
        }
        self.s.stats.direct_rows = if cfg.direct_chains {
            solve_chains(contacts, vel.v, vel.w, n as u32, &mut self.s.chain)
        } else {
            0
        };
        let mut res = 0.0;
        for _ in 0..cfg.iterations {
            res = if rot {
                sweep::<true>(contacts, &mut vel)
            } else {
                sweep::<false>(contacts, &mut vel)
            };
        }
        self.s.stats.iterations += cfg.iterations;
        self.s.stats.residual = res;
        restitution(
            contacts,
            &mut vel,
            cfg.restitution_threshold,
            cfg.restitution_iterations,
        );
        for i in 0..n {
            self.b.x[i] += h * self.b.v[i];
        }
        if rot {
            for i in 0..n {
                let w = self.b.omega[i];
                let q = self.b.orientation[i];
                let dq = Quat::from_xyzw(w.x, w.y, w.z, 0.0) * q;
                self.b.orientation[i] = (q + dq * (0.5 * h)).normalize();
            }
        }
    }
}

/// Sets `q`, `Sigma`, `1/D_kk` and `1/K_t` of every contact.
fn prepare<const ROT: bool>(contacts: &mut [Contact], vel: &Vel<'_>, p: &SpookParams, h: Real) {
    for c in contacts.iter_mut() {
        let (a, b) = (c.a as usize, c.b as usize);
        let wsum = vel.w[a] + vel.w[b];
        c.sigma = p.sigma;
        c.inv_dn = 1.0 / (wsum + p.sigma);
        let kt = if ROT {
            wsum + c.ra * c.ra * vel.inv_i[a] + c.rb * c.rb * vel.inv_i[b]
        } else {
            wsum
        };
        c.inv_kt = 1.0 / kt;
        c.q = if c.gap > 0.0 {
            -c.gap / h
        } else {
            p.q(c.gap, c.vn0)
        };
    }
}

/// Applies the friction impulse change `dp` (on `b`, `-dp` on `a`) at the contact points.
#[inline]
fn apply_tangent<const ROT: bool>(c: &Contact, vel: &mut Vel<'_>, dp: Vec3) {
    let (a, b) = (c.a as usize, c.b as usize);
    vel.v[b] += vel.w[b] * dp;
    vel.v[a] -= vel.w[a] * dp;
    if ROT {
        vel.omega[b] += vel.inv_i[b] * (-c.rb * c.n).cross(dp);
        vel.omega[a] -= vel.inv_i[a] * (c.ra * c.n).cross(dp);
    }
}

fn warm<const ROT: bool>(contacts: &mut [Contact], vel: &mut Vel<'_>) {
    for c in contacts.iter_mut() {
        c.lambda_n = c.lambda_n.max(0.0);
        let lim = c.mu * c.lambda_n;
        let lt = c.lambda_t.length();
        if lt > lim {
            c.lambda_t *= if lt > 0.0 { lim / lt } else { 0.0 };
        }
        let (a, b) = (c.a as usize, c.b as usize);
        vel.v[b] += vel.w[b] * c.lambda_n * c.n;
        vel.v[a] -= vel.w[a] * c.lambda_n * c.n;
        apply_tangent::<ROT>(c, vel, c.lambda_t);
    }
}

/// One projected Gauss–Seidel sweep; returns `sqrt(sum (D_kk dlambda_n)^2)`.
fn sweep<const ROT: bool>(contacts: &mut [Contact], vel: &mut Vel<'_>) -> Real {
    let mut xi = 0.0;
    for c in contacts.iter_mut() {
        let (a, b) = (c.a as usize, c.b as usize);
        // Normal row.
        let vn = c.n.dot(vel.v[b] - vel.v[a]);
        let r = vn + c.sigma * c.lambda_n - c.q;
        let new = (c.lambda_n - r * c.inv_dn).max(0.0);
        let dl = new - c.lambda_n;
        c.lambda_n = new;
        vel.v[b] += vel.w[b] * dl * c.n;
        vel.v[a] -= vel.w[a] * dl * c.n;
        let e = dl / c.inv_dn;
        xi += e * e;
        // Friction block.
        if c.mu > 0.0 {
            let mut u = vel.v[b] - vel.v[a];
            if ROT {
                u += vel.omega[b].cross(-c.rb * c.n) - vel.omega[a].cross(c.ra * c.n);
            }
            let ut = u - c.n * c.n.dot(u);
            let mut pt = c.lambda_t - ut * c.inv_kt;
            let lim = c.mu * c.lambda_n;
            let len = pt.length();
            if len > lim {
                pt *= lim / len;
            }
            let dp = pt - c.lambda_t;
            c.lambda_t = pt;
            apply_tangent::<ROT>(c, vel, dp);
        }
    }
    xi.sqrt()
}

/// Restitution sweeps: normal rows of contacts with `G v0 < -threshold`, `e > 0` and
/// `lambda_n > 0` toward the target `G v = -e G v0`.
fn restitution(contacts: &mut [Contact], vel: &mut Vel<'_>, threshold: Real, iterations: u32) {
    for _ in 0..iterations {
        for c in contacts.iter_mut() {
            if !(c.e > 0.0 && c.vn0 < -threshold && c.lambda_n > 0.0) {
                continue;
            }
            let (a, b) = (c.a as usize, c.b as usize);
            let vn = c.n.dot(vel.v[b] - vel.v[a]);
            let new = (c.lambda_n - (vn + c.e * c.vn0) * c.inv_dn).max(0.0);
            let dl = new - c.lambda_n;
            c.lambda_n = new;
            vel.v[b] += vel.w[b] * dl * c.n;
            vel.v[a] -= vel.w[a] * dl * c.n;
        }
    }
}
