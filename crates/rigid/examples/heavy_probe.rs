//! Probe (issue 11): the heavy sphere on the settled 1000-sphere pile with the joint solve.
use std::time::Instant;
use vsim_rigid::ContactMethod;
use vsim_rigid::contact::RigidConfig;
use vsim_testkit::scenes::rigid::{heavy_on_settled_pile, pit};

fn main() {
    let env = |k: &str, d: f64| std::env::var(k).ok().map_or(d, |v| v.parse().unwrap());
    let ratio = env("RATIO", 1000.0);
    let mu = env("MU", 1.0);
    let passes = env("PASSES", 4.0) as u32;
    let steps = env("STEPS", 60.0) as usize;
    let direct = env("DIRECT", 1.0) > 0.0;
    let pile = pit(1000, 0.05, 0.15, 1.5, 0.5, RigidConfig::default(), 7);
    let t = Instant::now();
    let rest = heavy_on_settled_pile(&pile, 5.0, 3.0, 1.0, RigidConfig::default()).unwrap();
    eprintln!("settled in {:.1} s", t.elapsed().as_secs_f64());
    let mut sc = rest.clone();
    let k = sc.spheres.len() - 1;
    for s in &mut sc.spheres {
        s.friction = mu;
    }
    sc.spheres[k].mass *= ratio;
    sc.config.substeps = env("SUBSTEPS", 1.0) as u32;
    sc.config.iterations = env("ITERS", 20.0) as u32;
    if direct {
        sc.config.solver = ContactMethod::Direct;
        sc.config.friction_passes = passes;
    }
    let mut sys = sc.build().unwrap();
    let (y0, r) = (sc.spheres[k].position.y, sc.spheres[k].radius);
    let scale = sc.potential_scale();
    let mut tot = 0.0;
    for i in 0..steps {
        let t = Instant::now();
        let st = sys.step(sc.h).unwrap();
        let dt = t.elapsed().as_secs_f64() * 1e3;
        tot += dt;
        let s = st.solve;
        let sink = (y0 - sys.positions()[k].y) / r;
        println!(
            "{i:4} sink {sink:.3e} ke {:.2e} ms {dt:7.1} rounds {} full {} maxr {} unconv {} open {} prim {} direct {} rows {} nnz {}",
            sys.kinetic_energy() / scale,
            s.rounds,
            s.primal_full_steps,
            s.max_island_rounds,
            s.primal_unconverged,
            s.primal_open_bounds,
            s.primal_islands,
            s.direct_islands,
            st.contacts,
            s.factor_nnz
        );
    }
    println!("mean ms/step {:.1}", tot / steps as f64);
}
