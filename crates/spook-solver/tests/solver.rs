//! The solvers against each other and against brute force.
#![allow(clippy::needless_range_loop, clippy::type_complexity, missing_docs)]

use vsim_math::{Mat3, Real, SplitMix64, Vec3};
use vsim_spook_solver::{
    Block, Bodies, DenseLdl, GraphShape, GsSettings, Row, Solver, SolverKind, StopReason,
    SweepOrder, projected_residual, schur_matrix,
};

fn unit(rng: &mut SplitMix64) -> Vec3 {
    loop {
        let v = rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0));
        let l = v.length();
        if l > 0.1 && l < 1.0 {
            return v / l;
        }
    }
}

/// Dense reference: lambda = D^-1 (q - G v*), with v* the unconstrained velocity.
fn dense_lambda(
    rows: &[Row],
    inv_mass: &[Real],
    inv_inertia: &[Mat3],
    v: &[Vec3],
    w: &[Vec3],
) -> Vec<Real> {
    let n = rows.len();
    let d = schur_matrix(rows, inv_mass, inv_inertia);
    let f = DenseLdl::factor(&d, n).expect("SPD");
    let mut b: Vec<Real> = rows
        .iter()
        .map(|r| {
            let mut gv = r.a.linear.dot(v[r.a.body as usize]);
            if !w.is_empty() {
                gv += r.a.angular.dot(w[r.a.body as usize]);
            }
            if let Some(bb) = &r.b {
                gv += bb.linear.dot(v[bb.body as usize]);
                if !w.is_empty() {
                    gv += bb.angular.dot(w[bb.body as usize]);
                }
            }
            r.q - gv
        })
        .collect();
    f.solve(&mut b);
    b
}

fn max_rel(a: &[Real], b: &[Real]) -> Real {
    let scale = b.iter().fold(0.0 as Real, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, Real::max)
        / scale
}

#[test]
fn dense_ldl_solves_a_known_system() {
    // A = [[4, 2], [2, 3]], b = [2, 1] -> x = [0.5, 0]
    let f = DenseLdl::factor(&[4.0, 2.0, 2.0, 3.0], 2).unwrap();
    let mut b = [2.0, 1.0];
    f.solve(&mut b);
    assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15, "{b:?}");
    assert!(DenseLdl::factor(&[1.0, 2.0, 2.0, 1.0], 2).is_err());
}

/// Random rows over random particles or 6-DOF bodies (loops allowed), Sigma > 0 so D is SPD.
fn random_system(
    rng: &mut SplitMix64,
    bodies: usize,
    rows: usize,
    angular: bool,
) -> (Vec<Row>, Vec<Real>, Vec<Mat3>, Vec<Vec3>, Vec<Vec3>) {
    let inv_mass: Vec<Real> = (0..bodies).map(|_| 1.0 / rng.uniform(0.1, 10.0)).collect();
    let inv_inertia: Vec<Mat3> = if angular {
        (0..bodies)
            .map(|_| {
                let a = Mat3::from_cols(unit(rng), unit(rng), unit(rng));
                a * a.transpose() + Mat3::IDENTITY * 0.1
            })
            .collect()
    } else {
        Vec::new()
    };
    let v: Vec<Vec3> = (0..bodies)
        .map(|_| rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)))
        .collect();
    let w: Vec<Vec3> = if angular {
        v.iter().map(|x| Vec3::new(x.z, x.y, x.x)).collect()
    } else {
        Vec::new()
    };
    let mut out = Vec::new();
    for _ in 0..rows {
        let i = rng.below(bodies as u64) as u32;
        let mut j = rng.below(bodies as u64) as u32;
        if j == i {
            j = (j + 1) % bodies as u32;
        }
        let u = unit(rng);
        let mut a = Block::linear(i, u);
        let mut b = Block::linear(j, -u);
        if angular {
            a.angular = unit(rng) * 0.5;
            b.angular = unit(rng) * 0.5;
        }
        let two = rng.next_f64() < 0.8;
        let mut r = Row::new(a, two.then_some(b));
        r.sigma = rng.uniform(1e-3, 1e-1);
        r.q = rng.uniform(-1.0, 1.0);
        out.push(r);
    }
    (out, inv_mass, inv_inertia, v, w)
}

#[test]
fn gauss_seidel_converges_to_the_dense_solve_on_random_spd_systems() {
    let mut rng = SplitMix64::new(42);
    for case in 0..40 {
        let angular = case % 2 == 1;
        let nb = 2 + rng.below(8) as usize;
        let nr = 1 + rng.below(12) as usize;
        let (rows0, im, ii, v0, w0) = random_system(&mut rng, nb, nr, angular);
        let reference = dense_lambda(&rows0, &im, &ii, &v0, &w0);
        for order in [
            SweepOrder::Forward,
            SweepOrder::Backward,
            SweepOrder::Symmetric,
        ] {
            let mut rows = rows0.clone();
            let gs = GsSettings {
                max_iterations: 200_000,
                tolerance: 1e-13,
                order,
                warm_start: false,
            };
            let mut s = Solver::new(&rows, &im, SolverKind::GaussSeidel, gs).unwrap();
            let (mut v, mut w) = (v0.clone(), w0.clone());
            let st = s
                .solve(
                    &mut rows,
                    &mut Bodies {
                        inv_mass: &im,
                        inv_inertia: &ii,
                        v: &mut v,
                        w: &mut w,
                    },
                )
                .unwrap();
            assert_eq!(
                st.stop,
                StopReason::Converged,
                "case {case} {order:?}: {st:?}"
            );
            let lam: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
            let e = max_rel(&lam, &reference);
            assert!(e < 1e-8, "case {case} {order:?}: rel error {e:.3e}");
        }
        // The direct solver (with fill-in where the graph has loops) agrees too.
        let mut rows = rows0.clone();
        let mut s = Solver::new(&rows, &im, SolverKind::Direct, GsSettings::default()).unwrap();
        let (mut v, mut w) = (v0.clone(), w0.clone());
        let st = s
            .solve(
                &mut rows,
                &mut Bodies {
                    inv_mass: &im,
                    inv_inertia: &ii,
                    v: &mut v,
                    w: &mut w,
                },
            )
            .unwrap();
        assert_eq!(st.stop, StopReason::Direct);
        let lam: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
        assert!(
            max_rel(&lam, &reference) < 1e-11,
            "case {case}: direct vs dense"
        );
        assert!(st.residual < 1e-11, "case {case}: residual {}", st.residual);
    }
}

#[test]
fn warm_start_from_the_solution_converges_in_one_sweep() {
    let mut rng = SplitMix64::new(9);
    let (rows0, im, ii, v0, w0) = random_system(&mut rng, 6, 8, false);
    let reference = dense_lambda(&rows0, &im, &ii, &v0, &w0);
    let mut rows = rows0.clone();
    for (r, l) in rows.iter_mut().zip(&reference) {
        r.lambda = *l;
    }
    let gs = GsSettings {
        max_iterations: 100,
        tolerance: 1e-12,
        order: SweepOrder::Forward,
        warm_start: true,
    };
    let mut s = Solver::new(&rows, &im, SolverKind::GaussSeidel, gs).unwrap();
    let mut v = v0.clone();
    let st = s
        .solve(
            &mut rows,
            &mut Bodies {
                inv_mass: &im,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        )
        .unwrap();
    assert_eq!(
        (st.iterations, st.stop),
        (1, StopReason::Converged),
        "{st:?}"
    );
    // and a cold start on the same problem needs more
    let mut rows = rows0.clone();
    s.set_gs_settings(GsSettings {
        warm_start: false,
        ..gs
    });
    let mut v = v0.clone();
    let cold = s
        .solve(
            &mut rows,
            &mut Bodies {
                inv_mass: &im,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        )
        .unwrap();
    assert!(cold.iterations > 1, "{cold:?}");
}

#[test]
fn iteration_cap_is_reported() {
    let mut rng = SplitMix64::new(3);
    let (mut rows, im, _, mut v, _) = random_system(&mut rng, 5, 10, false);
    let gs = GsSettings {
        max_iterations: 2,
        tolerance: 1e-14,
        order: SweepOrder::Forward,
        warm_start: false,
    };
    let mut s = Solver::new(&rows, &im, SolverKind::GaussSeidel, gs).unwrap();
    let st = s
        .solve(
            &mut rows,
            &mut Bodies {
                inv_mass: &im,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        )
        .unwrap();
    assert_eq!((st.iterations, st.stop), (2, StopReason::IterationCap));
    assert!(st.residual > 1e-14);
}

/// A chain (pinned at one or both ends) or a random tree over bodies with masses log-uniform in
/// [1, 1e6]; rigid rows (Sigma = 0).
fn tree_system(
    rng: &mut SplitMix64,
    n: usize,
    chain: bool,
    pin_both: bool,
) -> (Vec<Row>, Vec<Real>, Vec<Vec3>) {
    let mut inv_mass: Vec<Real> = (0..n)
        .map(|_| 1.0 / (10.0 as Real).powf(rng.uniform(0.0, 6.0)))
        .collect();
    inv_mass[0] = 0.0;
    if pin_both {
        inv_mass[n - 1] = 0.0;
    }
    let v: Vec<Vec3> = (0..n)
        .map(|i| {
            if inv_mass[i] > 0.0 {
                rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
            } else {
                Vec3::ZERO
            }
        })
        .collect();
    let mut rows = Vec::new();
    for i in 1..n {
        let parent = if chain {
            i - 1
        } else {
            rng.below(i as u64) as usize
        };
        let u = unit(rng);
        let mut r = Row::new(
            Block::linear(parent as u32, u),
            Some(Block::linear(i as u32, -u)),
        );
        r.q = rng.uniform(-1.0, 1.0);
        rows.push(r);
    }
    (rows, inv_mass, v)
}

#[test]
fn chain_and_tree_solver_equals_dense_solve_at_wide_mass_ratios() {
    let mut rng = SplitMix64::new(2024);
    for case in 0..60 {
        let chain = case % 3 != 0;
        let pin_both = chain && case % 2 == 0;
        let n = 3 + rng.below(40) as usize;
        let (rows0, im, v0) = tree_system(&mut rng, n, chain, pin_both);
        let reference = dense_lambda(&rows0, &im, &[], &v0, &[]);
        let mut rows = rows0.clone();
        let mut s = Solver::new(&rows, &im, SolverKind::Auto, GsSettings::default()).unwrap();
        assert_eq!(s.kind(), SolverKind::Direct);
        assert_eq!(
            s.fill_in(),
            0,
            "case {case}: a loop-free graph factors with no fill-in"
        );
        if chain {
            assert_eq!(s.shape(), GraphShape::Chain);
        } else {
            assert!(matches!(s.shape(), GraphShape::Tree | GraphShape::Chain));
        }
        let mut v = v0.clone();
        let st = s
            .solve(
                &mut rows,
                &mut Bodies {
                    inv_mass: &im,
                    inv_inertia: &[],
                    v: &mut v,
                    w: &mut [],
                },
            )
            .unwrap();
        let lam: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
        let e = max_rel(&lam, &reference);
        // Condition number of D is up to ~1e6-1e8 here; both solves are backward stable.
        assert!(
            e < 1e-8,
            "case {case} (n {n}, chain {chain}): rel diff {e:.3e}"
        );
        let vscale = v0.iter().fold(0.0 as Real, |m, x| m.max(x.length()));
        assert!(
            st.residual < 1e-9 * vscale.max(1.0),
            "case {case}: residual {}",
            st.residual
        );
    }
}

#[test]
fn graph_shapes_are_detected() {
    let im = [1.0; 4];
    let link =
        |i: u32, j: u32| Row::new(Block::linear(i, Vec3::X), Some(Block::linear(j, -Vec3::X)));
    let s = |rows: &[Row], im: &[Real]| {
        Solver::new(rows, im, SolverKind::Auto, GsSettings::default()).unwrap()
    };
    assert_eq!(
        s(&[link(0, 1), link(1, 2), link(2, 3)], &im).shape(),
        GraphShape::Chain
    );
    let star = s(&[link(0, 1), link(0, 2), link(0, 3)], &im);
    assert_eq!(
        (star.shape(), star.kind(), star.fill_in()),
        (GraphShape::Tree, SolverKind::Direct, 0)
    );
    let ring = s(&[link(0, 1), link(1, 2), link(2, 3), link(3, 0)], &im);
    assert_eq!(
        (ring.shape(), ring.kind()),
        (GraphShape::Loops, SolverKind::GaussSeidel)
    );
    // A pinned body does not close a loop.
    let pinned = [0.0, 1.0, 1.0, 1.0];
    let tri = s(&[link(0, 1), link(1, 2), link(2, 0)], &pinned);
    assert_eq!(tri.shape(), GraphShape::Chain);
    assert_eq!(s(&[], &im).shape(), GraphShape::Empty);
    let mut bounded = link(0, 1);
    bounded.lo = 0.0;
    assert_eq!(s(&[bounded], &im).kind(), SolverKind::GaussSeidel);
    assert!(Solver::new(&[bounded], &im, SolverKind::Direct, GsSettings::default()).is_err());
}

/// Brute-force MLCP: every assignment of rows to {free, lo, hi}; the one whose solution
/// satisfies the bounds and the sign conditions (unique for SPD D).
fn brute_force_mlcp(d: &[Real], b: &[Real], lo: &[Real], hi: &[Real]) -> Vec<Real> {
    let n = b.len();
    let mut best = None;
    for code in 0..3usize.pow(n as u32) {
        let mut state = vec![0u8; n];
        let mut c = code;
        for s in state.iter_mut() {
            *s = (c % 3) as u8;
            c /= 3;
        }
        if state
            .iter()
            .enumerate()
            .any(|(i, &s)| (s == 1 && lo[i].is_infinite()) || (s == 2 && hi[i].is_infinite()))
        {
            continue;
        }
        let mut lam = vec![0.0; n];
        for i in 0..n {
            lam[i] = match state[i] {
                1 => lo[i],
                2 => hi[i],
                _ => 0.0,
            };
        }
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
        if !free.is_empty() {
            let m = free.len();
            let mut a = vec![0.0; m * m];
            let mut rhs = vec![0.0; m];
            for (p, &i) in free.iter().enumerate() {
                rhs[p] = b[i];
                for j in 0..n {
                    if state[j] != 0 {
                        rhs[p] -= d[i * n + j] * lam[j];
                    }
                }
                for (q, &j) in free.iter().enumerate() {
                    a[p * m + q] = d[i * n + j];
                }
            }
            let f = DenseLdl::factor(&a, m).unwrap();
            f.solve(&mut rhs);
            for (p, &i) in free.iter().enumerate() {
                lam[i] = rhs[p];
            }
        }
        let ok = (0..n).all(|i| {
            let r: Real = (0..n).map(|j| d[i * n + j] * lam[j]).sum::<Real>() - b[i];
            match state[i] {
                0 => lam[i] >= lo[i] - 1e-12 && lam[i] <= hi[i] + 1e-12,
                1 => r >= -1e-12,
                _ => r <= 1e-12,
            }
        });
        if ok {
            best = Some(lam);
            break;
        }
    }
    best.expect("an SPD box MLCP has a solution")
}

#[test]
fn projected_gauss_seidel_solves_bounded_problems_like_brute_force() {
    let mut rng = SplitMix64::new(77);
    let mut active_seen = 0;
    for case in 0..200 {
        let nb = 2 + rng.below(3) as usize;
        let nr = 1 + rng.below(4) as usize;
        let (mut rows, im, _, v0, _) = random_system(&mut rng, nb, nr, false);
        for r in rows.iter_mut() {
            match rng.below(3) {
                0 => r.lo = 0.0, // contact-like
                1 => {
                    let m = rng.uniform(0.01, 0.5); // friction-like box
                    r.lo = -m;
                    r.hi = m;
                }
                _ => {}
            }
            r.q = rng.uniform(-2.0, 2.0);
        }
        let d = schur_matrix(&rows, &im, &[]);
        let b: Vec<Real> = rows
            .iter()
            .map(|r| {
                r.q - r.a.linear.dot(v0[r.a.body as usize])
                    - r.b.map_or(0.0, |bb| bb.linear.dot(v0[bb.body as usize]))
            })
            .collect();
        let lo: Vec<Real> = rows.iter().map(|r| r.lo).collect();
        let hi: Vec<Real> = rows.iter().map(|r| r.hi).collect();
        let reference = brute_force_mlcp(&d, &b, &lo, &hi);
        active_seen += reference
            .iter()
            .zip(lo.iter().zip(&hi))
            .filter(|(l, (a, c))| *l == *a || *l == *c)
            .count();
        let gs = GsSettings {
            max_iterations: 100_000,
            tolerance: 1e-13,
            order: SweepOrder::Symmetric,
            warm_start: false,
        };
        let mut s = Solver::new(&rows, &im, SolverKind::GaussSeidel, gs).unwrap();
        let mut v = v0.clone();
        let st = s
            .solve(
                &mut rows,
                &mut Bodies {
                    inv_mass: &im,
                    inv_inertia: &[],
                    v: &mut v,
                    w: &mut [],
                },
            )
            .unwrap();
        assert_eq!(st.stop, StopReason::Converged, "case {case}");
        for (k, r) in rows.iter().enumerate() {
            assert!(r.lambda >= r.lo && r.lambda <= r.hi, "case {case}: bounds");
            assert!(
                (r.lambda - reference[k]).abs() < 1e-8 * (1.0 + reference[k].abs()),
                "case {case} row {k}: {} vs {}",
                r.lambda,
                reference[k]
            );
        }
        let pr = projected_residual(
            &rows,
            &Bodies {
                inv_mass: &im,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        );
        assert!(pr < 1e-9, "case {case}: complementarity residual {pr:.3e}");
    }
    assert!(
        active_seen > 50,
        "the cases exercise active bounds ({active_seen})"
    );
}

/// A chain laid straight between two pins: every row along one line, so `D = G M^-1 G^T` is
/// singular with the null vector `z = (1, ..., 1)` (equal tension everywhere: `G^T z = 0`).
/// The direct solve must return the minimum-norm least-squares multipliers; the oracle is the
/// dense SPD solve of `(D + z z^T) x = b - z (z.b)/(z.z)` (for `b` orthogonal to `z` its
/// solution is orthogonal to `z` and solves `D x = b`), written without the tree solver.
#[test]
fn singular_straight_chain_gives_the_minimum_norm_least_squares_multipliers() {
    let mut rng = SplitMix64::new(11);
    for links in [2usize, 3, 10, 40] {
        let mut inv_mass: Vec<Real> = (0..=links).map(|_| rng.uniform(0.1, 10.0)).collect();
        inv_mass[0] = 0.0;
        inv_mass[links] = 0.0;
        let mut rows: Vec<Row> = (0..links)
            .map(|k| {
                let mut r = Row::new(
                    Block::linear(k as u32, Vec3::X),
                    Some(Block::linear(k as u32 + 1, -Vec3::X)),
                );
                r.q = rng.uniform(-1.0, 1.0); // inconsistent in general
                r
            })
            .collect();
        let v0: Vec<Vec3> = (0..=links)
            .map(|i| {
                if inv_mass[i] > 0.0 {
                    rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        let mut s =
            Solver::new(&rows, &inv_mass, SolverKind::Auto, GsSettings::default()).expect("solver");
        assert_eq!(s.kind(), SolverKind::Direct);
        let mut v = v0.clone();
        s.solve(
            &mut rows,
            &mut Bodies {
                inv_mass: &inv_mass,
                inv_inertia: &[],
                v: &mut v,
                w: &mut [],
            },
        )
        .expect("a singular D is not an error");
        assert_eq!(s.dependent_rows(), 1, "{links} links");
        // Oracle.
        let n = links;
        let mut d = schur_matrix(&rows, &inv_mass, &[]);
        for i in 0..n {
            for j in 0..n {
                d[i * n + j] += 1.0;
            }
        }
        let f = DenseLdl::factor(&d, n).expect("D + z z^T is SPD");
        let mut b: Vec<Real> = rows
            .iter()
            .map(|r| r.q - (v0[r.a.body as usize].x - v0[r.a.body as usize + 1].x))
            .collect();
        let mean = b.iter().sum::<Real>() / n as Real;
        for x in &mut b {
            *x -= mean;
        }
        f.solve(&mut b);
        let lam: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
        let err = max_rel(&lam, &b);
        assert!(err < 1e-10, "{links} links: {err:.3e}");
        // Only x moves, and only by the least-squares amount: y, z untouched.
        for i in 0..=links {
            assert_eq!((v[i].y, v[i].z), (v0[i].y, v0[i].z));
        }
    }
}

/// The fused chain path (rows in any order, blocks either way round, pins inside the chain,
/// dependent rows on straight segments between pins) against the generic tree factor and the
/// dense solve.
#[test]
fn fused_chain_path_equals_the_generic_factor_and_the_dense_solve() {
    let mut rng = SplitMix64::new(77);
    for case in 0..80 {
        let links = 2 + rng.below(30) as usize;
        let straight = case % 4 == 2; // pinned at both ends (case even)
        let mut inv_mass: Vec<Real> = (0..=links)
            .map(|_| 1.0 / (10.0 as Real).powf(rng.uniform(0.0, 5.0)))
            .collect();
        inv_mass[0] = 0.0;
        if case % 2 == 0 {
            inv_mass[links] = 0.0;
        }
        if case % 3 == 0 && links > 4 {
            inv_mass[links / 2] = 0.0; // a pin inside: two segments
        }
        let v0: Vec<Vec3> = (0..=links)
            .map(|i| {
                if inv_mass[i] > 0.0 {
                    rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        let mut rows: Vec<Row> = (0..links)
            .map(|k| {
                let u = if straight { Vec3::X } else { unit(&mut rng) };
                let (a, b) = (Block::linear(k as u32, u), Block::linear(k as u32 + 1, -u));
                let mut r = if rng.below(2) == 0 {
                    Row::new(a, Some(b))
                } else {
                    Row::new(b, Some(a))
                };
                r.q = rng.uniform(-1.0, 1.0);
                r.sigma = if case % 5 == 1 { 1e-6 } else { 0.0 };
                r
            })
            .collect();
        // Shuffle the rows (Fisher-Yates).
        for i in (1..rows.len()).rev() {
            let j = rng.below(i as u64 + 1) as usize;
            rows.swap(i, j);
        }
        let solve = |generic: bool, rows: &mut Vec<Row>| {
            let mut s = Solver::new(rows, &inv_mass, SolverKind::Direct, GsSettings::default())
                .expect("solver");
            assert!(s.has_chain_path(), "case {case}");
            s.set_generic_direct(generic);
            let mut v = v0.clone();
            s.solve(
                rows,
                &mut Bodies {
                    inv_mass: &inv_mass,
                    inv_inertia: &[],
                    v: &mut v,
                    w: &mut [],
                },
            )
            .expect("solve");
            let lam: Vec<Real> = rows.iter().map(|r| r.lambda).collect();
            (lam, v, s.dependent_rows())
        };
        let (mut r1, mut r2) = (rows.clone(), rows.clone());
        let (lc, vc, nc) = solve(false, &mut r1);
        let (lg, vg, ng) = solve(true, &mut r2);
        assert_eq!(nc, ng, "case {case}: dependent rows");
        if straight && case % 5 != 1 {
            assert!(
                nc >= 1,
                "case {case}: a straight segment between pins is dependent"
            );
        }
        let e = max_rel(&lc, &lg);
        assert!(e < 1e-9, "case {case}: chain vs generic lambda {e:.3e}");
        let vs = vg
            .iter()
            .fold(0.0 as Real, |m, x| m.max(x.length()))
            .max(1.0);
        let dv = vc
            .iter()
            .zip(&vg)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, Real::max);
        assert!(dv < 1e-9 * vs, "case {case}: chain vs generic v {dv:.3e}");
        if nc == 0 {
            let reference = dense_lambda(&rows, &inv_mass, &[], &v0, &[]);
            let e = max_rel(&lc, &reference);
            assert!(e < 1e-8, "case {case}: chain vs dense {e:.3e}");
        }
    }
}
