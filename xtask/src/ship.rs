//! `cargo xtask ship`: a trained run turned into a model folder (`experiments::ship`).

use std::path::PathBuf;

/// Flags of `ship`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run folder (from train).
    #[arg(long)]
    pub run: PathBuf,
    /// The dataset it was trained on (its test split is measured).
    #[arg(long)]
    pub dataset: PathBuf,
    /// The model folder to write.
    #[arg(long, default_value = concat!("models/", "vimednet-pen"))]
    pub out: PathBuf,
    /// More runs of the same head, input and data (other seeds), shipped beside the first as
    /// an ensemble whose raw outputs are averaged; repeatable.
    #[arg(long)]
    pub member: Vec<PathBuf>,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    experiments::ship::run(&experiments::ship::Options {
        run: args.run.clone(),
        dataset: args.dataset.clone(),
        out: args.out.clone(),
        members: args.member.clone(),
    })
}
