//! Experiment (issue 11): a heavy sphere on the settled 1000-sphere pile.
use std::time::Instant;
use vsim_math::Real;
use vsim_rigid::RigidConfig;
use vsim_spook_solver::ContactMethod;
use vsim_testkit::scenes::rigid::{heavy_on_settled_pile, pit};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ratio: Real = args.get(1).map_or(1000.0, |s| s.parse().unwrap());
    let mu: Real = args.get(2).map_or(1.0, |s| s.parse().unwrap());
    let steps: usize = args.get(3).map_or(60, |s| s.parse().unwrap());
    let method = match args.get(4).map(String::as_str) {
        Some("pgs") => ContactMethod::Pgs,
        Some("auto") => ContactMethod::Auto,
        _ => ContactMethod::Direct,
    };
    let pile = pit(1000, 0.05, 0.15, 1.5, 0.5, RigidConfig::default(), 7);
    let t = Instant::now();
    let mut sc = heavy_on_settled_pile(&pile, 5.0, 3.0, 1.0, RigidConfig::default()).unwrap();
    eprintln!("settled in {:.1} s", t.elapsed().as_secs_f64());
    let k = sc.spheres.len() - 1;
    for s in &mut sc.spheres {
        s.friction = mu;
    }
    sc.spheres[k].mass *= ratio;
    sc.config.solver = method;
    let mut sys = sc.build().unwrap();
    let (y0, r) = (sc.spheres[k].position.y, sc.spheres[k].radius);
    let scale = sc.potential_scale();
    let t = Instant::now();
    for i in 0..steps {
        let t1 = Instant::now();
        let st = sys.step(sc.h).unwrap();
        let dt = t1.elapsed().as_secs_f64();
        let sink = (y0 - sys.positions()[k].y) / r;
        if i < 5 || i % 10 == 0 || i + 1 == steps {
            println!(
                "step {i}: sink {sink:.3e} r  vy {:.5e}  KE/PE {:.2e}  {:.1} ms  islands {} direct {} primal {} unconv {} rounds {} facts {} analyses {} nnz {}",
                sys.velocities()[k].y,
                sys.kinetic_energy() / scale,
                dt * 1e3,
                st.solve.islands,
                st.solve.direct_islands,
                st.solve.primal_islands,
                st.solve.primal_unconverged,
                st.solve.rounds,
                st.solve.factorisations,
                st.solve.analyses,
                st.solve.factor_nnz,
            );
        }
    }
    eprintln!("{steps} steps in {:.1} s", t.elapsed().as_secs_f64());
}
