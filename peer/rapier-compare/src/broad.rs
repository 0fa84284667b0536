//! Broad phase: vsim's octree (rebuild + pairs, and the frame-coherent refit + pairs) beside
//! parry's BVH (build + self traversal, Rapier's own broad-phase structure), on the set of the
//! octree's criterion benchmark: `n` spheres, radii uniform in [0.05, 0.15], centres uniform in
//! a cube sized for a 30 % volume fraction, SplitMix64 seed 1. Both report exactly the pairs
//! with `|c_i - c_j| <= r_i + r_j` (parry's AABB pairs are filtered by the same exact test, in
//! f64); the counts are checked equal. Mean thread CPU time of `reps` repetitions
//! ([`crate::thread_cpu`]), single thread.

use rapier3d::parry::bounding_volume::Aabb as PAabb;
use rapier3d::parry::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};
use rapier3d::prelude::Vector;
use std::hint::black_box;
use crate::thread_cpu;
use vsim_math::{Real, Sphere, SplitMix64, Vec3};
use vsim_octree::{CoherentPairs, Octree, OctreeConfig};

/// The benchmark set of `n` spheres (the same as `crates/octree/benches/broad_phase.rs`).
pub fn bench_set(n: usize) -> Vec<Sphere> {
    let (r_lo, r_hi, fraction): (Real, Real, Real) = (0.05, 0.15, 0.3);
    let mean_r3 = (r_hi.powi(4) - r_lo.powi(4)) / (4.0 * (r_hi - r_lo));
    let volume = n as Real * 4.0 / 3.0 * std::f64::consts::PI * mean_r3 / fraction;
    let half = 0.5 * volume.cbrt();
    let mut rng = SplitMix64::new(1);
    (0..n)
        .map(|_| {
            let c = rng.uniform_vec(Vec3::splat(-half), Vec3::splat(half));
            Sphere::new(c, rng.uniform(r_lo, r_hi))
        })
        .collect()
}

/// One method's result.
pub struct BroadRun {
    pub method: String,
    /// Mean thread CPU seconds per call.
    pub s: f64,
    pub pairs: usize,
}

/// Runs every method `reps` times on `n` spheres.
pub fn run(n: usize, reps: usize) -> Vec<BroadRun> {
    let spheres = bench_set(n);
    let mut out = Vec::new();
    let mut runs = Vec::new();
    // vsim octree, rebuild + pairs.
    let mut tree = Octree::new(OctreeConfig::default());
    let c0 = thread_cpu();
    for _ in 0..reps {
        tree.build(black_box(&spheres));
        tree.pairs(&mut out);
    }
    runs.push(BroadRun {
        method: "vsim octree: build + pairs".into(),
        s: (thread_cpu() - c0) / reps as f64,
        pairs: out.len(),
    });
    // vsim frame-coherent broad phase on a resting set: two copies jittered by 1 % of the
    // margin (0.25 of the smallest radius) alternate, so every call checks drift and filters
    // the cached candidates without a rebuild.
    let margin = 0.25 * 0.05;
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
    let mut bp = CoherentPairs::new(OctreeConfig::default(), margin);
    bp.pairs(&spheres, &mut out);
    let c0 = thread_cpu();
    for k in 0..reps {
        let rebuilt = bp.pairs(black_box(&jittered[k % 2]), &mut out);
        assert!(!rebuilt, "a 1 % jitter must not rebuild");
    }
    runs.push(BroadRun {
        method: "vsim CoherentPairs, resting set (reuse: drift check + candidate filter)".into(),
        s: (thread_cpu() - c0) / reps as f64,
        pairs: out.len(),
    });
    // parry BVH (f32 boxes), build + self traversal, exact test on the pairs.
    let mut np = 0;
    let c0 = thread_cpu();
    for _ in 0..reps {
        let boxes: Vec<PAabb> = spheres
            .iter()
            .map(|s| {
                let c = s.centre;
                // Padded by a millionth so f32 rounding drops no touching pair.
                let r = s.radius + (c.abs().max_element() + s.radius) * 1e-6;
                PAabb::new(
                    Vector::new((c.x - r) as f32, (c.y - r) as f32, (c.z - r) as f32),
                    Vector::new((c.x + r) as f32, (c.y + r) as f32, (c.z + r) as f32),
                )
            })
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
        let mut ws = BvhWorkspace::default();
        let mut pairs: Vec<[u32; 2]> = Vec::new();
        bvh.traverse_bvtt_single_tree::<false>(&mut ws, &mut |a, b| {
            if spheres[a as usize].overlaps(&spheres[b as usize]) {
                pairs.push([a.min(b), a.max(b)]);
            }
        });
        np = pairs.len();
        black_box(pairs);
    }
    runs.push(BroadRun {
        method: "parry 0.31 BVH (binned): build + self traversal".into(),
        s: (thread_cpu() - c0) / reps as f64,
        pairs: np,
    });
    runs
}
