//! Checkpoint files: named f32 tensors plus a JSON document (a run's `CheckpointDoc`, a
//! verifier's `VerifierDoc`), in one safetensors file
//! (the JSON in its `__metadata__`), written atomically.
//!
//! One file per checkpoint means a run killed at any moment leaves either the previous or
//! the new checkpoint, never a mix of new weights and old training state.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::Error;

/// Writes `tensors` and `doc` to `path` through a temporary file and a rename.
pub(crate) fn save<D: serde::Serialize>(path: &Path, tensors: &[(String, Tensor)], doc: &D) -> Result<(), Error> {
    let mut bytes: Vec<(String, Vec<u8>, Vec<usize>)> = Vec::with_capacity(tensors.len());
    for (name, t) in tensors {
        let values: Vec<f32> = t.flatten_all()?.to_vec1::<f32>()?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("tensor {name:?} holds non-finite values; not writing {}", path.display())));
        }
        bytes.push((name.clone(), values.iter().flat_map(|v| v.to_le_bytes()).collect(), t.dims().to_vec()));
    }
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, b, s)| TensorView::new(Dtype::F32, s.clone(), b).map(|v| (n.clone(), v)))
        .collect::<Result<_, _>>()
        .map_err(|e| Error::Checkpoint(e.to_string()))?;
    let text = serde_json::to_string(doc).map_err(|e| Error::Checkpoint(e.to_string()))?;
    let metadata = HashMap::from([("im2path".to_string(), text)]);
    let data = safetensors::serialize(views, Some(metadata)).map_err(|e| Error::Checkpoint(e.to_string()))?;
    Ok(files::write_atomic(path, &data)?)
}

/// Reads a checkpoint written by [`save`]; errors name the file (and, for a document that
/// does not read as the document expected, the field).
pub(crate) fn load<D: serde::de::DeserializeOwned>(path: &Path, device: &Device) -> Result<(Vec<(String, Tensor)>, D), Error> {
    let data = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    parse(&data, &path.display().to_string(), device)
}

/// Parses the bytes of a checkpoint file; `name` (the file, or what stands for it) starts
/// every error message.
pub(crate) fn parse<D: serde::de::DeserializeOwned>(data: &[u8], name: &str, device: &Device) -> Result<(Vec<(String, Tensor)>, D), Error> {
    let bad = |m: String| Error::Checkpoint(format!("{name}: {m}"));
    let (_, metadata) = SafeTensors::read_metadata(data).map_err(|e| bad(e.to_string()))?;
    let st = SafeTensors::deserialize(data).map_err(|e| bad(e.to_string()))?;
    let meta_text =
        metadata.metadata().as_ref().and_then(|m| m.get("im2path").cloned()).ok_or_else(|| bad("not an im2path checkpoint (no metadata)".into()))?;
    let meta: D = serde_json::from_str(&meta_text).map_err(|e| bad(e.to_string()))?;
    let mut names: Vec<String> = st.names().into_iter().map(String::from).collect();
    names.sort();
    let mut tensors = Vec::with_capacity(names.len());
    for tensor_name in names {
        let view = st.tensor(&tensor_name).map_err(|e| bad(e.to_string()))?;
        if view.dtype() != Dtype::F32 {
            return Err(bad(format!("tensor {tensor_name:?} is not f32")));
        }
        let values: Vec<f32> = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        tensors.push((tensor_name, Tensor::from_vec(values, view.shape(), device)?));
    }
    Ok((tensors, meta))
}
