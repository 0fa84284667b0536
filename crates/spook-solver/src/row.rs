use vsim_math::{Mat3, Real, Vec3};

use crate::{SpookError, SpookParams};

/// One body's block of a constraint row's Jacobian: `G_kb = [linear; angular]`.
///
/// Particles (3 DOF) use `linear` only; `angular` is there for 6-DOF rigid bodies and is read
/// only when the solve is given angular velocities and inverse inertias (see [`Bodies`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Block {
    /// Body index.
    pub body: u32,
    /// Linear part of the Jacobian block (multiplies the body's velocity).
    pub linear: Vec3,
    /// Angular part (multiplies the body's angular velocity; zero for particles).
    pub angular: Vec3,
}

impl Block {
    /// A linear-only block (a 3-DOF particle).
    #[inline]
    #[must_use]
    pub const fn linear(body: u32, linear: Vec3) -> Self {
        Self {
            body,
            linear,
            angular: Vec3::ZERO,
        }
    }
}

/// One constraint row `k`: its Jacobian over one or two bodies, SPOOK terms, bounds and
/// multiplier.
///
/// The row enters the Schur complement system (docs/physics.md#schur-complement)
///
/// ```text
/// D lambda = q - G M^-1 p,   D = G M^-1 G^T + Sigma,   v = M^-1 (G^T lambda + p)   (3.12)
/// ```
///
/// with `lo <= lambda_k <= hi` (projected Gauss–Seidel: mixed complementarity; equality rows
/// have infinite bounds).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Row {
    /// First body's Jacobian block.
    pub a: Block,
    /// Second body's block, if the row touches two bodies.
    pub b: Option<Block>,
    /// Diagonal compliance term `Sigma_kk = 4 gamma eps / h^2`.
    pub sigma: Real,
    /// Right-hand side `q_k = -a g_k + b G_k v0`.
    pub q: Real,
    /// Lower bound of `lambda_k` (`-inf` for equality rows).
    pub lo: Real,
    /// Upper bound of `lambda_k` (`+inf` for equality rows).
    pub hi: Real,
    /// The multiplier (an impulse): input for warm starting, output of the solve.
    pub lambda: Real,
}

impl Row {
    /// An unbounded (equality) row with zero SPOOK terms and zero multiplier.
    #[must_use]
    pub const fn new(a: Block, b: Option<Block>) -> Self {
        Self {
            a,
            b,
            sigma: 0.0,
            q: 0.0,
            lo: Real::NEG_INFINITY,
            hi: Real::INFINITY,
            lambda: 0.0,
        }
    }

    /// Sets `Sigma` and `q` from SPOOK parameters, the violation `g` and the old constraint
    /// velocity `G v0` (docs/physics.md#spook-parameters).
    #[inline]
    pub fn set_spook(&mut self, p: &SpookParams, g: Real, gv0: Real) {
        self.sigma = p.sigma;
        self.q = p.q(g, gv0);
    }

    /// Whether the row has a finite bound.
    #[inline]
    #[must_use]
    pub fn is_bounded(&self) -> bool {
        self.lo > Real::NEG_INFINITY || self.hi < Real::INFINITY
    }
}

/// The bodies a solve acts on: inverse masses, optional inverse inertias, and velocities.
///
/// `v` holds on entry the unconstrained velocity `M^-1 p = v0 + h M^-1 f` and on return the
/// constrained velocity `M^-1 (G^T lambda + p)` (docs/physics.md#schur-complement). Leave `inv_inertia` and `w`
/// empty for particles; give both (same length as `inv_mass`) for 6-DOF bodies, with the world
/// inverse inertia tensors.
#[derive(Debug)]
pub struct Bodies<'a> {
    /// Inverse masses (0 = pinned / infinite mass).
    pub inv_mass: &'a [Real],
    /// World-frame inverse inertia tensors (empty for particles).
    pub inv_inertia: &'a [Mat3],
    /// Linear velocities.
    pub v: &'a mut [Vec3],
    /// Angular velocities (empty for particles).
    pub w: &'a mut [Vec3],
}

impl Bodies<'_> {
    /// Checks that the slices agree and that every row names an existing body.
    ///
    /// # Errors
    /// [`SpookError::InvalidInput`] on length mismatch or a negative/non-finite inverse mass;
    /// [`SpookError::BodyOutOfRange`] for a row naming a missing body.
    pub fn validate(&self, rows: &[Row]) -> Result<(), SpookError> {
        let n = self.inv_mass.len();
        if self.v.len() != n {
            return Err(SpookError::InvalidInput {
                field: "bodies.v",
                reason: format!("length {} != inv_mass length {n}", self.v.len()),
            });
        }
        if self.inv_inertia.len() != self.w.len() || !(self.w.is_empty() || self.w.len() == n) {
            return Err(SpookError::InvalidInput {
                field: "bodies.w / inv_inertia",
                reason: format!(
                    "lengths {} and {} must both be 0 or {n}",
                    self.w.len(),
                    self.inv_inertia.len()
                ),
            });
        }
        if let Some(i) = self
            .inv_mass
            .iter()
            .position(|m| !(m.is_finite() && *m >= 0.0))
        {
            return Err(SpookError::InvalidInput {
                field: "inverse mass",
                reason: format!("body {i}: {} (must be finite and >= 0)", self.inv_mass[i]),
            });
        }
        check_rows(rows, n)
    }

    #[inline]
    pub(crate) fn angular(&self) -> bool {
        !self.w.is_empty()
    }

    /// `G_kb v_b` for one block.
    #[inline]
    pub(crate) fn block_vel(&self, blk: &Block, ang: bool) -> Real {
        let b = blk.body as usize;
        let mut s = blk.linear.dot(self.v[b]);
        if ang {
            s += blk.angular.dot(self.w[b]);
        }
        s
    }

    /// `G_k v` of one row.
    #[inline]
    pub(crate) fn row_vel(&self, row: &Row, ang: bool) -> Real {
        let mut s = self.block_vel(&row.a, ang);
        if let Some(b) = &row.b {
            s += self.block_vel(b, ang);
        }
        s
    }

    /// `v_b += M_bb^-1 G_kb^T z` for one block.
    #[inline]
    pub(crate) fn apply_block(&mut self, blk: &Block, z: Real, ang: bool) {
        let b = blk.body as usize;
        self.v[b] += blk.linear * (self.inv_mass[b] * z);
        if ang {
            self.w[b] += self.inv_inertia[b] * (blk.angular * z);
        }
    }

    /// `v += M^-1 G_k^T z`.
    #[inline]
    pub(crate) fn apply_row(&mut self, row: &Row, z: Real, ang: bool) {
        self.apply_block(&row.a, z, ang);
        if let Some(b) = &row.b {
            self.apply_block(b, z, ang);
        }
    }
}

/// `G_ka M_b^-1 G_lb^T` for two blocks on the same body.
#[inline]
pub(crate) fn block_coupling(
    x: &Block,
    y: &Block,
    inv_mass: &[Real],
    inv_inertia: &[Mat3],
) -> Real {
    let b = x.body as usize;
    let mut s = inv_mass[b] * x.linear.dot(y.linear);
    if !inv_inertia.is_empty() {
        s += x.angular.dot(inv_inertia[b] * y.angular);
    }
    s
}

/// Diagonal `D_kk = sum_b G_kb M_bb^-1 G_kb^T + Sigma_kk` (docs/physics.md#gauss-seidel; the report's listing, line 4).
#[inline]
pub(crate) fn row_diag(row: &Row, inv_mass: &[Real], inv_inertia: &[Mat3]) -> Real {
    let mut d = row.sigma + block_coupling(&row.a, &row.a, inv_mass, inv_inertia);
    if let Some(b) = &row.b {
        d += block_coupling(b, b, inv_mass, inv_inertia);
        if b.body == row.a.body {
            d += 2.0 * block_coupling(&row.a, b, inv_mass, inv_inertia);
        }
    }
    d
}

pub(crate) fn check_rows(rows: &[Row], n: usize) -> Result<(), SpookError> {
    for (k, r) in rows.iter().enumerate() {
        for blk in std::iter::once(&r.a).chain(r.b.iter()) {
            if blk.body as usize >= n {
                return Err(SpookError::BodyOutOfRange {
                    row: k,
                    body: blk.body as usize,
                    bodies: n,
                });
            }
        }
        if r.lo.is_nan() || r.hi.is_nan() || r.lo > r.hi {
            return Err(SpookError::InvalidInput {
                field: "row bounds",
                reason: format!("row {k}: [{}, {}]", r.lo, r.hi),
            });
        }
    }
    Ok(())
}
