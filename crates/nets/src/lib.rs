//! Image-to-motion networks: IMEDNet, CIMEDNet and VIMEDNet with DMP or AL-DMP heads
//! (paper sections III–IV), their losses, training and evaluation.
//!
//! This crate owns the layer tables (`layers.rs`, the one place the sizes live), the candle
//! models (`model.rs`), CPU kernels as candle `CustomOp`s (`conv.rs`: convolution by
//! per-sample im2col + GEMM, one-pass 2×2 max pooling; `linear.rs`: fully connected
//! layers; both multiply through faer in `matmul.rs`; `activation.rs`: vectorized tanh; `cpu.rs`:
//! what the kernels share), output standardization and the losses as
//! batched tensors (`loss.rs`: eq 24, and eq 25 as `Φ·p` with Φ from `dmp`), Adam with checkpointable state
//! (`optim.rs`), the training step without candle's autograd (`tape.rs`: activations in reused
//! buffers, the table walked backwards through the same kernels), checkpoints (`checkpoint.rs`),
//! the training loop with early stopping and
//! exact resume (`train.rs`), evaluation by DTW (`eval.rs`), and tracing one image into a
//! path in its own pixels (`trace.rs`: `locate` finds and crops the digit for models trained
//! on `handwriting` crops; `refine.rs` then snaps the path onto the crop's ink and refits it).
//!
//! It does not own DMP math (`dmp`), the dataset format (`synth`), the metric (`metrics`),
//! plots or the command line (`xtask`). Everything runs on candle's CPU device; the `cuda`
//! feature switches candle's CUDA backend on (the custom kernels are CPU-only; other
//! devices use candle's own ops).
//!
//! ```
//! use candle_core::{Device, Tensor};
//! use nets::{Arch, Net, NetConfig};
//!
//! // VIMEDNet with an AL-DMP head, trained on 80×80 images, applied to a 120×120 one.
//! let cfg = NetConfig { arch: Arch::Vimednet, head: dmp::Kind::ArcLength, input: 80, n_basis: 25, dim: 2, segments: 1, code_width: None };
//! let net = Net::new(cfg, 1, &Device::Cpu)?;
//! // `infer` for inference (no gradient), `forward` where a gradient flows back.
//! let out = net.infer(&Tensor::zeros((1, 1, 120, 120), candle_core::DType::F32, &Device::Cpu)?)?;
//! assert_eq!(out.dims(), &[1, 56]); // standardized y0, y0', g, w (dmp::Layout)
//! # Ok::<(), nets::Error>(())
//! ```
#![deny(missing_docs)]

mod activation;
mod checkpoint;
mod classifier;
mod conv;
mod cpu;
mod data;
mod ensemble;
mod eval;
mod every;
mod forward;
mod head;
mod layers;
mod linear;
mod loss;
mod matmul;
mod model;
mod optim;
mod read;
mod refine;
mod tape;
mod trace;
mod train;
mod verify;

pub use activation::tanh;
pub use classifier::Crops;
pub use conv::{Conv2d, conv2d, global_max_pool, max_pool2};
pub use data::{Data, SegmentTargets, sized_images};
pub use ensemble::{AGREE_PX, Combine, INK_MARGIN};
pub use eval::{Checkpoint, Member, Model, Report, SampleError, evaluate, member_file, predict_for, score};
pub use every::{Every, EveryDigit, EveryOptions, LONE_LOGIT, candidate_at, cut_by_frame, every_candidates, overlap, read_label, trace_every};
pub use head::{Head, PEN_LIFT_GAP};
pub use layers::{Arch, Layer, parameter_count, reader_table, table, verifier_table};
pub use linear::Linear;
pub use loss::{PathLoss, Standardizer, parameter_loss};
pub use matmul::gemm_rate;
pub use model::{Net, NetConfig};
pub use optim::{Adam, AdamConfig};
pub use read::{Label, Labelled, READER_FILE, Reader, ReaderDoc, ReaderScores, ReaderTraining, reader_member_file};
pub use refine::{CLOSED_WIDTHS, Ends, PEN_END_REACH, SNAP_FIT_PX, SnapOptions, snap, snap_params, stroke_width};
pub use tape::Tape;
pub use trace::{
    Candidate, Frame, Ink, LOW_AGREEMENT, MAX_PIXELS, Polarity, Reframe, Scored, TraceOptions, Traced, candidates, choose, refine_window, score_candidates,
    search_windows, trace,
};
pub use train::{EpochLog, Event, FreshData, LossKind, LrSchedule, RunMeta, Start, Summary, TrainConfig, dataset_hash, train};
pub use verify::{Examples, VERIFIER_FILE, Verifier, VerifierDoc, VerifierScores, VerifierTraining};

use std::path::PathBuf;

/// What can go wrong in the networks.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A tensor operation failed.
    #[error("tensor error: {0}")]
    Candle(#[from] candle_core::Error),
    /// Inconsistent settings (network, dataset, loss).
    #[error("{0}")]
    Config(String),
    /// An input of the wrong shape.
    #[error("bad input: {0}")]
    Input(String),
    /// An image smaller than the network's receptive field.
    #[error("{arch} needs inputs of at least {min}×{min} pixels, got {width}×{height}")]
    InputTooSmall {
        /// The architecture.
        arch: &'static str,
        /// The input's width.
        width: usize,
        /// The input's height.
        height: usize,
        /// The smallest it accepts.
        min: usize,
    },
    /// No digit could be found in an image.
    #[error(transparent)]
    Locate(#[from] locate::Error),
    /// A new run was asked for in a folder that holds one.
    #[error("{} already holds a run: resume it, or choose another folder", .0.display())]
    RunExists(PathBuf),
    /// A checkpoint is missing, truncated or for another network.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Training diverged.
    #[error("{0}")]
    NonFinite(String),
    /// The dataset lacks what is asked of it.
    #[error("dataset: {0}")]
    Data(String),
    /// Writing a file failed.
    #[error(transparent)]
    File(#[from] files::Error),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A dataset array is missing.
    #[error(transparent)]
    Synth(#[from] synth::Error),
    /// DMP integration failed.
    #[error(transparent)]
    Dmp(#[from] dmp::Error),
    /// DTW failed.
    #[error(transparent)]
    Metrics(#[from] metrics::Error),
}
