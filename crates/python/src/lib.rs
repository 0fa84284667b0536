#![doc = include_str!("../README.md")]
// PyO3's macros (`#[pyclass]`, `#[pymethods]`, `#[pymodule]`) compile under `forbid`: their
// generated FFI code carries no `unsafe` of this crate's own.
#![forbid(unsafe_code)]
//!
//! ## The Rust side
//!
//! The module `vsim._vsim` wraps the runner's public API and nothing else:
//! [`vsim_sim_runner::Scene`] (parsed and validated from a file, TOML text or a Python dict),
//! [`vsim_sim_runner::World`] (built and planned as `vsim run` builds it:
//! [`vsim_sim_runner::plan::planned_world`]), its frame view as NumPy arrays, its live
//! parameters, and [`vsim_render::render_frame`] for pictures. Errors become the Python
//! exceptions of [`errors`].

pub mod dict;
pub mod errors;
pub mod world;

use pyo3::prelude::*;

/// The extension module (`vsim._vsim`; the Python package `vsim` re-exports it).
#[pymodule]
#[pyo3(name = "_vsim")]
fn vsim_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("Error", py.get_type::<errors::Error>())?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    m.add("DivergedError", py.get_type::<errors::DivergedError>())?;
    m.add_class::<world::PyWorld>()?;
    m.add_function(wrap_pyfunction!(world::plan_text, m)?)?;
    m.add_function(wrap_pyfunction!(dict::dict_to_toml, m)?)?;
    Ok(())
}
