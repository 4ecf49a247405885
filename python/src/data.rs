//! `im2path.generate`: the `synth` crate's datasets as numpy arrays, with the names,
//! shapes, element types and bytes of a `cargo xtask gen-data` folder's `data.safetensors`.

use std::path::PathBuf;

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{Element, IntoPyArray};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use synth::schema::Elem;
use synth::{BackgroundSource, Composite, DatasetKind, GenOptions, Tensor};

use crate::convert::{OrRaise, invalid};

/// The dataset kinds `generate` takes, by name.
#[pyfunction]
pub fn dataset_kinds() -> Vec<&'static str> {
    DatasetKind::ALL.into_iter().chain([DatasetKind::Handwriting]).map(DatasetKind::name).collect()
}

/// Generates a dataset in memory: a dict from array name (`images`, `paths`, `aldmp`, …;
/// docs/datasets.md) to numpy array. The same options and seed give the same bytes as
/// `cargo xtask gen-data --dataset KIND ...`, whatever the number of threads.
#[pyfunction]
#[pyo3(signature = (kind = "smnist", per_digit = 100, digits = vec![0, 6, 8, 9], seed = 1, *, image_size = None, sizes = vec![], composite = "patch", backgrounds = None))]
#[allow(clippy::too_many_arguments)]
pub fn generate<'py>(
    py: Python<'py>,
    kind: &str,
    per_digit: usize,
    digits: Vec<u8>,
    seed: u64,
    image_size: Option<usize>,
    sizes: Vec<usize>,
    composite: &str,
    backgrounds: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = DatasetKind::from_name(kind).ok_or_else(|| invalid(format!("unknown dataset kind {kind:?}; one of {}", dataset_kinds().join(", "))))?;
    let composite = Composite::from_name(composite).ok_or_else(|| invalid(format!("composite must be \"patch\" or \"strokes\", got {composite:?}")))?;
    // The flags gen-data refuses on datasets without a background are refused here too.
    if !kind.background() && (!sizes.is_empty() || image_size.is_some() || composite != Composite::Patch) {
        return Err(invalid(format!("{} has no background, so its images are always 40×40: sizes, image_size and composite do not apply", kind.name())));
    }
    let backgrounds = match backgrounds {
        Some(dir) => BackgroundSource::Photos(synth::load_photos(&dir).or_raise()?),
        None => BackgroundSource::default(),
    };
    let opts = GenOptions { per_digit, digits, seed, image_size: image_size.unwrap_or(80), sizes, backgrounds, composite, ..GenOptions::new(kind) };
    synth::check_options(&opts).or_raise()?;
    let dataset = py.detach(|| synth::generate(&opts, &|_| {})).or_raise()?;
    let out = PyDict::new(py);
    for (array, tensor) in dataset.arrays {
        let name = array.name();
        let value = match Elem::from_dtype(tensor.dtype) {
            Some(Elem::U8) => numpy_array(py, &tensor, u8::from_le_bytes)?,
            Some(Elem::I32) => numpy_array(py, &tensor, i32::from_le_bytes)?,
            Some(Elem::I64) => numpy_array(py, &tensor, i64::from_le_bytes)?,
            Some(Elem::F32) => numpy_array(py, &tensor, f32::from_le_bytes)?,
            Some(Elem::F64) => numpy_array(py, &tensor, f64::from_le_bytes)?,
            None => return Err(invalid(format!("array {name}: element type {} has no numpy counterpart here", Elem::label(tensor.dtype)))),
        };
        out.set_item(name, value)?;
    }
    Ok(out)
}

/// The little-endian bytes of `tensor` as a numpy array of its shape.
fn numpy_array<'py, T: Element, const W: usize>(py: Python<'py>, tensor: &Tensor, decode: fn([u8; W]) -> T) -> PyResult<Bound<'py, PyAny>> {
    let values: Vec<T> = tensor.bytes.chunks_exact(W).map(|c| decode(c.try_into().expect("exact chunks"))).collect();
    let array = ArrayD::from_shape_vec(IxDyn(&tensor.shape), values).map_err(|e| invalid(format!("shape {:?}: {e}", tensor.shape)))?;
    Ok(array.into_pyarray(py).into_any())
}
