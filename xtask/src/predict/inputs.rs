//! `predict`'s inputs: the image files of the files and folders given, and reading one.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// Reads an image for the networks at most `max_pixels` large (`im2path::load_image_within`),
/// with a note where it was downscaled.
pub fn load_image(path: &Path, max_pixels: usize) -> anyhow::Result<im2path::Loaded> {
    let loaded = im2path::load_image_within(path, max_pixels)?;
    if loaded.scale < 1.0 {
        let (w, h) = loaded.original;
        eprintln!(
            "note: {}: {w}×{h} downscaled to {}×{} (×{:.3}) to be read; the digit shrinks by the same factor, and the path is given back in input pixels",
            path.display(),
            loaded.gray.width,
            loaded.gray.height,
            loaded.scale
        );
    }
    Ok(loaded)
}

/// The image files of `inputs`: files as given, and the PNG/JPEG files of folders (by
/// extension, sorted by name; their content is checked when read).
pub fn expand(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let is_image = |p: &Path| p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"));
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("reading {}", input.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file() && is_image(p))
                .collect();
            found.sort();
            if found.is_empty() {
                bail!("{} holds no PNG or JPEG file", input.display());
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    if files.is_empty() {
        bail!("no input image: give image files or folders (cargo xtask predict IMAGE...)");
    }
    let mut stems: Vec<String> = files.iter().map(|f| stem(f)).collect();
    stems.sort();
    if let Some(w) = stems.windows(2).find(|w| w[0] == w[1]) {
        bail!("two inputs are named {:?}; their outputs would overwrite each other", w[0]);
    }
    Ok(files)
}

/// The file name without its extension, which names an image's outputs.
pub fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(|| "image".into(), |s| s.to_string_lossy().to_string())
}
