//! The scene memory estimate (`scene::budget`) against the heap actually used, measured with a
//! counting allocator: the peak of parsing, and the peak of the scene plus the world built from
//! it and stepped. The per-item figures were fitted on other sizes (named in `budget.rs`); here
//! every estimate must cover the measured peak and, where the scene's own items dominate the
//! fixed part, stay within 2x of it.
//!
//! One test in this binary, so no other test's allocations are counted with it. Cost: about
//! 2 s at the test profile.

use std::path::Path;
use vsim_sim_runner::{Scene, World};

/// (measured peak of loading, measured peak of scene + world, the scene's estimate).
fn measure(text: &str, steps: u32) -> (u64, u64, vsim_sim_runner::scene::MemoryEstimate) {
    let mut scene = None;
    let parse = allocation_counter::measure(|| {
        scene = Some(Scene::from_bytes(Path::new("m.toml"), text.as_bytes()).unwrap());
    });
    let s = scene.unwrap();
    let world = allocation_counter::measure(|| {
        let mut w = World::new(&s).unwrap();
        for _ in 0..steps {
            w.step().unwrap();
        }
    });
    let resident = u64::try_from(parse.bytes_current).unwrap();
    (parse.bytes_max, resident + world.bytes_max, s.memory)
}

fn pit(section: &str, n: u64, extra: &str) -> String {
    format!(
        "[world]\ndt = 0.016666666666666666\n[[obstacles.boxes]]\nmin = [-12.0, 0.0, -12.0]\nmax = [12.0, 60.0, 12.0]\nkind = \"walls\"\n[{section}]\n{extra}\n[[{section}.random]]\ncount = {n}\nseed = 7\nmin = [-11.5, 0.2, -11.5]\nmax = [11.5, 59.5, 11.5]\nradius = [0.1, 0.3]\nmass = 0.5\nspeed = 1.0\n"
    )
}

#[test]
fn estimate_covers_the_measured_peak_within_2x() {
    let mut cases: Vec<(String, String, u32, bool)> = Vec::new();
    cases.push((
        "particles 5000".into(),
        pit("particles", 5000, ""),
        30,
        true,
    ));
    cases.push((
        "rigid 5000, rotation".into(),
        pit("rigid", 5000, "rotation = true"),
        30,
        true,
    ));
    for integrator in ["symplectic_euler", "implicit_euler", "verlet", "bdf2"] {
        cases.push((
            format!("cloth 120x120 {integrator}"),
            format!(
                "[world]\ndt = 0.01\n[cloth]\nnu = 120\nnv = 120\nintegrator = \"{integrator}\"\npins = \"edge\"\n"
            ),
            3,
            true,
        ));
    }
    for solver in ["direct", "gauss_seidel"] {
        cases.push((
            format!("rope 30000 {solver}"),
            format!(
                "[world]\ndt = 0.01\n[[ropes]]\nparticles = 30000\nstart = [0.0, 0.0, 0.0]\nend = [30.0, 0.0, 0.0]\nmass = 0.1\nsolver = \"{solver}\"\niterations = 5\n"
            ),
            2,
            true,
        ));
    }
    for method in ["implicit_newton = 2", "implicit_bdf2 = 2"] {
        cases.push((
            format!("rope 5000 {method}"),
            format!(
                "[world]\ndt = 0.01\n[[ropes]]\nparticles = 5000\nstart = [0.0, 0.0, 0.0]\nend = [5.0, 0.0, 0.0]\nmass = 0.1\nend_mass = 100.0\n{method}\n"
            ),
            2,
            true,
        ));
    }
    let n = 2500;
    let mut chain = String::from("[world]\ndt = 0.001\n[springs]\n");
    let mut listed = String::from("[world]\ndt = 0.01\n");
    for k in 0..n {
        chain += &format!(
            "[[springs.particles]]\nposition = [{k}.0, 0.0, 0.0]\nmass = 1.0\npinned = {}\n",
            k == 0
        );
        listed += &format!(
            "[[particles.spheres]]\nposition = [{}.0, 1.0, {}.0]\nmass = 1.0\nradius = 0.1\n",
            k % 50,
            k / 50
        );
    }
    for k in 1..n {
        chain += &format!(
            "[[springs.links]]\na = {}\nb = {k}\nstiffness = 10.0\n",
            k - 1
        );
    }
    cases.push(("springs chain 2500".into(), chain, 3, true));
    cases.push(("2500 listed spheres".into(), listed, 3, true));
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            cases.push((name, text, 60, false));
        }
    }
    let mut report = Vec::new();
    for (name, text, steps, tight) in &cases {
        let (parse, world, estimate) = measure(text, *steps);
        let measured = parse.max(world);
        let total = estimate.total();
        report.push(format!(
            "{name}: measured {measured} (parse {parse}, world {world}), estimate {total} ({:.2}x)",
            total as f64 / measured as f64
        ));
        // Loading holds the parser's tree and then the validated scene (generated spheres
        // included): it must fit the whole estimate; the world must fit the world's part.
        assert!(
            total >= parse,
            "{name}: loading measured {parse} > estimated {total}"
        );
        assert!(
            estimate.world() >= world,
            "{name}: world measured {world} > estimated {}",
            estimate.world()
        );
        if *tight {
            assert!(
                total <= 2 * measured,
                "{name}: estimate {total} more than 2x the measured {measured}"
            );
        }
    }
    println!("{}", report.join("\n"));
}
