//! SPOOK softness as a time: a stretched rope link and a sphere resting in a plane relax at the
//! same rate whatever the substeps (docs/physics.md#spook-parameters; the scenes in
//! `vsim_testkit::scenes::relax`).
//!
//! With compliance 0 the SPOOK row's violation obeys `(h^2/4) g'' + tau g' = -g` as `h -> 0`
//! at fixed `tau`: `g0 exp(-t/tau)`. The step is first order in `h`. Stated before the run:
//! the error against the closed form halves with each halving of the substep (ratio 2 within
//! 0.45, the O(h) remainder at `h/tau <= 1/6`), and 4 substeps are within `h_s/tau · g0` of
//! it. With the relaxation counted in substeps (the report's form, still the default) the runs
//! at 1, 2 and 4 substeps have relaxation times `tau`, `tau/2`, `tau/4`: answers `e^-2.5`,
//! `e^-5`, `e^-10` of `g0`, so 1 and 4 substeps differ by more than ten times the time form's
//! 4-substep error (predicted `g0 (e^-2.5 - e^-10)` = 8.2e-4 against 4.3e-5).

use vsim_spook_solver::Relaxation;
use vsim_testkit::scenes::relax::{Relaxing, STUDY, errors_over_substeps, violation};

#[test]
fn a_relaxation_time_converges_over_substeps_a_substep_count_does_not() {
    let s = STUDY;
    for what in [Relaxing::RopeLink, Relaxing::Contact] {
        let (exact, e) = errors_over_substeps(what, Relaxation::Time(s.tau));
        println!("{what:?}: |error| at 1, 2, 4 substeps {e:?} against {exact:e}");
        for w in e.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (ratio - 2.0).abs() <= 0.45,
                "{what:?}: errors {e:?}: ratio {ratio} is not first order"
            );
        }
        assert!(e[2] <= s.dt / 4.0 / s.tau * s.g0, "{what:?}: {e:?}");
        let d = Relaxation::Substeps(s.tau / s.dt);
        let at = |k| violation(what, k, d, s.dt, s.steps, s.g0);
        let spread = (at(1) - at(4)).abs();
        assert!(
            spread > 10.0 * e[2],
            "{what:?}: substep form's spread {spread:e}"
        );
    }
}
