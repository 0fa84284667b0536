//! Spring chains: eigenfrequencies against closed forms, the symplectic limit, and the
//! implicit integrator's static solution.

use std::f64::consts::PI;
use vsim_math::Vec3;
use vsim_springs::stability::{
    gershgorin_omega_max, power_iteration_omega_max, symplectic_euler_max_omega,
};
use vsim_springs::{Integrator, Particle, Spring, SpringError, SpringSystem, SystemConfig};

/// A chain along `dir` with `free` free particles of mass `m` after a pinned one, springs
/// `k`, rest length `l0`; pinned at the far end too when `fixed_fixed`.
fn chain(free: usize, k: f64, m: f64, l0: f64, dir: Vec3, fixed_fixed: bool) -> Vec<Particle> {
    let mut p = vec![Particle::pinned(Vec3::ZERO, m)];
    for i in 1..=free {
        p.push(Particle::new(dir * (i as f64 * l0), m));
    }
    if fixed_fixed {
        p.push(Particle::pinned(dir * ((free + 1) as f64 * l0), m));
    }
    let _ = k;
    p
}

fn springs(n: usize, k: f64, l0: f64) -> Vec<Spring> {
    (0..n - 1)
        .map(|i| Spring {
            a: i as u32,
            b: i as u32 + 1,
            rest_length: l0,
            stiffness: k,
            damping: 0.0,
        })
        .collect()
}

fn system(p: &[Particle], k: f64, l0: f64, config: SystemConfig) -> SpringSystem {
    SpringSystem::new(p, &springs(p.len(), k, l0), config).unwrap()
}

#[test]
fn power_iteration_matches_fixed_free_and_fixed_fixed_chains() {
    let (k, m, l0, n) = (2.0, 0.5, 1.0, 10usize);
    // Fixed-free: w_j^2 = 4k/m sin^2((2j - 1) pi / (2 (2N + 1))), j = 1..N.
    let p = chain(n, k, m, l0, Vec3::X, false);
    let sys = system(&p, k, l0, SystemConfig::default());
    let exact = (4.0 * k / m).sqrt() * ((2 * n - 1) as f64 * PI / (2.0 * (2 * n + 1) as f64)).sin();
    let w = power_iteration_omega_max(&sys, 2000, 3);
    assert!((w / exact - 1.0).abs() < 1e-9, "{w} vs {exact}");
    let g = gershgorin_omega_max(&sys);
    assert!(
        g >= exact && (g - (4.0 * k / m).sqrt()).abs() < 1e-12,
        "{g}"
    );
    // Fixed-fixed: w_j^2 = 4k/m sin^2(j pi / (2 (N + 1))).
    let p = chain(n, k, m, l0, Vec3::new(1.0, 2.0, 2.0) / 3.0, true);
    let sys = system(&p, k, l0, SystemConfig::default());
    let exact = (4.0 * k / m).sqrt() * (n as f64 * PI / (2.0 * (n + 1) as f64)).sin();
    let w = power_iteration_omega_max(&sys, 2000, 3);
    assert!((w / exact - 1.0).abs() < 1e-9, "{w} vs {exact}");
    assert!(gershgorin_omega_max(&sys) >= exact);
}

/// A free-free chain (nothing pinned) perturbed at random, run under symplectic Euler with
/// `h` set to `ratio` times the predicted limit.
fn symplectic_run(ratio: f64) -> Result<f64, SpringError> {
    let (k, m, l0, n) = (50.0, 0.5, 1.0, 12usize);
    let mut p = chain(n, k, m, l0, Vec3::X, false);
    p[0].pinned = false;
    let mut rng = vsim_math::SplitMix64::new(11);
    for q in &mut p {
        q.position += rng.uniform_vec(Vec3::splat(-1e-3), Vec3::splat(1e-3));
    }
    let config = SystemConfig {
        gravity: Vec3::ZERO,
        damping: 0.0,
        integrator: Integrator::SymplecticEuler,
        ..SystemConfig::default()
    };
    let mut sys = system(&p, k, l0, config);
    let w = power_iteration_omega_max(&sys, 5000, 1);
    let h = ratio * symplectic_euler_max_omega(1.0, 0.0) / w; // 2 ratio / w
    let e0 = sys.total_energy();
    for _ in 0..20_000 {
        sys.step(h)?;
    }
    Ok(sys.total_energy() / e0)
}

#[test]
fn symplectic_euler_limit_is_h_w_max_equal_two() {
    let below = symplectic_run(0.97).expect("stable below h w = 2");
    // Near the limit the energy of the top mode swings by up to 1/(1 - (h w / 2)^2) around
    // the conserved shadow energy, but does not grow.
    assert!(
        below < 1.0 / (1.0 - 0.97f64.powi(2)),
        "energy ratio {below}"
    );
    match symplectic_run(1.03) {
        Err(SpringError::Diverged(d)) => assert!(d.step < 20_000),
        other => panic!("expected divergence above h w = 2, got {other:?}"),
    }
}

/// A vertical chain hanging from a pinned top particle, implicit Euler at the report's
/// h = 0.0166 with its k = 0.5 scaled by `factor`, gravity and damping.
fn hanging_chain(factor: f64, integrator: Integrator) -> (SpringSystem, f64, f64, f64) {
    let (k, m, l0, n) = (0.5 * factor, 0.5, 0.1, 20usize);
    let p = chain(n, k, m, l0, Vec3::NEG_Y, false);
    let config = SystemConfig {
        integrator,
        ..SystemConfig::report()
    };
    (system(&p, k, l0, config), k, m, l0)
}

#[test]
fn implicit_euler_at_k_x1000_and_x5000_converges_to_the_static_hanging_chain() {
    for factor in [1000.0, 5000.0] {
        let (mut sys, k, m, l0) = hanging_chain(factor, Integrator::ImplicitEuler);
        let g = 0.00981;
        for _ in 0..30_000 {
            sys.step(vsim_springs::REPORT_H).unwrap();
        }
        let n = sys.positions().len();
        for s in 0..n - 1 {
            // Spring s carries the weight of the particles below it: (n - 1 - s) m g.
            let stretch = (sys.positions()[s] - sys.positions()[s + 1]).length() - l0;
            let exact = (n - 1 - s) as f64 * m * g / k;
            assert!(
                (stretch / exact - 1.0).abs() < 1e-6,
                "x{factor} spring {s}: {stretch} vs {exact}"
            );
        }
    }
}

#[test]
fn symplectic_euler_diverges_on_the_stiff_chain_that_implicit_survives() {
    // 4k/m = 4 * 2500 / 0.5: h w_max ~ 0.0166 * 141 = 2.35 > 2.
    let (mut sys, ..) = hanging_chain(5000.0, Integrator::SymplecticEuler);
    let mut r = Ok(());
    for _ in 0..30_000 {
        if let Err(e) = sys.step(vsim_springs::REPORT_H) {
            r = Err(e);
            break;
        }
    }
    assert!(matches!(r, Err(SpringError::Diverged(_))), "{r:?}");
}
