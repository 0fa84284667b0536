use vsim_math::{Mat3, Real, Vec3};

use crate::SpookError;
use crate::band::BandLdl;

use super::Rope;

/// Unknown layout of the rope's KKT system: `x_i` (3 slots, dynamic particles only) followed by
/// the multiplier of link `i-1`, so every link's multiplier comes after both its particles and
/// the half bandwidth stays at 7 whatever is pinned.
#[derive(Clone, Debug)]
pub(super) struct KktLayout {
    pub slot_x: Vec<usize>,
    pub slot_mu: Vec<usize>,
    pub band: BandLdl,
    pub rhs: Vec<Real>,
    pub mu: Vec<Real>,
}

impl KktLayout {
    pub(super) fn new(inv_mass: &[Real]) -> Self {
        let n = inv_mass.len();
        let mut slot_x = vec![usize::MAX; n];
        let mut slot_mu = vec![0; n - 1];
        let mut next = 0;
        for i in 0..n {
            if inv_mass[i] > 0.0 {
                slot_x[i] = next;
                next += 3;
            }
            if i >= 1 {
                slot_mu[i - 1] = next;
                next += 1;
            }
        }
        let mut bw = 0;
        for k in 0..n - 1 {
            for i in [k, k + 1] {
                if slot_x[i] != usize::MAX {
                    bw = bw.max(slot_mu[k] - slot_x[i]);
                }
            }
            if slot_x[k] != usize::MAX && slot_x[k + 1] != usize::MAX {
                bw = bw.max(slot_x[k + 1] + 2 - slot_x[k]);
            }
        }
        Self {
            slot_x,
            slot_mu,
            band: BandLdl::new(next, bw.max(1)),
            rhs: vec![0.0; next],
            mu: vec![0.0; n - 1],
        }
    }
}

/// The time discretisation of [`Rope::newton_substep`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scheme {
    /// Backward Euler in positions (`implicit_newton`): strongly damping.
    BackwardEuler,
    /// Implicit midpoint with discrete-gradient constraints (`implicit_midpoint`): conserves
    /// energy.
    Midpoint,
    /// Second-order backward differentiation (`implicit_bdf2`): L-stable, damps the stiff
    /// modes, `O((h omega)^3)` per step on the slow ones.
    Bdf2,
}

impl Rope {
    /// The nonlinear implicit step, solved by Newton's method on the full KKT system, each
    /// iteration one banded O(n) factorisation.
    ///
    /// Unknowns: new positions `x` and position multipliers `mu` (`mu / h` is the link
    /// impulse). With `x~ = x_n + h v_n + h^2 g` and `alpha = eps / h^2`:
    ///
    /// ```text
    /// F(x, mu) = M (x - x~) - G(x)^T mu = 0,      C(x, mu) = g(x) + alpha mu = 0
    /// [ K   -G^T   ] [dx ]   [ -F ]      K = M - sum_k mu_k d^2 g_k / dx^2
    /// [ -G  -alpha ] [dmu] = [  C ]        = M + sum_k max(-mu_k, 0) / |r_k| (I - u_k u_k^T) (blocks)
    /// ```
    ///
    /// (tension has `mu < 0`; compressed links drop their geometric term, keeping `K` positive
    /// definite, so the system is quasi-definite and factors without pivoting). Iterates from
    /// `x = x~` and the previous step's `mu` until the largest relative violation and the
    /// largest position residual `|F_i| / (m_i l)` are below `newton_tolerance`; then
    /// `v = (x - x_n) / h`. Returns the iterations.
    ///
    /// With `midpoint` the step is the energy-conserving implicit midpoint rule with the
    /// discrete gradient of the constraints (Gonzalez 1996): `M (v' - v) = h M g + G~^T lambda`,
    /// `x' - x = h (v + v') / 2`, `g(x') = 0`, where link `k`'s row is the discrete gradient
    /// `d_k = (r_k' + r_k) / (|r_k'| + |r_k|)` (`r` the link vector before, `r'` after the step),
    /// which satisfies `d_k . (r_k' - r_k) = |r_k'| - |r_k|` exactly. Dotting the momentum
    /// equation with `(v + v')/2 = (x' - x)/h` gives `KE' + PE' = KE + PE + sum_k lambda_k
    /// (g_k' - g_k) / h`: with every link at its length before and after, the discrete energy is
    /// conserved to the Newton tolerance, whatever `h` (the method is A-stable and does not damp;
    /// the stiff transverse modes of light links are resolved as undamped aliased oscillations).
    /// In the same unknowns: `x~ = x_n + h v_n + h^2 g / 2`, `mu = h lambda / 2`,
    /// `F = M (x - x~) - G~(x)^T mu`, `C = g(x)` (with compliance `eps > 0`:
    /// `(g(x_n) + g(x)) / 2 + 2 eps mu / h^2`, the discrete gradient of the spring energy), and
    /// `v' = 2 (x - x_n) / h - v_n`. Newton uses the symmetric part of the Jacobian (`d_k` in
    /// both off-diagonal blocks, geometric term `max(-mu_k, 0) / (|r_k'| + |r_k|) (I - d^ d^T)`);
    /// the residuals are exact, so it converges to the exact midpoint step, linearly at a rate
    /// set by the links' rotation over the step.
    pub(super) fn newton_substep(&mut self, h: Real, scheme: Scheme) -> Result<u32, SpookError> {
        let (scheme, gfac) = self.predict(h, scheme);
        let params = self.newton_params(h, scheme, gfac);
        let taken = newton_iterate(
            &params,
            &mut self.x,
            &self.dx,
            &self.x_old,
            &self.mass,
            &self.rest,
            &mut self.kkt,
        )?;
        self.finish_implicit(h, scheme, gfac);
        Ok(taken)
    }

    /// The scheme of the rope's Newton implicit method (midpoint, then BDF2, then backward
    /// Euler, as [`Rope::step`] picks them).
    pub(super) fn implicit_scheme(&self) -> Scheme {
        if self.method.implicit_midpoint > 0 {
            Scheme::Midpoint
        } else if self.method.implicit_bdf2 > 0 {
            Scheme::Bdf2
        } else {
            Scheme::BackwardEuler
        }
    }

    /// The start of a Newton step: `x_old = x`, the prediction `x~` in `dx` and in `x` (the
    /// first iterate); returns the scheme taken (BDF2's first step is backward Euler) and its
    /// factor `c` (`mu = h^2 c f`).
    pub(super) fn predict(&mut self, h: Real, scheme: Scheme) -> (Scheme, Real) {
        let n = self.x.len();
        // BDF2 needs the previous (sub)step; its first step is backward Euler.
        let scheme = if scheme == Scheme::Bdf2 && !self.has_prev {
            Scheme::BackwardEuler
        } else {
            scheme
        };
        // x~ = x_n + h v_n + (h^2 / gfac_inv) g and mu = h^2 force * gfac (see the docs)
        let gfac = match scheme {
            Scheme::BackwardEuler => 1.0,
            Scheme::Midpoint => 0.5,
            Scheme::Bdf2 => 4.0 / 9.0,
        };
        let drag = 1.0 / (1.0 + h * self.damping);
        for i in 0..n {
            self.x_old[i] = self.x[i];
            if self.inv_mass[i] > 0.0 {
                // x~ kept in dx during the iteration
                self.dx[i] = if scheme == Scheme::Bdf2 {
                    let v = (self.v[i] * (4.0 / 3.0) - self.v_prev[i] * (1.0 / 3.0)) * drag;
                    self.x[i] * (4.0 / 3.0) - self.x_prev[i] * (1.0 / 3.0)
                        + v * (2.0 * h / 3.0)
                        + self.gravity * (h * h * gfac)
                } else {
                    self.x[i] + (self.v[i] * drag + self.gravity * (h * gfac)) * h
                };
                self.x[i] = self.dx[i];
            } else {
                self.dx[i] = self.x[i];
            }
        }
        (scheme, gfac)
    }

    /// The Newton iteration's settings for this rope, step `h` and scheme.
    pub(super) fn newton_params(&self, h: Real, scheme: Scheme, gfac: Real) -> NewtonParams {
        let cap = match scheme {
            Scheme::Midpoint => self.method.implicit_midpoint,
            Scheme::Bdf2 => self.method.implicit_bdf2,
            Scheme::BackwardEuler if self.method.implicit_bdf2 > 0 => self.method.implicit_bdf2,
            Scheme::BackwardEuler => self.method.implicit_newton,
        };
        NewtonParams {
            h,
            tol: self.method.newton_tolerance,
            alpha: self.compliance / (h * h * gfac),
            compliance: self.compliance,
            midpoint: scheme == Scheme::Midpoint,
            cap,
        }
    }

    /// The end of a Newton step: the velocities from the positions by the scheme, BDF2's
    /// history, the rows' impulses from `mu`.
    pub(super) fn finish_implicit(&mut self, h: Real, scheme: Scheme, gfac: Real) {
        let n = self.x.len();
        let drag = 1.0 / (1.0 + h * self.damping);
        for i in 0..n {
            let v = if self.inv_mass[i] == 0.0 {
                Vec3::ZERO
            } else {
                match scheme {
                    Scheme::Midpoint => (self.x[i] - self.x_old[i]) * (2.0 / h) - self.v[i] * drag,
                    Scheme::BackwardEuler => (self.x[i] - self.x_old[i]) / h,
                    Scheme::Bdf2 => {
                        (self.x[i] * 3.0 - self.x_old[i] * 4.0 + self.x_prev[i]) / (2.0 * h)
                    }
                }
            };
            self.x_prev[i] = self.x_old[i];
            self.v_prev[i] = self.v[i];
            self.v[i] = v;
        }
        self.has_prev = true;
        for k in 0..n - 1 {
            // mu = h^2 gfac f, impulse h f
            self.rows[k].lambda = self.kkt.mu[k] / (h * gfac);
        }
    }
}

/// What [`newton_iterate`] needs of the rope besides its arrays.
#[derive(Clone, Copy, Debug)]
pub(super) struct NewtonParams {
    pub h: Real,
    pub tol: Real,
    /// `eps / (h^2 c)`.
    pub alpha: Real,
    pub compliance: Real,
    pub midpoint: bool,
    pub cap: u32,
}

/// Newton's iterations on the KKT system of a chain of points (see [`Rope::newton_substep`]):
/// positions `x` from the prediction `xt` (`x_old` the step's start, read by the midpoint's
/// discrete gradient), masses `mass` (pinned points have no slot in `kkt`), link rest lengths
/// `rest`, multipliers in `kkt.mu` (warm start in, solution out). The rope alone, or the rope
/// with its joined bodies as points at the chain's ends ([`Rope::step_coupled`]). Returns the
/// iterations taken.
#[allow(clippy::too_many_arguments)]
pub(super) fn newton_iterate(
    prm: &NewtonParams,
    x: &mut [Vec3],
    xt: &[Vec3],
    x_old: &[Vec3],
    mass: &[Real],
    rest: &[Real],
    kkt: &mut KktLayout,
) -> Result<u32, SpookError> {
    let n = x.len();
    let (h, tol, alpha, midpoint) = (prm.h, prm.tol, prm.alpha, prm.midpoint);
    let lmin = rest.iter().copied().fold(Real::INFINITY, Real::min);
    let mut taken = 0;
    for _ in 0..prm.cap {
        kkt.band.clear();
        kkt.rhs.fill(0.0);
        let mut worst: Real = 0.0;
        // M (x - x~) part of F and K
        for i in 0..n {
            let s = kkt.slot_x[i];
            if s == usize::MAX {
                continue;
            }
            let m = mass[i];
            let f = (x[i] - xt[i]) * m;
            for c in 0..3 {
                kkt.rhs[s + c] -= f[c];
                kkt.band.add(s + c, s + c, m);
            }
        }
        for k in 0..n - 1 {
            let r = x[k] - x[k + 1];
            let len = r.length();
            let g = len - rest[k];
            let mu = kkt.mu[k];
            let (u, c, geo) = if midpoint {
                let r0 = x_old[k] - x_old[k + 1];
                let len0 = r0.length();
                let s = len + len0;
                let c = if prm.compliance > 0.0 {
                    0.5 * (g + len0 - rest[k]) + alpha * mu
                } else {
                    g
                };
                ((r + r0) / s, c, s)
            } else {
                (r / len, g + alpha * mu, len)
            };
            worst = worst.max(c.abs() / rest[k]);
            let sm = kkt.slot_mu[k];
            kkt.rhs[sm] += c;
            kkt.band.add(sm, sm, -alpha - 1e-14 * h * h);
            let uh = u.normalize_or_zero();
            let p = (Mat3::IDENTITY - Mat3::from_cols(uh * uh.x, uh * uh.y, uh * uh.z))
                * ((-mu).max(0.0) / geo);
            let ends = [(k, u), (k + 1, -u)];
            for (i, gi) in ends {
                let s = kkt.slot_x[i];
                if s == usize::MAX {
                    continue;
                }
                for a in 0..3 {
                    // -F gets +G^T mu
                    kkt.rhs[s + a] += gi[a] * mu;
                    kkt.band.add(sm, s + a, -gi[a]);
                    for b in 0..3 {
                        if s + b <= s + a {
                            kkt.band.add(s + a, s + b, p.col(b)[a]);
                        }
                    }
                }
            }
            let (sa, sb) = (kkt.slot_x[k], kkt.slot_x[k + 1]);
            if sa != usize::MAX && sb != usize::MAX {
                for a in 0..3 {
                    for b in 0..3 {
                        kkt.band.add(sb + a, sa + b, -p.col(b)[a]);
                    }
                }
            }
        }
        let fres = (0..n)
            .filter(|&i| kkt.slot_x[i] != usize::MAX)
            .map(|i| {
                let s = kkt.slot_x[i];
                Vec3::new(kkt.rhs[s], kkt.rhs[s + 1], kkt.rhs[s + 2]).length() / mass[i]
            })
            .fold(0.0, Real::max);
        if worst <= tol && fres <= tol * lmin {
            break;
        }
        kkt.band.factor()?;
        kkt.band.solve(&mut kkt.rhs);
        for i in 0..n {
            let s = kkt.slot_x[i];
            if s != usize::MAX {
                x[i] += Vec3::new(kkt.rhs[s], kkt.rhs[s + 1], kkt.rhs[s + 2]);
            }
        }
        for k in 0..n - 1 {
            kkt.mu[k] += kkt.rhs[kkt.slot_mu[k]];
        }
        taken += 1;
    }
    Ok(taken)
}
