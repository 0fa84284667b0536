//! Verification scenarios of the rigid spheres with SPOOK contacts (`vsim_rigid::contact`).
//!
//! "Stable" is defined as numbers: a run holds when it does not diverge, its largest
//! penetration stays below `HOLD_PEN` of the smallest radius and its kinetic energy over the
//! last 10 % of the run stays below `HOLD_KE` of the potential-energy scale.

use std::fmt::Write as _;
use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_rigid::{ContactMethod, RigidConfig, RigidSpheres, SphereDesc, StaticShape};
use vsim_testkit::rigid::{RunOutcome, penetration_stats, run_scene};
use vsim_testkit::scenes::rigid::{
    RigidScene, column, gas, heavy_on_settled_pile, pit, pyramid_2d, pyramid_3d, pyramid_321,
    random_stack,
};

use super::{Check, Rows, Scenario};

const HOLD_PEN: Real = 0.02;
const HOLD_KE: Real = 1e-6;
const STACK_SECONDS: Real = 5.0;
const STACK_N: usize = 10;
const CAP: u32 = 2048;
/// Run length of the sweep points (the largest penetration is the transient of the first
/// second; the settled energy is read over the last 10 %).
const SWEEP_SECONDS: Real = 3.0;

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "rigid/stack_report",
            run: stack_report,
        },
        Scenario {
            name: "rigid/iterations_vs_mass_ratio",
            run: vs_mass_ratio,
        },
        Scenario {
            name: "rigid/iterations_vs_height",
            run: vs_height,
        },
        Scenario {
            name: "rigid/column_1000",
            run: column_1000,
        },
        Scenario {
            name: "rigid/pit_1000",
            run: pit_1000,
        },
        Scenario {
            name: "rigid/gas_1000",
            run: gas_1000,
        },
        Scenario {
            name: "rigid/slide_to_roll",
            run: slide_to_roll,
        },
        Scenario {
            name: "rigid/pyramid_321",
            run: pyramid_321_holds,
        },
        Scenario {
            name: "rigid/pyramid_321_sweeps_vs_mass_ratio",
            run: pyramid_sweeps_vs_ratio,
        },
        Scenario {
            name: "rigid/pyramid_3d_1000",
            run: pyramid_3d_1000,
        },
        Scenario {
            name: "rigid/pyramid_20_layers_1000",
            run: pyramid_20_layers,
        },
        Scenario {
            name: "rigid/heavy_on_pile",
            run: heavy_on_pile_rows,
        },
        Scenario {
            name: "rigid/heavy_on_pile_reference",
            run: heavy_on_pile_reference,
        },
    ]
}

/// The solver variants compared.
#[derive(Clone, Copy)]
enum Method {
    /// The report's: cold-started projected Gauss–Seidel, one step.
    Plain,
    /// Warm-started projected Gauss–Seidel.
    Warm,
    /// Warm-started, 4 substeps (iterations counted over all substeps).
    Substep4,
    /// Exact chain solve of the normal rows, then warm-started Gauss–Seidel.
    Direct,
    /// Exact sparse `L D Lᵀ` of every island's normal rows, friction sweeps around them.
    Exact,
}

const METHODS: [(Method, &str); 4] = [
    (Method::Plain, "plain_pgs"),
    (Method::Warm, "warm_pgs"),
    (Method::Substep4, "warm_pgs_4_substeps"),
    (Method::Direct, "direct_chain"),
];

impl Method {
    fn config(self, iterations: u32) -> RigidConfig {
        let plain = RigidConfig::plain(iterations);
        match self {
            Self::Plain => plain,
            Self::Warm => RigidConfig {
                warm_start: true,
                ..plain
            },
            Self::Substep4 => RigidConfig {
                warm_start: true,
                substeps: 4,
                ..plain
            },
            Self::Direct => RigidConfig {
                warm_start: true,
                direct_chains: true,
                ..plain
            },
            Self::Exact => RigidConfig {
                warm_start: true,
                solver: ContactMethod::Direct,
                ..plain
            },
        }
    }

    /// Sweeps per step of `iterations` per substep.
    fn sweeps(self, iterations: u32) -> u32 {
        match self {
            Self::Substep4 => 4 * iterations,
            _ => iterations,
        }
    }
}

fn stack(n: usize, ratio: Real, cfg: RigidConfig) -> RigidScene {
    let heavy = (ratio != 1.0).then_some((n - 1, ratio));
    random_stack(n, 0.5, heavy, cfg, 1)
}

fn outcome(scene: &RigidScene, seconds: Real) -> RunOutcome {
    run_scene(scene, seconds).expect("scene builds")
}

/// Fewest iterations per substep (0 allowed) at which the stack holds: doubling, then
/// bisection (holding is monotone in the iteration count on these scenes). `None` past `CAP`.
fn needed(method: Method, n: usize, ratio: Real, seconds: Real) -> Option<u32> {
    let holds =
        |it: u32| outcome(&stack(n, ratio, method.config(it)), seconds).holds(HOLD_PEN, HOLD_KE);
    if holds(0) {
        return Some(0);
    }
    let (mut lo, mut hi) = (0u32, 1u32);
    while !holds(hi) {
        lo = hi;
        hi *= 2;
        if hi > CAP {
            return None;
        }
    }
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if holds(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

fn stack_report(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let eq = outcome(&stack(STACK_N, 1.0, RigidConfig::plain(100)), STACK_SECONDS);
    rows.check(
        "m=0.5, plain PGS 100 it: max penetration / r_min",
        eq.max_penetration,
        HOLD_PEN,
        Check::AtMost,
    )
    .report();
    rows.check(
        "m=0.5, plain PGS 100 it: settled KE / PE scale",
        eq.settled_kinetic,
        HOLD_KE,
        Check::AtMost,
    )
    .report();
    let h100 = outcome(
        &stack(STACK_N, 30.0, RigidConfig::plain(100)),
        STACK_SECONDS,
    );
    rows.check(
        "top 30x, plain PGS 100 it: max pen / r_min (fails)",
        h100.max_penetration,
        HOLD_PEN,
        Check::AtLeast,
    )
    .report();
    let h260 = outcome(
        &stack(STACK_N, 30.0, RigidConfig::plain(260)),
        STACK_SECONDS,
    );
    rows.check(
        "top 30x, plain PGS 260 it: max pen / r_min",
        h260.max_penetration,
        HOLD_PEN,
        Check::AtMost,
    )
    .report();
    rows.check(
        "top 30x, plain PGS 260 it: settled KE / PE scale",
        h260.settled_kinetic,
        HOLD_KE,
        Check::AtMost,
    )
    .report();
    for (ratio, label) in [(1.0, "m=0.5"), (30.0, "top 30x")] {
        let mut plain_need = None;
        for (m, name) in METHODS {
            let need = needed(m, STACK_N, ratio, STACK_SECONDS).map(|it| Real::from(m.sweeps(it)));
            let Some(need) = need else {
                // A method that never holds within the cap is recorded as such, not as a number.
                rows.check_true(
                    format!("{label}: {name} holds within {} sweeps", m.sweeps(CAP)),
                    false,
                )
                .regression();
                continue;
            };
            let q = format!("{label}: sweeps needed, {name}");
            match m {
                Method::Plain => {
                    plain_need = Some(need);
                    let report = if ratio == 1.0 { 100.0 } else { 260.0 };
                    rows.check(q, need, report, Check::AtMost).report();
                    if ratio != 1.0 {
                        rows.check(
                            format!("{label}: sweeps needed, {name} (> 100)"),
                            need,
                            101.0,
                            Check::AtLeast,
                        )
                        .report();
                    }
                }
                // The exact chain solve needs no sweep for the normals.
                Method::Direct | Method::Exact => {
                    rows.check(q, need, 1.0, Check::AtMost).closed_form()
                }
                // Warm starting against the plain PGS measured here, not the report's numbers.
                Method::Warm => match plain_need {
                    Some(p) => rows.check(q, need, p, Check::AtMost).oracle(),
                    None => rows.record(q, need),
                },
                Method::Substep4 => rows.record(q, need),
            }
        }
    }
    rows
}

fn sweep_csv(out: &Path, file: &str, var: &str, points: &[(usize, Real)], xs: &[Real]) -> Rows {
    let mut rows = Rows::default();
    let mut csv = format!("{var},method,sweeps_needed\n");
    let mut table = vec![Vec::new(); METHODS.len()];
    for (&(n, ratio), &x) in points.iter().zip(xs) {
        for (k, (m, name)) in METHODS.iter().enumerate() {
            let need = needed(*m, n, ratio, SWEEP_SECONDS).map(|it| m.sweeps(it));
            let _ = writeln!(
                csv,
                "{x},{name},{}",
                need.map_or_else(|| format!(">{}", m.sweeps(CAP)), |v| v.to_string())
            );
            table[k].push(need.map(Real::from));
        }
    }
    let path = out.join(file);
    rows.wrote(
        format!("wrote {file}"),
        super::write_atomic(&path, csv.as_bytes()).is_ok(),
    );
    // Plain PGS needs more sweeps at the hardest point than at the easiest; a point where it
    // never held is recorded as that, not as a number of sweeps.
    let plain = &table[0];
    let (first, last) = (xs[0], xs[xs.len() - 1]);
    match (plain[0], plain[plain.len() - 1]) {
        (Some(easy), Some(hard)) => rows
            .check(
                format!("plain PGS: sweeps at {var}={last} / at {var}={first}"),
                hard / easy.max(1.0),
                1.0,
                Check::AtLeast,
            )
            .regression(),
        (easy, hard) => rows
            .check_true(
                format!(
                    "plain PGS: holds at {var}={first}, did not hold within {} sweeps at \
                     {var}={last}",
                    CAP
                ),
                easy.is_some() && hard.is_none(),
            )
            .regression(),
    }
    // The chain solver needs at most one sweep everywhere.
    let direct = &table[3];
    rows.check(
        "direct chain: most sweeps needed over the sweep",
        direct
            .iter()
            .map(|d| d.unwrap_or(Real::INFINITY))
            .fold(0.0, Real::max),
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows
}

fn vs_mass_ratio(out: &Path) -> Rows {
    let ratios = [1.0, 10.0, 100.0, 1e3, 1e4];
    let points: Vec<(usize, Real)> = ratios.iter().map(|&r| (STACK_N, r)).collect();
    sweep_csv(
        out,
        "rigid_iterations_vs_mass_ratio.csv",
        "mass_ratio",
        &points,
        &ratios,
    )
}

fn vs_height(out: &Path) -> Rows {
    let heights = [2usize, 5, 10, 20, 50];
    let points: Vec<(usize, Real)> = heights.iter().map(|&n| (n, 1.0)).collect();
    let xs: Vec<Real> = heights.iter().map(|&n| n as Real).collect();
    sweep_csv(
        out,
        "rigid_iterations_vs_height.csv",
        "height",
        &points,
        &xs,
    )
}

fn column_1000(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let sc = column(10, 1000.0, RigidConfig::default());
    let o = run_scene(&sc, 10.0).expect("scene builds");
    rows.check(
        "default: top sink over 10 s / r",
        o.top_sink,
        0.01,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "default: KE over the last 1 s / PE scale",
        o.settled_kinetic,
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    rows.check_true("default: no divergence", o.error.is_none())
        .closed_form();
    let plain = run_scene(&column(10, 1000.0, RigidConfig::plain(20)), 10.0).expect("builds");
    rows.check(
        "plain PGS 20 it: top sink / r (fails)",
        plain.top_sink,
        0.01,
        Check::AtLeast,
    )
    .regression();
    let warm = RigidConfig {
        solver: ContactMethod::Pgs,
        direct_chains: false,
        ..RigidConfig::default()
    };
    let w = run_scene(&column(10, 1000.0, warm), 10.0).expect("builds");
    rows.check(
        "warm PGS 20 it, no chain solve: top sink / r",
        w.top_sink,
        0.01,
        Check::AtLeast,
    )
    .regression();
    rows
}

fn pit_1000(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let cfg = RigidConfig {
        iterations: 20,
        ..RigidConfig::default()
    };
    let sc = pit(1000, 0.05, 0.15, 1.5, 0.5, cfg, 7);
    let mut sys = sc.build().expect("pit builds");
    let steps = (5.0 / sc.h) as usize;
    let (mut p99, mut max, mut median) = (0.0, 0.0, 0.0);
    let mut err = None;
    for k in 0..steps {
        if let Err(e) = sys.step(sc.h) {
            err = Some(e);
            break;
        }
        // The worst figures over the last second, sampled every 6 steps.
        if k + 60 >= steps && k % 6 == 0 {
            let p = penetration_stats(&sys);
            p99 = Real::max(p99, p.p99);
            max = Real::max(max, p.max);
            median = Real::max(median, p.median);
        }
    }
    rows.check_true("no divergence", err.is_none())
        .closed_form();
    rows.check(
        "median penetration / r_min (last 1 s)",
        median,
        0.02,
        Check::AtMost,
    )
    .regression();
    rows.check(
        "p99 penetration / r_min (last 1 s)",
        p99,
        0.02,
        Check::AtMost,
    )
    .regression();
    rows.check(
        "max penetration / r_min (last 1 s)",
        max,
        0.05,
        Check::AtMost,
    )
    .regression();
    let contained = sys
        .positions()
        .iter()
        .all(|x| x.y > 0.0 && x.x.abs() < 1.5 && x.z.abs() < 1.5);
    rows.check_true("all spheres inside the box", contained)
        .closed_form();
    // Coulomb's disc on every contact of the last step: the largest excess of the friction
    // impulse over mu lambda_n, relative to the largest normal impulse (a box-shaped friction
    // model exceeds the disc by up to sqrt(2) - 1 of mu lambda_n on diagonal slips).
    let (mut excess, mut scale, mut count) = (0.0, 0.0, 0usize);
    for (mu, ln, lt) in sys.contact_impulses() {
        excess = Real::max(excess, lt - mu * ln);
        scale = Real::max(scale, ln);
        count += 1;
    }
    rows.record("contacts in the last step", count as f64);
    rows.check(
        "max (|lambda_t| - mu lambda_n) / max lambda_n, every contact of the last step",
        excess / scale.max(Real::MIN_POSITIVE),
        1e-12,
        Check::AtMost,
    )
    .closed_form();
    rows
}

/// One run of the elastic gas: the worst `|KE - KE0| / KE0` and the largest gain
/// `(KE - KE0) / KE0` after each of `marks` steps (ascending), and the impact groups resolved
/// up to each mark.
fn gas_run(iterations: u32, marks: &[usize]) -> Vec<(Real, Real, usize)> {
    let cfg = RigidConfig {
        restitution_iterations: iterations,
        ..RigidConfig::default()
    };
    let sc = gas(1000, 1.0, cfg, 3);
    let mut sys = sc.build().expect("gas builds");
    let ke0 = sys.kinetic_energy();
    let (mut worst, mut gain, mut groups): (Real, Real, usize) = (0.0, 0.0, 0);
    let mut out = Vec::new();
    let last = marks.last().copied().unwrap_or(0);
    for k in 1..=last {
        let st = sys.step(sc.h).expect("gas steps");
        groups += st.impacts;
        let rel = (sys.kinetic_energy() - ke0) / ke0;
        worst = worst.max(rel.abs());
        gain = gain.max(rel);
        if marks.contains(&k) {
            out.push((worst, gain, groups));
        }
    }
    out
}

fn gas_1000(_: &Path) -> Rows {
    let mut rows = Rows::default();
    // Prediction, stated before the runs (from the mechanism, not from data). Every impact of
    // the gas (e = 1, mu = 0, no gravity, threshold 0) is resolved at its time of impact in
    // time order (vsim-rigid's `impacts`): a pair alone, or a group of contacts meeting at one
    // instant solved together, undone and resolved one at a time if that would add energy.
    // In exact arithmetic each resolution keeps the kinetic energy of its bodies (Newton's
    // e = 1 for a pair; the energy guard for a group), and afterwards every row of the solve is
    // separating, so the restitution sweeps (which act only on rows with `lambda_n > 0`) never
    // run and the solve changes nothing. What is left is rounding: an impact group changes its
    // bodies' energy by at most ~8 ulps of it (the impulse `(1 + e) u / K`, two velocity
    // updates per body and the normal's rounding), and the bodies' energy is at most the
    // whole, so after `N` groups (counted by the step statistics)
    //   worst |KE - KE0| / KE0 <= (8 N + 4) eps,     eps = 2^-52 (the 4: KE's own sum),
    // at every run length (checked at 1 000, 3 000 and 10 000 steps), and the same figure,
    // to the bit, with 0 and 50 restitution sweeps as with 4 (over 3 000 steps).
    // (Before the impacts were resolved in time order, the clustered impacts' targets were
    // applied at the start of the step: 1.04e-3 over 1 000 steps, 1.57e-2 over 10 000, 6.1e-4
    // with 50 sweeps; that limit was a fit.)
    let eps = Real::EPSILON;
    let marks = [1000, 3000, 10_000];
    let base = gas_run(4, &marks);
    for (&steps, &(worst, gain, groups)) in marks.iter().zip(&base) {
        let bound = (8.0 * groups as Real + 4.0) * eps;
        rows.record(
            format!("e=1, mu=0: impact groups in {steps} steps"),
            groups as Real,
        );
        rows.check(
            format!("e=1, mu=0: max |KE - KE0| / KE0 over {steps} steps <= (8 N + 4) eps"),
            worst,
            bound,
            Check::AtMost,
        )
        .closed_form();
        if steps == 10_000 {
            rows.check(
                "e=1, mu=0: max (KE - KE0) / KE0 over 10 000 steps <= (8 N + 4) eps (no gain)",
                gain,
                bound,
                Check::AtMost,
            )
            .conserved();
        }
    }
    for sweeps in [0, 50] {
        let other = gas_run(sweeps, &marks[1..2]);
        rows.check(
            format!(
                "e=1, mu=0: max |KE - KE0| / KE0 over 3000 steps, {sweeps} restitution sweeps (= 4 sweeps')"
            ),
            other[0].0,
            base[1].0,
            Check::Exact,
        )
        .closed_form();
    }
    let sc = gas(1000, 0.5, RigidConfig::default(), 3);
    let mut sys = sc.build().expect("gas builds");
    let mut prev = sys.kinetic_energy();
    let ke0 = prev;
    let mut rise: Real = 0.0;
    for _ in 0..1000 {
        sys.step(sc.h).expect("gas steps");
        let ke = sys.kinetic_energy();
        rise = rise.max((ke - prev) / ke0);
        prev = ke;
    }
    rows.check(
        "e=0.5: largest one-step KE rise / KE0",
        rise,
        0.0,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "e=0.5: KE after 1000 steps / KE0",
        prev / ke0,
        1.0,
        Check::AtMost,
    )
    .closed_form();
    rows
}

/// A sphere sliding without spin on a rough floor: friction `mu m g` decelerates the centre and
/// spins the sphere up until `v = w r`; with `I = 2/5 m r^2` that happens at `v = 5/7 v0`,
/// after `t = 2 v0 / (7 mu g)`, and it then rolls at constant speed.
fn slide_to_roll(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (r, v0, mu, g) = (0.5, 3.0, 0.3, 9.81);
    let ball = SphereDesc {
        velocity: Vec3::new(v0, 0.0, 0.0),
        restitution: 0.0,
        friction: mu,
        ..SphereDesc::new(Vec3::new(0.0, r, 0.0), r, 2.0)
    };
    let floor = StaticShape::Plane {
        normal: Vec3::Y,
        offset: 0.0,
    };
    let cfg = RigidConfig {
        rotation: true,
        ..RigidConfig::default()
    };
    let mut sys = RigidSpheres::new(cfg, &[ball], &[floor]).expect("builds");
    let h = 1.0 / 240.0;
    let t_roll = 2.0 * v0 / (7.0 * mu * g);
    let mut t_measured = None;
    for k in 0..480 {
        sys.step(h).expect("steps");
        let v = sys.velocities()[0].x;
        let w = sys.angular_velocities()[0].z;
        if t_measured.is_none() && (v + w * r).abs() < 1e-9 {
            t_measured = Some((k + 1) as Real * h);
        }
    }
    rows.check(
        "rolling speed / v0",
        sys.velocities()[0].x / v0,
        5.0 / 7.0,
        Check::Rel(1e-9),
    )
    .closed_form();
    rows.check(
        "spin -w r / v at the end",
        -sys.angular_velocities()[0].z * r / sys.velocities()[0].x,
        1.0,
        Check::Rel(1e-9),
    )
    .closed_form();
    rows.check(
        "time to rolling [s]",
        t_measured.unwrap_or(Real::INFINITY),
        t_roll,
        Check::Abs(h),
    )
    .closed_form();
    rows
}

/// Top sink and settling limits of the pyramid and pile scenarios (issue 11).
const PYR_SINK: Real = 0.01;
const PYR_KE: Real = 1e-8;
const PYR_SECONDS: Real = 60.0;
const PYR_RATIOS: [Real; 4] = [1.0, 30.0, 1000.0, 1e4];

/// The 3-2-1 frictionless pyramid at the shipped defaults (`solver = auto`): the top sinks less
/// than 1 % of its radius over 60 s and the kinetic energy over the last 6 s stays below 1e-8 of
/// the potential-energy scale, at top-mass ratios 1 to 10^4. Warm projected Gauss–Seidel at the
/// default 20 sweeps is run beside it at 30× as the failing reference.
fn pyramid_321_holds(_: &Path) -> Rows {
    let mut rows = Rows::default();
    for ratio in PYR_RATIOS {
        let sc = pyramid_321(ratio, RigidConfig::default());
        let o = outcome(&sc, PYR_SECONDS);
        rows.check_true(
            format!("top {ratio}x, auto: no divergence"),
            o.error.is_none(),
        )
        .closed_form();
        rows.check(
            format!("top {ratio}x, auto: top sink over 60 s / r"),
            o.top_sink,
            PYR_SINK,
            Check::AtMost,
        )
        .closed_form();
        rows.check(
            format!("top {ratio}x, auto: KE over the last 6 s / PE scale"),
            o.settled_kinetic,
            PYR_KE,
            Check::AtMost,
        )
        .closed_form();
        // Auto chose the direct solve for the one island (6 spheres, 14 rows) when the mass
        // ratio is at least 10 (its rule), Gauss–Seidel at ratio 1.
        let mut sys = sc.build().expect("builds");
        let st = sys.step(sc.h).expect("steps");
        rows.check(
            format!("top {ratio}x, auto: rows solved directly / rows"),
            st.solve.direct_rows as Real / st.contacts.max(1) as Real,
            if ratio >= 10.0 { 1.0 } else { 0.0 },
            Check::Exact,
        )
        .closed_form();
    }
    let pgs = RigidConfig {
        solver: ContactMethod::Pgs,
        ..RigidConfig::default()
    };
    let o = outcome(&pyramid_321(30.0, pgs), 10.0);
    rows.check(
        "top 30x, warm PGS 20 sweeps: top sink over 10 s / r (fails)",
        o.top_sink,
        PYR_SINK,
        Check::AtLeast,
    )
    .regression();
    rows
}

/// Fewest sweeps per step at which the 3-2-1 pyramid holds over 10 s (top sink < 1 % of r,
/// KE over the last second < 1e-8 of the PE scale), per method and top-mass ratio; written to
/// `rigid_pyramid_sweeps_vs_mass_ratio.csv` for the chart.
fn pyramid_sweeps_vs_ratio(out: &Path) -> Rows {
    let mut rows = Rows::default();
    let methods = [
        (Method::Plain, "plain_pgs"),
        (Method::Warm, "warm_pgs"),
        (Method::Exact, "direct_ldlt"),
    ];
    let holds = |m: Method, ratio: Real, it: u32| {
        let o = outcome(&pyramid_321(ratio, m.config(it)), 10.0);
        o.error.is_none() && o.top_sink < PYR_SINK && o.settled_kinetic < PYR_KE
    };
    let mut csv = String::from("mass_ratio,method,sweeps_needed\n");
    let mut worst_direct: Real = 0.0;
    let mut pgs_first = 0.0;
    let mut pgs_last = 0.0;
    for (k, ratio) in PYR_RATIOS.iter().copied().enumerate() {
        for (m, name) in methods {
            let need = if holds(m, ratio, 0) {
                Some(0)
            } else {
                let (mut lo, mut hi) = (0u32, 1u32);
                loop {
                    if holds(m, ratio, hi) {
                        break;
                    }
                    lo = hi;
                    hi *= 2;
                    if hi > CAP {
                        break;
                    }
                }
                if hi > CAP {
                    None
                } else {
                    while hi - lo > 1 {
                        let mid = (lo + hi) / 2;
                        if holds(m, ratio, mid) {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    Some(hi)
                }
            };
            let _ = writeln!(
                csv,
                "{ratio},{name},{}",
                need.map_or_else(|| format!(">{CAP}"), |v| v.to_string())
            );
            let v = need.map_or(Real::from(CAP) + 1.0, Real::from);
            match m {
                Method::Exact => worst_direct = worst_direct.max(v),
                Method::Warm if k == 0 => pgs_first = v,
                Method::Warm if k + 1 == PYR_RATIOS.len() => pgs_last = v,
                _ => {}
            }
        }
    }
    let file = "rigid_pyramid_sweeps_vs_mass_ratio.csv";
    rows.wrote(
        format!("wrote {file}"),
        super::write_atomic(&out.join(file), csv.as_bytes()).is_ok(),
    );
    rows.check(
        "direct LDLT: most sweeps needed over ratios 1..1e4",
        worst_direct,
        0.0,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "warm PGS: sweeps needed at 1e4 / at 1",
        pgs_last / pgs_first.max(1.0),
        10.0,
        Check::AtLeast,
    )
    .regression();
    rows
}

/// A 5-layer square pyramid (55 spheres, friction 0.5) on the floor of a box exactly five
/// diameters wide, the top sphere 1000× heavier, shipped defaults, 60 s.
fn pyramid_3d_1000(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let sc = pyramid_3d(5, 0.5, 1000.0, RigidConfig::default());
    let o = outcome(&sc, PYR_SECONDS);
    rows.check_true("no divergence", o.error.is_none())
        .closed_form();
    rows.check(
        "top sink over 60 s / r",
        o.top_sink,
        PYR_SINK,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "KE over the last 6 s / PE scale",
        o.settled_kinetic,
        PYR_KE,
        Check::AtMost,
    )
    .closed_form();
    rows
}

/// The 20-layer plane pyramid (210 frictionless spheres, ~590 rows in one island, a
/// hyperstatic packing: `D` is singular without the compliance floor) with a 1000× top, 60 s
/// at h = 1/60, **shipped defaults** (`solver = "auto"`): the top sinks less than 1 % of r and
/// the kinetic energy over the last 6 s stays below 1e-8 of the potential scale (issue 11's
/// targets). Auto's cost model (docs/physics.md#auto-cost-model) prices the island direct
/// (Gauss–Seidel needs ~2000 sweeps at a contact mass ratio of 1000; the direct solve costs
/// ~6e4 row-sweeps against ~1.2e6): checked every step. Projected Newton at the floor alone
/// does not settle (563 rounds on the first step); continuation in the floor (1e-2, 1e-4, 1e-6,
/// 1e-8) does. The rounds are recorded: the first step's and the most of any later step.
fn pyramid_20_layers(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let sc = pyramid_2d(20, 1000.0, RigidConfig::default());
    let mut sys = sc.build().expect("builds");
    let top = sc.spheres.len() - 1;
    let (y0, r) = (sc.spheres[top].position.y, sc.spheres[top].radius);
    let scale = sc.potential_scale();
    let steps = (PYR_SECONDS / sc.h).round() as usize;
    let (mut sink, mut ke, mut ok) = (0.0 as Real, 0.0 as Real, true);
    let (mut first_rounds, mut later_rounds, mut fallbacks, mut continued) = (0, 0, 0, 0);
    let mut not_direct = 0;
    for i in 0..steps {
        let Ok(st) = sys.step(sc.h) else {
            ok = false;
            break;
        };
        let s = st.solve;
        if i == 0 {
            first_rounds = s.rounds;
        } else {
            later_rounds = later_rounds.max(s.rounds);
        }
        fallbacks += s.fallbacks;
        continued += s.continued;
        not_direct += usize::from(s.auto_priced_direct != 1 || s.pgs_rows > 0);
        sink = sink.max((y0 - sys.positions()[top].y) / r);
        if 10 * i >= 9 * steps {
            ke = ke.max(sys.kinetic_energy() / scale);
        }
    }
    rows.check_true("auto: no divergence", ok).closed_form();
    rows.check(
        "auto: top sink over 60 s / r",
        sink,
        PYR_SINK,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "auto: KE over the last 6 s / PE scale",
        ke,
        PYR_KE,
        Check::AtMost,
    )
    .closed_form();
    rows.check(
        "auto: steps whose island was not priced direct (or had Gauss-Seidel rows)",
        not_direct as Real,
        0.0,
        Check::Exact,
    )
    .regression();
    rows.check(
        "auto: islands handed to Gauss-Seidel (rounds ran out) over 60 s",
        fallbacks as Real,
        0.0,
        Check::Exact,
    )
    .closed_form();
    rows.record(
        "auto: projected-Newton rounds, first step",
        first_rounds as Real,
    );
    rows.record(
        "auto: most projected-Newton rounds of a later step",
        later_rounds as Real,
    );
    rows.record(
        "auto: island solves by continuation over 60 s",
        continued as Real,
    );
    rows
}

/// What a heavy-on-pile run did, split into solver error and rearrangement of the pile.
#[derive(Clone, Copy, Debug)]
struct PileRun {
    /// Sink of the heavy (last) sphere / its radius, largest over the run.
    sink: Real,
    /// Largest penetration seen by the narrow phase / the smallest radius (solver error).
    pen: Real,
    /// Mean relative tangential displacement at the pairs touching at the start (gap within
    /// 1e-3 r_min), at the end / r_min: without rotation, the slip at those contacts.
    slip: Real,
    /// Change of the mean height of the 50 highest pile spheres, at the end / r_min.
    height: Real,
}

/// Runs `sc` (its last sphere the heavy one) for `seconds`, measuring [`PileRun`].
fn pile_run(sc: &RigidScene, seconds: Real) -> PileRun {
    let mut sys = sc.build().expect("builds");
    let k = sc.spheres.len() - 1;
    let x0: Vec<Vec3> = sc.spheres.iter().map(|s| s.position).collect();
    let rad: Vec<Real> = sc.spheres.iter().map(|s| s.radius).collect();
    let r_min = rad.iter().copied().fold(Real::INFINITY, Real::min);
    let mut pairs = Vec::new();
    for a in 0..x0.len() {
        for b in a + 1..x0.len() {
            if (x0[b] - x0[a]).length() - rad[a] - rad[b] < 1e-3 * r_min {
                pairs.push((a, b));
            }
        }
    }
    let top = |x: &[Vec3]| {
        let mut ys: Vec<Real> = x[..k].iter().map(|p| p.y).collect();
        ys.sort_by(|a, b| b.total_cmp(a));
        ys.iter().take(50).sum::<Real>() / 50.0
    };
    let (y0, r) = (x0[k].y, rad[k]);
    let mut out = PileRun {
        sink: 0.0,
        pen: 0.0,
        slip: 0.0,
        height: 0.0,
    };
    for _ in 0..(seconds / sc.h).round() as usize {
        let st = sys.step(sc.h).expect("no divergence");
        out.pen = out.pen.max(st.max_penetration / r_min);
        out.sink = out.sink.max((y0 - sys.positions()[k].y) / r);
    }
    let x = sys.positions();
    let mut slip = 0.0;
    for &(a, b) in &pairs {
        let n = (x0[b] - x0[a]).normalize();
        let d = (x[b] - x0[b]) - (x[a] - x0[a]);
        slip += (d - n * n.dot(d)).length();
    }
    out.slip = slip / pairs.len().max(1) as Real / r_min;
    out.height = (top(x) - top(&x0)) / r_min;
    out
}

/// Seconds of the converged-reference runs of [`heavy_on_pile_reference`] (the sink of the
/// 1000x sphere is established within 0.1 s at every sweep count; session 7 measured the
/// 1000-sweep run to 3 s: 0.0657, 0.0658, 0.0659 r at 0.5, 1.5, 3 s).
const REFERENCE_SECONDS: Real = 0.5;

/// Issue 11, step 1: what of the heavy sphere's sink on the settled 1000-sphere pile is
/// physics and what is solver error. The same scene as `rigid/heavy_on_pile` (1000x, mu = 1,
/// which the static-capacity oracle says can rest) is run with projected Gauss-Seidel at
/// 1 000, 3 000 and 10 000 sweeps (no direct solve: the island has ~2 450 rows), and at 1 000
/// sweeps with 4 substeps; a 1x run at 10 000 sweeps is the pile's own creep. Measured apart:
/// the sink, the largest penetration (solver error), the mean slip at the contacts touching at
/// the start and the height of the pile's top (its rearrangement).
///
/// Checks (each can fail): the sink falls with the sweeps (a solver error converging away;
/// a pile that physically yields would keep a sink as the sweeps grow); the converged run
/// meets the issue's target 0.01 r; the rearrangement of the converged run is the pile's own
/// (mean slip at most twice the 1x run's). So the pile does not yield physically at mu = 1:
/// the requirement stands as written; the shipped solver misses it by solver error alone.
fn heavy_on_pile_reference(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let pile = pit(1000, 0.05, 0.15, 1.5, 0.5, RigidConfig::default(), 7);
    let rest =
        heavy_on_settled_pile(&pile, 5.0, 3.0, 1.0, RigidConfig::default()).expect("pile settles");
    let k = rest.spheres.len() - 1;
    let scene = |ratio: Real, iterations: u32, substeps: u32| {
        let mut sc = rest.clone();
        for s in &mut sc.spheres {
            s.friction = 1.0;
        }
        sc.spheres[k].mass *= ratio;
        sc.config.solver = ContactMethod::Pgs;
        sc.config.iterations = iterations;
        sc.config.substeps = substeps;
        sc
    };
    let t = REFERENCE_SECONDS;
    let runs = [
        ("1000x, 1 000 sweeps", pile_run(&scene(1000.0, 1000, 1), t)),
        ("1000x, 3 000 sweeps", pile_run(&scene(1000.0, 3000, 1), t)),
        (
            "1000x, 10 000 sweeps",
            pile_run(&scene(1000.0, 10_000, 1), t),
        ),
        (
            "1000x, 1 000 sweeps x 4 substeps",
            pile_run(&scene(1000.0, 1000, 4), t),
        ),
        ("1x, 10 000 sweeps", pile_run(&scene(1.0, 10_000, 1), t)),
    ];
    for (name, o) in &runs {
        rows.record(format!("{name}: sink over {t} s / r"), o.sink);
        rows.record(format!("{name}: largest penetration / r_min"), o.pen);
        rows.record(
            format!("{name}: mean slip at the initial contacts / r_min"),
            o.slip,
        );
        rows.record(format!("{name}: top height change / r_min"), o.height);
    }
    let (s1, s3, s10) = (runs[0].1.sink, runs[1].1.sink, runs[2].1.sink);
    rows.check(
        "sink at 3 000 sweeps / sink at 1 000 (< 1: the sink is solver error, it converges away)",
        s3 / s1,
        1.0,
        Check::AtMost,
    )
    .converged("3 000 sweeps");
    rows.check(
        "sink at 10 000 sweeps / sink at 3 000 (< 1)",
        s10 / s3,
        1.0,
        Check::AtMost,
    )
    .converged("10 000 sweeps");
    rows.check(
        format!("converged reference (10 000 sweeps): sink over {t} s / r (issue 11 target 0.01)"),
        s10,
        0.01,
        Check::AtMost,
    )
    .converged("10 000 sweeps");
    rows.check(
        "converged reference: mean slip / the 1x run's (<= 2: the load does not rearrange the pile)",
        runs[2].1.slip / runs[4].1.slip,
        2.0,
        Check::AtMost,
    )
    .converged("10 000 sweeps");
    rows
}

/// Seconds of the heavy-on-pile runs (the issue asks 60 s; 1000x sinks to the floor within
/// 2 s, so 5 s shows the outcome at a twelfth of the cost).
const HEAVY_SECONDS: Real = 5.0;

/// Runs `sc` (its last sphere the heavy one) for `HEAVY_SECONDS`: (sink of the heavy sphere
/// / r, KE over the last 10 % / PE scale, direct rows / rows at the end, no error).
fn heavy_run(sc: &RigidScene) -> (Real, Real, Real, bool) {
    let mut sys = sc.build().expect("builds");
    let k = sc.spheres.len() - 1;
    let (y0, r) = (sc.spheres[k].position.y, sc.spheres[k].radius);
    let scale = sc.potential_scale();
    let steps = (HEAVY_SECONDS / sc.h).round() as usize;
    let (mut sink, mut ke, mut direct) = (0.0, 0.0, 0.0);
    for i in 0..steps {
        match sys.step(sc.h) {
            Ok(st) => direct = st.solve.direct_rows as Real / st.contacts.max(1) as Real,
            Err(_) => return (Real::INFINITY, Real::INFINITY, direct, false),
        }
        sink = Real::max(sink, (y0 - sys.positions()[k].y) / r);
        if 10 * i >= 9 * steps {
            ke = Real::max(ke, sys.kinetic_energy() / scale);
        }
    }
    (sink, ke, direct, true)
}

/// One sphere resting on the settled 1000-sphere pit (5 s of settling, the extra sphere at
/// the pile's mean mass 3 s more: [`heavy_on_settled_pile`]), then 1x and 1000x its mass,
/// shipped defaults, `HEAVY_SECONDS` each (issue 11).
///
/// Whether the pile *can* carry the heavy sphere at all is decided by the static-equilibrium
/// oracle ([`super::pile_statics`]): the largest load of the sphere for which contact forces
/// inside the Coulomb cones balance every sphere of the settled configuration (a second-order
/// cone program solved by an interior-point method). At mu = 0.5, with every pair within 1 %
/// of the smallest radius counted as a contact (more contacts only raise the capacity), the
/// capacity is about 57 mean masses: **no solver can keep a 1000x sphere at rest there**, the
/// pile must move. At mu = 1 the same configuration carries any load (the cap of 10^6), and at
/// mu = 0.5 a 30x sphere is below the capacity: those runs are where an exact contact solve
/// must hold, and the shipped solver (Gauss-Seidel friction, around exact normals or not) still
/// sinks there: documented-defect rows (they pass while the sink is at least the target 0.01 r
/// and turn red when it is met; then flip them into checks). Their kinetic energies and the
/// best setting found for 30x (4 substeps) are recorded beside them.
fn heavy_on_pile_rows(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let pile = pit(1000, 0.05, 0.15, 1.5, 0.5, RigidConfig::default(), 7);
    let rest =
        heavy_on_settled_pile(&pile, 5.0, 3.0, 1.0, RigidConfig::default()).expect("pile settles");
    let k = rest.spheres.len() - 1;
    let mean = rest.spheres[k].mass;
    let r_min = rest
        .spheres
        .iter()
        .map(|s| s.radius)
        .fold(Real::INFINITY, Real::min);
    // The oracle: capacity at mu = 0.5 (generous contact set: an upper bound) and mu = 1.
    let c05 = super::pile_statics::capacity(&rest, k, mean, 0.5, 1e-2 * r_min, 1e6);
    rows.check_true(
        "oracle mu 0.5: converged (Solved), own force-balance residual <= 1e-9 of the weight, \
         cone violation <= 1e-8 (the interior point's feasibility tolerance)",
        c05.solved && c05.residual <= 1e-9 && c05.cone_violation <= 1e-8,
    )
    .closed_form();
    rows.check(
        "oracle mu 0.5 (pairs within 1 % r_min): static capacity / mean mass (< 1000: cannot carry it)",
        c05.s,
        1000.0,
        Check::AtMost,
    )
    .oracle();
    rows.check(
        "oracle mu 0.5: the settled pile carries the 1x sphere (capacity >= 1)",
        c05.s,
        1.0,
        Check::AtLeast,
    )
    .oracle();
    rows.record("oracle mu 0.5: contacts counted", c05.contacts as Real);
    rows.record(
        "oracle mu 0.5: dual bound of the capacity / mean mass",
        c05.s_dual,
    );
    let c1 = super::pile_statics::capacity(&rest, k, mean, 1.0, 1e-3 * r_min, 1e6);
    rows.check(
        "oracle mu 1 (pairs within 0.1 % r_min): static capacity / mean mass (>= 1000: can carry it)",
        c1.s,
        1000.0,
        Check::AtLeast,
    )
    .oracle();
    let (sink, ke, _, ok) = heavy_run(&rest);
    rows.check_true("1x: no divergence", ok).closed_form();
    rows.record(format!("1x: sink over {HEAVY_SECONDS} s / r"), sink);
    rows.record("1x: KE over the last 10 % / PE scale", ke);
    let scaled = |ratio: Real, mu: Real| {
        let mut sc = rest.clone();
        for s in &mut sc.spheres {
            s.friction = mu;
        }
        sc.spheres[k].mass *= ratio;
        sc
    };
    let (sink, _, direct, ok) = heavy_run(&scaled(1000.0, 0.5));
    rows.check_true("1000x mu 0.5: no divergence", ok)
        .closed_form();
    rows.record(
        format!("1000x mu 0.5, auto: sink over {HEAVY_SECONDS} s / r (must move: above capacity)"),
        sink,
    );
    rows.record(
        "1000x mu 0.5, auto: rows solved directly / rows (last step)",
        direct,
    );
    for (ratio, mu) in [(1000.0, 1.0), (30.0, 0.5)] {
        let (sink, ke, _, ok) = heavy_run(&scaled(ratio, mu));
        rows.check_true(format!("{ratio}x mu {mu}: no divergence"), ok)
            .closed_form();
        rows.record(
            format!("{ratio}x mu {mu}, auto: KE over the last 10 % / PE scale (target 1e-8)"),
            ke,
        );
        rows.check(
            format!(
                "{ratio}x mu {mu}, auto: sink over {HEAVY_SECONDS} s / r (fails while >= the \
                 target 0.01: the oracle says it can rest)"
            ),
            sink,
            0.01,
            Check::AtLeast,
        )
        .regression();
    }
    // The best setting found for 30x (session 6, issue 11): 4 substeps of the shipped
    // solver halve the sink, which happens in the first second; the target is still missed.
    let mut sub = scaled(30.0, 0.5);
    sub.config.substeps = 4;
    let (sink, ke, _, ok) = heavy_run(&sub);
    rows.check_true("30x mu 0.5, 4 substeps: no divergence", ok)
        .closed_form();
    rows.record(
        format!("30x mu 0.5, auto, 4 substeps: sink over {HEAVY_SECONDS} s / r (target 0.01)"),
        sink,
    );
    rows.record(
        "30x mu 0.5, auto, 4 substeps: KE over the last 10 % / PE scale (target 1e-8)",
        ke,
    );
    rows
}
