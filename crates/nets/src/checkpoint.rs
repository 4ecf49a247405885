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

/// Largest header [`read_doc`] reads (the safetensors crate's own limit).
const MAX_HEADER: u64 = 100_000_000;

/// The JSON document of a checkpoint written by [`save`], read from the file's header alone
/// (the weights are not read: a 150 M-parameter CIMEDNet's file is 600 MB).
pub(crate) fn read_doc<D: serde::de::DeserializeOwned>(path: &Path) -> Result<D, Error> {
    use std::io::Read;
    let bad = |m: String| Error::Checkpoint(format!("{}: {m}", path.display()));
    let io = |source| Error::Io { path: path.to_path_buf(), source };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut size = [0u8; 8];
    file.read_exact(&mut size).map_err(|_| bad(format!("{len} bytes is too short for a checkpoint")))?;
    let n = u64::from_le_bytes(size);
    if n > MAX_HEADER || n > len - 8 {
        return Err(bad(format!("its header claims {n} bytes of {len}: not a checkpoint, or cut short")));
    }
    let mut header = vec![0u8; n as usize];
    file.read_exact(&mut header).map_err(io)?;
    #[derive(serde::Deserialize)]
    struct Header {
        #[serde(rename = "__metadata__")]
        metadata: Option<HashMap<String, String>>,
    }
    let header: Header = serde_json::from_slice(&header).map_err(|e| bad(format!("its header does not read: {e}")))?;
    let text = header.metadata.and_then(|mut m| m.remove("im2path")).ok_or_else(|| bad("not an im2path checkpoint (no metadata)".into()))?;
    serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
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
        // Made a variable here, where its values are already a fresh vector: the networks keep
        // their weights as `Var`s, and `Var::from_tensor` copies any tensor that is not one
        // (a quarter of a model's load time went to those copies).
        tensors.push((tensor_name, candle_core::Var::from_vec(values, view.shape(), device)?.into_inner()));
    }
    Ok((tensors, meta))
}
