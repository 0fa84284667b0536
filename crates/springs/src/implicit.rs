//! Implicit (backward) Euler, linearised once per step (Baraff & Witkin, "Large steps in cloth
//! simulation", SIGGRAPH 1998).
//!
//! Backward Euler `v_{n+1} = v_n + h M^-1 f(x_{n+1}, v_{n+1})`, `x_{n+1} = x_n + h v_{n+1}`,
//! with `f` expanded to first order about `(x_n, v_n)`, gives one linear system for
//! `dv = v_{n+1} - v_n`:
//!
//! `(M - h D - h^2 K) dv = h (f_n + h K v_n)`, `K = df/dx`, `D = df/dv`.
//!
//! For a spring with `n = (p - q)/l` the stiffness block is `K_pp = -k [n n^T +
//! max(0, 1 - l0/l) (I - n n^T)]` (`K_pq = -K_pp`); the `max(0, .)` drops the transverse term
//! of a compressed spring, which would make `-K` indefinite (the usual Baraff–Witkin / Choi–Ko
//! treatment), so `A = M - h D - h^2 K` is symmetric positive definite. Axial spring damping
//! gives `D_pp = -d n n^T`, the per-particle damping `D = -c I`.
//!
//! The system is solved matrix-free by conjugate gradients with a Jacobi (diagonal)
//! preconditioner; one 3×3 block per spring is stored, all buffers are allocated at build time.
//! Pinned particles are filtered (their rows and columns removed, Baraff–Witkin's `S` filter):
//! their right-hand side and every product `A p` are zeroed there.
//!
//! - Order 1; numerically damped: a linear undamped mode loses energy by `1/(1 + h^2 w^2)` per
//!   step.
//! - Cost: one force + Jacobian pass over the springs, then per CG iteration one spring pass
//!   and a few particle passes; the iteration count grows like `sqrt(1 + h^2 w_max^2)`.
//! - Stability: unconditional for linear springs (`|1/(1 - h lambda)| <= 1`); for the nonlinear
//!   spring the single Newton step is stable in practice far past the explicit limits
//!   (verified at k×5000 in `cargo xtask verify --only cloth/`).
//!
//! # BDF2
//!
//! The two-step backward differentiation formula on the same first-order system,
//! `x_{n+1} = x^ + b h v_{n+1}`, `v_{n+1} = v^ + b h M^-1 f(x_{n+1}, v_{n+1})` with `b = 2/3`,
//! `x^ = x_n + (x_n - x_{n-1})/3`, `v^ = v_n + (v_n - v_{n-1})/3`, linearised about
//! `(x_n, v_n)` like implicit Euler, gives for `dv = v_{n+1} - v_n`
//!
//! `(M - b h D - b^2 h^2 K) dv = b h f_n + M (v^ - v_n) + b h K (x^ - x_n + b h v_n)`,
//!
//! the implicit Euler matrix with `h` replaced by `b h`, solved by the same conjugate gradients
//! on the same blocks (implicit Euler is the case `b = 1`, `x^ = x_n`, `v^ = v_n`). Dropping the
//! quadratic terms of `f` costs `O(h^3)` per step (the increments are `O(h)`), so the
//! linearised method keeps order 2, provided the right-hand side's `K` (which multiplies the
//! explicit part `x^ - x_n + b h v_n = O(h)`) is the exact Jacobian: there a compressed spring
//! keeps its (negative) transverse term, while the matrix keeps the clamp (it multiplies `dv`,
//! an `O(h^3)` error per step, and keeps `A` positive definite). With the clamp in the
//! right-hand side too the method drops to first order once springs are compressed (the
//! mutant `bdf2_clamped_rhs`). The first step, and the first after the step length or the
//! state was changed from outside (a contact, `set_velocity`, a new stiffness), is one implicit
//! Euler step, which also keeps order 2 (one `O(h^2)` local error).
//!
//! - Order 2; A-stable (a linear mode with `Re lambda <= 0` never grows), so like implicit Euler
//!   it has no step limit for springs, and L-stable (stiff modes are damped out).
//! - Numerical damping: an undamped mode `w` multiplies its energy per step by `|xi|^2`,
//!   `xi = (2 + sqrt(1 + 2 i h w)) / (3 - 2 i h w)`, which is `1 - (h w)^4/2 + O((h w)^6)`,
//!   against implicit Euler's `1/(1 + h^2 w^2) = 1 - (h w)^2 + ..`: at the report's step and
//!   frequencies (`h w <= 0.053`) BDF2 loses about `(h w)^2 / 2 = 1.4e-3` times what implicit
//!   Euler loses ([`crate::stability::bdf2_energy_factor`],
//!   [`crate::stability::implicit_euler_energy_factor`]; compared on the cloth by
//!   `cargo xtask verify --only cloth/energy`).
//! - Cost: implicit Euler's, plus two particle passes and four vectors per particle.

use crate::SpringSystem;
use vsim_math::{Mat3, Real, Vec3};

/// Preallocated solver buffers.
#[derive(Clone, Debug, Default)]
pub(crate) struct ImplicitBuffers {
    /// `h^2 K_s + h D_s` (sign-flipped, positive semidefinite) per spring.
    blocks: Vec<Mat3>,
    /// Right-hand side `b`.
    b: Vec<Vec3>,
    /// Solution `dv`.
    x: Vec<Vec3>,
    r: Vec<Vec3>,
    z: Vec<Vec3>,
    p: Vec<Vec3>,
    ap: Vec<Vec3>,
    /// Diagonal of `A` (Jacobi preconditioner).
    diag: Vec<Vec3>,
    /// BDF2 only (empty otherwise): the previous state `x_{n-1}`, `v_{n-1}`, the extrapolation
    /// `x^ - x_n`, and `x^ - x_n + b h v_n`.
    pub(crate) prev_pos: Vec<Vec3>,
    pub(crate) prev_vel: Vec<Vec3>,
    dx: Vec<Vec3>,
    y: Vec<Vec3>,
    /// The step length of the last BDF2 step, when `prev_*` hold its start (`None`: restart
    /// with implicit Euler).
    pub(crate) history: Option<Real>,
}

impl ImplicitBuffers {
    /// Buffers for `particles` and `springs`; with `bdf2` also BDF2's history.
    pub(crate) fn new(particles: usize, springs: usize, bdf2: bool) -> Self {
        let v = vec![Vec3::ZERO; particles];
        let h = if bdf2 { v.clone() } else { Vec::new() };
        Self {
            blocks: vec![Mat3::ZERO; springs],
            b: v.clone(),
            x: v.clone(),
            r: v.clone(),
            z: v.clone(),
            p: v.clone(),
            ap: v.clone(),
            diag: v,
            prev_pos: h.clone(),
            prev_vel: h.clone(),
            dx: h.clone(),
            y: h,
            history: None,
        }
    }

    /// Whether the buffers fit `particles` (and BDF2's history when `bdf2`).
    pub(crate) fn is_sized(&self, particles: usize, bdf2: bool) -> bool {
        self.b.len() == particles && (!bdf2 || self.prev_pos.len() == particles)
    }

    /// Restart BDF2 with an implicit Euler step (the state was changed between steps).
    pub(crate) fn invalidate_history(&mut self) {
        self.history = None;
    }
}

/// `alpha I + beta n n^T`.
#[inline]
fn iso_plus_outer(alpha: Real, beta: Real, n: Vec3) -> Mat3 {
    Mat3::from_cols(
        Vec3::new(alpha + beta * n.x * n.x, beta * n.y * n.x, beta * n.z * n.x),
        Vec3::new(beta * n.x * n.y, alpha + beta * n.y * n.y, beta * n.z * n.y),
        Vec3::new(beta * n.x * n.z, beta * n.y * n.z, alpha + beta * n.z * n.z),
    )
}

#[inline]
fn dot(a: &[Vec3], b: &[Vec3]) -> Real {
    let mut s = 0.0;
    for (x, y) in a.iter().zip(b) {
        s += x.dot(*y);
    }
    s
}

/// `y = A x` with pinned rows zeroed: `y_i = (m_i + h c) x_i + sum_s +-B_s (x_a - x_b)`.
fn apply(
    blocks: &[Mat3],
    ends: &[[u32; 2]],
    mass: &[Real],
    hc: Real,
    inv_mass: &[Real],
    x: &[Vec3],
    y: &mut [Vec3],
) {
    for i in 0..x.len() {
        y[i] = (mass[i] + hc) * x[i];
    }
    for (blk, &[a, b]) in blocks.iter().zip(ends) {
        let (a, b) = (a as usize, b as usize);
        let d = *blk * (x[a] - x[b]);
        y[a] += d;
        y[b] -= d;
    }
    for i in 0..x.len() {
        if inv_mass[i] == 0.0 {
            y[i] = Vec3::ZERO;
        }
    }
}

/// One linearised backward Euler step. Returns (max strain at the start, CG iterations,
/// final relative residual).
pub(crate) fn step(sys: &mut SpringSystem, h: Real) -> (Real, u32, Real) {
    solve(sys, h, false)
}

/// One linearised BDF2 step, or the implicit Euler step that starts it. Returns (max strain at
/// the start, CG iterations, final relative residual).
pub(crate) fn step_bdf2(sys: &mut SpringSystem, h: Real) -> (Real, u32, Real) {
    if sys.implicit.history == Some(h) {
        return solve(sys, h, true);
    }
    // Start: remember x_n, v_n for the next step, then one implicit Euler step.
    let buf = &mut sys.implicit;
    buf.prev_pos.copy_from_slice(&sys.pos);
    buf.prev_vel.copy_from_slice(&sys.vel);
    let out = solve(sys, h, false);
    sys.implicit.history = Some(h);
    out
}

/// Assembles and solves the linearised system of implicit Euler (`two_step == false`) or of
/// BDF2 (`true`, `prev_*` holding `x_{n-1}`, `v_{n-1}`; they are moved on to `x_n`, `v_n`),
/// then updates the state.
fn solve(sys: &mut SpringSystem, h: Real, two_step: bool) -> (Real, u32, Real) {
    let strain = sys.accumulate_forces();
    let n = sys.pos.len();
    let c = sys.config.damping;
    // b h and (b h)^2: exactly h and h * h for implicit Euler.
    let beta = if two_step { 2.0 / 3.0 } else { 1.0 };
    let bh = beta * h;
    let h2 = bh * bh;
    let buf = &mut sys.implicit;
    // b = b h f + M (v^ - v_n) - (b h) (-K) y: implicit Euler y = h v_n (scaled as h^2 v_n),
    // BDF2 y = x^ - x_n + b h v_n; diag = diagonal of A.
    for i in 0..n {
        buf.b[i] = bh * sys.force[i];
        buf.diag[i] = Vec3::splat(sys.mass[i] + bh * c);
        buf.x[i] = Vec3::ZERO;
    }
    if two_step {
        for i in 0..n {
            let dx = (sys.pos[i] - buf.prev_pos[i]) * (1.0 / 3.0);
            let dvh = (sys.vel[i] - buf.prev_vel[i]) * (1.0 / 3.0);
            buf.dx[i] = dx;
            buf.y[i] = dx + bh * sys.vel[i];
            buf.b[i] += sys.mass[i] * dvh;
            buf.prev_pos[i] = sys.pos[i];
            buf.prev_vel[i] = sys.vel[i];
        }
    }
    let (w, scale): (&[Vec3], Real) = if two_step {
        (&buf.y, bh)
    } else {
        (&sys.vel, h2)
    };
    for (s, &[a, b]) in sys.ends.iter().enumerate() {
        let (a, b) = (a as usize, b as usize);
        let d = sys.pos[a] - sys.pos[b];
        let l = d.length();
        if !(l > 0.0) {
            buf.blocks[s] = Mat3::ZERO;
            continue;
        }
        let nrm = d / l;
        let k = sys.stiff[s];
        let alpha_exact = 1.0 - sys.rest[s] / l;
        let alpha = alpha_exact.max(0.0);
        // -K_s = k [alpha I + (1 - alpha) n n^T]. In BDF2's right-hand side the exact Jacobian
        // (a compressed spring's transverse term unclamped): there it multiplies the explicit
        // part y = O(h) of the displacement, and the clamped one would cost O(h^2) per step,
        // i.e. first order. The clamp stays in the matrix (which must stay positive
        // definite), where it multiplies dv and costs O(h^3).
        let ar = if two_step { alpha_exact } else { alpha };
        // Mutant `bdf2_clamped_rhs`: the clamped Jacobian in BDF2's right-hand side too
        // (first order once springs are compressed).
        #[cfg(feature = "mutation")]
        let ar = if vsim_math::mutation::is("bdf2_clamped_rhs") {
            alpha
        } else {
            ar
        };
        let ks = iso_plus_outer(k * ar, k * (1.0 - ar), nrm);
        let dw = w[a] - w[b];
        let kv = scale * (ks * dw);
        buf.b[a] -= kv;
        buf.b[b] += kv;
        let blk = iso_plus_outer(
            h2 * k * alpha,
            h2 * k * (1.0 - alpha) + bh * sys.sdamp[s],
            nrm,
        );
        let dg = Vec3::new(blk.x_axis.x, blk.y_axis.y, blk.z_axis.z);
        buf.diag[a] += dg;
        buf.diag[b] += dg;
        buf.blocks[s] = blk;
    }
    for i in 0..n {
        if sys.inv_mass[i] == 0.0 {
            buf.b[i] = Vec3::ZERO;
        }
    }
    // Jacobi-preconditioned conjugate gradients from dv = 0.
    let bnorm = dot(&buf.b, &buf.b).sqrt();
    let mut iters = 0;
    let mut rel = 0.0;
    if bnorm > 0.0 {
        buf.r.copy_from_slice(&buf.b);
        for i in 0..n {
            buf.z[i] = buf.r[i] / buf.diag[i];
            buf.p[i] = buf.z[i];
        }
        let mut rz = dot(&buf.r, &buf.z);
        let tol = sys.config.cg.tolerance * bnorm;
        rel = 1.0;
        while iters < sys.config.cg.max_iterations {
            iters += 1;
            apply(
                &buf.blocks,
                &sys.ends,
                &sys.mass,
                bh * c,
                &sys.inv_mass,
                &buf.p,
                &mut buf.ap,
            );
            let pap = dot(&buf.p, &buf.ap);
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                buf.x[i] += alpha * buf.p[i];
                buf.r[i] -= alpha * buf.ap[i];
            }
            let rnorm = dot(&buf.r, &buf.r).sqrt();
            rel = rnorm / bnorm;
            if rnorm <= tol {
                break;
            }
            for i in 0..n {
                buf.z[i] = buf.r[i] / buf.diag[i];
            }
            let rz_new = dot(&buf.r, &buf.z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                buf.p[i] = buf.z[i] + beta * buf.p[i];
            }
        }
    }
    for i in 0..n {
        if sys.inv_mass[i] > 0.0 {
            sys.vel[i] += buf.x[i];
            if two_step {
                sys.pos[i] += buf.dx[i] + bh * sys.vel[i];
            } else {
                sys.pos[i] += h * sys.vel[i];
            }
        }
    }
    (strain, iters, rel)
}

/// `y = A x` for the system last assembled (test helper).
#[cfg(test)]
pub(crate) fn apply_last(sys: &SpringSystem, h: Real, x: &[Vec3], y: &mut [Vec3]) {
    let hc = h * sys.config.damping;
    apply(
        &sys.implicit.blocks,
        &sys.ends,
        &sys.mass,
        hc,
        &sys.inv_mass,
        x,
        y,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ClothBuilder, Integrator, PinSet};

    /// The assembled `A` must be symmetric positive definite on the free particles, and CG
    /// must solve `A dv = b` (checked by applying `A` to the solution).
    #[test]
    fn assembled_matrix_is_spd_and_cg_solves_it() {
        let mut sys = ClothBuilder::report()
            .integrator(Integrator::ImplicitEuler)
            .pins(PinSet::TwoCorners)
            .stiffness_factor(1000.0)
            .build()
            .unwrap();
        let h = crate::REPORT_H;
        for _ in 0..20 {
            sys.step(h).unwrap();
        }
        // Perturb so some springs are compressed and some stretched.
        let mut rng = vsim_math::SplitMix64::new(7);
        for i in 0..sys.pos.len() {
            if sys.inv_mass[i] > 0.0 {
                sys.pos[i] += rng.uniform_vec(Vec3::splat(-0.01), Vec3::splat(0.01));
            }
        }
        let stats = sys.step(h).unwrap();
        assert!(stats.cg_relative_residual <= 1e-10, "{stats:?}");
        let n = sys.pos.len();
        let mut x = vec![Vec3::ZERO; n];
        let mut y = vec![Vec3::ZERO; n];
        let mut ax = vec![Vec3::ZERO; n];
        let mut ay = vec![Vec3::ZERO; n];
        for i in 0..n {
            if sys.inv_mass[i] > 0.0 {
                x[i] = rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0));
                y[i] = rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0));
            }
        }
        apply_last(&sys, h, &x, &mut ax);
        apply_last(&sys, h, &y, &mut ay);
        let (yax, xay) = (dot(&y, &ax), dot(&x, &ay));
        assert!(
            (yax - xay).abs() <= 1e-12 * yax.abs().max(1.0),
            "{yax} vs {xay}"
        );
        assert!(dot(&x, &ax) > 0.0);
        // Residual of the last solve, recomputed independently.
        let dv = sys.implicit.x.clone();
        let mut adv = vec![Vec3::ZERO; n];
        apply_last(&sys, h, &dv, &mut adv);
        let mut rr = 0.0;
        let mut bb = 0.0;
        for (a, b) in adv.iter().zip(&sys.implicit.b) {
            rr += (*a - *b).length_squared();
            bb += b.length_squared();
        }
        assert!(
            (rr / bb).sqrt() <= 1e-9,
            "relative residual {}",
            (rr / bb).sqrt()
        );
    }
}
