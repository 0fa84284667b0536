//! One frame of the world, copied out of its frame view so it can be drawn later (the renderer
//! first runs the scene, then fits the camera to everything that moved, then draws).

use vsim_math::{Aabb, Real, Vec3};
use vsim_sim_runner::World;

/// A triangle mesh (a cloth) of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshFrame {
    /// Vertex positions, m.
    pub positions: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// The drawable state of the world at one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// The step it was taken at.
    pub step: u64,
    /// Simulated time, s.
    pub time: Real,
    /// Spheres as (centre, radius), in id order.
    pub bodies: Vec<(Vec3, Real)>,
    /// Meshes (cloth).
    pub meshes: Vec<MeshFrame>,
    /// Polylines (ropes).
    pub polylines: Vec<Vec<Vec3>>,
}

impl Snapshot {
    /// Copies the world's frame view.
    #[must_use]
    pub fn capture(world: &World) -> Self {
        let mut s = Self {
            step: world.step_count(),
            time: world.time(),
            ..Self::default()
        };
        world.for_each_body(|_, x, _, r| s.bodies.push((x, r)));
        world.for_each_mesh(|m| {
            s.meshes.push(MeshFrame {
                positions: m.positions.to_vec(),
                triangles: m.triangles.to_vec(),
            });
        });
        world.for_each_polyline(|p| s.polylines.push(p.positions.to_vec()));
        s
    }

    /// The box holding every sphere, vertex and rope particle, or `None` when there is none.
    /// Non-finite positions are skipped.
    #[must_use]
    pub fn bounds(&self) -> Option<Aabb> {
        let mut b: Option<Aabb> = None;
        let mut add = |lo: Vec3, hi: Vec3| {
            if lo.is_finite() && hi.is_finite() {
                let next = Aabb::new(lo, hi);
                b = Some(b.map_or(next, |b| b.union(&next)));
            }
        };
        for &(x, r) in &self.bodies {
            add(x - Vec3::splat(r), x + Vec3::splat(r));
        }
        for m in &self.meshes {
            for &p in &m.positions {
                add(p, p);
            }
        }
        for l in &self.polylines {
            for &p in l {
                add(p, p);
            }
        }
        b
    }
}
