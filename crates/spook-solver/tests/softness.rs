//! SPOOK softness as a time: a stretched rope link relaxes at the same rate whatever the
//! substeps (docs/physics.md#spook-parameters).
//!
//! A particle hangs from a pin on a link stretched by `g0`; with compliance 0 the SPOOK row's
//! violation obeys `(h^2/4) g'' + tau g' = -g` as `h -> 0` at fixed `tau`: `g0 exp(-t/tau)`
//! (the link stays vertical, so the row is linear). The step is first order in `h`.
//!
//! Stated before the run: the error against the closed form halves with each halving of the
//! substep, the ratio of successive errors 2 within 0.45 (2 for first order, the O(h)
//! remainder at `h/tau <= 1/6` moving it by less than 25 %), and the 4-substep answer within
//! `h/tau` of `g0` of the closed form. With the relaxation counted in substeps (the report's
//! form, still the default) the runs at 1, 2 and 4 substeps have relaxation times `tau`,
//! `tau/2` and `tau/4`: answers `e^-2.5`, `e^-5` and `e^-10` of `g0`.

use vsim_math::{Real, Vec3};
use vsim_spook_solver::{Relaxation, RopeDesc, SolverKind};

const G0: Real = 0.01;
const TAU: Real = 0.1;
const DT: Real = 1.0 / 60.0;
const STEPS: usize = 15; // T = 0.25 s

fn stretch(substeps: u32, relaxation: Relaxation) -> Real {
    let mut d = RopeDesc::straight(2, Vec3::ZERO, Vec3::new(0.0, -1.0, 0.0), 1.0);
    d.rest_lengths = vec![1.0 - G0];
    d.relaxation = relaxation;
    d.solver = SolverKind::Direct;
    d.method.substeps = substeps;
    d.method.max_auto_substeps = 0;
    let mut rope = d.build().expect("rope builds");
    for _ in 0..STEPS {
        rope.step(DT).expect("steps");
    }
    let x = rope.positions();
    (x[0] - x[1]).length() - (1.0 - G0)
}

fn check_first_order(name: &str, relaxation: Relaxation) {
    let exact = G0 * (-(STEPS as Real) * DT / TAU).exp();
    let e: Vec<Real> = [1, 2, 4]
        .iter()
        .map(|&k| (stretch(k, relaxation) - exact).abs())
        .collect();
    println!("{name}: |error| at 1, 2, 4 substeps {e:?} against the closed form {exact:e}");
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (ratio - 2.0).abs() <= 0.45,
            "{name}: errors {e:?} against {exact:e}: ratio {ratio} is not first order"
        );
    }
    assert!(
        e[2] <= DT / 4.0 / TAU * G0,
        "{name}: 4 substeps {:e} from the closed form {exact:e}",
        e[2]
    );
}

#[test]
fn rope_relaxation_time_converges_over_substeps() {
    check_first_order("Time(0.1 s)", Relaxation::Time(TAU));
    // The report's form, `d` counted in substeps (the default): three answers, each at its
    // own relaxation time `tau / k`. Stated before the run: 1 and 4 substeps differ by more
    // than ten times the time form's 4-substep error (predicted `g0(e^-2.5 - e^-10)`
    // = 8.2e-4 against 4.3e-5).
    let d = Relaxation::Substeps(TAU / DT);
    let spread = (stretch(1, d) - stretch(4, d)).abs();
    let exact = G0 * (-(STEPS as Real) * DT / TAU).exp();
    let e4 = (stretch(4, Relaxation::Time(TAU)) - exact).abs();
    assert!(
        spread > 10.0 * e4,
        "substep form: spread {spread:e}, time form's error {e4:e}"
    );
}
