//! `cargo xtask gen-data`: generate the paper's datasets with `synth`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use synth::{BackgroundSource, Composite, DatasetKind, GenOptions};

/// Flags of `gen-data` (declared in main.rs).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// smnist, smnist-ts, smnist-bg, smnist-ts-bg, gray-bg, all (those five), or handwriting (beyond the paper: the crops `predict` cuts from photos).
    #[arg(long, default_value = "smnist")]
    pub dataset: String,
    /// Samples per digit.
    #[arg(long, default_value_t = 5000)]
    pub per_digit: usize,
    /// Comma-separated digits.
    #[arg(long, default_value = "0,6,8,9")]
    pub digits: String,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (default datasets/NAME; with --dataset all, a folder holding one per kind).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Side of background images (default 80; background datasets only).
    #[arg(long)]
    pub image_size: Option<usize>,
    /// Extra test-image sizes, comma-separated (e.g. 60,80,120,200,360,680).
    #[arg(long, default_value = "")]
    pub sizes: String,
    /// Folder of PNG/JPEG photos to crop backgrounds from (default: procedural clutter).
    #[arg(long)]
    pub backgrounds: Option<PathBuf>,
    /// How the digit goes onto a background: patch (the whole 40×40 digit image, opaquely,
    /// as the paper pastes s-MNIST images) or strokes (only the strokes blended in; the
    /// patch-coordinate targets are then not observable from the image).
    #[arg(long, default_value = "patch")]
    pub composite: String,
    /// Replace existing dataset folders.
    #[arg(long)]
    pub force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

fn parse_list<T: std::str::FromStr>(text: &str, what: &str) -> anyhow::Result<Vec<T>> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<T>().map_err(|_| anyhow::anyhow!("--{what}: {s:?} is not a valid number")))
        .collect()
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    // Everything is checked before anything is generated or written.
    let kinds: Vec<DatasetKind> = match args.dataset.as_str() {
        "all" => DatasetKind::ALL.to_vec(),
        name => vec![
            DatasetKind::from_name(name)
                .with_context(|| format!("--dataset: unknown dataset {name:?} (smnist, smnist-ts, smnist-bg, smnist-ts-bg, gray-bg, all)"))?,
        ],
    };
    // Ranges, duplicates and sizes are `synth::check_options`'s, below.
    let digits: Vec<u8> = parse_list(&args.digits, "digits")?;
    let sizes: Vec<usize> = parse_list(&args.sizes, "sizes")?;
    // Flags that would do nothing are refused rather than ignored.
    if !kinds.iter().any(|k| k.background()) {
        if !sizes.is_empty() {
            bail!("--sizes: {} has no background, so its images are always 40×40; use smnist-bg, smnist-ts-bg or gray-bg", args.dataset);
        }
        if args.image_size.is_some() {
            bail!("--image-size: {} has no background, so its images are always 40×40; use smnist-bg, smnist-ts-bg or gray-bg", args.dataset);
        }
        if args.composite != "patch" {
            bail!("--composite: {} has no background to composite onto", args.dataset);
        }
    }
    let composite = Composite::from_name(&args.composite).with_context(|| format!("--composite: unknown value {:?} (patch, strokes)", args.composite))?;
    let backgrounds = match &args.backgrounds {
        Some(dir) => BackgroundSource::Photos(synth::load_photos(dir)?),
        None => BackgroundSource::default(),
    };
    let root = args.out.clone();
    let folder = |kind: DatasetKind| match (&root, kinds.len()) {
        (Some(out), 1) => out.clone(),
        (Some(out), _) => out.join(kind.name()),
        (None, _) => PathBuf::from("datasets").join(kind.name()),
    };
    let jobs: Vec<(DatasetKind, GenOptions)> = kinds
        .iter()
        .map(|&kind| {
            let opts = GenOptions {
                per_digit: args.per_digit,
                digits: digits.clone(),
                seed: args.seed,
                image_size: args.image_size.unwrap_or(80),
                sizes: if kind.background() { sizes.clone() } else { Vec::new() },
                backgrounds: backgrounds.clone(),
                composite,
                ..GenOptions::new(kind)
            };
            (kind, opts)
        })
        .collect();
    for (_, opts) in &jobs {
        synth::check_options(opts)?;
    }
    crate::set_threads(args.threads)?;
    let _locks: Vec<crate::fsutil::DirLock> = kinds.iter().map(|&k| crate::fsutil::DirLock::acquire(&folder(k))).collect::<anyhow::Result<_>>()?;
    for &kind in &kinds {
        if folder(kind).exists() && !args.force {
            bail!("{} already exists (pass --force to replace it)", folder(kind).display());
        }
    }
    for (kind, opts) in jobs {
        let n = (args.per_digit * digits.len()) as u64;
        let bar = ProgressBar::new(n).with_style(
            ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} samples, {per_sec}, eta {eta}").expect("valid template").progress_chars("=> "),
        );
        bar.set_message(kind.name());
        let start = Instant::now();
        let dataset = synth::generate(&opts, &|done| bar.set_position(done))?;
        let generated = start.elapsed().as_secs_f64();
        bar.finish_and_clear();
        let out = folder(kind);
        dataset.write(&out, args.force)?;
        let total = start.elapsed().as_secs_f64();
        println!(
            "wrote {} ({} samples) in {total:.2} s: generated in {generated:.2} s ({:.0} samples/s), written in {:.2} s",
            out.display(),
            n,
            n as f64 / generated,
            total - generated
        );
    }
    Ok(())
}
