//! Helpers shared by the integration tests.

use candle_core::{Device, Tensor};
use dmp::Kind;
use nets::{Arch, NetConfig};

pub fn cpu() -> Device {
    Device::Cpu
}

/// A new, empty scratch folder, removed when dropped (also when the test fails), so that no
/// run leaves files behind in the temporary folder.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("im2path-nets-{name}-")).tempdir().unwrap()
}

pub fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap()
}

/// Uniform values in `[lo, hi)` from a fixed seed, so every run tests the same numbers.
pub fn noise<S: Into<candle_core::Shape>>(shape: S, lo: f32, hi: f32, seed: u64) -> Result<Tensor, candle_core::Error> {
    use rand::{RngExt, SeedableRng};
    let shape = shape.into();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..shape.elem_count()).map(|_| lo + (hi - lo) * rng.random::<f32>()).collect();
    Tensor::from_vec(v, shape, &Device::Cpu)
}

pub fn net(arch: Arch, head: Kind, input: usize) -> NetConfig {
    NetConfig { arch, head, input, n_basis: 25, dim: 2, segments: 1, code_width: None }
}
