//! The native half of the Python package `im2path` (`python/im2path/`): the workspace's
//! crates behind a Python interface, numpy arrays in and out.
//!
//! This crate owns only the crossing: turning numpy arrays into the crates' types and
//! back (`convert.rs`), Python defaults and keyword arguments, mapping every crate error to
//! `im2path.Error` with its one-line message, and releasing the GIL around long calls. Every
//! computation is a call into `dmp` (`primitives.rs`), `metrics` (`align.rs`), `synth`
//! (`data.rs`), `nets` and `locate` (`model.rs`) or `robot` (`trajectory.rs`); nothing is
//! computed here that those crates do not compute for the command line too.
//!
//! docs/python.md is the user's page: the API, and how it maps onto movement_primitives'
//! and pydmps' names.

use pyo3::prelude::*;

mod align;
mod convert;
mod data;
mod model;
mod primitives;
mod trajectory;

pyo3::create_exception!(
    im2path,
    Error,
    pyo3::exceptions::PyException,
    "What went wrong in im2path (bad input, an unreadable model, a failed integration), in one line."
);

/// The module `im2path._native`; `im2path/__init__.py` re-exports what users call.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<primitives::Config>()?;
    m.add_class::<primitives::AlDmp>()?;
    m.add_class::<primitives::TimeDmp>()?;
    m.add_function(wrap_pyfunction!(primitives::sensitivity_matrix, m)?)?;
    m.add_class::<align::Alignment>()?;
    m.add_function(wrap_pyfunction!(align::dtw, m)?)?;
    m.add_function(wrap_pyfunction!(data::generate, m)?)?;
    m.add_function(wrap_pyfunction!(data::dataset_kinds, m)?)?;
    m.add_class::<model::Model>()?;
    m.add_class::<model::Prediction>()?;
    m.add_class::<model::Reading>()?;
    m.add_function(wrap_pyfunction!(trajectory::sample, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::shortest_duration, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::write, m)?)?;
    Ok(())
}
