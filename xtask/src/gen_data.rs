//! `cargo xtask gen-data`: generate the paper's datasets with `synth`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::bail;
use indicatif::{ProgressBar, ProgressStyle};
use synth::{BackgroundSource, Composite, DatasetKind, GenOptions};

use crate::flags::{CompositeArg, Dataset};

/// Flags of `gen-data` (declared in main.rs).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which dataset.
    #[arg(long, value_enum, default_value_t = Dataset::Smnist)]
    pub dataset: Dataset,
    /// Samples per digit.
    #[arg(long, default_value_t = 5000)]
    pub per_digit: usize,
    /// Comma-separated digits.
    #[arg(long, value_delimiter = ',', default_value = "0,6,8,9")]
    pub digits: Vec<u8>,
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
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<usize>,
    /// Folder of PNG/JPEG photos to crop backgrounds from (default: procedural clutter).
    #[arg(long)]
    pub backgrounds: Option<PathBuf>,
    /// How the digit goes onto a background.
    #[arg(long, value_enum, default_value_t = CompositeArg::Patch)]
    pub composite: CompositeArg,
    /// Replace existing dataset folders.
    #[arg(long)]
    pub force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The folder of tablet recordings that `--dataset pen` reads (not part of the repository).
    #[arg(long, default_value = experiments::pen::DEFAULT_DIR)]
    pub pen_dir: PathBuf,
    /// `--dataset pen`: renders of each training writer's instance (validation and test
    /// writers get 4).
    #[arg(long, default_value_t = 24)]
    pub renders: usize,
    /// `--dataset pen`: share of training renders drawn from a blend of two training writers'
    /// instances written alike (`synth::pen::blend`; 0: none).
    #[arg(long, default_value_t = 0.0)]
    pub blend: f64,
    /// `--dataset pen`: share of renders whose scene goes through a JPEG round trip before the
    /// crop (quality 60–95, `synth::pen::JPEG_QUALITY`; 0: none).
    #[arg(long, default_value_t = 0.0)]
    pub jpeg: f64,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.dataset == Dataset::Pen {
        return run_pen(args);
    }
    // Everything is checked before anything is generated or written.
    let kinds = args.dataset.kinds();
    // Ranges, duplicates and sizes are `synth::check_options`'s, below.
    let (digits, sizes) = (args.digits.clone(), args.sizes.clone());
    let named = kinds.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ");
    // Flags that would do nothing are refused rather than ignored.
    if !kinds.iter().any(|k| k.background()) {
        if !sizes.is_empty() {
            bail!("--sizes: {named} has no background, so its images are always 40×40; use smnist-bg, smnist-ts-bg or gray-bg");
        }
        if args.image_size.is_some() {
            bail!("--image-size: {named} has no background, so its images are always 40×40; use smnist-bg, smnist-ts-bg or gray-bg");
        }
        if args.composite != CompositeArg::Patch {
            bail!("--composite: {named} has no background to composite onto");
        }
    }
    let composite = Composite::from(args.composite);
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
        synth::check_options(opts).map_err(on_flags)?;
    }
    crate::set_threads(args.threads)?;
    let _locks: Vec<experiments::fsutil::DirLock> = kinds.iter().map(|&k| experiments::fsutil::DirLock::acquire(&folder(k))).collect::<anyhow::Result<_>>()?;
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
        write(&dataset, &out, args.force)?;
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

/// `--dataset pen`: real digits from the recordings in `--pen-dir`.
fn run_pen(args: &Args) -> anyhow::Result<()> {
    let recordings = experiments::pen::read(&args.pen_dir)?;
    let blend = synth::pen::BlendOptions { fraction: args.blend, ..Default::default() };
    let opts =
        synth::pen::PenGenOptions { renders_train: args.renders, digits: args.digits.clone(), seed: args.seed, blend, jpeg: args.jpeg, ..Default::default() };
    crate::set_threads(args.threads)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("datasets/pen"));
    let _lock = experiments::fsutil::DirLock::acquire(&out)?;
    if out.exists() && !args.force {
        bail!("{} already exists (pass --force to replace it)", out.display());
    }
    let start = Instant::now();
    let dataset = synth::pen::generate(&recordings, &opts, &|_| {})?;
    write(&dataset, &out, args.force)?;
    let pen = dataset.manifest.pen.as_ref().expect("a pen dataset names its writers");
    // How many smooth pieces the samples have, per digit: a segmented head needs as many slots
    // as the largest count (train --segments).
    let offsets = dataset.i64(synth::Array::SegmentOffsets)?;
    let digit = dataset.u8(synth::Array::Digit)?;
    let mut counts = std::collections::BTreeMap::<u8, std::collections::BTreeMap<i64, usize>>::new();
    for (i, d) in digit.iter().enumerate() {
        *counts.entry(*d).or_default().entry(offsets[i + 1] - offsets[i]).or_default() += 1;
    }
    for (d, c) in &counts {
        println!("digit {d}: pieces (count: samples) {c:?}");
    }
    println!(
        "wrote {} ({} samples of {:?} instances, writers train {:?}, validation {:?}, test {:?}) in {:.1} s",
        out.display(),
        dataset.len(),
        pen.instances,
        pen.writers.train,
        pen.writers.validation,
        pen.writers.test,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Writes `dataset` to `out`: an existing dataset folder is replaced only with --force.
fn write(dataset: &synth::Dataset, out: &std::path::Path, force: bool) -> anyhow::Result<()> {
    match dataset.write(out, if force { synth::IfExists::Replace } else { synth::IfExists::Refuse }) {
        Err(synth::Error::Exists(dir)) => anyhow::bail!("{} already exists (pass --force to replace it)", dir.display()),
        written => Ok(written?),
    }
}

/// `synth`'s option errors name its `GenOptions` fields; here they name the flags.
fn on_flags(e: synth::Error) -> anyhow::Error {
    const FLAGS: [(&str, &str); 5] =
        [("per_digit ", "--per-digit "), ("digits ", "--digits "), ("sizes ", "--sizes "), ("image_size ", "--image-size "), ("seed ", "--seed ")];
    match e {
        synth::Error::Options(m) => {
            let m = FLAGS.iter().find_map(|(field, flag)| m.strip_prefix(field).map(|rest| format!("{flag}{rest}"))).unwrap_or(m);
            anyhow::anyhow!("invalid option: {m}")
        }
        e => e.into(),
    }
}
