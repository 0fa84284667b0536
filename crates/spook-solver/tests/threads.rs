//! Threads (feature `parallel`): the coloured contact kernel on rayon pools of 1, 2, 4 and 8
//! threads gives the serial impulses and velocities bit for bit, with and without rotation.
#![cfg(feature = "parallel")]

use vsim_math::{Real, SplitMix64, Vec3};
use vsim_spook_solver::{
    ContactBodies, ContactMethod, ContactRow, ContactRows, ContactSettings, ContactSolver,
};

/// `n` bodies and `m` frictional rows between random pairs (every fifth against the static
/// body `n`), random normals, targets and warm starts: thousands of blocks.
fn problem(
    n: usize,
    m: usize,
    seed: u64,
) -> (ContactRows, Vec<Vec3>, Vec<Real>, Vec<Vec3>, Vec<Real>) {
    let mut rng = SplitMix64::new(seed);
    let mut w: Vec<Real> = (0..n).map(|_| 1.0 / rng.uniform(0.5, 2.0)).collect();
    w.push(0.0);
    let mut ii: Vec<Real> = (0..n).map(|_| 1.0 / rng.uniform(0.01, 0.1)).collect();
    ii.push(0.0);
    let mut v: Vec<Vec3> = (0..n)
        .map(|_| rng.uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0)))
        .collect();
    v.push(Vec3::new(-0.0, 0.0, -0.0));
    let mut om: Vec<Vec3> = (0..n)
        .map(|_| rng.uniform_vec(Vec3::splat(-3.0), Vec3::splat(3.0)))
        .collect();
    om.push(Vec3::ZERO);
    let mut r = ContactRows::with_capacity(m);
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
        r.push(&ContactRow {
            a,
            b,
            n: rng
                .uniform_vec(Vec3::splat(-1.0), Vec3::splat(1.0))
                .normalize(),
            ra: rng.uniform(0.05, 0.15),
            rb: rng.uniform(0.05, 0.15),
            q: rng.uniform(-0.5, 1.0),
            sigma: 1e-6,
            mu: if k % 7 == 0 { 0.0 } else { 0.5 },
            bounce: (k % 11 == 0).then_some(0.2),
            lambda_n: rng.uniform(0.0, 1.0),
            lambda_t: rng.uniform_vec(Vec3::splat(-0.3), Vec3::splat(0.3)),
        });
    }
    (r, v, w, om, ii)
}

type Out = (Vec<Real>, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, Real);

fn solve(solver: &mut ContactSolver, rot: bool) -> Out {
    let (mut r, mut v, w, mut om, ii) = problem(4000, 12_000, 3);
    let ii = if rot { ii } else { Vec::new() };
    if !rot {
        om.clear();
    }
    let mut bodies = ContactBodies {
        v: &mut v,
        inv_mass: &w,
        omega: &mut om,
        inv_inertia: &ii,
    };
    let settings = ContactSettings {
        method: ContactMethod::Pgs,
        iterations: 20,
        ..ContactSettings::default()
    };
    let st = solver.solve(&mut r, &mut bodies, &settings);
    (r.lambda_n, r.lambda_t, v, om, st.residual)
}

fn same(a: &Out, b: &Out) -> bool {
    let bits = |x: &[Real], y: &[Real]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
    let bits3 = |x: &[Vec3], y: &[Vec3]| {
        x.len() == y.len()
            && x.iter()
                .zip(y)
                .all(|(p, q)| bits(&p.to_array(), &q.to_array()))
    };
    bits(&a.0, &b.0)
        && bits3(&a.1, &b.1)
        && bits3(&a.2, &b.2)
        && bits3(&a.3, &b.3)
        && a.4.to_bits() == b.4.to_bits()
}

#[test]
fn threads_give_the_serial_bits() {
    for rot in [false, true] {
        let serial = solve(&mut ContactSolver::new(), rot);
        assert!(serial.4.is_finite() && serial.4 > 0.0);
        let mut solver = ContactSolver::new();
        solver.set_parallel(true);
        for threads in [1, 2, 4, 8] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let got = pool.install(|| solve(&mut solver, rot));
            assert!(
                same(&got, &serial),
                "rotation {rot}, {threads} threads: bits differ"
            );
            // One row at a time inside each block: the same bits too.
            solver.set_one_row_at_a_time(true);
            let got = pool.install(|| solve(&mut solver, rot));
            solver.set_one_row_at_a_time(false);
            assert!(
                same(&got, &serial),
                "rotation {rot}, {threads} threads, one row at a time"
            );
        }
    }
}
