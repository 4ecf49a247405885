//! `cargo xtask ten-digits`: the segmented head against one AL-DMP and one time DMP per digit
//! on all ten digits (`experiments::ten_digits`).

use std::path::PathBuf;

use experiments::ten_digits::{Data, Options, Scale};

/// Flags of `ten-digits`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// s-MNIST: quick 300 per digit, at most 150 epochs; medium 1000 per digit, at most 200;
    /// full the paper's 5000 per digit, at most 1000 epochs, patience 60. handwriting: quick 300
    /// per digit, 150 epochs; medium 3000 per digit, 150 epochs; full 3000 per digit, 300 epochs
    /// (the ten-digit shipped model's data and schedule).
    #[arg(long, value_enum, default_value_t = ScaleArg::Quick)]
    pub scale: ScaleArg,
    /// The data all three models learn from.
    #[arg(long, value_enum, default_value_t = DataArg::Smnist)]
    pub data: DataArg,
    /// The network of all three models.
    #[arg(long, value_enum, default_value_t = crate::flags::Net::Imednet)]
    pub net: crate::flags::Net,
    /// Where the run folders go (one per model, resumable).
    #[arg(long, default_value = "runs/ten-digits")]
    pub runs: PathBuf,
    /// Where the results files go.
    #[arg(long, default_value = "docs/results")]
    pub out: PathBuf,
}

/// `--scale`: how much data and training.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScaleArg {
    Quick,
    Medium,
    Full,
}

/// `--data`: the data the three models learn from, each with its own training recipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DataArg {
    /// s-MNIST patches of digits 0-9, the original Adam settings at a constant rate.
    Smnist,
    /// `handwriting` crops of digits 0-9 (wide shape jitter, thick blurred strokes; what the
    /// shipped models trace), the shipped ten-digit model's recipe: lr 1e-3, warm-up + cosine.
    Handwriting,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let scale = match args.scale {
        ScaleArg::Quick => Scale::Quick,
        ScaleArg::Medium => Scale::Medium,
        ScaleArg::Full => Scale::Full,
    };
    let data = match args.data {
        DataArg::Smnist => Data::Smnist,
        DataArg::Handwriting => Data::Handwriting,
    };
    experiments::ten_digits::run(&Options { scale, data, net: args.net.into(), runs: args.runs.clone(), out: args.out.clone() })
}
