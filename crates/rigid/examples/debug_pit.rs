//! debug
use vsim_rigid::scenes::sphere_pit;
use vsim_math::{Vec3, Sphere};
use vsim_octree::{Octree, OctreeConfig, reference::brute_force_pairs};
fn main() {
    let scene = sphere_pit(300, 0.1, 0.3, 1.5, 7);
    let mut sys = scene.build().unwrap();
    let h = 1.0/60.0;
    let g = Vec3::new(0.0, -9.81, 0.0);
    let mut tree = Octree::new(OctreeConfig::default());
    let (mut p1, mut p2) = (Vec::new(), Vec::new());
    for k in 0..200 {
        let sw: Vec<Sphere> = (0..sys.len()).map(|i| vsim_rigid::swept_sphere(sys.positions()[i], sys.velocities()[i], g, sys.radii()[i], h)).collect();
        tree.build(&sw); tree.pairs(&mut p1); brute_force_pairs(&sw, &mut p2);
        p1.sort(); p2.sort();
        if p1 != p2 { println!("step {k}: octree {} brute {}", p1.len(), p2.len()); }
        let st = sys.step(h).unwrap();
        // brute penetration
        let (x, r) = (sys.positions(), sys.radii());
        let mut worst = (0.0, 0, 0);
        for i in 0..x.len() { for j in i+1..x.len() { let p = r[i]+r[j]-x[i].distance(x[j]); if p > worst.0 { worst = (p, i, j); } } }
        if k % 10 == 0 || worst.0 > st.max_penetration + 1e-9 { println!("{k}: brute {:?} stats {:.3e} contacts {}", worst, st.max_penetration, st.contacts); }
    }
}
