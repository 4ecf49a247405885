//! The project's experiments as a library: the paper's protocol and tables (`reproduce`),
//! the segmented head on all ten digits (`ten_digits`), evaluation of a run or model
//! (`eval`, with the pipeline, real-handwriting, scene, pen and number checks), the digit
//! verifier's and reader's data and training, and shipping a run as a model folder.
//!
//! This is the application layer: it runs whole experiments, prints their progress and
//! writes their results files, like a binary, so its runners return `anyhow::Result`.
//! Front ends (`cargo xtask`) parse their flags into the option structs here and call it.
//!
//! ```
//! use experiments::reproduce::{Options, selected};
//!
//! // The rows a quick reproduction of both tables trains (`reproduce::run` trains them).
//! let rows = selected(&Options::default());
//! assert!(rows.iter().any(|r| r.table == 1) && rows.iter().any(|r| r.table == 2));
//! ```

#![deny(missing_docs)]

pub mod bench;
pub mod eval;
pub mod fsutil;
pub mod numbers;
pub mod pen;
pub mod pipeline;
pub mod reader;
pub mod real;
pub mod reproduce;
pub mod scenes;
pub mod ship;
pub mod ten_digits;
pub mod verifier;

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Mixed into the training seed for the fresh samples' seed, so that they never repeat the
/// dataset's own samples (generated from small seeds such as 1).
pub const FRESH_SEED: u64 = 0x5EED_F4E5_0000_0000;

/// The machine a result was measured on, as the results files record it: cores and CPU model.
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores} cores, {model}, no GPU")
}

/// The shipped model used where no model folder is given (`im2path::DEFAULT_MODEL`).
pub fn default_model_dir() -> PathBuf {
    im2path::default_model_dir()
}

/// Loads the model in `dir` (a model or run folder), or the shipped one without a folder;
/// errors say which was meant (the tests' way to the shipped models).
pub fn load_model(dir: Option<&Path>) -> anyhow::Result<(PathBuf, nets::Model)> {
    let path = dir.map_or_else(default_model_dir, Path::to_path_buf);
    let model = nets::Model::load(&path, nets::Checkpoint::Best, &candle_core::Device::Cpu).with_context(|| {
        if dir.is_none() {
            format!("loading the shipped model {} (or give --model DIR)", path.display())
        } else {
            format!("loading the model {}", path.display())
        }
    })?;
    Ok((path, model))
}

/// DTW cost / (n + m) of two paths, px (rows are points).
pub fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> anyhow::Result<f64> {
    let (fa, fb) = (dmp::path::flat_rows(a), dmp::path::flat_rows(b));
    let r = metrics::dtw(metrics::Points::new(&fa, a.ncols())?, metrics::Points::new(&fb, b.ncols())?, &Default::default())?;
    Ok(r.px())
}

/// Which part of a real check is measured: its writers (pen, numbers), or its MNIST examples,
/// photos and seed (real), or its scene seeds (scenes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The tuning part: every decision is made here.
    Tuning,
    /// The report part: only reported.
    Report,
}

/// Where a network runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Device {
    /// The CPU (built and tested).
    Cpu,
    /// CUDA device 0 (needs building nets with its `cuda` feature).
    Cuda,
}

impl Device {
    /// The candle device for training. CUDA is refused: there max pooling falls back to
    /// candle's `max_pool2d`, whose backward scales gradients by 1/4 (VIMEDNet's three pools
    /// would get gradients up to 64× too small), and our kernels are CPU-only.
    pub fn open_for_training(self) -> anyhow::Result<candle_core::Device> {
        if self == Device::Cuda {
            anyhow::bail!(
                "CUDA is refused for training: candle's max-pool backward on CUDA scales gradients by 1/4, and the fixed kernels run on the CPU only"
            );
        }
        self.open()
    }

    /// The candle device (inference only needs the forward pass, which is correct everywhere).
    pub fn open(self) -> anyhow::Result<candle_core::Device> {
        match self {
            Device::Cpu => Ok(candle_core::Device::Cpu),
            Device::Cuda => Ok(candle_core::Device::new_cuda(0).context("CUDA device 0 (build with `--features nets/cuda`)")?),
        }
    }
}

/// A dataset split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// 70 %.
    Train,
    /// 15 %.
    Validation,
    /// 15 %.
    Test,
}

impl Split {
    /// The lowercase name, as in report file names.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
        }
    }
}
