//! numpy ↔ the crates' types, and crate errors → `im2path.Error`.
//!
//! Points cross as `(n, d)` float64 arrays. Inputs are taken as array-likes (lists, other
//! dtypes and strides are converted by numpy once); a C-contiguous float64 array is read in
//! place. Matrices come back without a copy: nalgebra stores column-major, so they are
//! handed to numpy as Fortran-ordered arrays over the same buffer.

use nalgebra::DMatrix;
use numpy::ndarray::{Array2, ShapeBuilder};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::Error;

/// Float64 array-likes of one and two dimensions, converted by numpy where needed.
pub type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;
/// See [`Vector`].
pub type Matrix<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;

/// `im2path.Error` with `e`'s message, its sources appended as the command line prints
/// them (`message: source: …`), each only once.
pub fn error(e: &(dyn std::error::Error + 'static)) -> PyErr {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let part = s.to_string();
        if !text.contains(&part) {
            text = format!("{text}: {part}");
        }
        source = s.source();
    }
    Error::new_err(text)
}

/// `im2path.Error` with `message`.
pub fn invalid(message: impl Into<String>) -> PyErr {
    Error::new_err(message.into())
}

/// Maps a crate's `Result` into Python's.
pub trait OrRaise<T> {
    /// The value, or `im2path.Error` with the error's message.
    fn or_raise(self) -> PyResult<T>;
}

impl<T, E: std::error::Error + 'static> OrRaise<T> for Result<T, E> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(|e| error(&e))
    }
}

/// The `(n, d)` array `a` as an n × d matrix; `what` names it in errors.
pub fn points(a: &Matrix<'_>, what: &str) -> PyResult<DMatrix<f64>> {
    let view = a.as_array();
    let (n, d) = view.dim();
    if n == 0 || d == 0 {
        return Err(invalid(format!("{what} is empty ({n}×{d}); give an (n, d) array of points")));
    }
    if let Some(((i, l), v)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(invalid(format!("{what}[{i}, {l}] is not finite ({v})")));
    }
    Ok(DMatrix::from_fn(n, d, |i, l| view[(i, l)]))
}

/// The 1-D array `a` as a vector; `what` names it in errors.
pub fn values(a: &Vector<'_>, what: &str) -> PyResult<Vec<f64>> {
    let view = a.as_array();
    if let Some((i, v)) = view.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(invalid(format!("{what}[{i}] is not finite ({v})")));
    }
    Ok(view.to_vec())
}

/// An n × d matrix as an `(n, d)` array over its own buffer (Fortran order, no copy).
pub fn matrix(py: Python<'_>, m: DMatrix<f64>) -> Bound<'_, PyArray2<f64>> {
    let (n, d) = m.shape();
    let data: Vec<f64> = m.data.into();
    Array2::from_shape_vec((n, d).f(), data).expect("a matrix's buffer holds n·d values").into_pyarray(py)
}

/// A vector as a 1-D array (no copy).
pub fn vector(py: Python<'_>, v: Vec<f64>) -> Bound<'_, PyArray1<f64>> {
    v.into_pyarray(py)
}
