//! Probe (issue 11): the heavy sphere on the settled 1000-sphere pile; separates solver
//! error (penetration) from the pile's rearrangement (slip at the contacts, height).
//!
//! `cargo run --release -p vsim-rigid --example heavy_pile_probe` with the environment
//! variables `RATIO` (1000), `MU` (1), `SECONDS` (5), `METHOD` (0 auto, 1 pgs, 2 direct),
//! `ITERS` (20), `SUBSTEPS` (1), `HDIV` (1: `h = 1/(60 HDIV)`), `EVERY` (60 steps a line).
//! With `SCENE=path` it writes the heavy sphere on the settled pile (`RATIO`, `MU`, shipped
//! solver defaults) as a scene file and exits: `scenes/heavy_on_pile.toml`.
use std::time::Instant;
use vsim_math::{Real, Vec3};
use vsim_rigid::ContactMethod;
use vsim_rigid::contact::RigidConfig;
use vsim_testkit::scenes::rigid::{heavy_on_settled_pile, pit};

fn main() {
    let env = |k: &str, d: f64| std::env::var(k).ok().map_or(d, |v| v.parse().unwrap());
    let ratio = env("RATIO", 1000.0);
    let mu = env("MU", 1.0);
    let seconds = env("SECONDS", 5.0);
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
    if let Ok(path) = std::env::var("SCENE") {
        write_scene(&path, &sc, ratio, mu);
        return;
    }
    sc.config.substeps = env("SUBSTEPS", 1.0) as u32;
    sc.config.iterations = env("ITERS", 20.0) as u32;
    sc.config.solver = match env("METHOD", 0.0) as u32 {
        0 => ContactMethod::Auto,
        1 => ContactMethod::Pgs,
        _ => ContactMethod::Direct,
    };
    sc.h /= env("HDIV", 1.0);
    let x0: Vec<Vec3> = sc.spheres.iter().map(|s| s.position).collect();
    let rad: Vec<Real> = sc.spheres.iter().map(|s| s.radius).collect();
    let rmin = rad.iter().copied().fold(Real::INFINITY, Real::min);
    // Pairs touching at the start (gap within 1e-3 r_min).
    let mut pairs = Vec::new();
    for a in 0..x0.len() {
        for b in a + 1..x0.len() {
            let d = (x0[b] - x0[a]).length();
            if d - rad[a] - rad[b] < 1e-3 * rmin {
                pairs.push((a, b));
            }
        }
    }
    let height = |x: &[Vec3]| {
        // Mean height of the 50 highest pile spheres (excluding the heavy one).
        let mut ys: Vec<Real> = x[..k].iter().map(|p| p.y).collect();
        ys.sort_by(|a, b| b.partial_cmp(a).unwrap());
        ys[..50].iter().sum::<Real>() / 50.0
    };
    let h0 = height(&x0);
    let mut sys = sc.build().unwrap();
    let (y0, r) = (sc.spheres[k].position.y, sc.spheres[k].radius);
    let scale = sc.potential_scale();
    let steps = (seconds / sc.h).round() as usize;
    let every = env("EVERY", 60.0) as usize;
    let mut tot = 0.0;
    let mut pen_max: Real = 0.0;
    println!(
        "# ratio {ratio} mu {mu} method {:?} iters {} substeps {} h {:.5} pairs {}",
        sc.config.solver,
        sc.config.iterations,
        sc.config.substeps,
        sc.h,
        pairs.len()
    );
    for i in 0..steps {
        let t = Instant::now();
        let st = sys.step(sc.h).unwrap();
        tot += t.elapsed().as_secs_f64() * 1e3;
        pen_max = pen_max.max(st.max_penetration);
        if (i + 1) % every == 0 || i + 1 == steps {
            let x = sys.positions();
            let sink = (y0 - x[k].y) / r;
            // Slip: relative tangential displacement at the initially touching pairs.
            let (mut slip_max, mut slip_sum, mut heavy_slip): (Real, Real, Real) = (0.0, 0.0, 0.0);
            for &(a, b) in &pairs {
                let n = (x0[b] - x0[a]).normalize();
                let dd = (x[b] - x0[b]) - (x[a] - x0[a]);
                let t = (dd - n * n.dot(dd)).length();
                slip_max = slip_max.max(t);
                slip_sum += t;
                if b == k {
                    heavy_slip = heavy_slip.max(t);
                }
            }
            let mut disp_max: Real = 0.0;
            for j in 0..k {
                disp_max = disp_max.max((x[j] - x0[j]).length());
            }
            println!(
                "t {:6.2} sink/r {sink:.4e} pen/rmin {:.3e} (max {:.3e}) slip mean/rmin {:.3e} max/rmin {:.3e} heavy/rmin {:.3e} disp max/rmin {:.3e} height {:+.3e} ke {:.2e} ms/step {:.1} direct {} rounds {} fallbacks {}",
                (i + 1) as Real * sc.h,
                st.max_penetration / rmin,
                pen_max / rmin,
                slip_sum / pairs.len() as Real / rmin,
                slip_max / rmin,
                heavy_slip / rmin,
                disp_max / rmin,
                (height(x) - h0) / rmin,
                sys.kinetic_energy() / scale,
                tot / (i + 1) as f64,
                st.solve.direct_rows,
                st.solve.max_island_rounds,
                st.solve.fallbacks,
            );
        }
    }
}

/// The scene file of `sc` (a `BoxInside` and listed spheres, shipped solver defaults).
fn write_scene(path: &str, sc: &vsim_testkit::scenes::rigid::RigidScene, ratio: Real, mu: Real) {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Issue 11: one sphere {ratio}x the mean mass resting on a settled pile of 1 000 random spheres\n\
         # (radii 0.05..0.15, density 1, friction {mu}, no rotation), h = 1/60, shipped solver defaults.\n\
         # Generated by `SCENE=scenes/heavy_on_pile.toml cargo run --release -p vsim-rigid --example\n\
         # heavy_pile_probe` from vsim_testkit's heavy_on_settled_pile (the 1000-sphere pit, seed 7,\n\
         # settled 5 s; the extra sphere at the mean mass 3 s more; then its mass x{ratio}, every\n\
         # velocity 0). The static-capacity oracle says this configuration can carry the load at rest\n\
         # (verify rigid/heavy_on_pile), and a converged reference (projected Gauss-Seidel at 10 000\n\
         # sweeps) keeps the top within 0.15 % of its radius; the shipped defaults (20-sweep\n\
         # Gauss-Seidel: the island has ~2 450 rows, above auto's direct cap of 512) let it sink\n\
         # through the pile by several radii within 5 s (docs/physics.md#heavy-on-pile).\n"
    );
    let _ = writeln!(
        t,
        "[world]\ndt = {:?}\nsteps = 3600\ngravity = [0.0, -9.81, 0.0]\n",
        sc.h
    );
    for st in &sc.statics {
        if let vsim_rigid::StaticShape::BoxInside(b) = st {
            let _ = writeln!(
                t,
                "[[obstacles.boxes]]\nmin = [{:?}, {:?}, {:?}]\nmax = [{:?}, {:?}, {:?}]\nkind = \"walls\"\n",
                b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
            );
        }
    }
    let _ = writeln!(t, "[rigid]\nspheres = [");
    for s in &sc.spheres {
        let p = s.position;
        let _ = writeln!(
            t,
            "  {{ position = [{:?}, {:?}, {:?}], mass = {:?}, radius = {:?}, restitution = {:?}, friction = {:?} }},",
            p.x, p.y, p.z, s.mass, s.radius, s.restitution, s.friction
        );
    }
    let _ = writeln!(t, "]");
    std::fs::write(path, t).expect("scene written");
}
