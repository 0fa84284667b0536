//! How much of a second core is free: the machine's own ceiling for a threads benchmark.
//!
//! On a shared machine a second thread helps only as much as a second core is free. A threads
//! benchmark interleaves its rounds with [`spin`], an embarrassingly parallel compute loop (no
//! memory traffic, fixed chunks), on the same pools, and reports the ratio of its 1- and
//! 2-thread times beside its own.

use std::time::Instant;

/// Rayon pools of 1 and 2 threads.
///
/// # Panics
/// If rayon cannot start a pool's threads.
#[must_use]
pub fn pools_1_2() -> [rayon::ThreadPool; 2] {
    [1, 2].map(|t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("pool")
    })
}

/// Runs the compute-only loop over `work` (chunks of 256, 2000 multiply-adds per element) on
/// rayon's current pool and returns its wall time \[s\]. `1 << 14` elements take a few
/// milliseconds on one core.
pub fn spin(work: &mut [f64]) -> f64 {
    use rayon::prelude::*;
    let t = Instant::now();
    work.par_chunks_mut(256).for_each(|c| {
        for (i, x) in c.iter_mut().enumerate() {
            let mut y = i as f64;
            for _ in 0..2000 {
                y = y * 0.999_999 + 1.0;
            }
            *x = y;
        }
    });
    t.elapsed().as_secs_f64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loop_computes_the_same_on_any_pool() {
        let [one, two] = pools_1_2();
        let mut a = vec![0.0; 1024];
        let mut b = vec![0.0; 1024];
        one.install(|| spin(&mut a));
        two.install(|| spin(&mut b));
        assert_eq!(a, b);
        // y_{k+1} = c y_k + 1 from y_0 = i: the closed form after 2000 steps.
        let c: f64 = 0.999_999;
        let closed = |i: f64| c.powi(2000) * i + (1.0 - c.powi(2000)) / (1.0 - c);
        assert!((a[300] - closed(44.0)).abs() < 1e-9 * a[300]);
    }
}
