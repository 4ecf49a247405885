//! Helpers shared by the integration tests.

use dmp::path;
use std::path::PathBuf;
use synth::{DatasetKind, GenOptions};

pub fn opts(kind: DatasetKind, per_digit: usize, digits: &[u8]) -> GenOptions {
    GenOptions { per_digit, digits: digits.to_vec(), seed: 7, ..GenOptions::new(kind) }
}

/// A scratch folder of this test process, emptied when made and removed when dropped (also
/// when the test fails), so that no run leaves files behind in the temporary folder.
pub struct Scratch(std::path::PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::PathBuf;
    fn deref(&self) -> &std::path::PathBuf {
        &self.0
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn temp_dir(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("im2path-synth-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

pub fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> f64 {
    let (fa, fb) = (path::flat_rows(a), path::flat_rows(b));
    metrics::dtw(metrics::Points::new(&fa, 2).unwrap(), metrics::Points::new(&fb, 2).unwrap(), &Default::default()).unwrap().px()
}

pub const ALL_DIGITS: [u8; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9];
