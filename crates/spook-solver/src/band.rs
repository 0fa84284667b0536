use vsim_math::Real;

use crate::SpookError;

/// Symmetric banded `L D Lᵀ` without pivoting, for the quasi-definite KKT systems of the rope's
/// implicit Newton step: `O(n b^2)` to factor and `O(n b)` to solve, `b` the half bandwidth.
///
/// Row `i` stores columns `i-b ..= i`.
#[derive(Clone, Debug)]
pub(crate) struct BandLdl {
    n: usize,
    b: usize,
    a: Vec<Real>,
    d: Vec<Real>,
    dinv: Vec<Real>,
}

impl BandLdl {
    pub(crate) fn new(n: usize, b: usize) -> Self {
        Self {
            n,
            b,
            a: vec![0.0; n * (b + 1)],
            d: vec![0.0; n],
            dinv: vec![0.0; n],
        }
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        i * (self.b + 1) + (j + self.b - i)
    }

    pub(crate) fn clear(&mut self) {
        self.a.fill(0.0);
    }

    /// Adds `v` to entry `(i, j)` (and by symmetry `(j, i)`); `|i - j| <= b`.
    #[inline]
    pub(crate) fn add(&mut self, i: usize, j: usize, v: Real) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.b);
        let k = self.idx(i, j);
        self.a[k] += v;
    }

    /// Factors in place: `A = L D Lᵀ`.
    ///
    /// Row `i` is the slice `a[i (b+1) ..][..b+1]`; entry `(i, k)` sits at offset `k + b - i`,
    /// so for rows `i` and `j` the shared columns `k` line up as `ri[k + b - i]`, `rj[k + b - j]`.
    pub(crate) fn factor(&mut self) -> Result<(), SpookError> {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        for i in 0..n {
            let lo = i.saturating_sub(b);
            let (head, tail) = self.a.split_at_mut(i * w);
            let ri = &mut tail[..w];
            for j in lo..i {
                let kmin = lo.max(j.saturating_sub(b));
                let rj = &head[j * w..j * w + w];
                let li = &ri[kmin + b - i..j + b - i];
                let lj = &rj[kmin + b - j..b];
                let dk = &self.d[kmin..j];
                let mut s = ri[j + b - i];
                for ((x, y), z) in li.iter().zip(lj).zip(dk) {
                    s -= x * y * z;
                }
                ri[j + b - i] = s * self.dinv[j];
            }
            let li = &ri[lo + b - i..b];
            let mut s = ri[b];
            for (x, z) in li.iter().zip(&self.d[lo..i]) {
                s -= x * x * z;
            }
            if !(s.is_finite() && s != 0.0) {
                return Err(SpookError::NotPositiveDefinite { row: i, pivot: s });
            }
            ri[b] = s;
            self.d[i] = s;
            self.dinv[i] = 1.0 / s;
        }
        Ok(())
    }

    /// Solves `A x = r` in place with the factor.
    pub(crate) fn solve(&self, r: &mut [Real]) {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        for i in 0..n {
            let lo = i.saturating_sub(b);
            let ri = &self.a[i * w..i * w + w];
            let mut s = r[i];
            for (l, x) in ri[lo + b - i..b].iter().zip(&r[lo..i]) {
                s -= l * x;
            }
            r[i] = s;
        }
        for i in 0..n {
            r[i] *= self.dinv[i];
        }
        // L^T: scatter column-wise, row by row from the bottom.
        for i in (0..n).rev() {
            let lo = i.saturating_sub(b);
            let ri = &self.a[i * w..i * w + w];
            let xi = r[i];
            for (l, x) in ri[lo + b - i..b].iter().zip(&mut r[lo..i]) {
                *x -= l * xi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DenseLdl;
    use vsim_math::SplitMix64;

    #[test]
    fn banded_quasi_definite_solve_matches_dense() {
        let mut rng = SplitMix64::new(5);
        let (n, b) = (23, 4);
        let mut dense = vec![0.0; n * n];
        let mut band = BandLdl::new(n, b);
        for i in 0..n {
            // alternate positive and negative diagonal blocks: quasi-definite
            let d = if i % 3 == 2 { -2.0 } else { 4.0 };
            dense[i * n + i] += d;
            band.add(i, i, d);
            for j in i.saturating_sub(b)..i {
                let v = rng.uniform(-0.3, 0.3);
                dense[i * n + j] += v;
                dense[j * n + i] += v;
                band.add(i, j, v);
            }
        }
        let x: Vec<Real> = (0..n).map(|i| (i as Real).sin()).collect();
        let mut r: Vec<Real> = (0..n)
            .map(|i| (0..n).map(|j| dense[i * n + j] * x[j]).sum())
            .collect();
        band.factor().unwrap();
        band.solve(&mut r);
        for i in 0..n {
            assert!((r[i] - x[i]).abs() < 1e-12, "{i}: {} vs {}", r[i], x[i]);
        }
        // DenseLdl refuses the indefinite matrix (it is for SPD Schur complements).
        assert!(DenseLdl::factor(&dense, n).is_err());
    }
}
