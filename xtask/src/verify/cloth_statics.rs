//! An independent static solve of a spring network resting on a frictionless sphere, the
//! oracle of `cloth/sphere_statics` (no code of `vsim-springs` beyond its input data).
//!
//! The static equilibrium is a minimiser of the potential energy
//!
//! ```text
//! E(x) = sum_s k_s (|x_a - x_b| - l_s)^2 / 2  -  sum_i m_i g·x_i
//! ```
//!
//! over the free particles subject to `|x_i - c| >= R`. Its KKT conditions are those of the
//! physical statics: on a free particle the net force `F_i = -dE/dx_i` vanishes; a particle on
//! the sphere has `F_i = -lambda_i n_i` with a non-negative normal force `lambda_i` and no
//! tangential part (frictionless); no particle is inside. The solve is an active-set Newton
//! method: particles of the active set move on the sphere (two tangent coordinates, retracted
//! radially onto it), the others freely; each Newton step solves the reduced system with the
//! exact Hessian of the Lagrangian (spring blocks `k (1 - l0/l) (I - u u^T) + k u u^T`, the
//! sphere's curvature `-lambda_i / R` on the tangents) plus a Levenberg–Marquardt damping
//! `mu I` (raised until the dense Cholesky factorisation succeeds, lowered after full steps,
//! so the last iterations are plain Newton, quadratically convergent), with a backtracking
//! line search on `E`. A free particle that ends inside joins the active set; at
//! a converged point an active particle pulled away from the sphere (`lambda_i < 0`) leaves.

use vsim_math::Vec3;

/// The static problem.
pub struct Problem<'a> {
    pub pinned: &'a [bool],
    pub mass: &'a [f64],
    /// Springs `(a, b, rest length, stiffness)`.
    pub springs: &'a [(usize, usize, f64, f64)],
    pub gravity: Vec3,
    pub centre: Vec3,
    pub radius: f64,
}

/// The solution: positions, the set on the sphere, the normal force of each particle
/// (0 off the sphere), and the largest KKT residual `|F_i + lambda_i n_i|` \[N\].
pub struct Solution {
    pub x: Vec<Vec3>,
    pub on_sphere: Vec<bool>,
    pub lambda: Vec<f64>,
    pub residual: f64,
}

impl Problem<'_> {
    fn energy(&self, x: &[Vec3]) -> f64 {
        let mut e = 0.0;
        for &(a, b, l0, k) in self.springs {
            let s = x[a].distance(x[b]) - l0;
            e += 0.5 * k * s * s;
        }
        for (i, p) in x.iter().enumerate() {
            e -= self.mass[i] * self.gravity.dot(*p);
        }
        e
    }

    /// Net force `-dE/dx` per particle.
    fn force(&self, x: &[Vec3]) -> Vec<Vec3> {
        let mut f: Vec<Vec3> = self.mass.iter().map(|m| self.gravity * *m).collect();
        for &(a, b, l0, k) in self.springs {
            let d = x[b] - x[a];
            let l = d.length();
            let t = d * (k * (l - l0) / l);
            f[a] += t;
            f[b] -= t;
        }
        f
    }

    fn normal(&self, p: Vec3) -> Vec3 {
        (p - self.centre).normalize()
    }

    fn lambdas(&self, x: &[Vec3], f: &[Vec3], on: &[bool]) -> Vec<f64> {
        (0..x.len())
            .map(|i| {
                if on[i] {
                    -f[i].dot(self.normal(x[i]))
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Largest `|F_i + lambda_i n_i|` over the unpinned particles.
    fn kkt_residual(&self, x: &[Vec3], f: &[Vec3], on: &[bool]) -> f64 {
        let lam = self.lambdas(x, f, on);
        (0..x.len())
            .filter(|&i| !self.pinned[i])
            .map(|i| {
                let r = if on[i] {
                    f[i] + self.normal(x[i]) * lam[i]
                } else {
                    f[i]
                };
                r.length()
            })
            .fold(0.0, f64::max)
    }

    /// Solves from `x0` (with `on0` on the sphere, projected onto it). `tol` is the KKT
    /// residual \[N\] to reach.
    pub fn solve(&self, x0: &[Vec3], on0: &[bool], tol: f64) -> Option<Solution> {
        let n = x0.len();
        let mut x = x0.to_vec();
        let mut on = on0.to_vec();
        for i in 0..n {
            if on[i] {
                x[i] = self.centre + self.normal(x[i]) * self.radius;
            }
        }
        let mut lm = 1e-2;
        for _outer in 0..200 {
            self.newton(&mut x, &mut on, tol, &mut lm)?;
            let f = self.force(&x);
            let lam = self.lambdas(&x, &f, &on);
            // Release the particles the net force pulls off the sphere.
            let mut changed = false;
            for i in 0..n {
                if on[i] && lam[i] < -tol {
                    on[i] = false;
                    changed = true;
                }
            }
            if !changed {
                let residual = self.kkt_residual(&x, &f, &on);
                return Some(Solution {
                    x,
                    on_sphere: on,
                    lambda: lam,
                    residual,
                });
            }
        }
        None
    }

    /// Newton iterations on the active set until the KKT residual is below `tol`; free
    /// particles that end a step inside the sphere join the active set.
    fn newton(&self, x: &mut [Vec3], on: &mut [bool], tol: f64, lm: &mut f64) -> Option<()> {
        let n = x.len();
        for _ in 0..500 {
            let f = self.force(x);
            if self.kkt_residual(x, &f, on) <= tol {
                return Some(());
            }
            // Degrees of freedom: 3 per free particle, 2 tangents per particle on the sphere.
            let mut basis: Vec<(usize, Vec3)> = Vec::new();
            for i in 0..n {
                if self.pinned[i] {
                    continue;
                }
                if on[i] {
                    let (t1, t2) = self.normal(x[i]).any_orthonormal_pair();
                    basis.push((i, t1));
                    basis.push((i, t2));
                } else {
                    basis.push((i, Vec3::X));
                    basis.push((i, Vec3::Y));
                    basis.push((i, Vec3::Z));
                }
            }
            let m = basis.len();
            let mut dof_of: Vec<Vec<usize>> = vec![Vec::new(); n];
            for (d, &(i, _)) in basis.iter().enumerate() {
                dof_of[i].push(d);
            }
            // Reduced gradient g = -B^T F and Hessian B^T H B.
            let g: Vec<f64> = basis.iter().map(|&(i, t)| -f[i].dot(t)).collect();
            let mut h = vec![0.0; m * m];
            for &(a, b, l0, k) in self.springs {
                let d = x[b] - x[a];
                let l = d.length();
                let u = d / l;
                let c = k * (1.0 - l0 / l);
                // K = c (I - u u^T) + k u u^T; d2E/dxa dxa = K, dxa dxb = -K.
                let kq = |p: Vec3, q: Vec3| c * p.dot(q) + (k - c) * p.dot(u) * q.dot(u);
                for (ea, sa) in [(a, 1.0), (b, -1.0)] {
                    for (eb, sb) in [(a, 1.0), (b, -1.0)] {
                        for &da in &dof_of[ea] {
                            for &db in &dof_of[eb] {
                                h[da * m + db] += sa * sb * kq(basis[da].1, basis[db].1);
                            }
                        }
                    }
                }
            }
            // The Lagrangian's curvature on the sphere: -lambda_i / R on both tangents.
            let lam = self.lambdas(x, &f, on);
            for (d, &(i, _)) in basis.iter().enumerate() {
                if on[i] {
                    h[d * m + d] -= lam[i] / self.radius;
                }
            }
            // Levenberg–Marquardt damping `mu I`, raised until the matrix is positive definite.
            let step = loop {
                let mut hm = h.clone();
                for d in 0..m {
                    hm[d * m + d] += *lm;
                }
                if let Some(s) = cholesky_solve(&mut hm, &g, m) {
                    break s;
                }
                *lm = (*lm * 10.0).max(1e-9);
                if *lm > 1e12 {
                    return None;
                }
            };
            // Decrease of E along the step per unit alpha (first order): g·step > 0.
            let slope: f64 = g.iter().zip(&step).map(|(a, b)| a * b).sum();
            let e0 = self.energy(x);
            let mut alpha = 1.0;
            let mut trial = x.to_vec();
            loop {
                for (i, p) in trial.iter_mut().enumerate() {
                    *p = x[i];
                }
                for (d, &(i, t)) in basis.iter().enumerate() {
                    trial[i] -= t * (alpha * step[d]);
                }
                for i in 0..n {
                    if on[i] {
                        trial[i] = self.centre + self.normal(trial[i]) * self.radius;
                    }
                }
                let e = self.energy(&trial);
                // Armijo on the energy; once the decrease is below the rounding of E the full
                // (Newton) step.
                if e <= e0 - 1e-4 * alpha * slope
                    || slope < 1e-12 * e0.abs().max(1.0)
                    || alpha < 1e-12
                {
                    break;
                }
                alpha *= 0.5;
            }
            *lm = if alpha == 1.0 {
                *lm * 0.1
            } else if alpha < 0.1 {
                (*lm * 10.0).max(1e-6)
            } else {
                *lm
            };
            x.copy_from_slice(&trial);
            for i in 0..n {
                if !self.pinned[i] && !on[i] && (x[i] - self.centre).length() < self.radius {
                    on[i] = true;
                    x[i] = self.centre + self.normal(x[i]) * self.radius;
                }
            }
        }
        None
    }
}

/// Solves `A s = b` for a symmetric positive definite `A` (row-major, overwritten by its
/// Cholesky factor); `None` if it is not positive definite.
fn cholesky_solve(a: &mut [f64], b: &[f64], m: usize) -> Option<Vec<f64>> {
    for j in 0..m {
        let mut d = a[j * m + j];
        for k in 0..j {
            d -= a[j * m + k] * a[j * m + k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        a[j * m + j] = d;
        for i in j + 1..m {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= a[i * m + k] * a[j * m + k];
            }
            a[i * m + j] = s / d;
        }
    }
    let mut y = b.to_vec();
    for i in 0..m {
        for k in 0..i {
            y[i] -= a[i * m + k] * y[k];
        }
        y[i] /= a[i * m + i];
    }
    for i in (0..m).rev() {
        for k in i + 1..m {
            y[i] -= a[k * m + i] * y[k];
        }
        y[i] /= a[i * m + i];
    }
    Some(y)
}
