//! Ropes against closed forms: the pendulum's period (complete elliptic integral,
//! docs/physics.md#pendulum) and the discrete catenary of a chain between two pins
//! (docs/physics.md#catenary).

use crate::verify::{Check, Rows};
use std::path::Path;
use vsim_math::{Real, Vec3};
use vsim_spook_solver::RopeDesc;
use vsim_testkit::scenes::rope::discrete_catenary;

/// Complete elliptic integral of the first kind K(k) by the arithmetic-geometric mean.
fn elliptic_k(k: Real) -> Real {
    let (mut a, mut b) = (1.0 as Real, (1.0 - k * k).sqrt());
    while (a - b).abs() > 1e-16 * a {
        let an = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = an;
    }
    std::f64::consts::PI / (2.0 * a)
}

/// Period (mean over `periods`, from upward zero crossings) / T0, the largest energy gain and
/// the energy change at the end, relative to the swing energy,, of a 1 m pendulum released at theta0.
fn pendulum(theta0: Real, h: Real, periods: usize) -> (Real, Real, Real) {
    let l = 1.0;
    let g = 9.81;
    let desc = RopeDesc::straight(
        2,
        Vec3::ZERO,
        Vec3::new(l * theta0.sin(), -l * theta0.cos(), 0.0),
        1.0,
    );
    let mut r = desc.build().expect("scene");
    let e0 = r.kinetic_energy() + r.potential_energy();
    let swing = g * l * (1.0 - theta0.cos());
    let (mut prev, mut t, mut dev, mut crossings): (Real, Real, Real, Vec<Real>) =
        (r.positions()[1].x, 0.0, 0.0, Vec::new());
    while crossings.len() <= periods {
        r.step(h).expect("pendulum step");
        t += h;
        let x = r.positions()[1].x;
        if prev < 0.0 && x >= 0.0 {
            crossings.push(t - h * x / (x - prev));
        }
        prev = x;
        dev = dev.max((r.kinetic_energy() + r.potential_energy() - e0) / swing);
    }
    let drift = (r.kinetic_energy() + r.potential_energy() - e0) / swing;
    (
        (crossings[periods] - crossings[0])
            / periods as Real
            / (2.0 * std::f64::consts::PI * (l / g).sqrt()),
        dev,
        drift,
    )
}

pub(super) fn pendulum_period(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let th = (30.0 as Real).to_radians();
    let exact = 2.0 * elliptic_k((th / 2.0).sin()) / std::f64::consts::PI;
    rows.check("T/T0 closed form (AGM)", exact, 1.017409, Check::Abs(1e-6))
        .literature("tabulated T/T0 of a 30 degree pendulum, docs/physics.md#pendulum");
    let (r60, gain60, drift60) = pendulum(th, 1.0 / 60.0, 10);
    rows.check(
        "T/T0 at h = 1/60 (10 periods)",
        r60,
        exact,
        Check::Rel(0.005),
    )
    .closed_form();
    let (r600, gain600, drift600) = pendulum(th, 1.0 / 600.0, 10);
    rows.check("T/T0 at h = 1/600", r600, exact, Check::Rel(5e-5))
        .closed_form();
    // Convergence: the period and energy errors at h = 1/60, 1/600, 1/6000; the observed
    // order between the two finer steps, where the error is asymptotic.
    let (r6000, gain6000, drift6000) = pendulum(th, 1.0 / 6000.0, 10);
    let (e60, e600, e6000) = (r60 - exact, r600 - exact, r6000 - exact);
    for (what, a, b, c) in [
        ("period error", e60, e600, e6000),
        ("energy excursion", gain60, gain600, gain6000),
        (
            "energy change over 10 periods",
            drift60,
            drift600,
            drift6000,
        ),
    ] {
        rows.record(format!("{what}: h = 1/60 over h = 1/600"), a / b);
        rows.record(format!("{what}: h = 1/600 over h = 1/6000"), b / c);
    }
    // Symplectic Euler, which SPOOK reduces to on a pendulum, has a phase error of order 2
    // (`w_h = (2/h) asin(w h / 2)`) and an energy oscillation of order 1.
    rows.check(
        "period error: observed order (1/600 to 1/6000)",
        (e600 / e6000).abs().log10(),
        2.0,
        Check::Abs(0.1),
    )
    .closed_form();
    rows.check(
        "energy excursion: observed order (1/600 to 1/6000)",
        (gain600 / gain6000).abs().log10(),
        1.0,
        Check::Abs(0.1),
    )
    .closed_form();
    rows.check(
        "energy change over 10 periods / swing, h = 1/60",
        drift60,
        -0.05,
        Check::AtLeast,
    )
    .regression();
    rows.check(
        "largest energy excursion above start / swing, h = 1/60",
        gain60,
        0.05,
        Check::AtMost,
    )
    .regression();
    rows
}

pub(super) fn catenary_50(_dir: &Path) -> Rows {
    let mut rows = Rows::default();
    let (links, l, span, m, g) = (50usize, 0.1, 4.0, 0.5, 9.81);
    let reference = discrete_catenary(links, l, span, m, g);
    // Start: a V of the right link length; pin both ends; settle with drag.
    let ca = span / (links as Real * l);
    let sa = (1.0 - ca * ca).sqrt();
    let pos: Vec<Vec3> = (0..=links)
        .map(|i| {
            let down = i.min(links - i) as Real;
            Vec3::new(i as Real * l * ca, -down * l * sa, 0.0)
        })
        .collect();
    let mut desc = RopeDesc::straight(links + 1, Vec3::ZERO, Vec3::X, m);
    desc.positions = pos;
    desc.pinned = vec![0, links];
    desc.damping = 2.0;
    let mut rope = desc.build().expect("scene");
    let mut substeps = 1;
    let mut diverged = false;
    for _ in 0..1800 {
        match rope.step(1.0 / 60.0) {
            Ok(s) => substeps = s.substeps,
            Err(_) => {
                diverged = true;
                break;
            }
        }
    }
    rows.check_true("runs 30 s without divergence", !diverged)
        .closed_form();
    if diverged {
        return rows;
    }
    let err = rope
        .positions()
        .iter()
        .zip(&reference)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, Real::max);
    // The link tensions against the statics of the catenary shape (not the shape itself):
    // horizontal tension H = m g / (tan phi_{k+1} - tan phi_k), the same for every node, and
    // T_k = H / cos phi_k; the rope's tension is -lambda_k / h_s, h_s the last substep (the
    // substep rule takes 2 here: docs/physics.md#rope-substep-rule).
    let dirs: Vec<Vec3> = reference.windows(2).map(|w| (w[1] - w[0]) / l).collect();
    let hz = dirs
        .windows(2)
        .map(|d| m * g / (d[1].y / d[1].x - d[0].y / d[0].x))
        .sum::<Real>()
        / (links - 1) as Real;
    let tension_err = rope
        .lambdas()
        .zip(&dirs)
        .map(|(lam, d)| ((-lam * 60.0 * Real::from(substeps)) / (hz / d.x) - 1.0).abs())
        .fold(0.0, Real::max);
    rows.check(
        "max |T_k / T_k statics - 1| after 30 s",
        tension_err,
        0.0,
        Check::Abs(1e-10),
    )
    .oracle();
    // Settled for 30 s with drag, the chain is at its static solution to rounding (both
    // figures are ~1e-14); 1e-10 leaves room for rounding only.
    rows.check(
        "max |x - x_catenary| / span after 30 s",
        err / span,
        0.0,
        Check::Abs(1e-10),
    )
    .oracle();
    rows.check(
        "kinetic energy after 30 s [J]",
        rope.kinetic_energy(),
        1e-8,
        Check::AtMost,
    )
    .closed_form();
    rows
}
