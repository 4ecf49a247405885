//! `im2path.dtw`: the `metrics` crate's exact DTW, the tables' metric.

use std::borrow::Cow;

use metrics::{DtwOptions, Points};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::{Matrix, OrRaise};

/// One DTW alignment of two point sequences (Euclidean point cost).
#[pyclass(name = "Alignment", module = "im2path", frozen)]
#[derive(Debug)]
pub struct Alignment {
    inner: metrics::Dtw,
}

#[pymethods]
impl Alignment {
    /// Accumulated cost: the sum of point distances along the optimal warping path.
    #[getter]
    fn cost(&self) -> f64 {
        self.inner.cost
    }
    /// cost / (n + m): the figure of the paper's tables (`dtw_px`).
    #[getter]
    fn px(&self) -> f64 {
        self.inner.px()
    }
    /// Mean distance over the aligned pairs (`dtw_mean_aligned_px`).
    #[getter]
    fn mean_aligned_px(&self) -> f64 {
        self.inner.mean_aligned_px()
    }
    /// Number of aligned pairs on the optimal path.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps
    }
    /// The optimal warping path as a `(steps, 2)` int64 array of (index in a, index in b),
    /// from (0, 0) to (n−1, m−1); None unless `dtw(..., path=True)`.
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<i64>>> {
        self.inner.path.as_ref().map(|p| {
            let flat: Vec<i64> = p.iter().flat_map(|&(i, j)| [i as i64, j as i64]).collect();
            Array2::from_shape_vec((p.len(), 2), flat).expect("two indices per step").into_pyarray(py)
        })
    }
    fn __repr__(&self) -> String {
        format!("Alignment(cost={}, px={}, mean_aligned_px={}, steps={})", self.inner.cost, self.inner.px(), self.inner.mean_aligned_px(), self.inner.steps)
    }
}

/// The coordinates of `(n, d)` points, point-major: read in place when the array is
/// C-contiguous float64 (what numpy makes by default), copied otherwise.
fn flat<'a>(a: &'a Matrix<'_>) -> Cow<'a, [f64]> {
    // `as_slice` accepts any contiguous array, Fortran order included (as our own matrices
    // come back): only row-major memory is point-major.
    match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => Cow::Borrowed(s),
        _ => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// Exact dynamic time warping between point sequences `a` `(n, d)` and `b` `(m, d)`, with
/// an optional Sakoe–Chiba `band` (radius in samples around the diagonal) and, with
/// `path=True`, the optimal warping path.
#[pyfunction]
#[pyo3(signature = (a, b, *, band = None, path = false))]
pub fn dtw(py: Python<'_>, a: Matrix<'_>, b: Matrix<'_>, band: Option<usize>, path: bool) -> PyResult<Alignment> {
    let (da, db) = (a.as_array().ncols(), b.as_array().ncols());
    let (fa, fb) = (flat(&a), flat(&b));
    let options = DtwOptions { band, with_path: path };
    let inner = py
        .detach(|| {
            // Whole points by construction; an empty array is named by `dtw` itself.
            let a = Points::new(&fa, da.max(1))?;
            let b = Points::new(&fb, db.max(1))?;
            metrics::dtw(a, b, &options)
        })
        .or_raise()?;
    Ok(Alignment { inner })
}
