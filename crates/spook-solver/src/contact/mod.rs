//! Contact constraints: normal rows bounded below, friction discs bounded by their normal
//! row's multiplier, solved per island by projected Gauss–Seidel or exactly.
//!
//! # The interface
//!
//! A caller (the rigid spheres of `vsim-rigid`, any other contact system) fills
//! [`ContactRows`] with one [`ContactRow`] per contact, in a deterministic order, with the
//! warm-start impulses of the same contacts at the previous step, and calls
//! [`ContactSolver::solve`] with its [`ContactBodies`] holding `M⁻¹ p` (velocities after the
//! external impulse). On return the velocities are `M⁻¹ (Gᵀ lambda + p)` and the rows hold the
//! new impulses (to store for the next warm start).
//!
//! # One solve
//!
//! 1. [`ContactRows::prepare`]: inverse masses next to the rows, `1/D_kk`, `1/K_t` (once).
//! 2. Warm start: the given impulses, clamped to their bounds, are applied (else zeroed).
//! 3. Islands (union–find over dynamic bodies) and, per island, the method
//!    ([`ContactMethod`]; `Auto` by [`AutoRule`]).
//! 4. **Direct islands** (the split solver of AGX Dynamics): the normal rows' Schur complement
//!    `D = G M⁻¹ Gᵀ + Sigma` in sparse `L D Lᵀ` with a minimum-degree ordering, the symbolic
//!    analysis reused while the island's rows are the same pairs; `lambda_n >= 0` by an active
//!    set; then `iterations` projected Gauss–Seidel sweeps of the friction discs around those
//!    fixed normals; then the normals again with the same factor (new right-hand side), and
//!    the friction impulses clamped to the new discs. Dependent rows (a singular `D`) are
//!    handled by the factorisation's pivot threshold ([`PIVOT_TOL`]); an island that does
//!    not settle at the compliance floor is solved by continuation in the floor
//!    (`CONTINUATION`), then, if still unsettled, handed to Gauss–Seidel.
//! 5. **Gauss–Seidel islands**: `iterations` projected sweeps over their rows, normals and
//!    friction together (docs/physics.md#gauss-seidel), with the residual of the last sweep, by the coloured
//!    block kernel (`kernel.rs`): solver bodies in one compact array, the rows in
//!    structure-of-arrays blocks of 4 with their coefficients prepared once, Box2D v3's graph
//!    colouring into batches of rows that share no dynamic body, swept colour by colour (on
//!    threads with the `parallel` feature, the same bits). [`ContactSolver::set_row_order`]
//!    keeps the per-row reference kernel in row order instead.
//! 6. Restitution sweeps toward `G v = bounce` on the rows that have a target.

mod direct;
mod island;
mod kernel;
mod pgs;
mod primal;
mod rows;
mod sparse;

pub use island::IslandInfo;
pub use rows::{ContactBodies, ContactRow, ContactRows, contact_rhs};
pub use sparse::{PIVOT_TOL, SparseLdl, SymCsc};

use vsim_math::Real;

use direct::{Attempt, DirectScratch, IslandFactor};
use island::Islands;
use primal::{PrimalFactor, PrimalScratch};

/// The slot of [`SolverMemory::floored`] that names the chain islands' shared factor.
const CHAIN_SLOT: u32 = u32::MAX;

/// Projected-Newton rounds of the exact (unfloored) attempt before the compliance floor is tried.
const EXACT_ROUNDS: u32 = 16;

/// Compliance floors of the continuation of a floored island whose solve did not settle
/// (relative, like [`ContactSettings::sigma_floor`]), largest first. Measured on the first
/// step of the 20-layer plane pyramid with a 1000× top (592 rows; issue 11): at the floor
/// 1e-8 alone projected Newton had not settled after 563 rounds; from 1e-2 down by factors of
/// 100 the four solves took 44, 6, 1 and 1 rounds (by factors of 10: 44, 9, 6, 2, 1, 1, 1).
const CONTINUATION: [Real; 3] = [1e-2, 1e-4, 1e-6];

/// How an island's normal rows are solved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ContactMethod {
    /// Per island by [`AutoRule`].
    #[default]
    Auto,
    /// Projected Gauss–Seidel on every island.
    Pgs,
    /// Projected Gauss–Seidel, except chain islands (exact, as `Direct`).
    PgsDirectChains,
    /// Sparse `L D Lᵀ` with an active set on every island, friction by PGS around it.
    Direct,
}

/// The rule of [`ContactMethod::Auto`], a cost model per island (docs/physics.md#auto-cost-model).
///
/// An island in an impact (a row with a restitution target) keeps projected Gauss–Seidel
/// (measured on the elastic 1000-sphere gas: sequential impulses keep `|KE - KE0| / KE0` at
/// 0.99e-3 over 1000 steps, the exact normal solve followed by the restitution sweeps at
/// 1.2e-3). A chain (its `D` is tridiagonal: exact in O(n)) and an island of at most
/// `small_rows` rows are solved directly. Any other island is priced both ways, in row-sweeps
/// (one Gauss–Seidel update of one contact row), from counted work ([`AutoPrice`]):
///
/// ```text
/// S_need   = sweeps_per_ratio (mu_c + 1)          sweeps Gauss–Seidel needs to be exact
/// W_pgs    = S_need rows                          (mu_c: IslandInfo::contact_mass_ratio)
/// W_direct = [friction] iterations rows + (F + 4 nnz(L)) / flops_per_row_sweep
/// ```
///
/// with `F = sum_i nnz(L(:, i))²` the multiply–adds of one numeric factorisation and
/// `nnz(L)` the factor's entries (one factorisation and one solve per step in steady state;
/// the friction sweeps of a direct island are the same as a Gauss–Seidel island's). `F` and
/// `nnz(L)` are the counted ones of the cached analysis when the island's contact pattern is
/// the cached one, else estimated from the entries `d` of `D`: `F ≈ d² rows^(-2/3)` (fitted
/// on five islands: the plane pyramids of 10, 20, 50 layers, the 5-layer square pyramid, the
/// settled 1k pit's island; counted `F` / estimate 0.24–1.6) and `nnz(L) <= sqrt(F rows)`
/// (Cauchy–Schwarz). The island is solved directly when Gauss–Seidel's budget is short of
/// exact (`S_need > iterations`) and the direct solve costs less than making Gauss–Seidel
/// exact (`W_direct < W_pgs`). Everything else keeps Gauss–Seidel at `iterations` sweeps:
/// nearly uniform islands (exact enough at the budget), and big islands whose direct price
/// is higher than Gauss–Seidel's converged one (the 1k pit's, mass ratio 27: `W_direct`
/// about 2.4 times `W_pgs`), where Gauss–Seidel at its budget is the measured better
/// compromise (the rotating 300-sphere pit of mass ratio 27, ~880 rows: direct 30.5 ms per
/// step against 4.7 ms for 20-sweep Gauss–Seidel, p99 penetration 0.29 % against 0.019 % of
/// the smallest radius). The symbolic analysis of a new pattern is not priced: it is
/// amortised over the steps the pattern lasts.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AutoRule {
    /// Islands with at most this many rows are solved directly. Default 0 (off: measured on
    /// the 1k pit, 5th second, solving its small light islands exactly at 16 rows raised the
    /// p99 penetration from 0.085 % to 0.165 % of the smallest radius).
    pub small_rows: usize,
    /// Warm Gauss–Seidel sweeps needed per unit of `contact mass ratio + 1`. Default 2
    /// (fitted: the 3-2-1 pyramid needs 64 warm sweeps to hold at a 30× top, more than 2048
    /// at 1000×; a heavy body of mass ratio `mu` on a light one on the floor is a 2×2 `D`
    /// whose Gauss–Seidel contraction per sweep is `mu / (mu + 1)`, about `mu + 1` sweeps
    /// per factor `e`).
    pub sweeps_per_ratio: Real,
    /// Factorisation multiply–adds that cost as much as one row-sweep. Default 10 (measured
    /// in one run on the loaded 2-core machine: a row-sweep 9.4–48 ns, frictionless to
    /// frictional; one multiply–add of the numeric factorisation 0.8–3.6 ns, over the plane
    /// pyramids, the square pyramid and the 1k pit).
    pub flops_per_row_sweep: Real,
}

impl Default for AutoRule {
    fn default() -> Self {
        Self {
            small_rows: 0,
            sweeps_per_ratio: 2.0,
            flops_per_row_sweep: 10.0,
        }
    }
}

/// The two prices of one island ([`AutoRule::price`]), in row-sweeps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AutoPrice {
    /// Sweeps Gauss–Seidel needs to be exact on the island.
    pub pgs_sweeps_needed: Real,
    /// `pgs_sweeps_needed rows`.
    pub pgs_work: Real,
    /// Friction sweeps, one factorisation and one solve.
    pub direct_work: Real,
    /// `F` (multiply–adds of one factorisation) priced: counted or estimated.
    pub factor_flops: Real,
    /// Whether `factor_flops` is the counted one of a cached analysis.
    pub counted: bool,
}

/// What [`AutoRule::choose`] decided for an island, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoChoice {
    /// In an impact: Gauss–Seidel.
    Bouncing,
    /// A chain: direct.
    Chain,
    /// At most `small_rows` rows: direct.
    Small,
    /// Gauss–Seidel is exact at its budget.
    PgsExact,
    /// Gauss–Seidel is short of exact and the direct solve is the cheaper exact one.
    PricedDirect,
    /// Gauss–Seidel is short of exact and the direct solve costs more than Gauss–Seidel
    /// converged: Gauss–Seidel at its budget.
    PricedPgs,
}

impl AutoChoice {
    /// Whether the island is solved directly.
    #[must_use]
    pub fn direct(self) -> bool {
        matches!(self, Self::Chain | Self::Small | Self::PricedDirect)
    }
}

impl AutoRule {
    /// The prices of `info`'s island at `iterations` sweeps (`friction`: some row has
    /// `mu > 0`), with the counted `(F, nnz(L))` of its cached analysis if any.
    #[must_use]
    pub fn price(
        &self,
        info: &IslandInfo,
        iterations: u32,
        friction: bool,
        counted: Option<(usize, usize)>,
    ) -> AutoPrice {
        let rows = info.rows as Real;
        let need = self.sweeps_per_ratio * (info.contact_mass_ratio + 1.0);
        let (f, nnz_l) = match counted {
            Some((f, l)) => (f as Real, l as Real),
            None => {
                let d = info.d_entries as Real;
                let f = d * d * rows.max(1.0).powf(-2.0 / 3.0);
                (f, (f * rows).sqrt())
            }
        };
        let sweeps = if friction {
            Real::from(iterations)
        } else {
            0.0
        };
        AutoPrice {
            pgs_sweeps_needed: need,
            pgs_work: need * rows,
            direct_work: sweeps * rows + (f + 4.0 * nnz_l) / self.flops_per_row_sweep,
            factor_flops: f,
            counted: counted.is_some(),
        }
    }

    /// The choice for `info`'s island (see [`AutoRule`]).
    #[must_use]
    pub fn choose(
        &self,
        info: &IslandInfo,
        iterations: u32,
        friction: bool,
        counted: Option<(usize, usize)>,
    ) -> AutoChoice {
        if info.bouncing {
            return AutoChoice::Bouncing;
        }
        if info.chain {
            return AutoChoice::Chain;
        }
        if info.rows <= self.small_rows {
            return AutoChoice::Small;
        }
        let p = self.price(info, iterations, friction, counted);
        if p.pgs_sweeps_needed <= Real::from(iterations) {
            AutoChoice::PgsExact
        } else if p.direct_work < p.pgs_work {
            AutoChoice::PricedDirect
        } else {
            AutoChoice::PricedPgs
        }
    }
}

/// Settings of a contact solve.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactSettings {
    /// Method per island.
    pub method: ContactMethod,
    /// The rule of `Auto`.
    pub auto: AutoRule,
    /// Projected Gauss–Seidel sweeps (Gauss–Seidel islands: normals and friction; direct
    /// islands: friction only).
    pub iterations: u32,
    /// Start from the rows' given impulses (else from 0).
    pub warm_start: bool,
    /// Restitution sweeps.
    pub restitution_iterations: u32,
    /// Compliance floor of the direct solve, relative to each row's own scale: an island
    /// whose exact solve (no floor) has not settled within 16 projected-Newton rounds or met a
    /// dependent row is solved again with every normal row's `Sigma` at least
    /// `sigma_floor (w_a + w_b)`, and keeps the floor while its contact pattern is unchanged.
    /// The floor bounds the condition number of `D` by `~ 1/sigma_floor`, so redundant
    /// contacts (a square packing, a sphere squeezed between many) give bounded multipliers
    /// and the active set settles; the price is a relative softening of those islands' normal
    /// rows by `sigma_floor`. Default `1e-8` (measured: without it the 5-layer pyramid's
    /// active set stalls; at 1e-6 the 3-2-1 pyramid with a 10^4 top is softened out of its
    /// basin of stability, about 4e-5 m wide, and collapses).
    pub sigma_floor: Real,
    /// Largest number of projected-Newton rounds (each one solve, with a numeric factorisation when
    /// the active set changed) per normal solve of a direct island; an island that has not
    /// settled by then keeps its feasible multipliers and gets `iterations` Gauss–Seidel
    /// sweeps. Default 64.
    pub max_rounds: u32,
    /// Friction of the direct islands (bodies without rotation; experimental, off by default):
    /// with `n > 0`, normals and friction together by the primal Newton method in body space
    /// (`contact/primal.rs`: `n` passes, each with the Coulomb bounds `mu lambda_n` of the
    /// previous one, friction as a box aligned with last step's friction; the impulses are
    /// then clamped to the discs); an island whose Newton rounds run out (`max_rounds` per
    /// pass) is restored and solved by the split method. With 0 (default), `iterations`
    /// Gauss–Seidel sweeps of the friction discs around the exact normals, then one normal
    /// solve.
    ///
    /// Measured (issue 11) on the first step of a 1000x sphere on the settled 1000-sphere pit
    /// at mu = 1, whose configuration can carry it at rest (one island of 985 bodies, 2 448
    /// rows; body-space `H` of 2 955 unknowns, `L` with 91 300 nonzeros, ~60 ms per round on
    /// the loaded 2-core machine): the first pass (friction bounds from the warm start)
    /// settles in 23 Newton rounds, the second (bounds from those normals) needed ~1 900
    /// rounds, the third more than 1 300: semismooth Newton with `1/Sigma` ~1e8 times the
    /// mass changes the regime of about one row per round, like an active-set method, so the
    /// default 64 rounds fall back. The earlier row-space attempts: alternating exact
    /// friction-only and normal-only solves moved the heavy sphere's velocity only from
    /// -0.1630 to -0.1546 m/s in 16 alternations (free fall -0.1635); the joint row-space
    /// solve of its ~7 800 rows did not finish a step within 10 minutes. Block principal
    /// pivoting, a proximal point softening, projected Newton on the dual and a smoothing
    /// Newton method with continuation each settle that island's normals alone in 8–42
    /// rounds and none converges with friction (figures in `contact/primal.rs`).
    pub friction_passes: u32,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self {
            method: ContactMethod::Auto,
            auto: AutoRule::default(),
            iterations: 20,
            warm_start: true,
            restitution_iterations: 4,
            sigma_floor: 1e-8,
            max_rounds: 64,
            friction_passes: 0,
        }
    }
}

/// What a contact solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactStats {
    /// Islands.
    pub islands: usize,
    /// Islands solved directly, and their rows.
    pub direct_islands: usize,
    /// Rows of the direct islands.
    pub direct_rows: usize,
    /// Rows of the Gauss–Seidel islands.
    pub pgs_rows: usize,
    /// Symbolic analyses run (an island whose pattern changed, or a new one).
    pub analyses: usize,
    /// Numeric factorisations (at most one per projected-Newton round) over all direct islands.
    pub factorisations: usize,
    /// Projected-Newton rounds over all direct islands and normal solves (each one solve with
    /// a factor; a round whose free set is the factored one costs no factorisation).
    pub rounds: usize,
    /// Most rounds one normal solve of one island took.
    pub max_island_rounds: u32,
    /// Direct islands whose active set did not settle within `max_rounds` and were handed
    /// to Gauss–Seidel.
    pub fallbacks: usize,
    /// Floored direct islands whose solve did not settle at `sigma_floor` and were solved
    /// again by continuation in the floor (1e-2, 1e-4, 1e-6, then `sigma_floor`, each from
    /// the one before); their rounds are counted in `rounds`.
    pub continued: usize,
    /// Rows found dependent by the factorisations (pivot threshold).
    pub dependent_rows: usize,
    /// Nonzeros of the direct islands' factors `L`.
    pub factor_nnz: usize,
    /// Direct islands given to the joint (normals and friction) primal Newton solve.
    pub primal_islands: usize,
    /// Primal islands whose Newton rounds ran out in some pass: each was restored to its
    /// entry state and solved by the split method instead (exact normals, Gauss–Seidel
    /// friction).
    pub primal_unconverged: usize,
    /// Primal islands whose Coulomb bounds `mu lambda_n` had not reached their fixed point
    /// when the passes ran out (the impulses are feasible for the last bounds).
    pub primal_open_bounds: usize,
    /// Gauss–Seidel sweeps run over the rows (`iterations` when any row was swept: the
    /// Gauss–Seidel islands' sweeps and the direct islands' friction sweeps, else 0).
    pub sweeps: u32,
    /// `sqrt(sum (D_kk dlambda_n)^2)` of the last normal sweep of the Gauss–Seidel islands.
    pub residual: Real,
    /// What `Auto` chose ([`AutoChoice`]; all 0 under another method): chain islands solved
    /// directly.
    pub auto_chains: usize,
    /// `Auto`: islands solved directly by price (Gauss–Seidel short of exact, direct cheaper),
    /// small islands included.
    pub auto_priced_direct: usize,
    /// `Auto`: islands kept on Gauss–Seidel although short of exact (direct priced higher).
    pub auto_priced_pgs: usize,
    /// `Auto`: islands on Gauss–Seidel because it is exact at its budget, or in an impact.
    pub auto_pgs_exact: usize,
}

/// What a [`ContactSolver`] carries from one solve to the next that changes results: the
/// direct islands that needed the compliance floor keep it while their row pattern stays
/// ([`ContactSolver::memory`], [`ContactSolver::restore_memory`]; the cached analyses and
/// factors themselves are rebuilt bit-identically from the pattern).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverMemory {
    /// `(direct island slot, its rows' (a, b) pattern)` of each floored island; the slot
    /// `u32::MAX` is the factor shared by the chain islands.
    pub floored: Vec<(u32, Vec<[u32; 2]>)>,
}

/// The contact solver: its scratch and the cached factorisations, reused from solve to solve
/// (no allocation in steady state: buffers only grow).
#[derive(Clone, Debug, Default)]
pub struct ContactSolver {
    islands: Islands,
    factors: Vec<IslandFactor>,
    /// The factor every chain island is solved with (its pattern re-analysed when the chain
    /// differs from the last one solved: O(n) on a chain).
    chain: IslandFactor,
    chain_primal: PrimalFactor,
    primal_factors: Vec<PrimalFactor>,
    scratch: DirectScratch,
    primal_scratch: PrimalScratch,
    pgs_idx: Vec<u32>,
    direct_of_island: Vec<bool>,
    kernel: kernel::Kernel,
    row_order: bool,
}

impl ContactSolver {
    /// A solver with empty buffers.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Room for solves of up to `rows` rows over `bodies` bodies (statics included) by
    /// `method`, so that such a solve allocates nothing in its islands (not built by
    /// [`ContactMethod::Pgs`]), its Gauss–Seidel index and the coloured kernel (`rotation`:
    /// the kernel's rotation terms too). Bounded by the sizes, not by the contact graph: what
    /// stays unbounded is a directly solved island's analysis (its factor's fill depends on
    /// the island's pattern; it is made at the first solve of a pattern, counted in
    /// [`ContactStats::analyses`], and reused while the pattern stays) and a kernel load whose
    /// rows overflow the 32 colours (one row a block).
    pub fn reserve(&mut self, rows: usize, bodies: usize, method: ContactMethod, rotation: bool) {
        if method != ContactMethod::Pgs {
            self.islands.reserve(rows, bodies);
            self.direct_of_island.reserve(rows);
            // The shared scratch of the direct solve and the one factor every chain island
            // uses (a chain of `n` dynamic bodies has at most `n + 1` rows, each coupled with
            // at most two others): no solve allocates for a new chain island.
            let chain_rows = (bodies + 1).min(rows);
            self.scratch.reserve(bodies, chain_rows);
            self.chain.reserve_chain(chain_rows);
        }
        self.pgs_idx.reserve(rows);
        self.kernel.reserve(rows, bodies, rotation);
    }

    /// What the next solve inherits from the previous ones (see [`SolverMemory`]).
    #[must_use]
    pub fn memory(&self) -> SolverMemory {
        SolverMemory {
            floored: (0u32..)
                .zip(&self.factors)
                .chain(std::iter::once((CHAIN_SLOT, &self.chain)))
                .filter(|(_, f)| f.floored)
                .map(|(slot, f)| (slot, f.pattern().to_vec()))
                .collect(),
        }
    }

    /// Sets what the next solve inherits to `m` (from [`ContactSolver::memory`] of a solver
    /// of the same rows): a solver restored so solves bit-identically to the saved one. The
    /// cached factors are dropped; each is analysed again at its next solve.
    pub fn restore_memory(&mut self, m: &SolverMemory) {
        self.factors.clear();
        self.chain.reset(None);
        for (slot, pattern) in &m.floored {
            if *slot == CHAIN_SLOT {
                self.chain.reset(Some(pattern));
                continue;
            }
            let slot = *slot as usize;
            if self.factors.len() <= slot {
                self.factors.resize_with(slot + 1, IslandFactor::default);
            }
            self.factors[slot] = IslandFactor::restored(pattern);
        }
    }

    /// With `true`, the Gauss–Seidel islands are swept in row order, one row at a time on the
    /// caller's arrays (the per-row reference kernel, also used for the direct islands'
    /// friction sweeps) instead of the coloured block kernel (the default, `false`). Same
    /// method, another Gauss–Seidel order: results differ by the order's effect.
    pub fn set_row_order(&mut self, on: bool) {
        self.row_order = on;
    }

    /// With `true`, the coloured kernel solves the rows of a block one after the other
    /// instead of lane-parallel (default `false`); the same bits either way (for benchmarks).
    pub fn set_one_row_at_a_time(&mut self, on: bool) {
        self.kernel.one_row_at_a_time = on;
    }

    /// With `true`, the coloured kernel colours every solve afresh instead of reusing the
    /// last solve's colouring when its rows join the same body pairs in the same order
    /// (default `false`); the same bits either way (for benchmarks).
    pub fn set_fresh_colours(&mut self, on: bool) {
        self.kernel.fresh_colours = on;
    }

    /// Threads (feature `parallel`): with `true` the coloured kernel runs each colour's
    /// blocks on rayon's current pool (the global one, or the one a caller `install`s) when
    /// the Gauss–Seidel rows fill at least 512 blocks of 4 and the pool has more than one
    /// thread. The results are bit-identical at every thread count (a colour's rows share no
    /// dynamic body; the split into tasks of 64 blocks is fixed). Off by default.
    #[cfg(feature = "parallel")]
    pub fn set_parallel(&mut self, on: bool) {
        self.kernel.parallel = on;
    }

    /// The matrix `D` of the normal rows of the `slot`-th directly solved island that is not a
    /// chain of the last solve (in the island's row order), as the direct solve analysed and factored it; `None`
    /// past the last direct island. For benchmarks of the factorisation's parts.
    #[must_use]
    pub fn direct_matrix(&self, slot: usize) -> Option<&SymCsc> {
        let direct = self
            .islands
            .info
            .iter()
            .zip(&self.direct_of_island)
            .filter(|(i, d)| **d && !i.chain)
            .count();
        (slot < direct).then(|| self.factors[slot].matrix())
    }

    /// The islands of the last solve with their shape, and whether each was solved directly.
    pub fn islands(&self) -> impl Iterator<Item = (IslandInfo, bool)> + '_ {
        self.islands
            .info
            .iter()
            .copied()
            .zip(self.direct_of_island.iter().copied())
    }

    /// Solves the contact rows (module docs). `rows` must not be prepared yet.
    pub fn solve(
        &mut self,
        rows: &mut ContactRows,
        bodies: &mut ContactBodies<'_>,
        settings: &ContactSettings,
    ) -> ContactStats {
        let mut st = ContactStats::default();
        let m = rows.len();
        rows.prepare(bodies);
        self.pgs_idx.clear();
        if settings.warm_start {
            self.pgs_idx.extend(0..m as u32);
            pgs::warm(rows, bodies, &self.pgs_idx);
            self.pgs_idx.clear();
        } else {
            rows.lambda_n.fill(0.0);
            rows.lambda_t.fill(vsim_math::Vec3::ZERO);
        }
        let need_islands = settings.method != ContactMethod::Pgs;
        self.direct_of_island.clear();
        if need_islands {
            self.islands.build(rows, bodies);
        } else {
            self.islands.info.clear();
        }
        let ni = self.islands.len();
        st.islands = ni;
        let mut slot = 0;
        let mut swept = false;
        for i in 0..ni {
            let info = self.islands.info[i];
            let direct = match settings.method {
                ContactMethod::Auto => {
                    let isl = self.islands.rows_of(i);
                    let friction = isl.iter().any(|&k| rows.mu[k as usize] > 0.0);
                    let counted = if info.chain {
                        None
                    } else {
                        self.factors.get(slot).and_then(|f| f.counted(rows, isl))
                    };
                    let c = settings
                        .auto
                        .choose(&info, settings.iterations, friction, counted);
                    match c {
                        AutoChoice::Chain => st.auto_chains += 1,
                        AutoChoice::Small | AutoChoice::PricedDirect => st.auto_priced_direct += 1,
                        AutoChoice::PricedPgs => st.auto_priced_pgs += 1,
                        AutoChoice::Bouncing | AutoChoice::PgsExact => st.auto_pgs_exact += 1,
                    }
                    c.direct()
                }
                ContactMethod::Direct => true,
                ContactMethod::PgsDirectChains => info.chain,
                ContactMethod::Pgs => false,
            };
            self.direct_of_island.push(direct);
            if !direct {
                continue;
            }
            // Chain islands share one factor, reserved from the scene size
            // ([`ContactSolver::reserve`]): a new chain island never allocates. Other
            // direct islands keep their own cached analysis, by slot.
            let (f, pf) = if info.chain {
                (&mut self.chain, &mut self.chain_primal)
            } else {
                if self.factors.len() <= slot {
                    self.factors.push(IslandFactor::default());
                }
                if self.primal_factors.len() <= slot {
                    // (A restored solver has factors without primal ones.)
                    self.primal_factors.push(PrimalFactor::default());
                }
                slot += 1;
                (
                    &mut self.factors[slot - 1],
                    &mut self.primal_factors[slot - 1],
                )
            };
            let isl = self.islands.rows_of(i);
            let friction = isl.iter().any(|&k| rows.mu[k as usize] > 0.0);
            if friction && settings.friction_passes > 0 && !bodies.rotates() {
                // Normals and friction together in body space (`primal.rs`).
                let o = primal::solve(
                    rows,
                    bodies,
                    isl,
                    pf,
                    &mut self.primal_scratch,
                    settings.sigma_floor,
                    settings.max_rounds,
                    settings.friction_passes,
                );
                st.analyses += usize::from(o.analysed);
                st.factorisations += o.factorisations as usize;
                st.rounds += o.rounds as usize;
                st.max_island_rounds = st.max_island_rounds.max(o.rounds);
                st.primal_islands += 1;
                if o.converged {
                    pgs::clamp_friction(rows, bodies, isl);
                    st.direct_islands += 1;
                    st.factor_nnz += pf.factor_nnz();
                    if !o.fixed_point {
                        st.primal_open_bounds += 1;
                    }
                    continue;
                }
                // Not settled within the rounds: the entry state was restored; the split
                // solve below (exact normals, friction by Gauss–Seidel) takes the island.
                st.primal_unconverged += 1;
            }
            // Exact first (no floor, a few rounds); an island whose solve stalls or meets a
            // dependent row is solved again with the compliance floor, and keeps it while its
            // pattern stays the same.
            let sf = settings.sigma_floor;
            let (floor, rounds) = if f.floored {
                (sf, settings.max_rounds)
            } else {
                (0.0, settings.max_rounds.min(EXACT_ROUNDS))
            };
            let sc = &mut self.scratch;
            let how = Attempt {
                refill: true,
                floor,
                max_rounds: rounds,
            };
            let mut o = direct::solve_normals(rows, bodies, isl, f, sc, how);
            if !f.floored && sf > 0.0 && (!o.converged || o.dependent > 0) {
                f.floored = true;
                let (first, first_rounds, analysed) = (o.factorisations, o.rounds, o.analysed);
                let how = Attempt {
                    refill: true,
                    floor: sf,
                    max_rounds: settings.max_rounds,
                };
                o = direct::solve_normals(rows, bodies, isl, f, sc, how);
                o.factorisations += first;
                o.rounds += first_rounds;
                o.analysed |= analysed;
            }
            if f.floored && sf > 0.0 && !o.converged {
                // Continuation in the compliance floor (an ill-conditioned redundant island,
                // a big pyramid under a heavy top): solved at the floors of `CONTINUATION`
                // above `sigma_floor`, each warm-started from the one before, then at
                // `sigma_floor` again.
                st.continued += 1;
                let levels = CONTINUATION.iter().copied().filter(|&c| c > sf);
                for floor in levels.chain(std::iter::once(sf)) {
                    let how = Attempt {
                        refill: true,
                        floor,
                        max_rounds: settings.max_rounds,
                    };
                    let p = direct::solve_normals(rows, bodies, isl, f, sc, how);
                    o.factorisations += p.factorisations;
                    o.rounds += p.rounds;
                    o.converged = p.converged;
                    o.dependent = p.dependent;
                }
            }
            let mut converged = o.converged;
            let mut facts = o.factorisations;
            let mut rounds = o.rounds;
            st.analyses += usize::from(o.analysed);
            st.dependent_rows += o.dependent;
            st.direct_islands += 1;
            st.direct_rows += isl.len();
            st.factor_nnz += f.factor_nnz();
            if friction {
                for _ in 0..settings.iterations {
                    pgs::sweep(rows, bodies, isl, false);
                }
                swept = true;
                let how = Attempt {
                    refill: false,
                    floor: 0.0,
                    max_rounds: settings.max_rounds,
                };
                let o2 = direct::solve_normals(rows, bodies, isl, f, &mut self.scratch, how);
                converged &= o2.converged;
                facts += o2.factorisations;
                rounds = rounds.max(o2.rounds);
                st.rounds += o2.rounds as usize;
                pgs::clamp_friction(rows, bodies, isl);
            }
            st.factorisations += facts as usize;
            st.rounds += o.rounds as usize;
            st.max_island_rounds = st.max_island_rounds.max(rounds);
            if !converged {
                st.fallbacks += 1;
                for _ in 0..settings.iterations {
                    pgs::sweep(rows, bodies, isl, true);
                }
                swept = true;
            }
        }
        // Gauss–Seidel rows, in row order.
        for k in 0..m {
            let direct = need_islands && self.direct_of_island[self.islands.row_island[k] as usize];
            if !direct {
                self.pgs_idx.push(k as u32);
            }
        }
        st.pgs_rows = self.pgs_idx.len();
        st.direct_rows = m - st.pgs_rows;
        if self.row_order && !self.pgs_idx.is_empty() {
            for _ in 0..settings.iterations {
                st.residual = pgs::sweep(rows, bodies, &self.pgs_idx, true);
            }
            swept = true;
        } else if !self.pgs_idx.is_empty() && settings.iterations > 0 {
            self.kernel.load(rows, bodies, &self.pgs_idx);
            st.residual = self.kernel.solve(settings.iterations);
            self.kernel.store(rows, bodies, &self.pgs_idx);
            swept = true;
        }
        if swept {
            st.sweeps = settings.iterations;
        }
        pgs::restitution(rows, bodies.v, settings.restitution_iterations);
        st
    }
}
