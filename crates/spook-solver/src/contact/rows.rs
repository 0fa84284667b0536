//! Contact rows in structure-of-arrays and the bodies they act on.

use vsim_math::{Real, Vec3};

use crate::SpookParams;

/// The bodies a contact solve reads and writes: one compact array per quantity ("solver
/// bodies"). A body with inverse mass 0 (and inverse inertia 0) is static: it never moves and
/// does not join islands.
///
/// `omega` and `inv_inertia` are empty for bodies without rotation; otherwise both have the
/// length of `v`. The inverse inertia is a scalar (isotropic bodies: spheres, `I = 2/5 m r²`).
#[derive(Debug)]
pub struct ContactBodies<'a> {
    /// Linear velocities: `M⁻¹ p` on entry (plus warm-start impulses once applied), the
    /// constrained velocity on return.
    pub v: &'a mut [Vec3],
    /// Inverse masses.
    pub inv_mass: &'a [Real],
    /// Angular velocities (empty without rotation).
    pub omega: &'a mut [Vec3],
    /// Scalar inverse inertias (empty without rotation).
    pub inv_inertia: &'a [Real],
}

impl ContactBodies<'_> {
    /// Whether the bodies rotate.
    #[inline]
    #[must_use]
    pub fn rotates(&self) -> bool {
        !self.omega.is_empty()
    }
}

/// One contact as the narrow phase describes it (input of [`ContactRows::push`]).
///
/// The normal `n` points from body `a` to body `b`; the contact point lies at `+r_a n` from
/// `a`'s centre and at `-r_b n` from `b`'s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactRow {
    /// First body (may be static).
    pub a: u32,
    /// Second body.
    pub b: u32,
    /// Unit normal from `a` to `b`.
    pub n: Vec3,
    /// Lever of `a` along `+n` \[m\].
    pub ra: Real,
    /// Lever of `b` along `-n` \[m\].
    pub rb: Real,
    /// Right-hand side `q` of the normal row (see [`contact_rhs`]).
    pub q: Real,
    /// Compliance term `Sigma` of the normal row.
    pub sigma: Real,
    /// Coulomb friction coefficient (0 = frictionless, no friction block).
    pub mu: Real,
    /// Restitution target `G v = bounce` of the normal row, if restitution applies: the
    /// restitution sweeps after the main solve drive the rows that carry an impulse toward it.
    /// A caller may also put the target in `q` (as `vsim-rigid` does for its impacts), and
    /// then gives the same value here: the sweeps polish what the main solve met.
    pub bounce: Option<Real>,
    /// Warm-start normal impulse.
    pub lambda_n: Real,
    /// Warm-start friction impulse (in the tangent plane).
    pub lambda_t: Vec3,
}

/// The normal row's right-hand side: a touching or penetrating contact (`gap <= 0`) gets
/// SPOOK's `q = -a gap + b G v0`; a speculative one (`gap > 0`) gets `q = -gap / h`, so the
/// gap may close within the step but not more.
#[inline]
#[must_use]
pub fn contact_rhs(p: &SpookParams, h: Real, gap: Real, vn0: Real) -> Real {
    if gap > 0.0 { -gap / h } else { p.q(gap, vn0) }
}

/// Contact rows, structure-of-arrays: for contact `k` a **normal row** (bounded,
/// `lambda_n >= 0`)
///
/// ```text
/// G_n v = n·(v_b - v_a)         (the angular part of a sphere's normal row is zero: r n × n = 0)
/// G_n v + Sigma lambda_n = q
/// ```
///
/// and a **friction block** bounded by the normal row's multiplier, the Coulomb disc
///
/// ```text
/// u   = v_b + w_b × (-r_b n) - v_a - w_a × (r_a n),    u_t = u - (u·n) n
/// u_t = 0   with   |lambda_t| <= mu lambda_n
/// ```
///
/// whose effective mass `K_t = w_a + w_b + r_a²/I_a + r_b²/I_b` is the same along every tangent
/// for isotropic bodies, so the two tangent rows decouple.
///
/// The arrays the sweeps read are prepared once per solve by [`ContactRows::prepare`]
/// (inverse masses copied next to the row, `1/D_kk`, `1/K_t`), as in Box2D v3's
/// `contact_solver.c`: a sweep touches only these arrays and the body velocities.
#[derive(Clone, Debug, Default)]
pub struct ContactRows {
    /// First bodies.
    pub a: Vec<u32>,
    /// Second bodies.
    pub b: Vec<u32>,
    /// Normals.
    pub n: Vec<Vec3>,
    /// Levers.
    pub ra: Vec<Real>,
    /// Levers.
    pub rb: Vec<Real>,
    /// Normal-row targets.
    pub q: Vec<Real>,
    /// Normal-row compliance.
    pub sigma: Vec<Real>,
    /// Friction coefficients.
    pub mu: Vec<Real>,
    /// Restitution targets (`NaN` = none).
    pub bounce: Vec<Real>,
    /// Normal impulses `lambda_n >= 0` \[N s\].
    pub lambda_n: Vec<Real>,
    /// Friction impulses, `|lambda_t| <= mu lambda_n`.
    pub lambda_t: Vec<Vec3>,
    // Prepared by `prepare`.
    /// Inverse masses of `a` and `b`.
    pub(crate) wa: Vec<Real>,
    pub(crate) wb: Vec<Real>,
    /// `r_a² / I_a`, `r_b² / I_b` (rotation only), and the inverse inertias.
    pub(crate) ia: Vec<Real>,
    pub(crate) ib: Vec<Real>,
    /// `1 / D_kk`, `D_kk = w_a + w_b + Sigma`.
    pub(crate) inv_dn: Vec<Real>,
    /// `1 / K_t`.
    pub(crate) inv_kt: Vec<Real>,
}

impl ContactRows {
    /// Room for `cap` contacts.
    #[must_use]
    pub fn with_capacity(cap: usize) -> Self {
        let mut s = Self::default();
        s.reserve(cap);
        s
    }

    fn reserve(&mut self, cap: usize) {
        self.a.reserve(cap);
        self.b.reserve(cap);
        self.n.reserve(cap);
        self.ra.reserve(cap);
        self.rb.reserve(cap);
        self.q.reserve(cap);
        self.sigma.reserve(cap);
        self.mu.reserve(cap);
        self.bounce.reserve(cap);
        self.lambda_n.reserve(cap);
        self.lambda_t.reserve(cap);
        self.wa.reserve(cap);
        self.wb.reserve(cap);
        self.ia.reserve(cap);
        self.ib.reserve(cap);
        self.inv_dn.reserve(cap);
        self.inv_kt.reserve(cap);
    }

    /// Number of contacts.
    #[must_use]
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// `true` when there is no contact.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Removes every contact (capacity kept).
    pub fn clear(&mut self) {
        self.a.clear();
        self.b.clear();
        self.n.clear();
        self.ra.clear();
        self.rb.clear();
        self.q.clear();
        self.sigma.clear();
        self.mu.clear();
        self.bounce.clear();
        self.lambda_n.clear();
        self.lambda_t.clear();
    }

    /// Appends a contact.
    pub fn push(&mut self, c: &ContactRow) {
        self.a.push(c.a);
        self.b.push(c.b);
        self.n.push(c.n);
        self.ra.push(c.ra);
        self.rb.push(c.rb);
        self.q.push(c.q);
        self.sigma.push(c.sigma);
        // Mutant `friction_mu_halved`: the Coulomb bound `mu/2 lambda_n` (the cone's size wrong,
        // its shape right).
        #[cfg(feature = "mutation")]
        let c = &ContactRow {
            mu: if vsim_math::mutation::is("friction_mu_halved") {
                0.5 * c.mu
            } else {
                c.mu
            },
            ..*c
        };
        self.mu.push(c.mu);
        self.bounce.push(c.bounce.unwrap_or(Real::NAN));
        self.lambda_n.push(c.lambda_n);
        self.lambda_t.push(c.lambda_t);
    }

    /// Copies the inverse masses next to each row, computes `1/D_kk` and `1/K_t`, and projects
    /// each friction impulse onto its tangent plane.
    pub fn prepare(&mut self, bodies: &ContactBodies<'_>) {
        let m = self.len();
        let rot = bodies.rotates();
        for buf in [
            &mut self.wa,
            &mut self.wb,
            &mut self.ia,
            &mut self.ib,
            &mut self.inv_dn,
            &mut self.inv_kt,
        ] {
            buf.clear();
            buf.resize(m, 0.0);
        }
        for k in 0..m {
            // A friction impulse acts in the tangent plane: a warm start from a normal that
            // has since turned keeps only its tangential part.
            let n = self.n[k];
            let lt = self.lambda_t[k];
            self.lambda_t[k] = lt - n * n.dot(lt);
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let (wa, wb) = (bodies.inv_mass[a], bodies.inv_mass[b]);
            self.wa[k] = wa;
            self.wb[k] = wb;
            let dn = wa + wb + self.sigma[k];
            self.inv_dn[k] = 1.0 / dn;
            let mut kt = wa + wb;
            if rot {
                self.ia[k] = bodies.inv_inertia[a];
                self.ib[k] = bodies.inv_inertia[b];
                kt += self.ra[k] * self.ra[k] * self.ia[k] + self.rb[k] * self.rb[k] * self.ib[k];
            }
            // One division when the two are equal (no rotation, no compliance): same bits.
            self.inv_kt[k] = if kt == dn { self.inv_dn[k] } else { 1.0 / kt };
        }
    }
}
