//! Verification scenarios of the particle system (see `mod.rs` for the contract).

use std::fmt::Write as _;
use std::path::Path;

use vsim_math::{CompensatedSum, Real, Vec3};
use vsim_rigid::{ParticleConfig, ParticleSystem, StaticShape};
use vsim_testkit::scenes::particles::{converging_cloud, sphere_pit};

use super::{Check, Rows, Scenario};
use vsim_testkit::scenes::particles::{ball, floor};

const G: Real = 9.81;
const H: Real = 1.0 / 60.0;

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "particles/elastic_gas_1000",
            run: elastic_gas,
        },
        Scenario {
            name: "particles/bounce_e0.3",
            run: |d| bounce(d, 0.3),
        },
        Scenario {
            name: "particles/bounce_e0.5",
            run: |d| bounce(d, 0.5),
        },
        Scenario {
            name: "particles/bounce_e0.9",
            run: |d| bounce(d, 0.9),
        },
        Scenario {
            name: "particles/head_on",
            run: head_on,
        },
        Scenario {
            name: "particles/momentum_300",
            run: momentum_300,
        },
        Scenario {
            name: "particles/friction_sliding",
            run: |_| oblique(0.2),
        },
        Scenario {
            name: "particles/friction_sticking",
            run: |_| oblique(1.5),
        },
        Scenario {
            name: "particles/box_300",
            run: box_300,
        },
    ]
}

/// Ball dropped from h0 = 1 m on a plane at h = 1/60. Apex of each flight from the trajectory:
/// `E = y + v^2/(2g)` is constant in free flight and equals the flight's apex; a step end where
/// it changes is the first sample of a new flight (every flight checked here is longer than a
/// step).
fn bounce(dir: &Path, e: Real) -> Rows {
    let mut rows = Rows::default();
    let (h0, r) = (1.0, 0.1);
    let Ok(mut sys) = vsim_testkit::scenes::particles::ball_drop(e, h0).build() else {
        rows.check_true("system builds", false).closed_form();
        return rows;
    };
    let mut csv = String::from("t,y,vy\n");
    let mut apexes = Vec::new();
    let mut e_prev = h0;
    for _ in 0..400 {
        if sys.step(H).is_err() {
            rows.check_true("no divergence", false).closed_form();
            return rows;
        }
        let (y, v) = (sys.positions()[0].y - r, sys.velocities()[0].y);
        let _ = writeln!(csv, "{},{y},{v}", sys.time());
        let en = y + v * v / (2.0 * G);
        if (en - e_prev).abs() > 1e-9 * h0 && apexes.len() < 3 {
            apexes.push(en);
        }
        e_prev = en;
    }
    let _ = super::write_atomic(
        &dir.join(format!("particles_bounce_e{e}.csv")),
        csv.as_bytes(),
    );
    // Free flight is integrated exactly and each impact found at its exact time, so only
    // rounding separates the apexes from e^(2n) h0: 1e-12 relative (measured about 6e-15).
    for n in 0..3 {
        let exact = e.powi(2 * (n as i32 + 1)) * h0;
        let got = apexes.get(n).copied().unwrap_or(Real::NAN);
        rows.check(
            format!("apex {} height [m]", n + 1),
            got,
            exact,
            Check::Rel(1e-12),
        )
        .closed_form();
    }
    rows
}

/// Two spheres of masses 1 and 3, speeds 2 and -1, for e in {0, 0.5, 1}.
fn head_on(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (m1, m2, u1, u2) = (1.0, 3.0, 2.0, -1.0);
    for e in [0.0, 0.5, 1.0] {
        let cfg = ParticleConfig {
            gravity: Vec3::ZERO,
            ..ParticleConfig::default()
        };
        let a = ball(Vec3::new(-1.0, 0.0, 0.0), Vec3::X * u1, 0.5, m1, e, 0.4);
        let b = ball(Vec3::new(1.0, 0.0, 0.0), Vec3::X * u2, 0.5, m2, e, 0.4);
        let mut sys = ParticleSystem::new(cfg, &[a, b], &[]).expect("valid scene");
        for _ in 0..10 {
            sys.step(0.1).expect("no divergence");
        }
        let p = m1 * u1 + m2 * u2;
        let v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2);
        let v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2);
        let v = sys.velocities();
        rows.check(format!("e={e}: v1' [m/s]"), v[0].x, v1, Check::Abs(1e-12))
            .closed_form();
        rows.check(format!("e={e}: v2' [m/s]"), v[1].x, v2, Check::Abs(1e-12))
            .closed_form();
    }
    rows
}

fn momentum_scale(sys: &ParticleSystem) -> Real {
    let mut s = CompensatedSum::new();
    for (v, m) in sys.velocities().iter().zip(sys.masses()) {
        s.add(m * v.length());
    }
    s.value()
}

/// 300 spheres converging, no gravity, e = 0.7, mu = 0.5: |P(t) - P(0)| / sum m|v(0)|.
fn momentum_300(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let mut sys = converging_cloud(300, 0.7, 0.5, 11)
        .build()
        .expect("valid scene");
    let p0 = sys.momentum();
    let scale = momentum_scale(&sys);
    let mut impacts = 0;
    for _ in 0..600 {
        impacts += sys.step(H).expect("no divergence").impacts;
    }
    rows.check(
        "impacts over 600 steps",
        impacts as f64,
        300.0,
        Check::AtLeast,
    )
    .regression();
    rows.check(
        "relative momentum drift",
        (sys.momentum() - p0).length() / scale,
        1e-13,
        Check::AtMost,
    )
    .conserved();
    // Elastic, frictionless: kinetic energy too.
    let mut sys = converging_cloud(300, 1.0, 0.0, 12)
        .build()
        .expect("valid scene");
    let k0 = sys.kinetic_energy();
    for _ in 0..600 {
        sys.step(H).expect("no divergence");
    }
    rows.check(
        "e=1, mu=0: relative kinetic energy drift",
        vsim_math::rel_diff(sys.kinetic_energy(), k0),
        1e-9,
        Check::AtMost,
    )
    .conserved();
    rows
}

/// Oblique impact on the floor without gravity, u = (3, -2, 0), e = 0.5, m = 2: J_n = 6,
/// sticking iff mu >= 1; sliding: u'_t = 3 - mu J_n / m.
fn oblique(mu: Real) -> Rows {
    let mut rows = Rows::default();
    let mut sys = vsim_testkit::scenes::particles::oblique_impact(mu)
        .build()
        .expect("valid scene");
    for _ in 0..12 {
        sys.step(H).expect("no divergence");
    }
    let v = sys.velocities()[0];
    let vt = if mu >= 1.0 { 0.0 } else { 3.0 - mu * 6.0 / 2.0 };
    rows.check(
        "tangential velocity after [m/s]",
        v.x,
        vt,
        Check::Abs(1e-12),
    )
    .closed_form();
    rows.check("normal velocity after [m/s]", v.y, 1.0, Check::Abs(1e-12))
        .closed_form();
    if mu < 1.0 {
        // Sliding friction on a floor under gravity: friction takes mu g h off the speed
        // per step, v_(k+1) = max(v_k - mu g h, 0), and the resting impulse acts as a constant
        // force over the step, so each step advances the sphere by h (v_k + v_(k+1)) / 2: the
        // trapezoid sum, which is the continuous v0^2/(2 mu g) except in the step where the
        // sphere stops at a fraction f of it, which it exceeds by h v_k (1 - f)/2 <= mu g h^2/8.
        let (v0, mu, r) = (2.0, 0.4, 0.1);
        let b = ball(Vec3::new(0.0, r, 0.0), Vec3::X * v0, r, 1.0, 0.5, mu);
        let mut sys =
            ParticleSystem::new(ParticleConfig::default(), &[b], &[floor()]).expect("valid scene");
        let mut n = 0;
        while sys.velocities()[0].x > 0.0 && n < 10_000 {
            sys.step(H).expect("no divergence");
            n += 1;
        }
        let mut trapezoid = 0.0;
        let mut vk: Real = v0;
        while vk > 0.0 {
            let next = (vk - mu * G * H).max(0.0);
            trapezoid += H * (vk + next) / 2.0;
            vk = next;
        }
        let x = sys.positions()[0].x;
        rows.check(
            "slide distance v0=2, mu=0.4 [m] (h sum (v_k + v_k+1)/2)",
            x,
            trapezoid,
            Check::Rel(1e-12),
        )
        .closed_form();
        rows.check(
            "slide distance - v0²/(2 mu g) [m] (bound mu g h²/8)",
            (x - v0 * v0 / (2.0 * mu * G)).abs(),
            mu * G * H * H / 8.0,
            Check::AtMost,
        )
        .closed_form();
    }
    rows
}

/// The report's scene: 300 spheres, radii uniform in [0.1, 0.3], dropped into a 3 m wide box;
/// after 10 s: penetration by brute force over all pairs and walls, none escaped.
fn box_300(dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let scene = sphere_pit(300, 0.1, 0.3, 1.5, 7);
    let StaticShape::BoxInside(bounds) = scene.statics[0] else {
        unreachable!("sphere_pit has one BoxInside")
    };
    let mut sys = scene.build().expect("valid scene");
    let mut csv = String::from("step,t,kinetic,max_penetration,contacts,impacts\n");
    for k in 0..600 {
        match sys.step(H) {
            Ok(st) => {
                let _ = writeln!(
                    csv,
                    "{k},{},{},{},{},{}",
                    sys.time(),
                    sys.kinetic_energy(),
                    st.max_penetration,
                    st.contacts,
                    st.impacts
                );
            }
            Err(_) => {
                rows.check_true("no divergence", false).closed_form();
                return rows;
            }
        }
    }
    let _ = super::write_atomic(&dir.join("particles_box_300.csv"), csv.as_bytes());
    let (x, r) = (sys.positions(), sys.radii());
    let mut ratio: Real = 0.0;
    let mut depth: Real = 0.0;
    let mut outside = 0;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let p = r[i] + r[j] - x[i].distance(x[j]);
            depth = depth.max(p);
            ratio = ratio.max(p / r[i].min(r[j]));
        }
        let p = -(x[i] - r[i] - bounds.min)
            .min(bounds.max - x[i] - r[i])
            .min_element();
        depth = depth.max(p);
        ratio = ratio.max(p / r[i]);
        if !bounds.contains_point(x[i]) {
            outside += 1;
        }
    }
    let mean_v = sys.velocities().iter().map(|v| v.length()).sum::<Real>() / x.len() as Real;
    // Coulomb's cone on every resting contact of the settled pit: |J_t| <= mu J_n.
    let (mut cone, mut resting) = (0.0f64, 0usize);
    for (jn, jt, mu) in sys.resting_impulses() {
        resting += 1;
        cone = cone.max(jt.length() / (mu * jn));
    }
    rows.record("resting contacts at 10 s", resting as f64);
    rows.check(
        "max |J_t| / (mu J_n) over the resting contacts at 10 s",
        cone,
        1.0 + 1e-12,
        Check::AtMost,
    )
    .closed_form();
    rows.check("spheres outside the box", outside as f64, 0.0, Check::Exact)
        .closed_form();
    rows.check("max penetration [m]", depth, 0.015, Check::AtMost)
        .regression();
    rows.check(
        "max penetration / smaller radius",
        ratio,
        0.15,
        Check::AtMost,
    )
    .regression();
    rows.check("mean speed after 10 s [m/s]", mean_v, 0.02, Check::AtMost)
        .regression();
    rows
}

/// The energy figure for the impulse model: an elastic (e = 1), frictionless gas of
/// 1 000 spheres in a box without gravity (the same spheres as the rigid-contact gas) keeps its
/// kinetic energy over 10 000 steps; with e = 0.5 the energy never rises in a step.
///
/// The e = 1 bound is predicted from the mechanism, not from the data: without gravity the
/// free flight leaves every velocity unchanged (bit for bit), and an impact with e = 1 keeps
/// its pair's kinetic energy in exact arithmetic (Newton's law along the normal; a wall
/// reflects the normal component). What is left is rounding: an impact changes its bodies'
/// energy by at most ~8 ulps of it (the impulse, two velocity updates, the normal), at most
/// the whole, so after `N` impacts `max |KE - KE0| / KE0 <= (8 N + 4) eps` (the 4: KE's own
/// sum), the bound of the rigid contacts' gas (`rigid/gas_1000`). It is checked over the
/// whole run, not only at its end; an impact law off by more than a few ulps per impact fails.
fn elastic_gas(_: &Path) -> Rows {
    let mut rows = Rows::default();
    for (e, steps) in [(1.0, 10_000), (0.5, 2_000)] {
        let g = vsim_testkit::scenes::rigid::gas(1000, e, vsim_rigid::RigidConfig::default(), 3);
        let config = ParticleConfig {
            gravity: Vec3::ZERO,
            ..ParticleConfig::default()
        };
        let mut sys = ParticleSystem::new(config, &g.spheres, &g.statics).expect("valid scene");
        let k0 = sys.kinetic_energy();
        let (mut prev, mut rises, mut impacts) = (k0, 0_u32, 0_usize);
        let mut worst: Real = 0.0;
        for _ in 0..steps {
            impacts += sys.step(H).expect("no divergence").impacts;
            let k = sys.kinetic_energy();
            if k > prev * (1.0 + 1e-12) {
                rises += 1;
            }
            worst = worst.max((k - k0).abs() / k0);
            prev = k;
        }
        if e == 1.0 {
            rows.check(
                "e=1: impacts over 10 000 steps",
                impacts as f64,
                10_000.0,
                Check::AtLeast,
            )
            .regression();
            rows.record(
                "e=1: relative kinetic energy drift at 10 000 steps",
                (sys.kinetic_energy() - k0).abs() / k0,
            );
            rows.check(
                "e=1: max |KE - KE0| / KE0 over 10 000 steps <= (8 N + 4) eps",
                worst,
                (8.0 * impacts as Real + 4.0) * Real::EPSILON,
                Check::AtMost,
            )
            .closed_form();
        } else {
            rows.check(
                "e=0.5: steps in which kinetic energy rose",
                f64::from(rises),
                0.0,
                Check::Exact,
            )
            .closed_form();
            rows.check(
                "e=0.5: kinetic energy lost [fraction]",
                1.0 - sys.kinetic_energy() / k0,
                0.0,
                Check::AtLeast,
            )
            .closed_form();
        }
    }
    rows
}
