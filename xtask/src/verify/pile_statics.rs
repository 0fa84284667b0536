//! Static-equilibrium oracle of a sphere pile: the largest load a configuration can carry
//! with Coulomb friction, as a second-order cone program solved to convergence by an
//! interior-point method (Clarabel), independent of the time-stepping solver.
//!
//! The rigid spheres of `vsim-rigid` without rotation are points under gravity with contact
//! forces `f_k = lambda_n n_k + t_k`, `t_k ⟂ n_k`, `|t_k| <= mu lambda_n` (friction acts on the
//! centres, as in the solver). A configuration can rest under a load `w` iff forces exist with
//!
//! ```text
//! sum_k (±) f_k + w_i = 0   for every sphere i,   f_k in the Coulomb cone K_mu
//! ```
//!
//! (a convex feasibility problem: every method that keeps the pile at rest produces such
//! forces). For the load `w = m g` on the pile and `s m_H g` on the sphere `H`, the **static
//! capacity** `s* = max { s : feasible }` is the largest mass (in units of `m_H`) that this
//! configuration can hold; `s* < ratio` proves that no solver, exact or not, can keep the
//! `ratio`-times sphere at rest there (the pile must move: Farkas' lemma gives a motion of the
//! pile, admissible at every contact, along which gravity does positive work).
//!
//! Contacts are the sphere pairs and sphere-wall pairs with gap at most `gap_tol`: counting
//! nearly touching pairs as contacts can only raise the capacity, so `s*` with a generous
//! `gap_tol` is an upper bound for the configuration and its neighbours within that gap.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use vsim_math::{Real, Vec3};
use vsim_rigid::StaticShape;
use vsim_testkit::scenes::rigid::RigidScene;

/// The oracle's answer for one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Capacity {
    /// Largest carried mass of the loaded sphere in units of its base mass (primal value).
    pub s: Real,
    /// The dual bound (equal to `s` to the solver's gap).
    pub s_dual: Real,
    /// Contacts counted.
    pub contacts: usize,
    /// Largest force-balance residual of the returned forces, relative to the largest weight.
    pub residual: Real,
    /// Largest cone violation `|t| - mu lambda_n` of the returned forces, same scale.
    pub cone_violation: Real,
    /// The solver reported `Solved` (or the capacity cap was reached).
    pub solved: bool,
}

/// Largest `s` that the configuration of `sc` (positions, radii, masses, `BoxInside` and plane
/// statics) holds at rest with friction `mu` and gravity `sc.config.gravity`, sphere `loaded`
/// weighing `s * base_mass` (module docs). `cap` bounds `s` (reported as `s = cap`).
///
/// # Panics
/// On a static shape other than `BoxInside` or `Plane` (not used by the pile scenes).
#[must_use]
pub fn capacity(
    sc: &RigidScene,
    loaded: usize,
    base_mass: Real,
    mu: Real,
    gap_tol: Real,
    cap: Real,
) -> Capacity {
    let g = sc.config.gravity;
    let sp = &sc.spheres;
    let n = sp.len();
    // Contacts (a, b, n): `a = None` for a wall; the normal points from a to b.
    let mut contacts: Vec<(Option<usize>, usize, Vec3)> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let d = sp[j].position - sp[i].position;
            let dist = d.length();
            if dist - sp[i].radius - sp[j].radius <= gap_tol && dist > 0.0 {
                contacts.push((Some(i), j, d / dist));
            }
        }
    }
    let mut walls: Vec<(Vec3, Real)> = Vec::new();
    for s in &sc.statics {
        match s {
            StaticShape::BoxInside(b) => {
                for ax in 0..3 {
                    let mut e = Vec3::ZERO;
                    e[ax] = 1.0;
                    walls.push((e, b.min[ax]));
                    walls.push((-e, -b.max[ax]));
                }
            }
            StaticShape::Plane { normal, offset } => {
                let l = normal.length();
                walls.push((*normal / l, offset / l));
            }
            StaticShape::BoxOutside(_) => panic!("pile oracle: BoxOutside not supported"),
        }
    }
    for (i, s) in sp.iter().enumerate() {
        for &(wn, off) in &walls {
            if wn.dot(s.position) - off - s.radius <= gap_tol {
                contacts.push((None, i, wn));
            }
        }
    }
    let nc = contacts.len();
    // Variables: x = [s, (lambda_n, t1, t2) per contact]. Rows: 3n equalities (Zero cone),
    // s <= cap (Nonnegative), one 3-row second-order cone per contact.
    let nv = 1 + 3 * nc;
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = vec![0.0; 3 * n + 1 + 3 * nc];
    let basis: Vec<(Vec3, Vec3)> = contacts
        .iter()
        .map(|c| c.2.any_orthonormal_pair())
        .collect();
    for (k, &(a, bb, nk)) in contacts.iter().enumerate() {
        let (e1, e2) = basis[k];
        for (body, sign) in [(Some(bb), 1.0), (a, -1.0)] {
            let Some(body) = body else { continue };
            for c in 0..3 {
                let row = 3 * body + c;
                for (v, dir) in [(1, nk), (2, e1), (3, e2)] {
                    if dir[c] != 0.0 {
                        ii.push(row);
                        jj.push(3 * k + v);
                        vv.push(sign * dir[c]);
                    }
                }
            }
        }
    }
    for (i, s) in sp.iter().enumerate() {
        for c in 0..3 {
            if i == loaded {
                // sum f + s m_H g = 0  ->  sum f + s m_H g_c = 0
                ii.push(3 * i + c);
                jj.push(0);
                vv.push(base_mass * g[c]);
            } else {
                b[3 * i + c] = -s.mass * g[c];
            }
        }
    }
    let r_cap = 3 * n;
    ii.push(r_cap);
    jj.push(0);
    vv.push(1.0);
    b[r_cap] = cap;
    for k in 0..nc {
        let r0 = 3 * n + 1 + 3 * k;
        ii.extend([r0, r0 + 1, r0 + 2]);
        jj.extend([3 * k + 1, 3 * k + 2, 3 * k + 3]);
        vv.extend([-mu, -1.0, -1.0]);
    }
    let rows = 3 * n + 1 + 3 * nc;
    let a = CscMatrix::new_from_triplets(rows, nv, ii, jj, vv);
    let p = CscMatrix::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[0] = -1.0;
    let mut cones: Vec<SupportedConeT<Real>> = vec![ZeroConeT(3 * n), NonnegativeConeT(1)];
    cones.extend((0..nc).map(|_| SecondOrderConeT(3)));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(400)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("clarabel settings");
    let mut solver =
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("clarabel problem data");
    solver.solve();
    let sol = &solver.solution;
    let x = &sol.x;
    // Own check of the returned forces: balance and cones.
    let wmax = sp
        .iter()
        .map(|s| s.mass)
        .fold(base_mass * x[0].abs(), Real::max)
        * g.length();
    let mut net = vec![Vec3::ZERO; n];
    let mut cone_violation: Real = 0.0;
    for (k, &(a, bb, nk)) in contacts.iter().enumerate() {
        let (e1, e2) = basis[k];
        let (ln, t1, t2) = (x[3 * k + 1], x[3 * k + 2], x[3 * k + 3]);
        let f = ln * nk + t1 * e1 + t2 * e2;
        net[bb] += f;
        if let Some(a) = a {
            net[a] -= f;
        }
        cone_violation = cone_violation.max((t1.hypot(t2) - mu * ln).max(-ln));
    }
    let mut residual: Real = 0.0;
    for (i, s) in sp.iter().enumerate() {
        let m = if i == loaded {
            x[0] * base_mass
        } else {
            s.mass
        };
        residual = residual.max((net[i] + m * g).length());
    }
    Capacity {
        s: x[0],
        s_dual: -sol.obj_val_dual,
        contacts: nc,
        residual: residual / wmax,
        cone_violation: cone_violation / wmax,
        solved: matches!(sol.status, SolverStatus::Solved),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsim_math::Aabb;
    use vsim_rigid::{RigidConfig, SphereDesc};

    /// Closed forms: a sphere on the floor carries any load (s reaches the cap); a sphere on
    /// one plane inclined at `theta` carries any load iff `tan theta <= mu`, else none.
    #[test]
    fn closed_forms() {
        let on_floor = RigidScene {
            config: RigidConfig::default(),
            spheres: vec![SphereDesc::new(Vec3::new(0.0, 0.5, 0.0), 0.5, 1.0)],
            statics: vec![StaticShape::BoxInside(Aabb::new(
                Vec3::new(-5.0, 0.0, -5.0),
                Vec3::new(5.0, 10.0, 5.0),
            ))],
            h: 1.0 / 60.0,
        };
        let c = capacity(&on_floor, 0, 1.0, 0.5, 1e-9, 1e6);
        assert!(c.solved && (c.s - 1e6).abs() < 1e-3, "{c:?}");
        for (theta, mu, holds) in [(0.4_f64, 0.5, true), (0.5, 0.5, false)] {
            let nrm = Vec3::new(-theta.sin(), theta.cos(), 0.0);
            let sc = RigidScene {
                config: RigidConfig::default(),
                spheres: vec![SphereDesc::new(nrm * 0.5, 0.5, 1.0)],
                statics: vec![StaticShape::Plane {
                    normal: nrm,
                    offset: 0.0,
                }],
                h: 1.0 / 60.0,
            };
            let c = capacity(&sc, 0, 1.0, mu, 1e-9, 100.0);
            // tan 0.4 = 0.423 <= 0.5 holds any load (s = cap); tan 0.5 = 0.546 > 0.5 holds
            // none (s = 0: only the unloaded state is in equilibrium).
            if holds {
                assert!(c.solved && (c.s - 100.0).abs() < 1e-4, "{theta}: {c:?}");
            } else {
                assert!(c.s.abs() < 1e-4, "{theta}: {c:?}");
            }
        }
    }
}
