//! Deliberately broken physics for mutation testing (feature `mutation`, off by default).
//!
//! A physics crate built with its `mutation` feature checks, at a few marked places, whether a
//! named mutant is active on the current thread and, if so, computes something wrong on
//! purpose (friction as a box instead of a disc, restitution squared, a spring force with the
//! wrong sign...). The verification suite's mutation test activates each mutant in turn and
//! asserts that at least one verification check fails: a check no broken implementation can
//! fail is not a check.
//!
//! The selection is per thread, so tests running in parallel do not see each other's mutants.
//! Without the feature this module does not exist and no hook is compiled.

use std::cell::Cell;

thread_local! {
    static ACTIVE: Cell<Option<&'static str>> = const { Cell::new(None) };
}

/// Whether the mutant `name` is active on this thread.
#[inline]
#[must_use]
pub fn is(name: &str) -> bool {
    ACTIVE.with(|a| a.get() == Some(name))
}

/// The mutant active on this thread, if any.
#[must_use]
pub fn active() -> Option<&'static str> {
    ACTIVE.with(Cell::get)
}

/// Activates `name` (or none) on this thread; returns the previous one.
pub fn set(name: Option<&'static str>) -> Option<&'static str> {
    ACTIVE.with(|a| a.replace(name))
}

/// Runs `f` with the mutant `name` active on this thread, then restores the previous one
/// (also when `f` panics).
pub fn with<R>(name: &'static str, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<&'static str>);
    impl Drop for Restore {
        fn drop(&mut self) {
            set(self.0);
        }
    }
    let _restore = Restore(set(Some(name)));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_activates_and_restores() {
        assert!(!is("a"));
        let inside = with("a", || (is("a"), is("b"), active()));
        assert_eq!(inside, (true, false, Some("a")));
        assert_eq!(active(), None);
    }
}
