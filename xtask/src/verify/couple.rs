//! Coupled systems (issue 18, `[[couple]]`, docs/physics.md#coupling): a rigid sphere hanging
//! on a rope of light links, its end attached to a point of the sphere's surface by a SPOOK
//! distance row solved together with the links.
//!
//! The closed form (rope mass -> 0): a light taut rope is a massless rod of length `L` from
//! the pivot to the attachment point, hinged at both ends; the sphere (mass `M`, radius `R`,
//! inertia `I = 2/5 M R^2` about its centre) hangs from the hinge. Small angles `th1` (rod) and
//! `th2` (the line from the attachment point to the centre) give
//!
//! ```text
//! A = M [[L^2, L R], [L R, R^2 + 2/5 R^2]],   K = M g [[L, 0], [0, R]],   det(K - w^2 A) = 0
//! => (2/5) L R^2 s^2 - g (7/5 R^2 + R L) s + g^2 R = 0,  s = w^2
//! ```
//!
//! whose smaller root is the slow (pendulum) mode. Without rotation the sphere only translates,
//! the point keeps its offset, and the system is a simple pendulum of length `L`:
//! `s = g / L`.
//!
//! A plain SPOOK rope holds its links only while its end is at most a few hundred times its
//! particles' mass (the same with and without the coupling), so the rope simulated here weighs
//! 8 % of the sphere. Its period is checked
//! against the oracle of the same discrete system: the small-oscillation modes of the 8 rope
//! particles, the links and the sphere (one angle per link and the sphere's own angle; mass
//! and stiffness matrices from the linearised kinetic and potential energies, the slow mode by
//! power iteration), which itself must reproduce the closed form as the rope's mass goes to 0.
//! The sphere starts in the oracle's slow-mode shape; the period is the mean over 5 upward
//! zero crossings of its centre, at three steps, the error falling with `h`.

use super::{Check, Rows, Scenario};
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_sim_runner::{Scene, World};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "couple/ball_on_rope_period",
            run: ball_on_rope_period,
        },
        Scenario {
            name: "couple/two_ball_chain",
            run: two_ball_chain,
        },
    ]
}

/// Issue 11's two-ball chain through the world (`scenes/chain_two_balls.toml`): two 1000 kg
/// rigid balls joined by a rope of 49 particles of 1 kg, `[[couple]]` at both ends (one joint
/// to each ball's centre: 50 links of 0.1 m), thrown at (2, 8, 0) m/s spinning at 3 rad/s,
/// 3 s at h = 1/60. Every link and both joints measured from the world's positions each step.
///
/// - The shipped BDF2 rope: no link or joint over 0.1 % (issue 11's bound).
/// - The same scene with backward Euler (`implicit_newton`) against the oracle of the
///   monolithic chain (issue 11's rope with the balls as its end particles, the same method):
///   the balls' centres in the rope's Newton solve do the monolithic rope's arithmetic, so the
///   positions agree to the Newton tolerance; a joint solved apart from the links (alternated)
///   would not.
/// - The plain SPOOK velocity step (one linear solve of the links and joints, no implicit
///   terms): recorded, the stretch or the step it tears at.
///
/// The bodies take their own system's update (`x += h v`, backward Euler in the rope's
/// position unknowns), so with BDF2 the coupled system is first order in the balls: its
/// energy change over 3 s is recorded beside the monolithic BDF2 chain's. Every figure goes to
/// `couple_two_ball_chain.csv`.
fn two_ball_chain(dir: &Path) -> Rows {
    use std::fmt::Write as _;
    let mut rows = Rows::default();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/chain_two_balls.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        rows.wrote(format!("{} readable", path.display()), false);
        return rows;
    };
    let mut csv = String::from(
        "method,max_rel_stretch,max_joint_stretch,energy_change_over_kinetic,monolithic_energy_change_over_kinetic,vs_monolithic_m,torn_at_step\n",
    );
    let variants: [(&str, String); 3] = [
        ("implicit BDF2 <=20 (shipped)", text.clone()),
        (
            "backward Euler <=30",
            text.replace("implicit_bdf2 = 20", "implicit_newton = 30"),
        ),
        (
            "plain SPOOK velocity step",
            text.replace("implicit_bdf2 = 20", ""),
        ),
    ];
    for (name, text) in variants {
        let mut w =
            World::new(&Scene::from_bytes(&path, text.as_bytes()).expect("scene")).expect("world");
        // The monolithic reference: the same method on one rope whose ends are the balls.
        let method = w.ropes()[0].method();
        let mut mono =
            vsim_testkit::scenes::rope::two_ball_chain(50, 1000.0, Vec3::new(2.0, 8.0, 0.0), 3.0);
        for x in &mut mono.positions {
            *x += Vec3::new(0.0, 2.0, 0.0);
        }
        mono.gravity = Vec3::new(0.0, -G, 0.0);
        mono.method = method;
        mono.method.max_auto_substeps = 0;
        let mut mono = mono.build().expect("monolithic chain");
        let k0 = w.kinetic_energy();
        let e0 = k0 + w.potential_energy();
        let (mk0, me0) = (
            mono.kinetic_energy(),
            mono.kinetic_energy() + mono.potential_energy(),
        );
        let points = |w: &World| {
            let b = w.rigid().expect("rigid").positions();
            let mut p = vec![b[0]];
            p.extend_from_slice(w.ropes()[0].positions());
            p.push(b[1]);
            p
        };
        let stretch = |p: &[Vec3]| {
            p.windows(2)
                .map(|s| (((s[0] - s[1]).length() - 0.1) / 0.1).abs())
                .fold(0.0, Real::max)
        };
        let (mut worst, mut joints, mut apart, mut torn): (Real, Real, Real, Option<u64>) =
            (0.0, 0.0, 0.0, None);
        for _ in 0..180 {
            if w.step().is_err() {
                torn = Some(w.step_count() + 1);
                worst = Real::INFINITY;
                break;
            }
            let p = points(&w);
            worst = worst.max(stretch(&p));
            joints = joints.max(stretch(&p[..2]).max(stretch(&p[49..])));
            if mono.step(1.0 / 60.0).is_ok() {
                for (a, b) in p.iter().zip(mono.positions()) {
                    apart = apart.max((*a - *b).length());
                }
            } else {
                apart = Real::INFINITY;
            }
        }
        let de = (w.kinetic_energy() + w.potential_energy() - e0) / k0;
        let mde = (mono.kinetic_energy() + mono.potential_energy() - me0) / mk0;
        let _ = writeln!(
            csv,
            "{name},{worst:.4e},{joints:.4e},{de:.4e},{mde:.4e},{apart:.4e},{}",
            torn.map_or(String::new(), |s| s.to_string())
        );
        if name.starts_with("implicit BDF2") {
            rows.check(
                format!("{name}: largest link or joint stretch in 3 s"),
                worst,
                1e-3,
                Check::AtMost,
            )
            .closed_form();
            rows.check(
                format!("{name}: largest joint stretch in 3 s"),
                joints,
                1e-3,
                Check::AtMost,
            )
            .closed_form();
            rows.record(format!("{name}: energy change / initial kinetic"), de);
            rows.record(
                format!("{name}: the monolithic chain's energy change / initial kinetic"),
                mde,
            );
        } else if name.starts_with("backward Euler") {
            rows.check(
                format!("{name}: largest distance from the monolithic chain in 3 s, m"),
                apart,
                1e-8,
                Check::AtMost,
            )
            .oracle();
            rows.record(format!("{name}: energy change / initial kinetic"), de);
        } else if let Some(step) = torn {
            rows.record(
                format!("{name}: torn (stretch over 1000 %) at step"),
                step as Real,
            );
        } else {
            rows.record(format!("{name}: largest link or joint stretch"), worst);
        }
    }
    let ok = super::write_atomic(&dir.join("couple_two_ball_chain.csv"), csv.as_bytes()).is_ok();
    rows.wrote("couple_two_ball_chain.csv written", ok);
    rows
}

const G: Real = 9.81;
/// Pivot to attachment point, m (8 links of 0.1125 m and the joining link of 0.1 m).
const L: Real = 1.0;
const R: Real = 0.2;
const M: Real = 1.0;
/// Each rope particle's mass, kg: the rope is 8 % of the sphere. A plain SPOOK rope tears with
/// an end more than a few hundred times its particles (2e-3 kg stretched its links by 180 %
/// at h = T/400 with or without the coupling); 1e-2 holds them to 4e-7.
const LINK_MASS: Real = 1e-2;
const LINKS: usize = 8;
/// The joining link (last particle to the sphere's surface point), m.
const JOIN: Real = 0.1;
/// Largest angle at release, rad: the amplitude's own period change (~th^2/16 = 6e-8, which
/// the linear oracle leaves out) stays below the step's error (at 0.02 it was 2.5e-5 and hid
/// the convergence).
const THETA: Real = 1e-3;

/// The closed form's slow-mode `w^2` (massless rope): rotating or translating sphere.
fn closed_form(rotation: bool) -> Real {
    if !rotation {
        return G / L;
    }
    let a = 0.4 * L * R * R;
    let b = G * (1.4 * R * R + R * L);
    let c = G * G * R;
    (b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

/// The discrete system's slow mode: `(w^2, shape)` with the shape one angle per link (from the
/// pivot) and, rotating, the sphere's angle last; largest angle `THETA`.
fn oracle(rotation: bool, link_mass: Real) -> (Real, Vec<Real>) {
    let nl = LINKS + 1;
    let lens: Vec<Real> = (0..nl)
        .map(|k| {
            if k < LINKS {
                (L - JOIN) / LINKS as Real
            } else {
                JOIN
            }
        })
        .collect();
    let nq = nl + usize::from(rotation);
    // Horizontal displacement of a point below links 0..j: sum_{k<j} l_k phi_k.
    let below = |j: usize| -> Vec<Real> {
        let mut a = vec![0.0; nq];
        a[..j].copy_from_slice(&lens[..j]);
        a
    };
    let mut am = vec![vec![0.0; nq]; nq];
    let mut add = |a: &[Real], m: Real| {
        for i in 0..nq {
            for j in 0..nq {
                am[i][j] += m * a[i] * a[j];
            }
        }
    };
    for j in 1..=LINKS {
        add(&below(j), link_mass);
    }
    let mut centre = below(nl);
    if rotation {
        centre[nl] = R;
    }
    add(&centre, M);
    if rotation {
        let mut e = vec![0.0; nq];
        e[nl] = 1.0;
        add(&e, 0.4 * M * R * R);
    }
    // Stiffness (diagonal): link k carries every mass below it.
    // Below link k hang the particles k+1..=LINKS (LINKS - k of them) and the sphere.
    let mut kd: Vec<Real> = (0..nl)
        .map(|k| G * lens[k] * (M + link_mass * (LINKS - k.min(LINKS)) as Real))
        .collect();
    if rotation {
        kd.push(G * M * R);
    }
    // K v = s A v  <=>  A' w = (1/s) w, A' = K^-1/2 A K^-1/2, w = K^1/2 v: the slow mode is
    // A''s largest eigenvalue, by power iteration.
    let ks: Vec<Real> = kd.iter().map(|k| k.sqrt()).collect();
    let ap = |i: usize, j: usize| am[i][j] / (ks[i] * ks[j]);
    let mut w = vec![1.0; nq];
    let mut lam = 0.0;
    for _ in 0..20_000 {
        let mut next = vec![0.0; nq];
        for (i, n) in next.iter_mut().enumerate() {
            *n = (0..nq).map(|j| ap(i, j) * w[j]).sum();
        }
        let norm = next.iter().map(|x| x * x).sum::<Real>().sqrt();
        let new_lam = norm / w.iter().map(|x| x * x).sum::<Real>().sqrt();
        w = next.iter().map(|x| x / norm).collect();
        if (new_lam - lam).abs() <= 1e-15 * new_lam {
            lam = new_lam;
            break;
        }
        lam = new_lam;
    }
    let v: Vec<Real> = w.iter().zip(&ks).map(|(w, k)| w / k).collect();
    let top = v.iter().fold(0.0, |m: Real, x| m.max(x.abs()));
    let sign = if v[0] < 0.0 { -1.0 } else { 1.0 };
    (
        1.0 / lam,
        v.iter().map(|x| sign * THETA * x / top).collect(),
    )
}

/// The scene text: pivot at the origin, the particles, the surface point and the centre
/// placed along the slow mode's angles.
fn scene(rotation: bool, dt: Real, steps: u64, shape: &[Real]) -> Scene {
    // The rope is built straight at the mean of the links' angles, with exact link lengths;
    // `period` then moves every particle onto its own angle.
    let seg = (L - JOIN) / LINKS as Real;
    let phi = shape[..LINKS].iter().sum::<Real>() / LINKS as Real;
    let p = [
        LINKS as Real * seg * phi.sin(),
        -(LINKS as Real) * seg * phi.cos(),
    ];
    let a = [
        p[0] + JOIN * shape[LINKS].sin(),
        p[1] - JOIN * shape[LINKS].cos(),
    ];
    let th = if rotation { shape[LINKS + 1] } else { 0.0 };
    let c = [a[0] + R * th.sin(), a[1] - R * th.cos()];
    let mut text = format!(
        "[world]\ndt = {dt:?}\nsteps = {steps}\ngravity = [0.0, {:?}, 0.0]\n\n",
        -G
    );
    text.push_str(&format!(
        "[[ropes]]\nparticles = {}\nstart = [0.0, 0.0, 0.0]\nend = [{:?}, {:?}, 0.0]\nmass = {LINK_MASS:?}\nlink_length = {seg:?}\npinned = \"first\"\n\n",
        LINKS + 1,
        p[0],
        p[1]
    ));
    text.push_str(&format!(
        "[rigid]\nrotation = {rotation}\n\n[[rigid.spheres]]\nposition = [{:?}, {:?}, 0.0]\nradius = {R:?}\nmass = {M:?}\n\n",
        c[0], c[1]
    ));
    // The sphere starts unrotated: the body-frame point is the world offset from centre to A.
    text.push_str(&format!(
        "[[couple]]\nrope = 0\nrigid = 0\npoint = [{:?}, {:?}, 0.0]\n",
        a[0] - c[0],
        a[1] - c[1]
    ));
    Scene::from_bytes(Path::new("ball_on_rope.toml"), text.as_bytes()).expect("scene")
}

/// Mean period of the sphere centre's x over `periods` upward zero crossings, s; `None` when
/// the run diverged or did not swing.
fn period(rotation: bool, dt: Real, periods: usize, t_ref: Real, shape: &[Real]) -> Option<Real> {
    let steps = ((periods as Real + 1.5) * t_ref / dt).ceil() as u64;
    let mut w = World::new(&scene(rotation, dt, steps, shape)).expect("world");
    // The scene's rope is straight; put every particle and the sphere on the mode's angles
    // exactly, through the world's own state (the joining link keeps its length).
    let seg = (L - JOIN) / LINKS as Real;
    let mut snap = w.snapshot();
    let mut p = Vec3::ZERO;
    for (j, &phi) in shape[..LINKS].iter().enumerate() {
        p += Vec3::new(phi.sin(), -phi.cos(), 0.0) * seg;
        snap.ropes[0].positions[j + 1] = p;
    }
    let a = p + Vec3::new(shape[LINKS].sin(), -shape[LINKS].cos(), 0.0) * JOIN;
    let th = if rotation { shape[LINKS + 1] } else { 0.0 };
    snap.rigid.as_mut().expect("rigid").positions[0] = a + Vec3::new(th.sin(), -th.cos(), 0.0) * R;
    w.restore(&snap).expect("mode shape");
    let x = |w: &World| w.rigid().expect("rigid").positions()[0].x;
    let (mut prev, mut crossings) = (x(&w), Vec::new());
    for _ in 0..steps {
        w.step().ok()?;
        let now = x(&w);
        if prev < 0.0 && now >= 0.0 {
            let t = w.time();
            crossings.push(t - dt * now / (now - prev));
        }
        prev = now;
        if crossings.len() > periods {
            break;
        }
    }
    (crossings.len() > periods).then(|| (crossings[periods] - crossings[0]) / periods as Real)
}

fn ball_on_rope_period(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let two_pi = 2.0 * std::f64::consts::PI;
    for (rotation, what) in [(true, "rotating sphere"), (false, "translating sphere")] {
        let exact = two_pi / closed_form(rotation).sqrt();
        rows.record(
            format!("{what}: closed-form period (massless rope), s"),
            exact,
        );
        // The oracle reproduces the closed form as the rope's mass goes to 0.
        let (s0, _) = oracle(rotation, 1e-12);
        rows.check(
            format!("{what}: oracle period at rope mass 1e-11 M"),
            two_pi / s0.sqrt(),
            exact,
            Check::Rel(1e-9),
        )
        .closed_form();
        let (s, shape) = oracle(rotation, LINK_MASS);
        let t_ref = two_pi / s.sqrt();
        rows.record(
            format!("{what}: oracle period at rope mass 0.08 M, s"),
            t_ref,
        );
        let mut errors = Vec::new();
        for d in [400.0, 800.0, 1600.0] {
            // A run that diverges or stops swinging counts as an infinite error.
            let e = period(rotation, t_ref / d, 5, t_ref, &shape)
                .map_or(Real::INFINITY, |t| (t - t_ref).abs() / t_ref);
            rows.record(format!("{what}: |T - T_oracle| / T at h = T/{d}"), e);
            errors.push(e);
        }
        // Set before running: within 2e-3 at the finest step, and every halving of h cuts
        // the error by at least 1.5 (a first-order method halves it).
        rows.check(
            format!("{what}: period error at h = T/1600 (5 periods)"),
            errors[2],
            2e-3,
            Check::AtMost,
        )
        .oracle();
        for k in 1..errors.len() {
            rows.check(
                format!(
                    "{what}: error ratio h = T/{} over T/{}",
                    400 << (k - 1),
                    400 << k
                ),
                errors[k - 1] / errors[k],
                1.5,
                Check::AtLeast,
            )
            .oracle();
        }
    }
    rows
}
