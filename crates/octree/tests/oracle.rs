//! The octree against the brute-force oracle (and sweep and prune) on random and degenerate
//! sets: the sorted pair lists must be equal, with no duplicates.

use vsim_math::SplitMix64;
use vsim_octree::reference::{SweepAndPrune, brute_force_pairs, sweep_and_prune_pairs};
use vsim_octree::{Aabb, Octree, OctreeConfig, Real, Sphere, Vec3};

fn random_set(seed: u64, n: usize, half: Real, r_lo: Real, r_hi: Real, log: bool) -> Vec<Sphere> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let c = rng.uniform_vec(Vec3::splat(-half), Vec3::splat(half));
            let r = if log {
                (rng.uniform(r_lo.ln(), r_hi.ln())).exp()
            } else {
                rng.uniform(r_lo, r_hi)
            };
            Sphere::new(c, r)
        })
        .collect()
}

fn sorted(mut v: Vec<[u32; 2]>) -> Vec<[u32; 2]> {
    v.sort_unstable();
    v
}

/// Builds, collects pairs, and checks them against brute force: each pair ordered, no
/// duplicates, same set. Returns the pair count.
fn check_pairs(tree: &mut Octree, spheres: &[Sphere]) -> usize {
    tree.build(spheres);
    let mut got = Vec::new();
    tree.pairs(&mut got);
    assert!(got.iter().all(|p| p[0] < p[1]), "pair not ordered");
    let got = sorted(got);
    let mut dedup = got.clone();
    dedup.dedup();
    assert_eq!(dedup.len(), got.len(), "duplicate pairs");
    let mut want = Vec::new();
    brute_force_pairs(spheres, &mut want);
    let want = sorted(want);
    assert_eq!(got.len(), want.len(), "pair count differs from brute force");
    assert_eq!(got, want, "pairs differ from brute force");
    let mut sap = Vec::new();
    sweep_and_prune_pairs(spheres, &mut sap);
    assert_eq!(
        sorted(sap),
        want,
        "sweep and prune differs from brute force"
    );
    want.len()
}

fn brute_query(spheres: &[Sphere], pred: impl Fn(&Sphere) -> bool) -> Vec<u32> {
    (0..spheres.len() as u32)
        .filter(|&i| vsim_octree::is_indexable(&spheres[i as usize]) && pred(&spheres[i as usize]))
        .collect()
}

/// Random sphere and box queries against a linear scan.
fn check_queries(tree: &Octree, spheres: &[Sphere], seed: u64, half: Real) {
    let mut rng = SplitMix64::new(seed ^ 0xABCD);
    let mut got = Vec::new();
    for _ in 0..50 {
        let q = Sphere::new(
            rng.uniform_vec(Vec3::splat(-1.2 * half), Vec3::splat(1.2 * half)),
            rng.uniform(0.0, 0.5 * half),
        );
        tree.query_sphere(&q, &mut got);
        let n = got.len();
        got.sort_unstable();
        got.dedup();
        assert_eq!(got.len(), n, "duplicate ids in query_sphere");
        assert_eq!(
            got,
            brute_query(spheres, |s| q.overlaps(s)),
            "query_sphere {q:?}"
        );

        let a = rng.uniform_vec(Vec3::splat(-1.2 * half), Vec3::splat(1.2 * half));
        let e = rng.uniform_vec(Vec3::ZERO, Vec3::splat(0.6 * half));
        let b = Aabb::new(a, a + e);
        tree.query_aabb(&b, &mut got);
        let n = got.len();
        got.sort_unstable();
        got.dedup();
        assert_eq!(got.len(), n, "duplicate ids in query_aabb");
        assert_eq!(
            got,
            brute_query(spheres, |s| s.overlaps_aabb(&b)),
            "query_aabb {b:?}"
        );
    }
}

fn configs() -> [OctreeConfig; 4] {
    [
        OctreeConfig::default(),
        OctreeConfig {
            split_threshold: 8,
            max_depth: 0,
        },
        OctreeConfig {
            split_threshold: 1,
            max_depth: 8,
        },
        OctreeConfig {
            split_threshold: 4,
            max_depth: 32,
        },
    ]
}

#[test]
fn uniform_radii_match_brute_force() {
    let mut total = 0;
    for cfg in configs() {
        let mut tree = Octree::new(cfg);
        for seed in 0..6 {
            let s = random_set(seed, 1500, 2.0, 0.05, 0.15, false);
            total += check_pairs(&mut tree, &s);
            check_queries(&tree, &s, seed, 2.0);
        }
    }
    assert!(
        total > 1000,
        "the sets must contain pairs to be a test ({total})"
    );
}

#[test]
fn wide_radius_spread_matches_brute_force() {
    let mut total = 0;
    for cfg in configs() {
        let mut tree = Octree::new(cfg);
        for seed in 10..14 {
            // Log-uniform radii over three decades, 1e-3 to 1.
            let s = random_set(seed, 1200, 4.0, 1e-3, 1.0, true);
            total += check_pairs(&mut tree, &s);
            check_queries(&tree, &s, seed, 4.0);
            // Linearly uniform over the same range.
            let s = random_set(seed + 100, 1200, 4.0, 1e-3, 1.0, false);
            total += check_pairs(&mut tree, &s);
            check_queries(&tree, &s, seed, 4.0);
        }
    }
    assert!(total > 1000, "{total}");
}

/// Centres on a lattice of spacing `2 r` aligned with the root's split planes: every neighbour
/// touches exactly (closed test: a pair), and the contact points lie on cell boundaries.
#[test]
fn lattice_on_cell_boundaries_touching_exactly() {
    for cfg in configs() {
        let mut tree = Octree::new(cfg);
        for m in [2usize, 4, 8, 9] {
            // Radius 0.5 on integer centres 0..m: sphere boxes span [-0.5, m - 0.5], splits at
            // multiples of (m / 2^k); dyadic values, so all arithmetic is exact.
            let mut s = Vec::new();
            for i in 0..m {
                for j in 0..m {
                    for k in 0..m {
                        s.push(Sphere::new(Vec3::new(i as Real, j as Real, k as Real), 0.5));
                    }
                }
            }
            let n = check_pairs(&mut tree, &s);
            // Face neighbours touch (distance 1 = r + r); diagonal ones do not.
            assert_eq!(n, 3 * m * m * (m - 1), "lattice m = {m}");
            check_queries(&tree, &s, m as u64, m as Real);
            // Radius 0 points on the lattice: no pairs, but box queries on the planes hit them.
            let pts: Vec<Sphere> = s.iter().map(|x| Sphere::new(x.centre, 0.0)).collect();
            assert_eq!(check_pairs(&mut tree, &pts), 0);
            check_queries(&tree, &pts, m as u64, m as Real);
        }
    }
}

/// Spheres whose boxes start exactly on the root's mid planes and touch across them.
#[test]
fn touching_across_split_planes() {
    let mut tree = Octree::new(OctreeConfig {
        split_threshold: 1,
        max_depth: 10,
    });
    let mut s = Vec::new();
    // Two spheres touching at the origin along each axis, with the root spanning [-4, 4].
    s.push(Sphere::new(Vec3::splat(-3.0), 1.0));
    s.push(Sphere::new(Vec3::splat(3.0), 1.0));
    for axis in 0..3 {
        let mut e = Vec3::ZERO;
        e[axis] = 0.25;
        s.push(Sphere::new(-e, 0.25));
        s.push(Sphere::new(e, 0.25));
    }
    let n = check_pairs(&mut tree, &s);
    // Within each axis couple the spheres touch at 0; across couples centres are 0.25 sqrt 2
    // apart < 0.5, so all six small spheres overlap each other: 15 pairs.
    assert_eq!(n, 15);
}

#[test]
fn all_spheres_at_one_point() {
    for cfg in configs() {
        let mut tree = Octree::new(cfg);
        for (n, r) in [(400usize, 0.1), (300, 0.0), (64, 1e-300)] {
            let s = vec![Sphere::new(Vec3::new(0.3, -0.7, 1.1), r); n];
            assert_eq!(check_pairs(&mut tree, &s), n * (n - 1) / 2);
            let st = tree.stats();
            assert!(st.entries <= 6 * n + 4096, "entries blew up: {st:?}");
            assert!(st.nodes < 10_000, "nodes blew up: {st:?}");
        }
    }
}

#[test]
fn one_sphere_enclosing_all_others() {
    for cfg in configs() {
        let mut tree = Octree::new(cfg);
        let mut s = random_set(7, 2000, 1.0, 0.01, 0.03, false);
        s.insert(1000, Sphere::new(Vec3::ZERO, 10.0));
        let n = check_pairs(&mut tree, &s);
        assert!(n >= 2000, "{n}");
        let st = tree.stats();
        assert!(st.entries <= 6 * s.len() + 4096, "{st:?}");
        check_queries(&tree, &s, 7, 1.0);
    }
}

/// Many large spheres among many small ones: large ones straddle every cell, so naive splitting
/// would copy them exponentially; the guards must keep memory linear and the answer exact.
#[test]
fn dense_large_spheres_do_not_blow_up() {
    let mut s = random_set(21, 1500, 2.0, 0.8, 1.0, false);
    s.extend(random_set(22, 1500, 2.0, 1e-3, 2e-3, false));
    let mut tree = Octree::new(OctreeConfig {
        split_threshold: 2,
        max_depth: 32,
    });
    check_pairs(&mut tree, &s);
    let st = tree.stats();
    assert!(st.entries <= 6 * s.len() + 4096, "{st:?}");
}

#[test]
fn empty_and_single_sphere() {
    let mut tree = Octree::default();
    let mut out = vec![[9, 9]];
    let mut ids = vec![9];
    tree.build(&[]);
    assert!(tree.is_empty());
    tree.pairs(&mut out);
    assert!(out.is_empty());
    tree.query_sphere(&Sphere::new(Vec3::ZERO, 1e9), &mut ids);
    assert!(ids.is_empty());
    tree.query_aabb(&Aabb::new(Vec3::splat(-1.0), Vec3::ONE), &mut ids);
    assert!(ids.is_empty());

    let one = [Sphere::new(Vec3::new(2.0, 0.0, 0.0), 0.5)];
    tree.build(&one);
    assert_eq!(tree.len(), 1);
    tree.pairs(&mut out);
    assert!(out.is_empty());
    tree.query_sphere(&Sphere::new(Vec3::ZERO, 1.25), &mut ids);
    assert!(ids.is_empty(), "2 > 1.25 + 0.5");
    tree.query_sphere(&Sphere::new(Vec3::ZERO, 1.5), &mut ids);
    assert_eq!(ids, vec![0], "touching query (closed test): 2 = 1.5 + 0.5");
    tree.query_aabb(
        &Aabb::new(Vec3::splat(-1.0), Vec3::new(1.5, 1.0, 1.0)),
        &mut ids,
    );
    assert_eq!(ids, vec![0], "box face touching the sphere");
    tree.query_aabb(
        &Aabb::new(Vec3::splat(-1.0), Vec3::new(1.4, 1.0, 1.0)),
        &mut ids,
    );
    assert!(ids.is_empty());
}

#[test]
fn invalid_spheres_are_skipped_never_panic() {
    let mut s = random_set(3, 200, 1.0, 0.05, 0.2, false);
    s[3].radius = Real::NAN;
    s[4].centre.x = Real::INFINITY;
    s[5].radius = -0.1;
    s[6].centre.y = Real::NAN;
    s[7].radius = Real::INFINITY;
    s[8].centre.z = 1e200;
    let mut tree = Octree::default();
    check_pairs(&mut tree, &s);
    assert_eq!(tree.stats().skipped, 6);
    assert_eq!(tree.len(), 200);
    let mut ids = Vec::new();
    tree.query_aabb(&Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0)), &mut ids);
    assert_eq!(ids.len(), 194);
    for bad in [3usize, 4, 5, 6, 7, 8] {
        assert!(!ids.contains(&(bad as u32)));
    }
    // Invalid queries find nothing.
    tree.query_sphere(&Sphere::new(Vec3::ZERO, Real::NAN), &mut ids);
    assert!(ids.is_empty());
    tree.query_aabb(&Aabb::new(Vec3::ONE, Vec3::ZERO), &mut ids);
    assert!(ids.is_empty());
    // An unbounded box finds every indexed sphere.
    tree.query_aabb(
        &Aabb::new(Vec3::splat(Real::NEG_INFINITY), Vec3::splat(Real::INFINITY)),
        &mut ids,
    );
    assert_eq!(ids.len(), 194);
    // Only invalid spheres.
    tree.build(&[Sphere::new(Vec3::ZERO, Real::NAN); 5]);
    let mut out = Vec::new();
    tree.pairs(&mut out);
    assert!(out.is_empty());
    assert_eq!(tree.stats().skipped, 5);
}

#[test]
fn repeated_builds_of_different_sizes_reuse_correctly() {
    let mut tree = Octree::default();
    let mut sap = SweepAndPrune::new();
    let mut out = Vec::new();
    let mut sap_out = Vec::new();
    for (k, n) in [3000usize, 10, 0, 1, 2500, 50, 3000]
        .into_iter()
        .enumerate()
    {
        let s = random_set(40 + k as u64, n, 2.5, 0.05, 0.2, false);
        tree.build(&s);
        tree.pairs(&mut out);
        sap.pairs(&s, &mut sap_out);
        let mut want = Vec::new();
        brute_force_pairs(&s, &mut want);
        assert_eq!(sorted(out.clone()), want, "build {k} (n = {n})");
        assert_eq!(sorted(sap_out.clone()), want, "sap {k} (n = {n})");
        assert_eq!(tree.len(), n);
    }
}

#[test]
fn same_input_gives_identical_order() {
    let s = random_set(5, 3000, 2.0, 0.05, 0.15, false);
    let mut a = Octree::default();
    let mut b = Octree::default();
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    a.build(&s);
    a.pairs(&mut pa);
    b.build(&random_set(6, 100, 1.0, 0.1, 0.2, false));
    b.build(&s);
    b.pairs(&mut pb);
    assert_eq!(pa, pb);
    assert_eq!(a.stats(), b.stats());
}

#[test]
fn narrow_tests_are_far_fewer_than_all_pairs() {
    let s = random_set(300, 2000, 2.0, 0.1, 0.3, false);
    let mut tree = Octree::default();
    let n = check_pairs(&mut tree, &s);
    let st = tree.stats();
    assert!(st.narrow_tests >= n);
    assert!(st.narrow_tests < 2000 * 1999 / 2 / 10, "{st:?}");
}

#[test]
fn config_validation() {
    assert!(OctreeConfig::default().validate().is_ok());
    let zero = OctreeConfig {
        split_threshold: 0,
        max_depth: 4,
    };
    assert!(Octree::try_new(zero).is_err());
    assert_eq!(Octree::new(zero).config().split_threshold, 1);
    let deep = OctreeConfig {
        split_threshold: 8,
        max_depth: 100,
    };
    assert!(deep.validate().is_err());
    assert_eq!(
        Octree::new(deep).config().max_depth,
        vsim_octree::MAX_DEPTH_LIMIT
    );
}

#[test]
fn repeated_builds_allocate_nothing() {
    let big = random_set(50, 20_000, 4.0, 0.05, 0.15, false);
    let mut tree = Octree::default();
    let mut out = Vec::new();
    tree.build(&big);
    tree.pairs(&mut out);
    let (bytes, cap) = (tree.heap_bytes(), out.capacity());
    assert!(bytes > 20_000 * 32, "the buffers hold the set: {bytes}");
    for _ in 0..3 {
        tree.build(&big);
        tree.pairs(&mut out);
        assert_eq!(
            tree.heap_bytes(),
            bytes,
            "a rebuild of the same set grew a buffer"
        );
        assert_eq!(out.capacity(), cap);
    }
    // A subset (the first 5000 spheres) fits in the buffers of the full set.
    tree.build(&big[..5000]);
    tree.pairs(&mut out);
    assert_eq!(tree.heap_bytes(), bytes, "a smaller set grew a buffer");
    assert_eq!(out.capacity(), cap);
}

/// Sets scaled to extreme magnitudes (1e140 and 1e-140): the padding keeps the candidate set a
/// superset of the float predicate's pairs at any scale.
#[test]
fn extreme_scales_match_brute_force() {
    for scale in [1e140, 1e-140, 1e-300] {
        let s: Vec<Sphere> = random_set(77, 800, 2.0, 0.05, 0.3, false)
            .into_iter()
            .map(|x| Sphere::new(x.centre * scale, x.radius * scale))
            .collect();
        let mut tree = Octree::new(OctreeConfig {
            split_threshold: 4,
            max_depth: 32,
        });
        let n = check_pairs(&mut tree, &s);
        assert!(n > 100, "scale {scale}: {n}");
        if scale == 1e-300 {
            // Squares underflow to 0: the float predicate calls every pair overlapping, and the
            // contract is that predicate.
            assert_eq!(n, 800 * 799 / 2);
        }
        assert_eq!(tree.stats().skipped, 0);
    }
}
