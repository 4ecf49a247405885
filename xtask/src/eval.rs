//! `cargo xtask eval`: DTW of a trained run on a dataset split (and at extra image sizes),
//! or one of the checks of a model that finds the digit itself: real handwriting, scenes,
//! writers' pen recordings, photos of numbers (`experiments::eval`).

use std::path::PathBuf;

use experiments::Part;
use experiments::eval::Options;

use crate::flags::{Device, Split};

/// Flags of `eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run folder (from train) or model folder (models/…); with --real, default: the shipped
    /// models/vimednet-pen.
    #[arg(long, visible_alias = "model", required_unless_present_any = ["real", "scenes", "pen", "numbers"])]
    pub run: Option<PathBuf>,
    /// Dataset folder.
    #[arg(long, required_unless_present_any = ["real", "scenes", "pen", "numbers"])]
    pub dataset: Option<PathBuf>,
    /// Measure on real handwriting instead (MNIST digits on real photos, built from data/ in
    /// the repository; path-to-ink precision and coverage) and write
    /// docs/results/real_handwriting.{json,md,png}.
    #[arg(long, conflicts_with_all = ["dataset", "sizes", "scenes"])]
    pub real: bool,
    /// Measure on generated scenes with a known answer instead (the digit at a random place
    /// and size; DTW, locator error) and write docs/results/scenes.{json,md} (scenes_tuning.*
    /// with --part tuning).
    #[arg(long, conflicts_with_all = ["dataset", "sizes"])]
    pub scenes: bool,
    /// Measure the motion on real writers instead: their tablet recordings in DIR (default
    /// ../shared/pen-dev; not part of the repository), drawn in two renderings and traced as
    /// `predict` traces them, against the writer's own pen path (DTW, shape, start, strokes);
    /// writes docs/results/pen.{json,md,png} (pen_tuning.* with --part tuning).
    #[arg(long, num_args = 0..=1, default_missing_value = experiments::pen::DEFAULT_DIR, conflicts_with_all = ["dataset", "sizes", "real", "scenes"])]
    pub pen: Option<PathBuf>,
    /// Photos of numbers (2–6 digits by one held-out writer of this folder of pen recordings,
    /// default ../shared/pen-dev, on a sheet in a cluttered 480×320 photo), read as `predict`
    /// reads them; writes docs/results/numbers.{json,md,png} (numbers_tuning.* with --part tuning).
    #[arg(long, num_args = 0..=1, default_missing_value = experiments::pen::DEFAULT_DIR, conflicts_with_all = ["dataset", "sizes", "real", "scenes", "pen"])]
    pub numbers: Option<PathBuf>,
    /// With --numbers: how many photos (the first of the part's fixed sequence, so a larger
    /// count holds the smaller one's photos).
    #[arg(long, default_value_t = experiments::numbers::PHOTOS as u64, requires = "numbers", value_parser = clap::value_parser!(u64).range(1..=999))]
    pub photos: u64,
    /// With --pen, --numbers, --real or --scenes: the part measured (writers; for --real, MNIST
    /// examples, photos and seed; for --scenes, seeds), the tuning part (every decision is made on it) or the report part
    /// (nothing is decided on it; real_handwriting_tuning.* for the tuning part).
    #[arg(long, value_enum, default_value_t = PenPart::Report)]
    pub part: PenPart,
    /// With --pen: more model folders measured beside --run, as baselines.
    #[arg(long)]
    pub baseline: Vec<PathBuf>,
    /// With --real: the digits to measure, comma-separated (the check has 50 of each of 0–9;
    /// the images of a digit depend on which digits are listed before it).
    #[arg(long, value_delimiter = ',', default_values_t = experiments::real::DIGITS)]
    pub digits: Vec<u8>,
    /// With --real, --scenes or a model that finds the digit itself: keep the network's own
    /// paths, not snapped onto the ink (what `predict --no-snap` does).
    #[arg(long)]
    pub no_snap: bool,
    /// Where --real, --scenes and a model that finds the digit itself (on --dataset's test
    /// split: table2_pipeline.{json,md}) write their results.
    #[arg(long, default_value = "docs/results")]
    pub results: PathBuf,
    /// Which split.
    #[arg(long, value_enum, default_value_t = Split::Test)]
    pub split: Split,
    /// Extra image sizes of the test split to evaluate, comma-separated (needs a dataset
    /// generated with the same --sizes).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<usize>,
    /// Use the last checkpoint instead of the best.
    #[arg(long)]
    pub last: bool,
    /// More runs of the same head, DMP constants and input size: the networks' raw outputs
    /// are averaged with --run's and the mean is scored (an ensemble); reports are named
    /// `…_ensemble_K`.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["real", "scenes"])]
    pub ensemble: Vec<PathBuf>,
    /// With --pen, --numbers or --real: how an ensemble model's networks are joined: every
    /// network's raw outputs averaged (mean), the mean unless one network's own path agrees
    /// with the crop's ink better (best-on-ink, the default), or only the largest group of
    /// networks that read the digit alike (majority).
    #[arg(long, value_enum)]
    pub combine: Option<CombineKind>,
    /// With --combine majority: the largest DTW between two networks' paths read alike,
    /// network pixels (the crop's 40 px grid) [default: nets::AGREE_PX, 2].
    #[arg(long, requires = "combine")]
    pub agree_px: Option<f64>,
    /// With --combine best-on-ink: the least gain in agreement with the ink (0–1) for one
    /// network's own path to replace the mean's [default: nets::INK_MARGIN, 0.02].
    #[arg(long, requires = "combine")]
    pub ink_margin: Option<f64>,
    /// cpu or cuda.
    #[arg(long, value_enum, default_value_t = Device::Cpu)]
    pub device: Device,
}

/// `eval --combine`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CombineKind {
    /// The mean of every network's raw outputs.
    Mean,
    /// The largest group of networks that agree, averaged.
    Majority,
    /// The mean, or one network's own output where its path follows the crop's ink better.
    BestOnInk,
}

/// `eval --part`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PenPart {
    /// The validation writers: decisions are made here.
    Tuning,
    /// The test writers: only reported.
    Report,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.real {
        anyhow::ensure!(!args.digits.is_empty() && args.digits.iter().all(|&d| d <= 9), "--digits: give digits 0 to 9, not {:?}", args.digits);
    }
    experiments::eval::run(&Options {
        run: args.run.clone(),
        dataset: args.dataset.clone(),
        real: args.real,
        scenes: args.scenes,
        pen: args.pen.clone(),
        numbers: args.numbers.clone(),
        photos: args.photos as usize,
        part: match args.part {
            PenPart::Tuning => Part::Tuning,
            PenPart::Report => Part::Report,
        },
        baseline: args.baseline.clone(),
        digits: args.digits.clone(),
        no_snap: args.no_snap,
        results: args.results.clone(),
        split: args.split.into(),
        sizes: args.sizes.clone(),
        last: args.last,
        ensemble: args.ensemble.clone(),
        combine: args.combine.map(|k| match k {
            CombineKind::Mean => nets::Combine::Mean,
            CombineKind::Majority => nets::Combine::Majority { agree_px: args.agree_px.unwrap_or(nets::AGREE_PX) },
            CombineKind::BestOnInk => nets::Combine::BestOnInk { margin: args.ink_margin.unwrap_or(nets::INK_MARGIN) },
        }),
        device: args.device.into(),
    })
}
