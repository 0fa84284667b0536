//! SPOOK's discrete constraint dynamics against their closed form (see `mod.rs` for the
//! contract).
//!
//! - `spook/relaxation`: one particle tied to a pin by an inextensible link (`eps = 0`),
//!   released at rest with the link stretched by `g0`, no gravity. The motion stays on the
//!   link's line, so the SPOOK step is exact in closed form: the constrained velocity is
//!   `w_{k+1} = q = -(4 gamma / h) g_k + gamma w_k` (for `eps = 0`, `G v = q`) and
//!   `g_{k+1} = g_k + h w_{k+1}`, with `gamma = 1/(1 + 4 d)`.
//! - `spook/relaxation_time`: the softness given as a time (`Relaxation::Time`) does not
//!   depend on the substeps (the default, `d` counted in substeps, does: recorded). With `eps = 0` the
//!   row's violation obeys `(h^2/4) g'' + tau g' = -g` as `h -> 0` at fixed `tau`
//!   (docs/physics.md#spook-parameters), so it decays as `g0 exp(-t/tau)`; the step is first
//!   order in `h`. A stretched rope link hanging from its pin and a sphere resting on a plane
//!   with a penetration (its decay's deceleration `g0/tau^2 = 1 m/s^2` below gravity, so the
//!   contact keeps pushing) at 1, 2 and 4 substeps. Stated before the runs: each halving of
//!   the substep halves the error against the closed form (ratio 2, within 0.45 for the O(h)
//!   remainder at `h/tau <= 1/6`), and 4 substeps are within `h_s/tau · g0` of it.

use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_spook_solver::{Relaxation, RopeDesc};
use vsim_testkit::scenes::relax::{Relaxing, STUDY, errors_over_substeps, violation};

use super::{Check, Rows, Scenario};

pub fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "spook/relaxation",
            run: relaxation,
        },
        Scenario {
            name: "spook/relaxation_time",
            run: relaxation_time,
        },
    ]
}

fn relaxation_time(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let s = STUDY;
    for what in [Relaxing::RopeLink, Relaxing::Contact] {
        let name = match what {
            Relaxing::RopeLink => "rope link",
            Relaxing::Contact => "sphere on a plane",
        };
        let d = Relaxation::Substeps(s.tau / s.dt);
        let at = |k| violation(what, k, d, s.dt, s.steps, s.g0);
        rows.record(
            format!(
                "{name}, d = 6 substeps (the report's form): g at 1 / at 4 substeps, t = 0.25 s"
            ),
            at(1) / at(4),
        );
        let (_, e) = errors_over_substeps(what, Relaxation::Time(s.tau));
        for (i, w) in e.windows(2).enumerate() {
            let (a, b) = (1 << i, 2 << i);
            rows.check(
                format!("{name}, tau = 0.1 s: error at {a} / at {b} substeps (first order: 2)"),
                w[0] / w[1],
                2.0,
                Check::Abs(0.45),
            )
            .closed_form();
        }
        rows.check(
            format!("{name}, tau = 0.1 s: |g - g0 exp(-t/tau)| at 4 substeps, t = 0.25 s [m]"),
            e[2],
            s.dt / 4.0 / s.tau * s.g0,
            Check::AtMost,
        )
        .closed_form();
    }
    rows
}

fn relaxation(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h, g0, steps) = (1.0 / 60.0, 0.1, 30);
    for d in [0.75, 1.0, 4.0] {
        let mut desc = RopeDesc::straight(2, Vec3::ZERO, Vec3::new(1.0 + g0, 0.0, 0.0), 1.0);
        desc.rest_lengths = vec![1.0];
        desc.gravity = Vec3::ZERO;
        desc.relaxation = vsim_spook_solver::Relaxation::Substeps(d);
        let mut rope = desc.build().expect("valid rope");
        let gamma = 1.0 / (1.0 + 4.0 * d);
        let (mut g, mut w) = (g0, 0.0);
        let mut worst: Real = 0.0;
        for _ in 0..steps {
            rope.step(h).expect("no divergence");
            w = -(4.0 * gamma / h) * g + gamma * w;
            g += h * w;
            let got = rope.positions()[1].x - 1.0;
            worst = worst.max((got - g).abs());
        }
        rows.check(
            format!("d = {d}: max |g_k - g_k closed form| over {steps} steps [m]"),
            worst,
            0.0,
            Check::Abs(1e-12),
        )
        .closed_form();
    }
    rows
}
