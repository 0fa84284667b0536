//! The contact solver against oracles: the direct island solve agrees with a converged
//! projected Gauss–Seidel (the LCP's unique solution on a positive definite `D`), meets the
//! complementarity conditions to rounding, and survives redundant rows.

use vsim_math::{Real, SplitMix64, Vec3};
use vsim_spook_solver::contact::SparseLdl;
use vsim_spook_solver::{
    AutoRule, ContactBodies, ContactMethod, ContactRow, ContactRows, ContactSettings, ContactSolver,
};

/// A random frictionless island: `n` bodies (masses 1..1000), contacts between random pairs
/// with random normals and targets, and a few rows against the static body `n`.
fn random_island(n: usize, m: usize, seed: u64) -> (Vec<Real>, Vec<Vec3>, Vec<ContactRow>) {
    let mut rng = SplitMix64::new(seed);
    let mut inv_mass: Vec<Real> = (0..n).map(|_| 1.0 / rng.uniform(1.0, 1000.0)).collect();
    inv_mass.push(0.0);
    let v: Vec<Vec3> = (0..=n)
        .map(|i| {
            if i == n {
                Vec3::ZERO
            } else {
                rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
            }
        })
        .collect();
    let mut rows = Vec::new();
    for k in 0..m {
        let a = if k % 5 == 0 {
            n as u32
        } else {
            (rng.next_u64() % n as u64) as u32
        };
        let mut b = (rng.next_u64() % n as u64) as u32;
        if a == b {
            b = (b + 1) % n as u32;
        }
        let nrm = rng
            .uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
            .normalize();
        rows.push(ContactRow {
            a,
            b,
            n: nrm,
            q: rng.uniform(-0.5, 1.0),
            ..ContactRow::default()
        });
    }
    (inv_mass, v, rows)
}

fn solve(
    inv_mass: &[Real],
    v0: &[Vec3],
    rows: &[ContactRow],
    method: ContactMethod,
    iterations: u32,
) -> (Vec<Real>, Vec<Vec3>, vsim_spook_solver::ContactStats) {
    let mut r = ContactRows::with_capacity(rows.len());
    for c in rows {
        r.push(c);
    }
    let mut v = v0.to_vec();
    let mut omega = Vec::new();
    let mut bodies = ContactBodies {
        v: &mut v,
        inv_mass,
        omega: &mut omega,
        inv_inertia: &[],
    };
    let settings = ContactSettings {
        method,
        iterations,
        sigma_floor: 0.0,
        ..ContactSettings::default()
    };
    let st = ContactSolver::new().solve(&mut r, &mut bodies, &settings);
    (r.lambda_n.clone(), v, st)
}

#[test]
fn direct_island_matches_converged_gauss_seidel_and_complementarity() {
    for seed in 0..4 {
        // 12 bodies, 14 rows: D (14 x 14, rank <= 36) is positive definite for random normals.
        let (w, v0, rows) = random_island(12, 14, seed);
        let (lam_d, v_d, st) = solve(&w, &v0, &rows, ContactMethod::Direct, 0);
        assert_eq!(st.fallbacks, 0);
        assert_eq!(st.direct_rows, rows.len());
        let (lam_g, _, _) = solve(&w, &v0, &rows, ContactMethod::Pgs, 20_000);
        let scale = lam_g.iter().fold(0.0, |a: Real, &l| a.max(l)).max(1e-12);
        for (k, (d, g)) in lam_d.iter().zip(&lam_g).enumerate() {
            assert!(
                (d - g).abs() <= 1e-6 * scale,
                "seed {seed} row {k}: {d} vs {g}"
            );
        }
        // Complementarity: lambda >= 0, velocity >= target, and one of them tight.
        for (k, c) in rows.iter().enumerate() {
            let (a, b) = (c.a as usize, c.b as usize);
            let vn = c.n.dot(v_d[b] - v_d[a]);
            let slack = vn - c.q;
            assert!(lam_d[k] >= 0.0);
            assert!(slack >= -1e-9, "seed {seed} row {k}: slack {slack}");
            assert!(
                (lam_d[k] * slack).abs() <= 1e-9 * scale,
                "row {k}: {} * {slack}",
                lam_d[k]
            );
        }
    }
}

/// A sphere squeezed between the six walls of a box it fills (six rows on one body of three
/// degrees of freedom: `D` has rank 3) and penetrating all of them (an inconsistent right-hand
/// side): the solve runs, every multiplier is finite and non-negative, and the velocity comes
/// out finite and bounded by the targets.
#[test]
fn redundant_rows_on_one_body_never_stop_the_solve() {
    let w = [1.0, 0.0];
    let v0 = [Vec3::new(0.3, -1.0, 0.2), Vec3::ZERO];
    let mut rows = Vec::new();
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        for s in [1.0, -1.0] {
            rows.push(ContactRow {
                a: 1,
                b: 0,
                n: s * axis,
                q: 0.1,
                ..ContactRow::default()
            });
        }
    }
    for floor in [0.0, 1e-8] {
        let mut r = ContactRows::with_capacity(6);
        for c in &rows {
            r.push(c);
        }
        let mut v = v0.to_vec();
        let mut bodies = ContactBodies {
            v: &mut v,
            inv_mass: &w,
            omega: &mut [],
            inv_inertia: &[],
        };
        let settings = ContactSettings {
            method: ContactMethod::Direct,
            sigma_floor: floor,
            ..ContactSettings::default()
        };
        let st = ContactSolver::new().solve(&mut r, &mut bodies, &settings);
        assert!(
            r.lambda_n.iter().all(|l| l.is_finite() && *l >= 0.0),
            "{:?}",
            r.lambda_n
        );
        assert!(
            v[0].is_finite() && v[0].length() < 1.0,
            "floor {floor}: {:?} {st:?}",
            v[0]
        );
    }
    // With consistent targets (q = 0: stay put) the sphere stops exactly.
    let mut r = ContactRows::with_capacity(6);
    for c in &rows {
        r.push(&ContactRow { q: 0.0, ..*c });
    }
    let mut v = v0.to_vec();
    let mut bodies = ContactBodies {
        v: &mut v,
        inv_mass: &w,
        omega: &mut [],
        inv_inertia: &[],
    };
    let st = ContactSolver::new().solve(
        &mut r,
        &mut bodies,
        &ContactSettings {
            method: ContactMethod::Direct,
            ..ContactSettings::default()
        },
    );
    assert!(v[0].length() < 1e-6, "{:?} {st:?}", v[0]);
}

/// Auto sends a heavy-topped chain and a small island to the direct solve and keeps a big
/// uniform island on Gauss–Seidel.
#[test]
fn auto_chooses_by_shape_size_and_mass_ratio() {
    let (w, v0, rows) = random_island(12, 14, 7);
    let (_, _, st) = solve(&w, &v0, &rows, ContactMethod::Auto, 20);
    assert_eq!((st.direct_islands, st.pgs_rows), (1, 0));
    // A big uniform island (mass ratio 1, hundreds of rows, not a chain) stays on
    // Gauss–Seidel; the same island with one body 1000x heavier and at most 1024 rows goes direct.
    for (heavy, want_direct) in [(1.0, false), (1e-3, true)] {
        let (mut w, v0, rows) = random_island(200, 400, 8);
        for x in w.iter_mut().take(200) {
            *x = 1.0;
        }
        w[0] = heavy;
        let mut r = ContactRows::with_capacity(rows.len());
        for c in &rows {
            r.push(c);
        }
        let mut v = v0.clone();
        let mut bodies = ContactBodies {
            v: &mut v,
            inv_mass: &w,
            omega: &mut [],
            inv_inertia: &[],
        };
        let mut solver = ContactSolver::new();
        let st = solver.solve(&mut r, &mut bodies, &ContactSettings::default());
        let (info, direct) = solver
            .islands()
            .max_by_key(|(i, _)| i.rows)
            .expect("an island");
        assert!(info.rows > 300 && !info.chain, "{info:?}");
        assert_eq!(direct, want_direct, "{info:?}");
        // The run summary's counts: every island is counted once, the direct ones as chains
        // or priced direct.
        let counted =
            st.auto_chains + st.auto_priced_direct + st.auto_priced_pgs + st.auto_pgs_exact;
        assert_eq!(counted, st.islands, "{st:?}");
        assert_eq!(
            st.auto_chains + st.auto_priced_direct,
            st.direct_islands,
            "{st:?}"
        );
        // The prices (docs/physics.md#auto-cost-model): uniform, Gauss–Seidel is exact at 20
        // sweeps (2 (1 + 1) = 4); 1000x, it needs 2002 and the direct solve is priced lower.
        let p = AutoRule::default().price(&info, 20, false, None);
        if want_direct {
            assert!(
                p.pgs_sweeps_needed > 2000.0 && p.direct_work < p.pgs_work,
                "{p:?}"
            );
        } else {
            assert!((p.pgs_sweeps_needed - 4.0).abs() < 1e-12, "{p:?}");
        }
    }
}

/// Auto prices an island from the counted work of its cached analysis once it has one: the
/// same `F` as a fresh analysis of the matrix the solve factored.
#[test]
fn auto_prices_a_cached_island_from_its_counted_factor() {
    let (mut w, v0, rows) = random_island(200, 400, 8);
    for x in w.iter_mut().take(200) {
        *x = 1.0;
    }
    w[0] = 1e-3;
    let mut r = ContactRows::with_capacity(rows.len());
    for c in &rows {
        r.push(c);
    }
    let mut v = v0.clone();
    let mut bodies = ContactBodies {
        v: &mut v,
        inv_mass: &w,
        omega: &mut [],
        inv_inertia: &[],
    };
    let mut solver = ContactSolver::new();
    let st = solver.solve(&mut r, &mut bodies, &ContactSettings::default());
    assert_eq!(st.auto_priced_direct, 1, "{st:?}");
    let a = solver.direct_matrix(0).expect("a direct island").clone();
    let mut ldl = SparseLdl::default();
    ldl.analyse(&a);
    let (info, _) = solver.islands().max_by_key(|(i, _)| i.rows).unwrap();
    // D's entries: the island's estimate is exact here (no two rows join the same pair) or
    // an upper bound.
    assert!(
        info.d_entries >= a.row_idx.len(),
        "{info:?} {}",
        a.row_idx.len()
    );
    let counted = AutoRule::default().price(
        &info,
        20,
        false,
        Some((ldl.factor_flops(), ldl.factor_nnz())),
    );
    assert!(counted.counted && counted.factor_flops == ldl.factor_flops() as Real);
    // The estimate is within the stated band of the count (0.24–1.6 on the fitted islands;
    // this random island is not among them: a factor 10 either way).
    let est = AutoRule::default().price(&info, 20, false, None);
    let ratio = counted.factor_flops / est.factor_flops;
    assert!((0.1..10.0).contains(&ratio), "counted / estimate {ratio}");
}

/// Exact friction (`friction_passes`) against closed forms: a body on a plane inclined at
/// `theta` with `mu > tan theta` sticks (velocity 0 after the step); with `mu < tan theta` it
/// slides with the tangential velocity reduced by exactly `mu` times the normal impulse.
/// Also a column of two bodies on the incline (a light one under a 1000x heavier one).
#[test]
fn exact_friction_sticks_and_slides_on_an_incline() {
    let h = 1.0 / 60.0;
    let g = Vec3::new(0.0, -9.81, 0.0);
    for (theta, mu, sticks) in [(0.4_f64, 0.5, true), (0.5, 0.5, false)] {
        let n = Vec3::new(-theta.sin(), theta.cos(), 0.0);
        for two in [false, true] {
            let mut inv_mass = vec![1.0];
            let mut v0 = vec![h * g];
            let mut rows = vec![ContactRow {
                a: 1 + u32::from(two),
                b: 0,
                n,
                mu,
                ..ContactRow::default()
            }];
            if two {
                inv_mass.push(1e-3);
                v0.push(h * g);
                rows.push(ContactRow {
                    a: 0,
                    b: 1,
                    n,
                    mu,
                    ..ContactRow::default()
                });
            }
            inv_mass.push(0.0);
            v0.push(Vec3::ZERO);
            let mut r = ContactRows::with_capacity(rows.len());
            for c in &rows {
                r.push(c);
            }
            let mut v = v0.clone();
            let mut bodies = ContactBodies {
                v: &mut v,
                inv_mass: &inv_mass,
                omega: &mut [],
                inv_inertia: &[],
            };
            let settings = ContactSettings {
                method: ContactMethod::Direct,
                friction_passes: 8,
                sigma_floor: 0.0,
                ..ContactSettings::default()
            };
            let st = ContactSolver::new().solve(&mut r, &mut bodies, &settings);
            let nb = if two { 2 } else { 1 };
            for (i, vi) in v.iter().take(nb).enumerate() {
                let vn = vi.dot(n);
                let vt = (*vi - n * vn).length();
                // Sliding: each body's tangential speed drops by exactly mu g cos(theta) h
                // from g sin(theta) h (the normal impulse is m g cos(theta) h per body).
                let want = if sticks {
                    0.0
                } else {
                    9.81 * h * (theta.sin() - mu * theta.cos())
                };
                // The joint solve softens every row by the compliance floor `f (w_a + w_b)`
                // (at least 1e-8): a row carrying the weight of `load` bodies' masses gives
                // way by `f g h load` per step, and the rows below a body add up.
                let load = if two { 1001.0 } else { 1.0 };
                let soft = 2.0 * 1e-8 * 9.81 * h * load;
                assert!(vn.abs() < soft, "{theta} {two} body {i}: vn {vn} {st:?}");
                assert!(
                    (vt - want).abs() < soft + 1e-9,
                    "{theta} {two} body {i}: vt {vt} want {want} {st:?}"
                );
            }
        }
    }
}

/// The joint normal + friction solve (`friction_passes`, the primal Newton method) against
/// the contact conditions themselves, on random frictional islands (12 bodies, masses 1 to
/// 1000, 14 rows with random normals and targets, some against a static body). With
/// `Sigma_n = Sigma_t = f (w_a + w_b)` (`f` the compliance floor) and the bound
/// `L = mu lambda_n` of the last pass, every contact must satisfy, to rounding:
/// `lambda_n >= 0`, `s_n = n·u + Sigma_n lambda_n - q >= 0`, `lambda_n s_n = 0`; and either
/// sticking, `|lambda_t| < L` and `u_t + Sigma_t lambda_t = 0`, or sliding, `|lambda_t| = L`
/// with `lambda_t` opposite to `u_t + Sigma_t lambda_t` (the maximum-dissipation condition of
/// the softened disc); to 1e-8 in velocity (the solve stops at 1e-9 of the velocity scale
/// per body, a contact sees two). Once the passes have reached Coulomb's fixed point, `L` is
/// `mu lambda_n` of the result, which is what is checked. (The bound update is a damped
/// Picard iteration, not guaranteed to converge — Coulomb's problem may have several
/// solutions: with mu up to 1 on these random normals it had not reached its fixed point in
/// 400 passes on 1 of 6 islands, so mu is drawn from 0.1..0.5, the range of the scenes.)
#[test]
fn joint_friction_meets_the_contact_conditions_on_random_islands() {
    let floor: Real = 1e-6;
    for seed in 0..6 {
        let (w, v0, mut rows) = random_island(12, 14, 40 + seed);
        let mut rng = SplitMix64::new(seed);
        for c in &mut rows {
            c.mu = rng.uniform(0.1, 0.5);
        }
        let mut r = ContactRows::with_capacity(rows.len());
        for c in &rows {
            r.push(c);
        }
        let mut v = v0.clone();
        let mut bodies = ContactBodies {
            v: &mut v,
            inv_mass: &w,
            omega: &mut [],
            inv_inertia: &[],
        };
        let settings = ContactSettings {
            method: ContactMethod::Direct,
            friction_passes: 400,
            sigma_floor: floor,
            ..ContactSettings::default()
        };
        let st = ContactSolver::new().solve(&mut r, &mut bodies, &settings);
        assert_eq!(st.primal_islands, st.direct_islands, "{st:?}");
        assert_eq!(st.primal_unconverged, 0, "{st:?}");
        assert_eq!(st.primal_open_bounds, 0, "{st:?}");
        let scale = r.lambda_n.iter().fold(1e-12, |a: Real, &l| a.max(l));
        for (k, c) in rows.iter().enumerate() {
            let (a, b) = (c.a as usize, c.b as usize);
            let u = v[b] - v[a];
            let sig = floor * (w[a] + w[b]);
            let ln = r.lambda_n[k];
            let lt = r.lambda_t[k];
            let sn = c.n.dot(u) + sig * ln - c.q;
            assert!(ln >= 0.0, "seed {seed} row {k}: lambda_n {ln}");
            assert!(sn >= -1e-8, "seed {seed} row {k}: normal slack {sn}");
            assert!(
                (ln * sn).abs() <= 1e-8 * scale,
                "seed {seed} row {k}: {ln} * {sn}"
            );
            assert!(
                lt.dot(c.n).abs() <= 1e-12 * scale,
                "seed {seed} row {k}: not tangent"
            );
            let ut = u - c.n * c.n.dot(u);
            let res = ut + sig * lt;
            let lim = c.mu * ln;
            if lt.length() < lim - 1e-8 * scale {
                assert!(
                    res.length() <= 1e-8,
                    "seed {seed} row {k}: sticking, tangential residual {res} lt {lt} lim {lim} ln {ln} ut {ut} sn {sn} {st:?}"
                );
            } else {
                assert!(
                    (lt.length() - lim).abs() <= 1e-8 * scale,
                    "seed {seed} row {k}: |lambda_t| {} vs L {lim}",
                    lt.length()
                );
                // Opposite to the residual velocity (or both zero).
                let cross = lt.cross(res).length();
                assert!(
                    lt.dot(res) <= 1e-8 * scale && cross <= 1e-8 * scale,
                    "seed {seed} row {k}: sliding, lambda_t {lt} vs residual velocity {res}"
                );
            }
        }
    }
}

/// A joint (primal) solve that runs out of Newton rounds restores the island's entry state and
/// hands it to the split solve: the result is bit-identical to the split solve alone.
#[test]
fn unconverged_joint_solve_falls_back_to_the_split_solve_exactly() {
    let (w, v0, mut rows) = random_island(12, 14, 41);
    for c in &mut rows {
        c.mu = 0.5;
        c.lambda_n = 1.0;
    }
    let run = |passes: u32| {
        let mut r = ContactRows::with_capacity(rows.len());
        for c in &rows {
            r.push(c);
        }
        let mut v = v0.clone();
        let mut bodies = ContactBodies {
            v: &mut v,
            inv_mass: &w,
            omega: &mut [],
            inv_inertia: &[],
        };
        let settings = ContactSettings {
            method: ContactMethod::Direct,
            friction_passes: passes,
            max_rounds: 1,
            ..ContactSettings::default()
        };
        let st = ContactSolver::new().solve(&mut r, &mut bodies, &settings);
        (v, r.lambda_n.clone(), r.lambda_t.clone(), st)
    };
    let (v_joint, ln_joint, lt_joint, st) = run(4);
    assert!(st.primal_unconverged > 0, "{st:?}");
    let (v_split, ln_split, lt_split, _) = run(0);
    assert_eq!(v_joint, v_split);
    assert_eq!(ln_joint, ln_split);
    assert_eq!(lt_joint, lt_split);
}

/// Factor reuse: each island keeps its symbolic analysis while its rows are the same body
/// pairs, across solves (steps), and the reused analysis gives the bits of a fresh one.
/// (Islands are matched to their cached analysis by slot, the order of the direct islands:
/// moving analyses between slots when islands are renumbered was tried and dropped, as the
/// slots' buffers then keep growing and the elastic gas allocated inside steps.)
#[test]
fn island_analysis_is_reused_across_solves() {
    let (mut inv_mass, mut v, x_rows) = random_island(12, 30, 11);
    // A second island: two more bodies, one row each to the static body (index 12 of the
    // first island) and one between them.
    let s = 12u32;
    inv_mass.extend([0.5, 0.25]);
    v.extend([Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.3, -0.5, 0.1)]);
    let y_rows = [
        ContactRow {
            a: s,
            b: 13,
            n: Vec3::Y,
            q: 0.1,
            ..ContactRow::default()
        },
        ContactRow {
            a: 13,
            b: 14,
            n: Vec3::X,
            q: 0.2,
            ..ContactRow::default()
        },
        ContactRow {
            a: s,
            b: 14,
            n: Vec3::Y,
            q: 0.0,
            ..ContactRow::default()
        },
    ];
    let settings = ContactSettings {
        method: ContactMethod::Direct,
        iterations: 0,
        ..ContactSettings::default()
    };
    let run = |solver: &mut ContactSolver, rows: &[ContactRow]| {
        let mut r = ContactRows::with_capacity(rows.len());
        for c in rows {
            r.push(c);
        }
        let mut vel = v.clone();
        let mut bodies = ContactBodies {
            v: &mut vel,
            inv_mass: &inv_mass,
            omega: &mut [],
            inv_inertia: &[],
        };
        let st = solver.solve(&mut r, &mut bodies, &settings);
        (r.lambda_n.clone(), vel, st)
    };
    let both: Vec<ContactRow> = y_rows.iter().chain(&x_rows).copied().collect();
    let mut solver = ContactSolver::new();
    let (_, _, st) = run(&mut solver, &both);
    assert_eq!((st.direct_islands, st.analyses), (2, 2), "{st:?}");
    // The same rows again: no analysis, and the bits of a fresh solver.
    let (lam, vel, st) = run(&mut solver, &both);
    assert_eq!(st.analyses, 0, "{st:?}");
    let (lam0, vel0, st0) = run(&mut ContactSolver::new(), &both);
    assert_eq!(st0.analyses, 2);
    assert_eq!(lam, lam0);
    assert_eq!(vel, vel0);
}
