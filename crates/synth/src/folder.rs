//! A dataset's folder on disk: written atomically (a temporary folder renamed into place, so a
//! dataset folder is either complete or absent; only a dataset folder is ever replaced), read
//! back with every array checked against the manifest and the schema.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::{SafeTensors, tensor::TensorView};

use crate::Error;
use crate::dataset::{Dataset, FORMAT_VERSION, Manifest, Tensor};
use crate::schema::{Array, Elem};

/// What [`Dataset::write`] does when its folder already exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IfExists {
    /// Refuse with [`Error::Exists`]; the folder is left as it was.
    Refuse,
    /// Replace it, but only if it is a dataset folder (its `manifest.json` says so, of any
    /// format version): anything else at the path, a user's folder or a file, is refused.
    Replace,
}

impl Dataset {
    /// Writes the dataset folder `dir` atomically; what happens to an existing folder is
    /// `if_exists`'s choice (a user's folder that is not a dataset is never replaced).
    pub fn write(&self, dir: &Path, if_exists: IfExists) -> Result<(), Error> {
        if dir.exists() && if_exists == IfExists::Refuse {
            return Err(Error::Exists(dir.to_path_buf()));
        }
        if dir.exists() && !is_dataset_folder(dir) {
            return Err(Error::Options(format!(
                "{} is not a dataset folder (no im2path manifest.json in it); only a dataset folder is ever replaced",
                dir.display()
            )));
        }
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source: std::io::Error| Error::Io { path, source }
        };
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(io(parent))?;
        let name = dir.file_name().ok_or_else(|| Error::Options(format!("{} has no folder name", dir.display())))?;
        remove_stale_temporaries(parent, &name.to_string_lossy());
        let tmp = parent.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir(&tmp).map_err(io(&tmp))?;
        let result = (|| {
            let manifest = serde_json::to_string_pretty(&self.manifest).map_err(|e| Error::Internal(e.to_string()))?;
            std::fs::write(tmp.join("manifest.json"), manifest + "\n").map_err(io(&tmp.join("manifest.json")))?;
            let views: Vec<(String, TensorView<'_>)> = self
                .arrays
                .iter()
                .map(|(a, t)| TensorView::new(t.dtype, t.shape.clone(), &t.bytes).map(|v| (a.name(), v)))
                .collect::<Result<_, _>>()
                .map_err(|e| Error::Internal(e.to_string()))?;
            let bytes = safetensors::serialize(views, None).map_err(|e| Error::Internal(e.to_string()))?;
            std::fs::write(tmp.join("data.safetensors"), bytes).map_err(io(&tmp.join("data.safetensors")))?;
            std::fs::write(tmp.join("preview.png"), self.preview_png()?).map_err(io(&tmp.join("preview.png")))?;
            Ok(())
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
        if dir.exists() {
            let old = parent.join(format!(".{}.old-{}", name.to_string_lossy(), std::process::id()));
            std::fs::rename(dir, &old).map_err(io(dir))?;
            std::fs::rename(&tmp, dir).map_err(io(dir))?;
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        } else {
            std::fs::rename(&tmp, dir).map_err(io(dir))?;
        }
        Ok(())
    }

    /// Reads a dataset folder, checking every array against the manifest.
    pub fn read(dir: &Path) -> Result<Dataset, Error> {
        let manifest_path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&manifest_path).map_err(|source| Error::Io { path: manifest_path.clone(), source })?;
        let bad = |message: String| Error::Format { path: manifest_path.clone(), message };
        // The format and its version first, so that an older folder is named as such rather
        // than failing on a field its version did not have.
        let raw: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if raw["format"] != "im2path-dataset" {
            return Err(bad("not an im2path dataset (its \"format\" is not \"im2path-dataset\")".into()));
        }
        match raw["format_version"].as_u64() {
            Some(v) if v == FORMAT_VERSION as u64 => {}
            Some(v) => {
                return Err(bad(format!(
                    "a dataset of format version {v}; this version of im2path reads version {FORMAT_VERSION} only (regenerate it with `cargo xtask gen-data`)"
                )));
            }
            None => return Err(bad("no format_version".into())),
        }
        let manifest: Manifest = serde_json::from_value(raw).map_err(|e| bad(e.to_string()))?;
        let data_path = dir.join("data.safetensors");
        let bytes = std::fs::read(&data_path).map_err(|source| Error::Io { path: data_path.clone(), source })?;
        let st = SafeTensors::deserialize(&bytes).map_err(|e| Error::Format { path: data_path.clone(), message: e.to_string() })?;
        let mut arrays = BTreeMap::new();
        for (name, info) in &manifest.arrays {
            let view = st.tensor(name).map_err(|e| Error::Format { path: data_path.clone(), message: format!("array {name:?}: {e}") })?;
            let dtype = view.dtype();
            if Elem::label(dtype) != info.dtype || view.shape() != info.shape.as_slice() {
                return Err(Error::Format {
                    path: data_path.clone(),
                    message: format!("array {name:?} is {} {:?}, the manifest says {} {:?}", Elem::label(dtype), view.shape(), info.dtype, info.shape),
                });
            }
            let a =
                Array::parse(name).ok_or_else(|| Error::Format { path: data_path.clone(), message: format!("array {name:?} is not part of the format") })?;
            arrays.insert(a, Tensor { dtype, shape: view.shape().to_vec(), bytes: view.data().to_vec() });
        }
        let ds = Dataset { manifest, arrays };
        ds.validate().map_err(|message| Error::Format { path: dir.to_path_buf(), message })?;
        Ok(ds)
    }
}

/// Removes `.NAME.tmp-PID` and `.NAME.old-PID` folders in `parent` left by writers that were
/// killed (their process no longer runs). Where `/proc` is not available nothing is removed.
fn remove_stale_temporaries(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().to_string();
        let pid = [".tmp-", ".old-"].iter().find_map(|tag| file.strip_prefix(&format!(".{name}{tag}")));
        if let Some(pid) = pid.and_then(|p| p.parse::<u32>().ok())
            && files::process_alive(pid) == Some(false)
        {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether `dir` is a folder holding an im2path `manifest.json` (any format version).
fn is_dataset_folder(dir: &Path) -> bool {
    dir.is_dir()
        && std::fs::read_to_string(dir.join("manifest.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v["format"] == "im2path-dataset")
}
