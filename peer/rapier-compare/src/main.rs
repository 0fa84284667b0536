//! The same scenes in vsim and in Rapier 0.36 (`rapier3d`, f32), side by side in one process:
//! step time and each scene's quality figure, with ratios. Run by `cargo xtask compare`;
//! writes `<out>/compare.md` and `<out>/compare.csv`.
//!
//! Scenes: the sphere pit (1k, 10k), the heavy-topped column, the rope with a 1000x heavy end
//! (Rapier impulse and multibody spherical joints), the bouncing ball, the pinned cloth.
//! Both engines step at h = 1/60 s with their default solver settings unless stated. Rapier is
//! built in f32 (the `rapier3d` crate); vsim is f64.

use rapier3d::prelude::*;
mod broad;
mod pit;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;
use vsim_math::Vec3 as DV;
use vsim_octree::{Octree, OctreeConfig};
use vsim_rigid::{
    ParticleConfig, ParticleSystem, RigidConfig, RigidSpheres, SphereDesc, StaticShape,
};
use vsim_spook_solver::RopeMethod;
use vsim_testkit::scenes::rope::heavy_end_rope;
use vsim_springs::{ClothBuilder, DivergenceLimits, Integrator, PinSet};

const H: f64 = 1.0 / 60.0;

/// CPU time of the calling thread in seconds (`/proc/thread-self/schedstat`, first field;
/// the wall clock since the first call where that file does not exist). On the shared machine
/// the wall clock also counts the time a thread waited for a core. The clock advances in
/// scheduler ticks (~4 ms), so it times batches (a round of pit steps, all repetitions of a
/// broad phase), never single short calls.
pub(crate) fn thread_cpu() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or_else(
            || START.get_or_init(Instant::now).elapsed().as_secs_f64(),
            |ns| ns as f64 * 1e-9,
        )
}

pub(crate) fn v32(v: DV) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}
pub(crate) fn v64(v: Vector) -> DV {
    DV::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn rapier_world() -> PhysicsWorld {
    let mut w = PhysicsWorld::default();
    w.integration_parameters.dt = H as f32;
    w
}

/// One engine's result on a scene.
struct Run {
    engine: String,
    /// Mean wall time per step [s].
    step_s: f64,
    /// The quality figure (smaller is better), in the scene's unit.
    quality: f64,
    /// Other figures, as text.
    note: String,
}

struct Scene {
    name: String,
    setup: String,
    quality: String,
    runs: Vec<Run>,
}

/// Penetration depths [m] of every overlapping sphere pair and sphere-wall contact.
pub(crate) fn penetrations(p: &[DV], r: &[f64], bounds: Option<(DV, DV)>) -> Vec<f64> {
    let spheres: Vec<vsim_math::Sphere> = p
        .iter()
        .zip(r)
        .map(|(c, r)| vsim_math::Sphere::new(*c, *r))
        .collect();
    let mut tree = Octree::new(OctreeConfig::default());
    tree.build(&spheres);
    let mut pairs = Vec::new();
    tree.pairs(&mut pairs);
    let mut d: Vec<f64> = pairs
        .iter()
        .map(|&[a, b]| r[a as usize] + r[b as usize] - (p[a as usize] - p[b as usize]).length())
        .filter(|x| *x > 0.0)
        .collect();
    if let Some((lo, hi)) = bounds {
        for (c, r) in p.iter().zip(r) {
            for k in 0..3 {
                d.push(r - (c[k] - lo[k]));
                d.push(r - (hi[k] - c[k]));
            }
        }
        d.retain(|x| *x > 0.0);
    }
    d.sort_by(f64::total_cmp);
    d
}

pub(crate) fn pct(d: &[f64], q: f64) -> f64 {
    if d.is_empty() {
        0.0
    } else {
        d[((d.len() - 1) as f64 * q).round() as usize]
    }
}

fn column(seconds: f64) -> Scene {
    let (n, r, heavy) = (10usize, 1.0, 1000.0);
    let steps = (seconds / H).round() as usize;
    let top0 = r + 2.0 * r * (n - 1) as f64;
    let spheres: Vec<SphereDesc> = (0..n)
        .map(|i| {
            let mut s = SphereDesc::new(
                DV::new(0.0, r + 2.0 * r * i as f64, 0.0),
                r,
                if i == n - 1 { heavy } else { 1.0 },
            );
            s.restitution = 0.0;
            s.friction = 0.3;
            s
        })
        .collect();
    let floor = StaticShape::Plane {
        normal: DV::Y,
        offset: 0.0,
    };
    let mut sys =
        ParticleSystem::new(ParticleConfig::default(), &spheres, &[floor]).expect("valid column");
    let t0 = Instant::now();
    for _ in 0..steps {
        sys.step(H).expect("no divergence");
    }
    let vs = t0.elapsed().as_secs_f64() / steps as f64;
    let sink_v = top0 - sys.positions()[n - 1].y;
    // vsim's SPOOK contacts with the exact chain solve of the normal rows.
    let mut rb = RigidSpheres::new(RigidConfig::default(), &spheres, &[floor]).expect("column");
    let t0 = Instant::now();
    for _ in 0..steps {
        rb.step(H).expect("no divergence");
    }
    let vr = t0.elapsed().as_secs_f64() / steps as f64;
    let sink_rb = top0 - rb.positions()[n - 1].y;
    let mut w = rapier_world();
    w.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(0.0, -0.5, 0.0)),
        ColliderBuilder::cuboid(5.0, 0.5, 5.0)
            .friction(0.3)
            .restitution(0.0),
    );
    let hs: Vec<RigidBodyHandle> = spheres
        .iter()
        .map(|s| {
            w.insert(
                RigidBodyBuilder::dynamic().translation(v32(s.position)),
                ColliderBuilder::ball(r as f32)
                    .mass(s.mass as f32)
                    .restitution(0.0)
                    .friction(0.3),
            )
            .0
        })
        .collect();
    let t0 = Instant::now();
    for _ in 0..steps {
        w.step();
    }
    let rs = t0.elapsed().as_secs_f64() / steps as f64;
    let top = v64(w.bodies[hs[n - 1]].translation());
    let sink_r = top0 - top.y;
    let lateral = |x: f64, z: f64| (x * x + z * z).sqrt();
    Scene {
        name: "heavy-topped column".into(),
        setup: format!(
            "{n} spheres r = {r} m (mass 1 kg, the top one {heavy} kg) stacked on the floor, \
             e = 0, mu = 0.3, {seconds} s at h = 1/60"
        ),
        quality: "sink of the top sphere [m]".into(),
        runs: vec![
            Run {
                engine: "vsim SPOOK contacts".into(),
                step_s: vr,
                quality: sink_rb,
                note: format!(
                    "top lateral drift {:.2e} m",
                    lateral(rb.positions()[n - 1].x, rb.positions()[n - 1].z)
                ),
            },
            Run {
                engine: "vsim impulses".into(),
                step_s: vs,
                quality: sink_v,
                note: format!(
                    "top lateral drift {:.2e} m",
                    lateral(sys.positions()[n - 1].x, sys.positions()[n - 1].z)
                ),
            },
            Run {
                engine: "Rapier".into(),
                step_s: rs,
                quality: sink_r,
                note: format!("top lateral drift {:.2e} m", lateral(top.x, top.z)),
            },
        ],
    }
}

fn max_stretch(p: &[DV], l0: f64) -> f64 {
    p.windows(2)
        .map(|w| ((w[1] - w[0]).length() - l0).abs() / l0)
        .fold(0.0, f64::max)
}

fn rope(seconds: f64) -> Scene {
    let (n, ratio, l0) = (20usize, 1000.0, 0.1);
    let steps = (seconds / H).round() as usize;
    let mut runs = Vec::new();
    let base = RopeMethod::default();
    for (label, method) in [
        ("vsim plain SPOOK", base),
        (
            "vsim geometric stiffness + projection x1",
            RopeMethod {
                geometric_stiffness: 1.0,
                projection_iterations: 1,
                ..base
            },
        ),
    ] {
        let mut d = heavy_end_rope(n, ratio);
        d.method = method;
        let mut r = d.build().expect("scene");
        let mut worst: f64 = 0.0;
        let mut failed = None;
        let t0 = Instant::now();
        let mut done = 0;
        for k in 0..steps {
            if r.step(H).is_err() {
                failed = Some(k);
                break;
            }
            done += 1;
            worst = worst.max(max_stretch(r.positions(), l0));
        }
        runs.push(Run {
            engine: label.into(),
            step_s: t0.elapsed().as_secs_f64() / done.max(1) as f64,
            quality: if failed.is_some() {
                f64::INFINITY
            } else {
                worst
            },
            note: failed.map_or(String::new(), |k| format!("diverged at step {k}")),
        });
    }
    for multibody in [false, true] {
        let mut w = rapier_world();
        let mut hs = Vec::new();
        for i in 0..n {
            let m = if i == n - 1 { ratio } else { 1.0 };
            let b = if i == 0 {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            }
            .translation(Vector::new((l0 * i as f64) as f32, 0.0, 0.0))
            // A point mass needs some rotational inertia for a spherical joint: a solid sphere
            // of radius 0.02 m.
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                m as f32,
                Vector::splat((0.4 * m * 0.02 * 0.02) as f32),
            ))
            .can_sleep(false);
            hs.push(w.insert_body(b));
        }
        for i in 0..n - 1 {
            let j = SphericalJointBuilder::new()
                .local_anchor1(Vector::new(l0 as f32, 0.0, 0.0))
                .local_anchor2(Vector::ZERO);
            if multibody {
                w.insert_multibody_joint(hs[i], hs[i + 1], j);
            } else {
                w.insert_impulse_joint(hs[i], hs[i + 1], j);
            }
        }
        let mut worst: f64 = 0.0;
        let t0 = Instant::now();
        for _ in 0..steps {
            w.step();
            let p: Vec<DV> = hs.iter().map(|h| v64(w.bodies[*h].translation())).collect();
            worst = worst.max(max_stretch(&p, l0));
        }
        runs.push(Run {
            engine: if multibody {
                "Rapier multibody spherical joints".into()
            } else {
                "Rapier impulse spherical joints".into()
            },
            step_s: t0.elapsed().as_secs_f64() / steps as f64,
            quality: worst,
            note: String::new(),
        });
    }
    Scene {
        name: "rope, 1000x heavy end".into(),
        setup: format!(
            "{n} particles, links {l0} m, masses 1 kg, the end {ratio} kg, first pinned, \
             released horizontal, {seconds} s at h = 1/60 (Rapier: bodies with point-like \
             inertia joined by spherical joints anchored one link apart)"
        ),
        quality: "max relative link stretch over the run".into(),
        runs,
    }
}

fn bounce() -> Scene {
    let (h0, r, e) = (1.0, 0.1, 0.5);
    let steps = 240;
    let floor = StaticShape::Plane {
        normal: DV::Y,
        offset: 0.0,
    };
    let mut s = SphereDesc::new(DV::new(0.0, r + h0, 0.0), r, 1.0);
    s.restitution = e;
    s.friction = 0.3;
    let mut sys = ParticleSystem::new(ParticleConfig::default(), &[s], &[floor]).expect("ball");
    // The first rebound apex: the highest point after the first upward velocity.
    let apex = |ys: &[f64], vs: &[f64]| {
        let up = vs.iter().position(|v| *v > 0.0).unwrap_or(vs.len());
        ys[up..]
            .iter()
            .zip(&vs[up..])
            .take_while(|(_, v)| **v > -1e-9)
            .map(|(y, _)| *y)
            .fold(f64::NAN, f64::max)
    };
    let (mut ys, mut vs) = (Vec::new(), Vec::new());
    let t0 = Instant::now();
    for _ in 0..steps {
        sys.step(H).expect("no divergence");
        ys.push(sys.positions()[0].y - r);
        vs.push(sys.velocities()[0].y);
    }
    let vt = t0.elapsed().as_secs_f64() / steps as f64;
    let a_v = apex(&ys, &vs);
    let mut w = rapier_world();
    w.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(0.0, -0.5, 0.0)),
        ColliderBuilder::cuboid(5.0, 0.5, 5.0)
            .restitution(e as f32)
            .friction(0.3),
    );
    let (hb, _) = w.insert(
        RigidBodyBuilder::dynamic().translation(Vector::new(0.0, (r + h0) as f32, 0.0)),
        ColliderBuilder::ball(r as f32)
            .mass(1.0)
            .restitution(e as f32)
            .friction(0.3),
    );
    let (mut ys, mut vs) = (Vec::new(), Vec::new());
    let t0 = Instant::now();
    for _ in 0..steps {
        w.step();
        ys.push(f64::from(w.bodies[hb].translation().y) - r);
        vs.push(f64::from(w.bodies[hb].linvel().y));
    }
    let rt = t0.elapsed().as_secs_f64() / steps as f64;
    let a_r = apex(&ys, &vs);
    let want = e * e * h0;
    Scene {
        name: "bouncing ball".into(),
        setup: format!(
            "sphere r = {r} m dropped from {h0} m (lowest point) onto the floor, e = {e}, \
             h = 1/60; expected first rebound apex e^2 h0 = {want} m (sampled at steps)"
        ),
        quality: "|first rebound apex - e^2 h0| / (e^2 h0)".into(),
        runs: vec![
            Run {
                engine: "vsim".into(),
                step_s: vt,
                quality: (a_v - want).abs() / want,
                note: format!("apex {a_v:.4} m"),
            },
            Run {
                engine: "Rapier".into(),
                step_s: rt,
                quality: (a_r - want).abs() / want,
                note: format!("apex {a_r:.4} m"),
            },
        ],
    }
}

/// Largest relative stretch of the structural edges of an `n x n` grid (index `i * n + j`).
fn grid_strain(p: &[DV], p0: &[DV], n: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            let a = i * n + j;
            for b in [(i + 1 < n).then(|| a + n), (j + 1 < n).then(|| a + 1)]
                .into_iter()
                .flatten()
            {
                let l0 = (p0[a] - p0[b]).length();
                worst = worst.max(((p[a] - p[b]).length() - l0) / l0);
            }
        }
    }
    worst
}

fn cloth(seconds: f64) -> Scene {
    let n = 21usize;
    let steps = (seconds / H).round() as usize;
    let mut runs = Vec::new();
    let mut geometry = None;
    for (integrator, factor) in [
        (Integrator::SymplecticEuler, 1.0),
        (Integrator::ImplicitEuler, 1.0),
        (Integrator::ImplicitEuler, 1000.0),
    ] {
        let mut b = ClothBuilder::report()
            .integrator(integrator)
            .stiffness_factor(factor)
            .pins(PinSet::TwoCorners);
        b.v_extent = DV::new(0.0, -4.0, 0.0);
        let mut sys = b.build().expect("cloth");
        sys.set_limits(DivergenceLimits {
            max_strain: f64::INFINITY,
            max_kinetic_energy: f64::INFINITY,
        })
        .expect("limits");
        let p0 = sys.positions().to_vec();
        let pins: Vec<u32> = (0..p0.len())
            .filter(|&i| sys.is_pinned(i) == Some(true))
            .map(|i| i as u32)
            .collect();
        geometry.get_or_insert((p0.clone(), pins));
        let t0 = Instant::now();
        for _ in 0..steps {
            let _ = sys.step(H);
        }
        runs.push(Run {
            engine: format!("vsim {} k x{factor}", integrator.name()),
            step_s: t0.elapsed().as_secs_f64() / steps as f64,
            quality: grid_strain(sys.positions(), &p0, n),
            note: String::new(),
        });
    }
    let (p0, pins) = geometry.expect("one cloth ran");
    let mut w = rapier_world();
    let (o, du, dv) = (p0[0], p0[n] - p0[0], p0[1] - p0[0]);
    let h = w.insert_soft_body(
        SoftBodyBuilder::cloth(v32(o), v32(du), v32(dv), n, n)
            .mass(0.5)
            .pinned_particles(pins.iter().copied()),
    );
    let t0 = Instant::now();
    for _ in 0..steps {
        w.step();
    }
    let rt = t0.elapsed().as_secs_f64() / steps as f64;
    let p: Vec<DV> = w.soft_bodies[h].particle_positions().map(v64).collect();
    runs.push(Run {
        engine: "Rapier soft-body cloth (default material)".into(),
        step_s: rt,
        quality: grid_strain(&p, &p0, n),
        note: format!("{} particles", p.len()),
    });
    Scene {
        name: "pinned cloth".into(),
        setup: format!(
            "the report's cloth, {n} x {n} particles over 2 m x 4 m, mass 0.5 kg, hung by two \
             corners, {seconds} s at h = 1/60 (vsim: mass-spring, k = 0.5 x factor; Rapier: its \
             soft-body cloth with the same particles, pins and mass, default material: the \
             material models differ, so the strain compares what each gives by default)"
        ),
        quality: "max structural-edge strain at the end".into(),
        runs,
    }
}

/// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV line from fields.
fn csv_line(fields: &[String]) -> String {
    let mut l = fields
        .iter()
        .map(|f| csv_field(f))
        .collect::<Vec<_>>()
        .join(",");
    l.push('\n');
    l
}

const PIT_HEADER: &str = "scene,engine,rotation,settings,threads,step_ms,p99_end,max_end,p99_run,max_run,moving_end,settled,wall_ms\n";

fn pit_csv(file: &str, r: &pit::PitRun) -> String {
    csv_line(&[
        file.to_string(),
        r.engine.clone(),
        r.rotation.to_string(),
        r.settings.clone(),
        r.threads.to_string(),
        format!("{:.6}", r.step_s * 1e3),
        format!("{:.6e}", r.p99_end),
        format!("{:.6e}", r.max_end),
        format!("{:.6e}", r.p99_run),
        format!("{:.6e}", r.max_run),
        r.moving.to_string(),
        r.settled().to_string(),
        format!("{:.6}", r.wall_s * 1e3),
    ])
}

/// The markdown table of one pit's runs, with ratios to Rapier's defaults and best settled
/// single-thread run of the same rotation mode.
fn pit_md(md: &mut String, s: &pit::PitScene, runs: &[pit::PitRun]) {
    let _ = writeln!(
        md,
        "## {} ({} spheres, {} steps at h = 1/60)\n\n\
         Penetration relative to the smallest radius ({} m); \"run\" is the largest over the \
         sampled steps; settled: every sphere below {} m/s at the end (count of those still \
         moving otherwise). Best: the fastest settled single-thread Rapier run of the same \
         rotation mode. The bar of today's 20 sweeps: p99 at the end at most {} %. Step: thread \
         CPU time (one thread), wall: the wall clock of the same steps.\n\n\
         | engine | rotation | settings | threads | step [ms] | wall [ms] | p99 end | max end | p99 run | max run | settled | / Rapier defaults | / Rapier best |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|",
        s.file,
        s.spheres.len(),
        s.steps,
        s.min_r,
        pit::SETTLED_SPEED,
        pit::P99_BAR * 100.0
    );
    for r in runs {
        // The particle system does not rotate: its like-for-like peer is the locked Rapier.
        let def = pit::rapier_default(runs, r.rotation);
        let best = pit::rapier_best(runs, r.rotation);
        let ratio = |p: Option<&pit::PitRun>| {
            p.map_or("–".to_string(), |p| format!("{:.2}", r.step_s / p.step_s))
        };
        let pc = |x: f64| format!("{:.3} %", x * 100.0);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.3} | {:.3} | {} | {} | {} | {} | {} | {} | {} |",
            r.engine,
            if r.rotation { "on" } else { "off" },
            r.settings,
            r.threads,
            r.step_s * 1e3,
            r.wall_s * 1e3,
            pc(r.p99_end),
            pc(r.max_end),
            pc(r.p99_run),
            pc(r.max_run),
            if r.settled() {
                "yes".to_string()
            } else {
                format!("no ({} moving)", r.moving)
            },
            ratio(def),
            ratio(best),
        );
    }
    md.push('\n');
}

/// Reads the best Rapier settings written by the single-thread run (`rapier_best.csv`).
#[cfg(feature = "parallel")]
fn read_best(path: &std::path::Path) -> Vec<(String, bool, usize, f32)> {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some((
                f.first()?.to_string(),
                f.get(1)?.parse().ok()?,
                f.get(2)?.parse().ok()?,
                f.get(3)?.parse().ok()?,
            ))
        })
        .collect()
}

fn main() {
    let mut out = PathBuf::from("target/compare");
    let mut quick = false;
    let mut parallel_from: Option<PathBuf> = None;
    let mut threads = 2usize;
    let mut profile = false;
    let mut only: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = args.next().map(PathBuf::from).unwrap_or(out),
            "--quick" => quick = true,
            "--parallel-from" => parallel_from = args.next().map(PathBuf::from),
            "--threads" => threads = args.next().and_then(|t| t.parse().ok()).unwrap_or(2),
            "--profile" => profile = true,
            "--only" => only = args.next(),
            other => {
                eprintln!(
                    "rapier-compare: unknown argument {other:?} (use --out DIR, --quick, \
                     --parallel-from FILE, --threads N, --profile, --only broad)"
                );
                std::process::exit(2);
            }
        }
    }
    std::fs::create_dir_all(&out).expect("output folder");
    let scenes_dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes"));
    let pit_files: &[&str] = if quick {
        &["rigid_pit_1k.toml"]
    } else {
        &["rigid_pit_1k.toml", "rigid_pit_10k.toml"]
    };

    if profile {
        profile_main(&out, &scenes_dir, pit_files);
        return;
    }
    if only.as_deref() == Some("broad") {
        broad_main(&out, if quick { 10_000 } else { 100_000 }, if quick { 5 } else { 11 });
        return;
    }
    if let Some(o) = only {
        eprintln!("rapier-compare: --only {o:?}: only `broad` is known");
        std::process::exit(2);
    }
    if let Some(best) = parallel_from {
        parallel_main(&out, &scenes_dir, &best, threads);
        return;
    }

    let t0 = Instant::now();
    let mut pits = Vec::new();
    for f in pit_files {
        eprintln!("{f} ...");
        let s = pit::PitScene::load(&scenes_dir, f);
        let grid: &[(usize, f32)] = if s.spheres.len() > 5_000 {
            &pit::RAPIER_GRID_10K
        } else {
            &pit::RAPIER_GRID
        };
        let runs = pit::all_runs(&s, grid);
        pits.push((s, runs));
    }
    eprintln!("broad phase ...");
    let broad_n = if quick { 10_000 } else { 100_000 };
    let broad = broad::run(broad_n, if quick { 5 } else { 11 });
    let mut scenes = Vec::new();
    eprintln!("column ...");
    scenes.push(column(10.0));
    eprintln!("rope ...");
    scenes.push(rope(10.0));
    eprintln!("bounce ...");
    scenes.push(bounce());
    eprintln!("cloth ...");
    scenes.push(cloth(10.0));

    let mut csv = String::from("scene,engine,step_ms,quality,quality_measure,note\n");
    let mut md = String::from("# vsim against Rapier 0.36, side by side\n\n");
    let _ = writeln!(
        md,
        "Written by `cargo xtask compare{}` (peer/rapier-compare) in {:.0} s, both engines in \
         one process, one thread each (Rapier's default features, f32; vsim f64), on a shared \
         machine whose load this run does not control: compare ratios within this file, not \
         absolute times across runs. Step time: mean wall time of the step calls; the pits' \
         one-thread rows: mean thread CPU time of the steps. Time ratios \
         are vsim / Rapier (< 1: vsim is faster).\n",
        if quick { " --quick" } else { "" },
        t0.elapsed().as_secs_f64()
    );
    let mut pit_rows = String::from(PIT_HEADER);
    let mut best_rows = String::from("scene,rotation,iterations,length_unit\n");
    for (s, runs) in &pits {
        pit_md(&mut md, s, runs);
        for r in runs {
            pit_rows += &pit_csv(&s.file, r);
        }
        for rotation in [true, false] {
            if let Some(b) = pit::rapier_best(runs, rotation) {
                let (it, lu) = b.rapier.expect("a Rapier run");
                best_rows += &format!("{},{rotation},{it},{lu}\n", s.file);
            }
        }
    }
    let _ = writeln!(
        md,
        "## Broad phase, {broad_n} spheres (30 % volume fraction)\n\n\
         The octree benchmark's set (radii 0.05–0.15 m, uniform in a cube, seed 1); build and \
         all overlapping pairs, mean thread CPU time of the repetitions, single thread. parry's boxes are f32 \
         (vsim f64) and its pairs get the same exact sphere test.\n\n\
         | method | ms | ns/sphere | pairs | / vsim octree |\n|---|---:|---:|---:|---:|"
    );
    for b in &broad {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.1} | {} | {:.2} |",
            b.method,
            b.s * 1e3,
            b.s * 1e9 / broad_n as f64,
            b.pairs,
            b.s / broad[0].s
        );
        csv += &csv_line(&[
            format!("broad phase {broad_n}"),
            b.method.clone(),
            format!("{:.6}", b.s * 1e3),
            format!("{:.6e}", b.s * 1e9 / broad_n as f64),
            "ns per sphere".into(),
            format!("{} pairs", b.pairs),
        ]);
    }
    md.push('\n');
    for s in &scenes {
        let _ = writeln!(
            md,
            "## {}\n\n{}. Quality: {}.\n\n| engine | step [ms] | quality | time / Rapier | quality / Rapier | notes |\n|---|---:|---:|---:|---:|---|",
            s.name, s.setup, s.quality
        );
        let rapier = s.runs.iter().find(|r| r.engine.starts_with("Rapier"));
        for r in &s.runs {
            let (tr, qr) = rapier.map_or((f64::NAN, f64::NAN), |p| {
                (r.step_s / p.step_s, r.quality / p.quality)
            });
            let _ = writeln!(
                md,
                "| {} | {:.4} | {:.3e} | {:.3} | {:.3e} | {} |",
                r.engine,
                r.step_s * 1e3,
                r.quality,
                tr,
                qr,
                r.note
            );
            csv += &csv_line(&[
                s.name.clone(),
                r.engine.clone(),
                format!("{:.6}", r.step_s * 1e3),
                format!("{:.6e}", r.quality),
                s.quality.clone(),
                r.note.clone(),
            ]);
        }
        md.push('\n');
    }
    std::fs::write(out.join("compare.md"), &md).expect("write compare.md");
    std::fs::write(out.join("compare.csv"), &csv).expect("write compare.csv");
    std::fs::write(out.join("pits.csv"), &pit_rows).expect("write pits.csv");
    std::fs::write(out.join("rapier_best.csv"), &best_rows).expect("write rapier_best.csv");
    println!("{md}");
}

/// `--profile`: each pit with vsim's SPOOK contacts (rotation on and off, the scene's settings,
/// phase times on) interleaved with Rapier at its defaults (rotation on and off): vsim's phases
/// and their shares beside Rapier's total step time. Written to `profile.md`.
fn profile_main(out: &std::path::Path, scenes: &std::path::Path, files: &[&str]) {
    let mut md = String::from(
        "# vsim's SPOOK contacts by phase beside Rapier 0.36's step\n\n\
         Written by `rapier-compare --profile`: per pit, vsim (`RigidSpheres::set_timings`, \
         the same bits) and Rapier at its defaults (4 iterations, length_unit 1), rotation on \
         in both and off in both, one thread each, stepped interleaved through the scene. Times: \
         mean ms per step; a share is of vsim's step (the phases' sum); `/ Rapier`: to Rapier's \
         step with the same rotation.\n\n\
         | scene | rotation | engine | step [ms] | broad | narrow | solve | integrate | / Rapier |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for f in files {
        let s = pit::PitScene::load(scenes, f);
        let mut configs = Vec::new();
        for rotation in [true, false] {
            configs.push(pit::vsim_rigid(&s, rotation).timed());
            configs.push(pit::rapier(&s, rotation, 4, 1.0, 1));
        }
        let runs = pit::run_interleaved(&s, configs);
        for pair in runs.chunks(2) {
            let (v, r) = (&pair[0], &pair[1]);
            let n = s.steps as f64;
            let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / n;
            let tot = ms(v.phases.total());
            let cell = |d: std::time::Duration| format!("{:.3} ({:.0} %)", ms(d), 100.0 * ms(d) / tot);
            let rot = if v.rotation { "on" } else { "off" };
            let _ = writeln!(
                md,
                "| {f} | {rot} | vsim SPOOK contacts, {} | {:.3} | {} | {} | {} | {} | {:.2} |",
                v.settings,
                v.step_s * 1e3,
                cell(v.phases.broad),
                cell(v.phases.narrow),
                cell(v.phases.solve),
                cell(v.phases.integrate),
                v.step_s / r.step_s
            );
            let _ = writeln!(
                md,
                "| {f} | {rot} | Rapier 0.36, {} | {:.3} | | | | | 1 |",
                r.settings,
                r.step_s * 1e3
            );
        }
    }
    std::fs::write(out.join("profile.md"), &md).expect("write profile.md");
    println!("{md}");
}

/// `--only broad`: the broad-phase table alone (`broad.md`).
fn broad_main(out: &std::path::Path, n: usize, reps: usize) {
    let broad = broad::run(n, reps);
    let mut md = format!(
        "# Broad phase, {n} spheres (30 % volume fraction)\n\n\
         Written by `rapier-compare --only broad`: the octree benchmark's set, build and all \
         overlapping pairs, mean thread CPU time of {reps} repetitions, single thread.\n\n\
         | method | ms | ns/sphere | pairs | / vsim octree |\n|---|---:|---:|---:|---:|\n"
    );
    for b in &broad {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.1} | {} | {:.2} |",
            b.method,
            b.s * 1e3,
            b.s * 1e9 / n as f64,
            b.pairs,
            b.s / broad[0].s
        );
    }
    std::fs::write(out.join("broad.md"), &md).expect("write broad.md");
    println!("{md}");
}

/// The `parallel` build: Rapier's best single-thread settings (from `best`) on a pool of
/// `threads` threads, appended to `compare.md` and `pits.csv`.
#[cfg(feature = "parallel")]
fn parallel_main(
    out: &std::path::Path,
    scenes: &std::path::Path,
    best: &std::path::Path,
    threads: usize,
) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("rayon pool");
    let mut md = format!(
        "## Rapier with its `parallel` feature and vsim with its threads, {threads} threads\n\n\
         A second build of the peer (`--features parallel`: Rapier's `parallel` and \
         `vsim-rigid/parallel`), run right after the table above: Rapier's best settled \
         single-thread settings of each pit and rotation mode and vsim's SPOOK contacts \
         (`RigidSpheres::set_parallel`, the same bits as one thread), interleaved, on a \
         {threads}-thread rayon pool. Ratio: to the same engine and settings on one thread \
         above.\n\n\
         | scene | engine | rotation | settings | threads | step [ms] | p99 end | max end | settled | / 1 thread |\n\
         |---|---|---|---|---:|---:|---:|---:|---|---:|\n"
    );
    let one: Vec<(String, String, bool, f64, String, usize)> = std::fs::read_to_string(out.join("pits.csv"))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|l| {
            // scene,engine,rotation,settings,threads,step_ms,...,wall_ms: settings may be
            // quoted but holds no comma. The base of a threaded run is the one-thread run's
            // wall time (a threaded run's step time is its wall time).
            let f: Vec<&str> = l.split(',').collect();
            Some((
                f.first()?.to_string(),
                f.get(3)?.to_string(),
                f.get(2)?.parse().ok()?,
                f.get(12)?.parse().ok()?,
                f.get(1)?.to_string(),
                f.get(4)?.parse().ok()?,
            ))
        })
        .collect();
    let mut rows = String::new();
    let mut loaded: Vec<pit::PitScene> = Vec::new();
    for (file, rotation, it, lu) in read_best(best) {
        if !loaded.iter().any(|s| s.file == file) {
            loaded.push(pit::PitScene::load(scenes, &file));
        }
        let s = loaded.iter().find(|s| s.file == file).expect("loaded");
        eprintln!("  {file} Rapier parallel rotation {rotation} iterations {it} length_unit {lu}");
        eprintln!("  {file} vsim parallel rotation {rotation}");
        let runs = pit::run_interleaved(
            s,
            vec![
                pit::rapier(s, rotation, it, lu, threads),
                pit::vsim_rigid_threads(s, rotation, threads),
            ],
        );
        for r in runs {
            let base = one
                .iter()
                .find(|(f, set, rot, _, eng, th)| {
                    *f == file
                        && *set == r.settings
                        && *rot == rotation
                        && *eng == r.engine
                        && *th == 1
                })
                .map(|x| x.3);
            let _ = writeln!(
                md,
                "| {file} | {} | {} | {} | {threads} | {:.3} | {:.3} % | {:.3} % | {} | {} |",
                r.engine,
                if rotation { "on" } else { "off" },
                r.settings,
                r.step_s * 1e3,
                r.p99_end * 100.0,
                r.max_end * 100.0,
                if r.settled() {
                    "yes".to_string()
                } else {
                    format!("no ({} moving)", r.moving)
                },
                base.map_or("–".into(), |b| format!("{:.2}", r.step_s * 1e3 / b)),
            );
            rows += &pit_csv(&file, &r);
        }
    }
    md.push('\n');
    let mut all = std::fs::read_to_string(out.join("compare.md")).unwrap_or_default();
    all += &md;
    std::fs::write(out.join("compare.md"), all).expect("write compare.md");
    let mut csv =
        std::fs::read_to_string(out.join("pits.csv")).unwrap_or_else(|_| PIT_HEADER.into());
    csv += &rows;
    std::fs::write(out.join("pits.csv"), csv).expect("write pits.csv");
    println!("{md}");
}

#[cfg(not(feature = "parallel"))]
fn parallel_main(_: &std::path::Path, _: &std::path::Path, _: &std::path::Path, _: usize) {
    eprintln!("rapier-compare: --parallel-from needs the build with `--features parallel`");
    std::process::exit(2);
}
