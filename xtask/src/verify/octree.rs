//! Verification scenarios of the octree broad phase (see `mod.rs` for the contract): the octree's
//! pairs and queries against the brute-force oracle of `vsim_octree::reference`.

use super::{Check, Rows, Scenario};
use std::path::Path;
use vsim_math::{Aabb, Real, Sphere, SplitMix64, Vec3};
use vsim_octree::reference::brute_force_pairs;
use vsim_octree::{Octree, OctreeConfig, is_indexable};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "octree/report_300",
            run: report_300,
        },
        Scenario {
            name: "octree/random_sets",
            run: random_sets,
        },
    ]
}

/// `n` spheres, centre uniform in `[-half, half]^3` then radius (uniform, or log-uniform when
/// `log`), in that draw order per sphere.
fn random_set(seed: u64, n: usize, half: Real, r: (Real, Real), log: bool) -> Vec<Sphere> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let c = rng.uniform_vec(Vec3::splat(-half), Vec3::splat(half));
            let radius = if log {
                rng.uniform(r.0.ln(), r.1.ln()).exp()
            } else {
                rng.uniform(r.0, r.1)
            };
            Sphere::new(c, radius)
        })
        .collect()
}

/// Entries in `got` but not in `want`, plus the reverse, plus duplicates in `got`
/// (both lists are sorted first).
fn mismatches<T: Ord + Copy>(mut got: Vec<T>, mut want: Vec<T>) -> usize {
    got.sort_unstable();
    want.sort_unstable();
    let before = got.len();
    got.dedup();
    let mut bad = before - got.len();
    let (mut i, mut j) = (0, 0);
    while i < got.len() || j < want.len() {
        match (got.get(i), want.get(j)) {
            (Some(a), Some(b)) if a == b => {
                i += 1;
                j += 1;
            }
            (Some(a), Some(b)) if a < b => {
                bad += 1;
                i += 1;
            }
            (Some(_), Some(_)) | (None, Some(_)) => {
                bad += 1;
                j += 1;
            }
            (Some(_), None) => {
                bad += 1;
                i += 1;
            }
            (None, None) => break,
        }
    }
    bad
}

/// Octree pairs vs brute force: (mismatches, octree pair count, brute-force pair count).
fn pair_mismatches(tree: &mut Octree, spheres: &[Sphere]) -> (usize, usize, usize) {
    tree.build(spheres);
    let mut got = Vec::new();
    tree.pairs(&mut got);
    let mut want = Vec::new();
    brute_force_pairs(spheres, &mut want);
    let (g, w) = (got.len(), want.len());
    (mismatches(got, want), g, w)
}

/// 40 random sphere and box queries vs a linear scan: total mismatches.
fn query_mismatches(tree: &Octree, spheres: &[Sphere], seed: u64, half: Real) -> usize {
    let mut rng = SplitMix64::new(seed ^ 0x5eed);
    let scan = |pred: &dyn Fn(&Sphere) -> bool| -> Vec<u32> {
        (0..spheres.len() as u32)
            .filter(|&i| is_indexable(&spheres[i as usize]) && pred(&spheres[i as usize]))
            .collect()
    };
    let mut bad = 0;
    let mut got = Vec::new();
    for _ in 0..40 {
        let q = Sphere::new(
            rng.uniform_vec(Vec3::splat(-1.2 * half), Vec3::splat(1.2 * half)),
            rng.uniform(0.0, 0.5 * half),
        );
        tree.query_sphere(&q, &mut got);
        bad += mismatches(got.clone(), scan(&|s| q.overlaps(s)));
        let lo = rng.uniform_vec(Vec3::splat(-1.2 * half), Vec3::splat(1.2 * half));
        let b = Aabb::new(
            lo,
            lo + rng.uniform_vec(Vec3::ZERO, Vec3::splat(0.6 * half)),
        );
        tree.query_aabb(&b, &mut got);
        bad += mismatches(got.clone(), scan(&|s| s.overlaps_aabb(&b)));
    }
    bad
}

/// The report's scene: 300 spheres, radius uniform in [0.1, 0.3], centres uniform in
/// [-2, 2]^3, SplitMix64 seed 300.
fn report_300(_out: &Path) -> Rows {
    let mut rows = Rows::default();
    let spheres = random_set(300, 300, 2.0, (0.1, 0.3), false);
    let mut tree = Octree::new(OctreeConfig::default());
    let (bad, got, want) = pair_mismatches(&mut tree, &spheres);
    rows.check(
        "pair mismatches vs brute force",
        bad as f64,
        0.0,
        Check::Exact,
    )
    .oracle();
    rows.check("overlapping pairs", got as f64, want as f64, Check::Exact)
        .oracle();
    rows.record(
        "narrow tests per sphere",
        tree.stats().narrow_tests as f64 / 300.0,
    );
    // A tree with small leaves, so the ownership rule across many cells is exercised too.
    let mut fine = Octree::new(OctreeConfig {
        split_threshold: 4,
        max_depth: 20,
    });
    let (bad, _, _) = pair_mismatches(&mut fine, &spheres);
    rows.check(
        "pair mismatches, split_threshold 4",
        bad as f64,
        0.0,
        Check::Exact,
    )
    .oracle();
    rows.record(
        "narrow tests per sphere, split_threshold 4",
        fine.stats().narrow_tests as f64 / 300.0,
    );
    // A bound on the candidate tests per sphere, stated from the build's rules before any
    // data: a leaf holds at most T = split_threshold entries (a node with more splits, unless
    // a split is refused), so its pair loop does at most C(n_leaf, 2) <= (T - 1)/2 n_leaf
    // tests, and the tree stores at most 6 n + 4096 entries (the build's budget). So
    // tests / n <= (T - 1)/2 (6 + 4096 / n) at any n and density: 253.5 at n = 2000, 197.1 at
    // 16 000 for T = 64 (an all-pairs "broad phase" does (n - 1)/2 = 999.5 and 7999.5 and fails
    // it; so does a tree whose leaves overflow). Checked at fixed density (8x the spheres in
    // 8x the volume), with every leaf within T.
    //
    // The expected count from the density (a second, tighter row): a cell holds a sphere's box
    // when the centre lies within `r` of it, so its entries are about Poisson with mean
    // `rho E_r[prod_axes |[lo - r, hi + r] ∩ [-half, half]|]` (`rho` = centres per volume; the
    // root's side `2 half + 2 r_max`). A cell is a leaf with `N <= T` entries (`C(N, 2)`
    // tests) or splits into eight: tests = `sum_(N <= T) p(N) C(N, 2) + P(N > T) (children)`,
    // summed from the root's children ([`density_tests_per_sphere`]). Measured / predicted
    // within [2/3, 3/2], stated before any run. Labelled a fit: the first model (every cell at
    // the full density, no boundary) met 0.78 and 0.81 at the first density and missed the
    // held-out 8x density at 2000 spheres (0.51, 116.6 predicted); the boundary is the
    // revision, made after seeing that. At 8x the density refused splits leave leaves above T
    // (the loose bound's premise), so there the loose bound and the fullest leaf are recorded.
    let t = OctreeConfig::default().split_threshold;
    // (n, half, whether it is the first density, where every leaf holds at most T)
    for (n, half, fit) in [
        (2000usize, 4.0, true),
        (16_000, 8.0, true),
        (2000, 2.0, false),
        (16_000, 4.0, false),
    ] {
        let set = random_set(301, n, half, (0.1, 0.3), false);
        let mut tree = Octree::new(OctreeConfig::default());
        let mut out = Vec::new();
        tree.build(&set);
        tree.pairs(&mut out);
        let st = tree.stats();
        let per_sphere = st.narrow_tests as f64 / n as f64;
        let bound = (t as f64 - 1.0) / 2.0 * (6.0 + 4096.0 / n as f64);
        let tag = format!("{n} spheres in [-{half}, {half}]^3");
        rows.record(
            format!("{tag}: entries per sphere (straddling copies)"),
            st.entries as f64 / n as f64,
        );
        if fit {
            rows.check(
                format!("{tag}: entries of the fullest leaf (<= split_threshold)"),
                st.max_leaf_entries as f64,
                t as f64,
                Check::AtMost,
            )
            .closed_form();
            rows.check(
                format!("{tag}: narrow tests per sphere <= (T - 1)/2 (6 + 4096/n)"),
                per_sphere,
                bound,
                Check::AtMost,
            )
            .closed_form();
        } else {
            rows.record(
                format!("{tag}: entries of the fullest leaf (refused splits: above T)"),
                st.max_leaf_entries as f64,
            );
            rows.record(
                format!("{tag}: narrow tests per sphere / (T - 1)/2 (6 + 4096/n)"),
                per_sphere / bound,
            );
        }
        let predicted = density_tests_per_sphere(n, half, (0.1, 0.3), t, 20);
        rows.record(
            format!("{tag}: narrow tests per sphere, predicted from the density"),
            predicted,
        );
        let ratio = per_sphere / predicted;
        let row = rows.check(
            format!("{tag}: |ln(tests per sphere / predicted from the density)| <= ln 1.5"),
            ratio.ln().abs(),
            1.5f64.ln(),
            Check::AtMost,
        );
        row.fitted("model's boundary added after the first model missed 2000 in [-2, 2]^3");
    }
    let q = query_mismatches(&tree, &spheres, 300, 2.0);
    rows.check("query mismatches vs scan", q as f64, 0.0, Check::Exact)
        .oracle();
    rows
}

/// Expected narrow tests per sphere of an octree (split threshold `t`, depth limit `max_d`)
/// over `n` spheres with centres uniform in `[-half, half]^3` and radii uniform in `r` (see
/// `report_300`): each cell's entries Poisson with mean `rho E_r[prod_axes |[lo - r, hi + r]
/// ∩ [-half, half]|]` (the centres whose box reaches the cell), a leaf at `N <= t` with
/// `C(N, 2)` tests, else its eight children. The entry budget and refused splits are not
/// modelled.
fn density_tests_per_sphere(n: usize, half: Real, r: (Real, Real), t: usize, max_d: u32) -> Real {
    let rho = n as Real / (2.0 * half).powi(3);
    let radii: Vec<Real> = (0..8)
        .map(|i| r.0 + (r.1 - r.0) * (Real::from(i) + 0.5) / 8.0)
        .collect();
    let mu = |lo: Vec3, l: Real| {
        let len = |x: Real, rr: Real| ((x + l + rr).min(half) - (x - rr).max(-half)).max(0.0);
        rho * radii
            .iter()
            .map(|&rr| len(lo.x, rr) * len(lo.y, rr) * len(lo.z, rr))
            .sum::<Real>()
            / radii.len() as Real
    };
    fn cell(
        lo: Vec3,
        l: Real,
        d: u32,
        t: usize,
        max_d: u32,
        mu: &dyn Fn(Vec3, Real) -> Real,
    ) -> Real {
        let m = mu(lo, l);
        // Poisson terms up to t: P(N <= t) and E[C(N, 2); N <= t].
        let (mut p, mut below, mut pairs) = ((-m).exp(), 0.0, 0.0);
        for k in 0..=t {
            if k > 0 {
                p *= m / k as Real;
            }
            below += p;
            pairs += p * (k * k.saturating_sub(1)) as Real / 2.0;
        }
        let split = (1.0 - below).max(0.0);
        if d >= max_d || split < 1e-9 {
            return pairs;
        }
        let h = l / 2.0;
        let mut children = 0.0;
        for c in 0..8u32 {
            let off = Vec3::new(
                Real::from(c & 1),
                Real::from((c >> 1) & 1),
                Real::from((c >> 2) & 1),
            ) * h;
            children += cell(lo + off, h, d + 1, t, max_d, mu);
        }
        pairs + split * children
    }
    // The root splits; its side covers every sphere's box.
    let side = 2.0 * half + 2.0 * r.1;
    let lo = Vec3::splat(-half - r.1);
    let h = side / 2.0;
    let mut total = 0.0;
    for c in 0..8u32 {
        let off = Vec3::new(
            Real::from(c & 1),
            Real::from((c >> 1) & 1),
            Real::from((c >> 2) & 1),
        ) * h;
        total += cell(lo + off, h, 1, t, max_d, &mu);
    }
    total / n as Real
}

/// Several seeds and radius spreads, plus the degenerate sets, at two split thresholds.
fn random_sets(_out: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut cases: Vec<(String, Vec<Sphere>, Real)> = Vec::new();
    for seed in 1..=3u64 {
        cases.push((
            format!("uniform r [0.05, 0.15], seed {seed}"),
            random_set(seed, 3000, 2.5, (0.05, 0.15), false),
            2.5,
        ));
        cases.push((
            format!("log-uniform r [1e-3, 1], seed {seed}"),
            random_set(100 + seed, 2000, 4.0, (1e-3, 1.0), true),
            4.0,
        ));
    }
    // Unit spheres of radius 0.5 on an integer lattice: every face neighbour touches exactly,
    // on the root's split planes (all values dyadic, arithmetic exact).
    let m = 10;
    let lattice: Vec<Sphere> = (0..m * m * m)
        .map(|i| {
            let (x, y, z) = (i % m, (i / m) % m, i / (m * m));
            Sphere::new(Vec3::new(x as Real, y as Real, z as Real), 0.5)
        })
        .collect();
    cases.push(("touching lattice 10^3".into(), lattice, 5.0));
    cases.push((
        "500 spheres at one point".into(),
        vec![Sphere::new(Vec3::new(0.25, -1.0, 3.0), 0.1); 500],
        1.0,
    ));
    let mut enclosing = random_set(9, 2000, 1.0, (0.01, 0.03), false);
    enclosing.push(Sphere::new(Vec3::ZERO, 10.0));
    cases.push(("one sphere enclosing 2000".into(), enclosing, 1.0));

    let mut total_bad = 0;
    let mut total_pairs = 0;
    let mut total_query_bad = 0;
    for (name, spheres, half) in &cases {
        for t in [4, OctreeConfig::default().split_threshold] {
            let mut tree = Octree::new(OctreeConfig {
                split_threshold: t,
                ..OctreeConfig::default()
            });
            let (bad, _, want) = pair_mismatches(&mut tree, spheres);
            if bad > 0 {
                eprintln!("octree/random_sets: {name}, split_threshold {t}: {bad} mismatches");
            }
            total_bad += bad;
            total_pairs += want;
            total_query_bad += query_mismatches(&tree, spheres, 7, *half);
        }
    }
    rows.check(
        format!("pair mismatches, {} sets x 2", cases.len()),
        total_bad as f64,
        0.0,
        Check::Exact,
    )
    .oracle();
    rows.check(
        "query mismatches vs scan",
        total_query_bad as f64,
        0.0,
        Check::Exact,
    )
    .oracle();
    // The sets must hold pairs for the comparison to mean anything (lattice alone: 2700 x 2).
    rows.check(
        "brute-force pairs compared",
        total_pairs as f64,
        5400.0,
        Check::AtLeast,
    )
    .regression();
    rows
}
