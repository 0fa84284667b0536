use vsim_math::{Mat3, Real};

use crate::row::{block_coupling, row_diag};
use crate::{Row, SpookError};

/// The dense Schur complement `D = G M^-1 G^T + Sigma` (docs/physics.md#schur-complement), row-major `n x n`,
/// for reference solves and tests. `inv_inertia` may be empty (particles).
#[must_use]
pub fn schur_matrix(rows: &[Row], inv_mass: &[Real], inv_inertia: &[Mat3]) -> Vec<Real> {
    let n = rows.len();
    let mut d = vec![0.0; n * n];
    for k in 0..n {
        d[k * n + k] = row_diag(&rows[k], inv_mass, inv_inertia);
        for l in 0..k {
            let mut s = 0.0;
            for x in std::iter::once(&rows[k].a).chain(rows[k].b.iter()) {
                for y in std::iter::once(&rows[l].a).chain(rows[l].b.iter()) {
                    if x.body == y.body {
                        s += block_coupling(x, y, inv_mass, inv_inertia);
                    }
                }
            }
            d[k * n + l] = s;
            d[l * n + k] = s;
        }
    }
    d
}

/// Dense `L D L^T` factorisation of a symmetric positive definite matrix (no pivoting: the
/// Schur complement is SPD when every row touches a body of finite mass or has `Sigma > 0`).
///
/// `A = L diag(d) L^T`, `L` unit lower triangular; `O(n^3)` to factor, `O(n^2)` to solve. The
/// reference the O(n) tree solver and Gauss–Seidel are tested against.
#[derive(Clone, Debug)]
pub struct DenseLdl {
    n: usize,
    /// Row-major; strictly lower part holds `L`, diagonal holds `d`.
    f: Vec<Real>,
}

impl DenseLdl {
    /// Factors the row-major `n x n` matrix `a`.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] when `a.len() != n*n`; [`SpookError::NotPositiveDefinite`] when
    /// a pivot is not positive and finite.
    pub fn factor(a: &[Real], n: usize) -> Result<Self, SpookError> {
        if a.len() != n * n {
            return Err(SpookError::InvalidInput {
                field: "dense matrix",
                reason: format!("length {} != {n}^2", a.len()),
            });
        }
        let mut f = a.to_vec();
        for j in 0..n {
            let mut dj = f[j * n + j];
            for k in 0..j {
                dj -= f[j * n + k] * f[j * n + k] * f[k * n + k];
            }
            if !(dj.is_finite() && dj > 0.0) {
                return Err(SpookError::NotPositiveDefinite { row: j, pivot: dj });
            }
            f[j * n + j] = dj;
            for i in j + 1..n {
                let mut s = f[i * n + j];
                for k in 0..j {
                    s -= f[i * n + k] * f[j * n + k] * f[k * n + k];
                }
                f[i * n + j] = s / dj;
            }
        }
        Ok(Self { n, f })
    }

    /// Solves `A x = b` in place.
    ///
    /// # Panics
    /// When `b.len()` differs from the factored size.
    pub fn solve(&self, b: &mut [Real]) {
        let n = self.n;
        assert_eq!(b.len(), n, "DenseLdl::solve: right-hand side length");
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= self.f[i * n + k] * b[k];
            }
            b[i] = s;
        }
        for i in 0..n {
            b[i] /= self.f[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in i + 1..n {
                s -= self.f[k * n + i] * b[k];
            }
            b[i] = s;
        }
    }
}
