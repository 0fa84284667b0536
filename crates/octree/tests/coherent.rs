//! The frame-coherent broad phase against the brute-force oracle over moving sets: at every
//! step, reused or rebuilt, the sorted pairs equal brute force's, each once; queries equal a
//! linear scan.

use vsim_math::SplitMix64;
use vsim_octree::reference::brute_force_pairs;
use vsim_octree::{CoherentPairs, OctreeConfig, Real, Sphere, Vec3, is_indexable};

fn random_set(rng: &mut SplitMix64, n: usize, half: Real, r_lo: Real, r_hi: Real) -> Vec<Sphere> {
    (0..n)
        .map(|_| {
            let c = rng.uniform_vec(Vec3::splat(-half), Vec3::splat(half));
            Sphere::new(c, rng.uniform(r_lo, r_hi))
        })
        .collect()
}

fn sorted(mut v: Vec<[u32; 2]>) -> Vec<[u32; 2]> {
    v.sort_unstable();
    v
}

/// Checks one call: same set as brute force, no duplicates, ordered pairs.
fn check(bp: &mut CoherentPairs, s: &[Sphere]) -> bool {
    let mut got = Vec::new();
    let rebuilt = bp.pairs(s, &mut got);
    assert!(got.iter().all(|p| p[0] < p[1]), "pair not ordered");
    let got = sorted(got);
    let mut dedup = got.clone();
    dedup.dedup();
    assert_eq!(dedup.len(), got.len(), "duplicate pairs");
    let mut want = Vec::new();
    brute_force_pairs(s, &mut want);
    assert_eq!(got, sorted(want), "pairs differ from brute force");
    rebuilt
}

/// A jittering set (each sphere moves a random fraction of the margin per step, some steps a
/// kick beyond it; radii grow a little): exact at every step, and it does reuse.
#[test]
fn moving_set_matches_brute_force_every_step() {
    let mut rng = SplitMix64::new(5);
    let margin = 0.02;
    let mut s = random_set(&mut rng, 2000, 2.0, 0.05, 0.15);
    let mut bp = CoherentPairs::new(OctreeConfig::default(), margin);
    let mut rebuilds = 0;
    for step in 0..60 {
        if check(&mut bp, &s) {
            rebuilds += 1;
        }
        // Drift up to 0.2 margin per step; every 17th step one sphere jumps by 2 margins; every
        // 23rd step one sphere grows by half the margin.
        for sp in &mut s {
            let d =
                rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)) * (0.2 * margin / 3f64.sqrt());
            sp.centre += d;
        }
        if step % 17 == 16 {
            s[step].centre.x += 2.0 * margin;
        }
        if step % 23 == 22 {
            s[step].radius += 0.5 * margin;
        }
    }
    let (r, u) = bp.counts();
    assert_eq!(r, rebuilds);
    assert_eq!(r + u, 60);
    assert!(u >= 30, "reused only {u} times of 60");
    assert!(
        r >= 4,
        "rebuilt only {r} times: the kicks must force rebuilds"
    );
}

/// A lattice whose odd columns slide from a 0.01 gap on their left (overlapping on their
/// right) to exact contact on the left (a 0.01 gap on the right): the pair set changes, and
/// the reused candidates still give it exactly; a margin of 0 reuses only when nothing moved.
#[test]
fn touching_lattice_and_zero_margin() {
    let mut s: Vec<Sphere> = (0..10)
        .flat_map(|i| (0..10).map(move |j| (i, j)))
        .map(|(i, j)| {
            let x = i as Real * 0.2 + if i % 2 == 1 { 0.01 } else { 0.0 };
            Sphere::new(Vec3::new(x, j as Real * 0.2, 0.0), 0.1)
        })
        .collect();
    let odd: Vec<bool> = (0..100).map(|k| (k / 10) % 2 == 1).collect();
    for margin in [0.0, 0.015] {
        let mut bp = CoherentPairs::new(OctreeConfig::default(), margin);
        check(&mut bp, &s);
        // Nothing moved: reuse.
        assert!(!check(&mut bp, &s));
        let mut before = Vec::new();
        bp.pairs(&s, &mut before);
        for (sp, &o) in s.iter_mut().zip(&odd) {
            if o {
                sp.centre.x -= 0.01;
            }
        }
        let rebuilt = check(&mut bp, &s);
        assert_eq!(rebuilt, margin < 0.01);
        let mut after = Vec::new();
        bp.pairs(&s, &mut after);
        assert_ne!(
            sorted(before),
            sorted(after),
            "the slide must change the pair set"
        );
        for (sp, &o) in s.iter_mut().zip(&odd) {
            if o {
                sp.centre.x += 0.01;
            }
        }
    }
}

/// Invalid spheres: skipped as by the octree, and a sphere turning invalid or valid rebuilds.
#[test]
fn invalid_spheres_rebuild_and_are_skipped() {
    let mut rng = SplitMix64::new(8);
    let mut s = random_set(&mut rng, 300, 1.0, 0.05, 0.15);
    s[3].centre.x = Real::NAN;
    s[9].radius = -1.0;
    let mut bp = CoherentPairs::new(OctreeConfig::default(), 0.05);
    assert!(check(&mut bp, &s));
    assert!(!check(&mut bp, &s));
    s[3].centre.x = 0.0;
    assert!(check(&mut bp, &s));
    s[4].centre.y = Real::INFINITY;
    assert!(check(&mut bp, &s));
    // A count change rebuilds.
    s.pop();
    assert!(check(&mut bp, &s));
    // A huge sphere that cannot grow by the margin: exact, never reused.
    s[0] = Sphere::new(Vec3::ZERO, vsim_octree::MAX_COORDINATE);
    assert!(check(&mut bp, &s));
    assert!(check(&mut bp, &s));
}

/// Queries on a reused cache equal a linear scan over the current spheres.
#[test]
fn queries_match_linear_scan() {
    let mut rng = SplitMix64::new(11);
    let margin = 0.03;
    let mut s = random_set(&mut rng, 1500, 2.0, 0.05, 0.15);
    let mut bp = CoherentPairs::new(OctreeConfig::default(), margin);
    let mut out = Vec::new();
    let mut ids = Vec::new();
    for _ in 0..5 {
        bp.pairs(&s, &mut out);
        for _ in 0..200 {
            let q = Sphere::new(
                rng.uniform_vec(Vec3::splat(-2.2), Vec3::splat(2.2)),
                rng.uniform(0.0, 0.4),
            );
            bp.query_sphere(&s, &q, &mut ids);
            ids.sort_unstable();
            let want: Vec<u32> = (0..s.len() as u32)
                .filter(|&i| is_indexable(&s[i as usize]) && q.overlaps(&s[i as usize]))
                .collect();
            assert_eq!(ids, want);
        }
        for sp in &mut s {
            sp.centre += rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)) * (0.3 * margin);
        }
    }
    assert!(bp.counts().1 >= 1, "no reuse happened");
}

/// A cache restored from its anchors into a fresh broad phase gives the same pairs in the same
/// order as the one it was saved from, at the save and on every later call (a rebuild's order
/// differs from a reused cache's, so a saved simulation must carry the anchors).
#[test]
fn restored_cache_gives_the_same_order() {
    let mut rng = SplitMix64::new(11);
    let margin = 0.05;
    let mut s = random_set(&mut rng, 1500, 2.0, 0.05, 0.15);
    let mut a = CoherentPairs::new(OctreeConfig::default(), margin);
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    a.pairs(&s, &mut pa);
    let mut restored = 0;
    for step in 0..12 {
        for sp in &mut s {
            sp.centre += rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)) * (0.1 * margin);
        }
        let saved: Option<Vec<Sphere>> = a.anchors().map(<[Sphere]>::to_vec);
        let mut b = CoherentPairs::new(OctreeConfig::default(), margin);
        b.restore(saved.as_deref());
        restored += usize::from(saved.is_some());
        let ra = a.pairs(&s, &mut pa);
        let rb = b.pairs(&s, &mut pb);
        assert_eq!(ra, rb, "step {step}: one rebuilt, the other did not");
        assert_eq!(pa, pb, "step {step}: pairs or their order differ");
        // The fresh broad phase's own rebuild has another order: the check can fail.
        if step == 0 {
            let mut c = CoherentPairs::new(OctreeConfig::default(), margin);
            let mut pc = Vec::new();
            c.pairs(&s, &mut pc);
            assert_ne!(pa, pc, "a rebuild happened to give the reused order");
        }
    }
    assert!(restored > 0, "no step saved a reusable cache");
}
