//! CPU time of the calling thread, for benchmarks on a shared machine.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// CPU time of the calling thread (`/proc/thread-self/schedstat`, first field, ns), or the
/// wall clock since the first call where that file does not exist: on a shared machine the
/// wall clock also counts the time the thread waited for a core. The schedstat clock advances
/// in scheduler ticks (~4 ms), so time batches of many operations with it, not single ones.
///
/// ```
/// let t0 = vsim_testkit::cpu::thread_cpu();
/// let t1 = vsim_testkit::cpu::thread_cpu();
/// assert!(t1 >= t0);
/// ```
#[must_use]
pub fn thread_cpu() -> Duration {
    static START: OnceLock<Instant> = OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or_else(
            || START.get_or_init(Instant::now).elapsed(),
            Duration::from_nanos,
        )
}
