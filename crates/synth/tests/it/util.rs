//! Helpers shared by the integration tests.

use dmp::path;
use synth::{DatasetKind, GenOptions};

pub fn opts(kind: DatasetKind, per_digit: usize, digits: &[u8]) -> GenOptions {
    GenOptions { per_digit, digits: digits.to_vec(), seed: 7, ..GenOptions::new(kind) }
}

/// A new, empty scratch folder, removed when dropped (also when the test fails), so that no
/// run leaves files behind in the temporary folder.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("im2path-synth-{name}-")).tempdir().unwrap()
}

pub fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> f64 {
    let (fa, fb) = (path::flat_rows(a), path::flat_rows(b));
    metrics::dtw(metrics::Points::new(&fa, 2).unwrap(), metrics::Points::new(&fb, 2).unwrap(), &Default::default()).unwrap().px()
}

pub const ALL_DIGITS: [u8; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9];
