//! `cargo xtask verifier`: the digit verifier's scenes, labels and training, into a model
//! folder (`experiments::verifier`).

use std::path::PathBuf;

use experiments::verifier::MAX_SCENES;

/// Flags of `verifier`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model folder (a crop-frame model); the verifier is written into it
    /// (`verifier.safetensors`).
    #[arg(long, default_value = "models/vimednet-pen")]
    pub model: PathBuf,
    /// Generated scenes (a tenth held out).
    #[arg(long, default_value_t = 6000)]
    pub scenes: usize,
    /// The digits it accepts (those the model traces), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = experiments::real::DIGITS)]
    pub digits: Vec<u8>,
    /// `handwriting` crops per digit added as digits (the crops the model was trained on).
    #[arg(long, default_value_t = 1000)]
    pub crops_per_digit: usize,
    /// Training epochs.
    #[arg(long, default_value_t = 12)]
    pub epochs: usize,
    /// Seed of the scenes and of the training.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also learn from number photos by the training writers of this folder of pen recordings
    /// (default ../shared/pen-dev): every candidate `predict` reads there.
    #[arg(long, num_args = 0..=1, default_missing_value = experiments::pen::DEFAULT_DIR)]
    pub numbers: Option<PathBuf>,
    /// With --numbers: photos drawn (a tenth held out).
    #[arg(long, default_value_t = 600)]
    pub photos: usize,
    /// Also learn from the single-digit search's windows in every scene, read with the model
    /// folder's present verifier (the windows it wrongly accepts on a photo's texture are
    /// clutter the locator's candidates never showed it).
    #[arg(long)]
    pub mine_windows: bool,
    /// Where the figures go.
    #[arg(long, default_value = "docs/results")]
    pub results: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(!args.digits.is_empty() && args.digits.iter().all(|&d| d <= 9), "--digits: give digits 0 to 9, not {:?}", args.digits);
    anyhow::ensure!((10..=MAX_SCENES).contains(&args.scenes), "--scenes {}: give 10 to {MAX_SCENES}", args.scenes);
    experiments::verifier::run(&experiments::verifier::Options {
        model: args.model.clone(),
        scenes: args.scenes,
        digits: args.digits.clone(),
        crops_per_digit: args.crops_per_digit,
        epochs: args.epochs,
        seed: args.seed,
        numbers: args.numbers.clone(),
        photos: args.photos,
        windows: if args.mine_windows { experiments::verifier::Windows::Mined } else { experiments::verifier::Windows::Off },
        results: args.results.clone(),
    })
}
