//! Broad phase benchmark: octree build + pairs against sweep and prune and brute force.
//!
//! Sets: `n` spheres with radii uniform in [0.05, 0.15] and centres uniform in a cube sized for
//! a 30 % volume fraction (sum of sphere volumes / cube volume = 0.3), SplitMix64 seed 1.
//! After criterion's report, prints a summary table: median time per iteration of criterion's
//! samples, ns per sphere, ns per pair, and the ratios to sweep and prune and brute force.
//!
//! Run: `cargo bench -p vsim-octree --bench broad_phase` (a few minutes). Set
//! `VSIM_BENCH_SAP_1M=1` to also time sweep and prune at 1M spheres (about 2 minutes more).

use criterion::{BenchmarkId, Criterion};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::{Duration, Instant};
use vsim_math::SplitMix64;
use vsim_octree::reference::{SweepAndPrune, brute_force_pairs};
use vsim_octree::{CoherentPairs, Octree, OctreeConfig, Real, Sphere, Vec3};

/// The smallest radius of the set.
const R_LO: Real = 0.05;

/// The benchmark set of `n` spheres (see the module docs), shared with `cargo xtask bench`.
fn bench_set(n: usize) -> Vec<Sphere> {
    vsim_testkit::sets::octree_set(n)
}

thread_local! {
    /// Per benchmark id: (iterations, elapsed) of every sample criterion took.
    static SAMPLES: RefCell<BTreeMap<String, Vec<(u64, Duration)>>> = const { RefCell::new(BTreeMap::new()) };
}

fn record(id: &str, iters: u64, d: Duration) {
    SAMPLES.with(|s| {
        s.borrow_mut()
            .entry(id.to_string())
            .or_default()
            .push((iters, d))
    });
}

/// Median seconds per iteration over the recorded samples of `id`.
fn median(id: &str) -> Option<f64> {
    SAMPLES.with(|s| {
        let s = s.borrow();
        let v = s.get(id)?;
        let mut t: Vec<f64> = v.iter().map(|(i, d)| d.as_secs_f64() / *i as f64).collect();
        t.sort_by(f64::total_cmp);
        Some(t[t.len() / 2])
    })
}

const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];

fn broad_phase(c: &mut Criterion) {
    let sap_1m = std::env::var_os("VSIM_BENCH_SAP_1M").is_some();
    let mut g = c.benchmark_group("broad_phase");
    for n in SIZES {
        let spheres = bench_set(n);
        if n >= 100_000 {
            g.sample_size(10);
            g.warm_up_time(Duration::from_millis(500));
            g.measurement_time(Duration::from_secs(if n >= 1_000_000 { 8 } else { 4 }));
        } else {
            g.sample_size(20);
            g.warm_up_time(Duration::from_millis(500));
            g.measurement_time(Duration::from_secs(2));
        }
        let mut tree = Octree::new(OctreeConfig::default());
        let mut out = Vec::new();
        g.bench_function(BenchmarkId::new("octree", n), |b| {
            b.iter_custom(|iters| {
                let t = Instant::now();
                for _ in 0..iters {
                    tree.build(black_box(&spheres));
                    tree.pairs(&mut out);
                    black_box(out.len());
                }
                let d = t.elapsed();
                record(&format!("octree/{n}"), iters, d);
                d
            });
        });
        if n < 1_000_000 || sap_1m {
            let mut sap = SweepAndPrune::new();
            g.bench_function(BenchmarkId::new("sweep_and_prune", n), |b| {
                b.iter_custom(|iters| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        sap.pairs(black_box(&spheres), &mut out);
                        black_box(out.len());
                    }
                    let d = t.elapsed();
                    record(&format!("sap/{n}"), iters, d);
                    d
                });
            });
        }
        if n <= 10_000 {
            g.bench_function(BenchmarkId::new("brute_force", n), |b| {
                b.iter_custom(|iters| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        brute_force_pairs(black_box(&spheres), &mut out);
                        black_box(out.len());
                    }
                    let d = t.elapsed();
                    record(&format!("brute/{n}"), iters, d);
                    d
                });
            });
        }
    }
    g.finish();
}

/// Octree build + pairs at 100k spheres for a range of split thresholds (chooses the default).
fn thresholds(c: &mut Criterion) {
    let n = 100_000;
    let spheres = bench_set(n);
    let mut g = c.benchmark_group("threshold_100k");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(2));
    for t in [16usize, 24, 32, 48, 64, 96, 128] {
        let mut tree = Octree::new(OctreeConfig {
            split_threshold: t,
            ..OctreeConfig::default()
        });
        let mut out = Vec::new();
        g.bench_function(BenchmarkId::from_parameter(t), |b| {
            b.iter_custom(|iters| {
                let t0 = Instant::now();
                for _ in 0..iters {
                    tree.build(black_box(&spheres));
                    tree.pairs(&mut out);
                    black_box(out.len());
                }
                let d = t0.elapsed();
                record(&format!("threshold/{t}"), iters, d);
                d
            });
        });
    }
    g.finish();
}

/// Frame coherence at 100k: [`CoherentPairs`] on a resting set (two copies jittered by 1 % of
/// the margin alternate, so every call reuses the tree) against the rebuild.
fn coherent(c: &mut Criterion) {
    let n = 100_000;
    let spheres = bench_set(n);
    let margin = 0.25 * R_LO;
    let mut rng = SplitMix64::new(2);
    let jittered: Vec<Vec<Sphere>> = (0..2)
        .map(|_| {
            spheres
                .iter()
                .map(|s| {
                    let d = rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0));
                    Sphere::new(s.centre + d * (0.01 * margin / 3f64.sqrt()), s.radius)
                })
                .collect()
        })
        .collect();
    let mut g = c.benchmark_group("coherent_100k");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(2));
    let mut bp = CoherentPairs::new(OctreeConfig::default(), margin);
    let mut out = Vec::new();
    bp.pairs(&spheres, &mut out);
    let mut k = 0;
    g.bench_function("reuse", |b| {
        b.iter_custom(|iters| {
            let t = Instant::now();
            for _ in 0..iters {
                k += 1;
                let rebuilt = bp.pairs(black_box(&jittered[k % 2]), &mut out);
                assert!(!rebuilt);
                black_box(out.len());
            }
            let d = t.elapsed();
            record("coherent/reuse", iters, d);
            d
        });
    });
    g.finish();
}

fn summary() {
    println!("\nbroad phase summary (median of criterion samples, single thread)");
    println!(
        "{:>9} {:>9} {:>10} {:>11} {:>10} {:>9} {:>9} {:>8} {:>8}",
        "spheres",
        "pairs",
        "octree ms",
        "ns/sphere",
        "ns/pair",
        "SAP ms",
        "brute ms",
        "SAP/oct",
        "bru/oct"
    );
    for n in SIZES {
        let Some(oct) = median(&format!("octree/{n}")) else {
            continue;
        };
        let spheres = bench_set(n);
        let mut tree = Octree::default();
        let mut out = Vec::new();
        tree.build(&spheres);
        tree.pairs(&mut out);
        let pairs = out.len();
        let sap = median(&format!("sap/{n}"));
        let brute = median(&format!("brute/{n}"));
        let ms = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.2}", x * 1e3));
        let ratio = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.1}", x / oct));
        println!(
            "{:>9} {:>9} {:>10.2} {:>11.1} {:>10.1} {:>9} {:>9} {:>8} {:>8}",
            n,
            pairs,
            oct * 1e3,
            oct * 1e9 / n as f64,
            oct * 1e9 / pairs.max(1) as f64,
            ms(sap),
            ms(brute),
            ratio(sap),
            ratio(brute),
        );
        let st = tree.stats();
        println!(
            "          octree: {} nodes, {} leaves, depth {}, {} entries ({:.2} per sphere), {} narrow tests ({:.1} per sphere)",
            st.nodes,
            st.leaves,
            st.depth,
            st.entries,
            st.entries as f64 / n as f64,
            st.narrow_tests,
            st.narrow_tests as f64 / n as f64
        );
    }
    let mut line = String::new();
    for t in [16usize, 24, 32, 48, 64, 96, 128] {
        if let Some(x) = median(&format!("threshold/{t}")) {
            line += &format!("  {t}: {:.1}", x * 1e9 / 100_000.0);
        }
    }
    if !line.is_empty() {
        println!("ns/sphere at 100k by split_threshold:{line}");
    }
    if let (Some(reuse), Some(rebuild)) = (median("coherent/reuse"), median("octree/100000")) {
        println!(
            "coherent at 100k, resting set: reuse {:.1} ns/sphere, rebuild {:.1} ns/sphere ({:.1}x)",
            reuse * 1e9 / 100_000.0,
            rebuild * 1e9 / 100_000.0,
            rebuild / reuse
        );
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    broad_phase(&mut c);
    thresholds(&mut c);
    coherent(&mut c);
    c.final_summary();
    summary();
}
