//! SPOOK's discrete constraint dynamics against their closed form (see `mod.rs` for the
//! contract).
//!
//! - `spook/relaxation`: one particle tied to a pin by an inextensible link (`eps = 0`),
//!   released at rest with the link stretched by `g0`, no gravity. The motion stays on the
//!   link's line, so the SPOOK step is exact in closed form: the constrained velocity is
//!   `w_{k+1} = q = -(4 gamma / h) g_k + gamma w_k` (for `eps = 0`, `G v = q`) and
//!   `g_{k+1} = g_k + h w_{k+1}`, with `gamma = 1/(1 + 4 d)`.

use std::path::Path;

use vsim_math::{Real, Vec3};
use vsim_spook_solver::RopeDesc;

use super::{Check, Rows, Scenario};

pub fn scenarios() -> Vec<Scenario> {
    vec![Scenario {
        name: "spook/relaxation",
        run: relaxation,
    }]
}

fn relaxation(_: &Path) -> Rows {
    let mut rows = Rows::default();
    let (h, g0, steps) = (1.0 / 60.0, 0.1, 30);
    for d in [0.75, 1.0, 4.0] {
        let mut desc = RopeDesc::straight(2, Vec3::ZERO, Vec3::new(1.0 + g0, 0.0, 0.0), 1.0);
        desc.rest_lengths = vec![1.0];
        desc.gravity = Vec3::ZERO;
        desc.relaxation = vsim_spook_solver::Relaxation::Steps(d);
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
