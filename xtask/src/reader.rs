//! `cargo xtask reader`: the digit reader's crops and training, into a model folder
//! (`experiments::reader`).

use std::path::PathBuf;

/// Flags of `reader`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model folder (a crop-frame model); the reader is written into it
    /// (`reader.safetensors`).
    #[arg(long)]
    pub model: PathBuf,
    /// A crop dataset (`gen-data --dataset pen`, 40 px crops with digit labels).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Passes over the training crops.
    #[arg(long, default_value_t = 8)]
    pub epochs: usize,
    /// Seed of the weights and the order.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also learn from the digits of number photos (`synth::numbers`) by the training writers
    /// of this folder of pen recordings, cut as `predict` cuts a number's digits (with their
    /// neighbours' ink at the crop's sides).
    #[arg(long, num_args = 0..=1, default_missing_value = experiments::pen::DEFAULT_DIR)]
    pub numbers: Option<PathBuf>,
    /// With --numbers: photos drawn.
    #[arg(long, default_value_t = 1500)]
    pub photos: usize,
    /// Bend each training crop afresh every epoch by an elastic warp moving the corners of a
    /// 4 × 4 lattice up to this many pixels (`synth::warp::Warp`, 4 its default); 0, the
    /// shipped reader's recipe, reads them as they are (docs/nets.md "Every digit").
    #[arg(long, default_value_t = 0.0)]
    pub warp: f64,
    /// Where reader.{json,md} go (`reader_member_K.{json,md}` with --member).
    #[arg(long, default_value = "docs/results")]
    pub results: PathBuf,
    /// Train the folder's K-th further reader (`reader-member-K.safetensors`; K from 1, the ones
    /// before it there already): an ensemble whose probabilities are averaged. Give it another
    /// --seed.
    #[arg(long)]
    pub member: Option<usize>,
    /// Also learn from the real MNIST training digits (`data/mnist-train/`, 2,000, not the
    /// check's), each drawn this many times in a row of three on a lit sheet (JPEG) and cut as
    /// `predict` cuts a number's digits; 0: none.
    #[arg(long, default_value_t = 0)]
    pub mnist: usize,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    experiments::reader::run(&experiments::reader::Options {
        model: args.model.clone(),
        dataset: args.dataset.clone(),
        epochs: args.epochs,
        seed: args.seed,
        numbers: args.numbers.clone(),
        photos: args.photos,
        warp: (args.warp > 0.0).then_some(synth::warp::Warp { amplitude_px: args.warp, ..synth::warp::Warp::default() }),
        results: args.results.clone(),
        member: args.member,
        mnist_renders: args.mnist,
    })
}
