//! The Python exceptions of `vsim` and the mapping of [`RunError`] onto them.
//!
//! | Rust | Python | attributes |
//! |---|---|---|
//! | [`RunError::Scene`] | `vsim.SceneError` | `path`, `line`, `col`, `field`, `reason` (`line`/`col`/`field` `None` for an unreadable file) |
//! | [`RunError::Diverged`] | `vsim.DivergedError` | `step`, `time`, `subsystem`, `reason` |
//! | [`RunError::Usage`] | `ValueError` | |
//! | [`RunError::Output`] | `OSError` | `filename` |
//! | [`RunError::Snapshot`], [`RunError::ReplayMismatch`] | `vsim.Error` | |
//!
//! `str(e)` is the message `vsim` prints after `error: ` for the same input (the
//! `file:line:col: field ...` form for a scene).

use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use vsim_sim_runner::{RunError, SceneError as RustSceneError};

pyo3::create_exception!(vsim, Error, PyException, "Base class of vsim's own errors.");
pyo3::create_exception!(
    vsim,
    SceneError,
    Error,
    "A scene that cannot be used: `path`, `line`, `col` (1-based), `field` and `reason`; \
     str() is the `file:line:col: field ...` message of `vsim check`."
);
pyo3::create_exception!(
    vsim,
    DivergedError,
    Error,
    "The simulation diverged: `step` (1-based, the step that produced it), `time` (s, at its \
     start), `subsystem` (`cloth`, `rope`, ...) and `reason`."
);

/// Sets `attrs` on the exception value of `err`; an attribute that cannot be set is left out
/// (the message still names everything).
fn with_attrs<'py>(py: Python<'py>, err: PyErr, attrs: &[(&str, Bound<'py, PyAny>)]) -> PyErr {
    let value = err.value(py);
    for (name, v) in attrs {
        let _ = value.setattr(*name, v);
    }
    err
}

/// The Python exception for `e`.
pub fn to_py(py: Python<'_>, e: RunError) -> PyErr {
    let msg = e.to_string();
    match e {
        RunError::Scene(s) => scene_error(py, s, msg),
        RunError::Diverged {
            step,
            time,
            subsystem,
            reason,
        } => {
            let none = || py.None().into_bound(py);
            let attrs = [
                (
                    "step",
                    step.into_pyobject(py)
                        .map_or_else(|_| none(), Bound::into_any),
                ),
                (
                    "time",
                    time.into_pyobject(py)
                        .map_or_else(|_| none(), Bound::into_any),
                ),
                (
                    "subsystem",
                    subsystem
                        .into_pyobject(py)
                        .map_or_else(|_| none(), Bound::into_any),
                ),
                (
                    "reason",
                    reason
                        .as_str()
                        .into_pyobject(py)
                        .map_or_else(|_| none(), Bound::into_any),
                ),
            ];
            with_attrs(py, DivergedError::new_err(msg), &attrs)
        }
        RunError::Usage(_) => PyValueError::new_err(msg),
        RunError::Output { path, source } => {
            PyOSError::new_err((source.raw_os_error().unwrap_or(0), msg, path))
        }
        RunError::Snapshot(_) | RunError::ReplayMismatch { .. } => Error::new_err(msg),
    }
}

/// The `vsim.SceneError` for `s` (message `msg`).
pub fn scene_error(py: Python<'_>, s: RustSceneError, msg: String) -> PyErr {
    let none = || py.None().into_bound(py);
    let int = |v: usize| v.into_pyobject(py).map_or_else(|_| none(), Bound::into_any);
    let text = |v: &str| v.into_pyobject(py).map_or_else(|_| none(), Bound::into_any);
    let path_of = |p: &std::path::Path| text(&p.display().to_string());
    let attrs = match &s {
        RustSceneError::Read { path, source } => vec![
            ("path", path_of(path)),
            ("line", none()),
            ("col", none()),
            ("field", none()),
            ("reason", text(&source.to_string())),
        ],
        RustSceneError::NotText {
            path, line, col, ..
        } => vec![
            ("path", path_of(path)),
            ("line", int(*line)),
            ("col", int(*col)),
            ("field", text("(file)")),
            ("reason", text("not UTF-8 text")),
        ],
        RustSceneError::Invalid {
            path,
            line,
            col,
            field,
            message,
        } => vec![
            ("path", path_of(path)),
            ("line", int(*line)),
            ("col", int(*col)),
            ("field", text(field)),
            ("reason", text(message)),
        ],
    };
    with_attrs(py, SceneError::new_err(msg), &attrs)
}
