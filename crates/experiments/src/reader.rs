//! `cargo xtask reader`: trains the digit reader (`nets::Reader`) of a crop-frame model on a
//! crop dataset's training split (for a `pen` dataset: its training writers), scores it on the
//! validation split (the tuning writers), and writes it into the model folder with
//! `docs/results/reader.{json,md}`. The test split (the report writers) is not read.

use std::path::{Path, PathBuf};

use anyhow::Context;
use nets::{Labelled, Reader, ReaderScores, ReaderTraining};
use serde::Serialize;
use synth::Array;

use crate::fsutil::write_atomic;

/// The settings of `reader` (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// The model folder (a crop-frame model); the reader is written into it
    /// (`reader.safetensors`).
    pub model: PathBuf,
    /// A crop dataset (`gen-data --dataset pen`, 40 px crops with digit labels).
    pub dataset: PathBuf,
    /// Passes over the training crops.
    pub epochs: usize,
    /// Seed of the weights and the order.
    pub seed: u64,
    /// Also learn from the digits of number photos (`synth::numbers`) by the training writers
    /// of this folder of pen recordings, cut as `predict` cuts a number's digits (with their
    /// neighbours' ink at the crop's sides).
    pub numbers: Option<PathBuf>,
    /// With --numbers: photos drawn.
    pub photos: usize,
    /// The warp of the training crops, if any (`nets::VerifierTraining::warp`).
    pub warp: Option<synth::warp::Warp>,
    /// Where reader.{json,md} go (`reader_member_K.{json,md}` for a member).
    pub results: PathBuf,
    /// Train the folder's `K`-th further reader of its ensemble (`nets::reader_member_file`)
    /// instead of its reader: another seed, the same recipe.
    pub member: Option<usize>,
}

#[derive(Serialize)]
struct Results {
    command: String,
    machine: String,
    dataset: String,
    train_crops: usize,
    training: ReaderTraining,
    validation: ReaderScores,
    seconds: f64,
}

/// The crops of `rows` with their digits.
fn labelled(images: &[u8], digits: &[u8], grid: usize, rows: &[usize]) -> anyhow::Result<Labelled> {
    let mut set = Labelled { grid, ..Labelled::default() };
    let g2 = grid * grid;
    for &r in rows {
        let image: Vec<f32> = images[r * g2..(r + 1) * g2].iter().map(|&v| v as f32 / 255.0).collect();
        set.push(&image, digits[r])?;
    }
    Ok(set)
}

/// Builds the reader's crops, trains it into the model folder and writes `reader.{json,md}`.
pub fn run(args: &Options) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    if let Some(k) = args.member {
        // The folder's members are read in turn from 1 up to the first missing one.
        anyhow::ensure!(k >= 1, "--member counts from 1 (the reader itself is the one without --member)");
        let before = if k == 1 { nets::READER_FILE.to_string() } else { nets::reader_member_file(k - 1) };
        anyhow::ensure!(args.model.join(&before).is_file(), "{}: no {before}; train it before member {k}", args.model.display());
    }
    let ds = synth::Dataset::read(&args.dataset).with_context(|| format!("reading {}", args.dataset.display()))?;
    let m = &ds.manifest;
    anyhow::ensure!(
        m.kind.crop_frame() && m.image_size == synth::PATCH,
        "{}: a reader learns from {}-px crops of a crop dataset (pen or handwriting), not {} of {} px",
        args.dataset.display(),
        synth::PATCH,
        m.kind.name(),
        m.image_size
    );
    let (images, digits) = (ds.u8(Array::Images)?, ds.u8(Array::Digit)?);
    let mut train = labelled(&images, &digits, synth::PATCH, &m.splits.train)?;
    if let Some(dir) = &args.numbers {
        let before = train.len();
        number_crops(dir, args.photos, &mut train)?;
        eprintln!("{} crops of digits in number photos by the training writers", train.len() - before);
    }
    let held = labelled(&images, &digits, synth::PATCH, &m.splits.validation)?;
    let _lock = crate::fsutil::DirLock::acquire(&args.model)?;
    let mut model =
        nets::Model::load(&args.model, nets::Checkpoint::Best, &candle_core::Device::Cpu).with_context(|| format!("loading {}", args.model.display()))?;
    let source = match &m.pen {
        Some(p) => format!("{} ({} training writers: {})", args.dataset.display(), p.writers.train.len(), p.writers.train.join(", ")),
        None => format!("{} ({} crops)", args.dataset.display(), m.kind.name()),
    };
    eprintln!("{} training crops, {} held out", train.len(), held.len());
    let training = ReaderTraining { epochs: args.epochs, seed: args.seed, warp: args.warp, ..ReaderTraining::default() };
    let reader = Reader::train(&train, &held, training.clone(), source, &mut |e, loss| eprintln!("epoch {:>3}: loss {loss:.4}", e + 1))?;
    let validation = reader.doc().validation.clone().context("no held-out crops (the dataset's validation split is empty)")?;
    eprintln!("held out: {:.2} % read right", 100.0 * validation.accuracy);
    let file = args.member.map_or(nets::READER_FILE.to_string(), nets::reader_member_file);
    reader.save(&args.model.join(&file))?;
    model.reader = Some(reader);
    let results = Results {
        command: format!(
            "cargo xtask reader --model {} --dataset {} --epochs {} --seed {}{}{}{}",
            args.model.display(),
            args.dataset.display(),
            args.epochs,
            args.seed,
            args.numbers.as_ref().map_or(String::new(), |d| format!(" --numbers {} --photos {}", d.display(), args.photos)),
            args.warp.map_or(String::new(), |w| format!(" --warp {}", w.amplitude_px)),
            args.member.map_or(String::new(), |k| format!(" --member {k}"))
        ),
        machine: crate::machine(),
        dataset: args.dataset.display().to_string(),
        train_crops: train.len(),
        training,
        validation,
        seconds: started.elapsed().as_secs_f64(),
    };
    update_model_json(&args.model, &file, args.member, &results)?;
    let stem = args.member.map_or("reader".to_string(), |k| format!("reader_member_{k}"));
    write_atomic(&args.results.join(format!("{stem}.json")), serde_json::to_string_pretty(&results)?.as_bytes())?;
    write_atomic(&args.results.join(format!("{stem}.md")), markdown(&results).as_bytes())?;
    eprintln!("wrote {} and {stem}.{{json,md}} in {}", args.model.join(&file).display(), args.results.display());
    Ok(())
}

/// Adds the digits of `photos` number photos by the training writers of `dir` to `set`.
fn number_crops(dir: &Path, photos: usize, set: &mut Labelled) -> anyhow::Result<()> {
    let crops: Vec<Vec<(Vec<f32>, u8)>> = crate::numbers::training_photos(dir, photos, NUMBER_SEED, |photo| {
        Ok(photo.digits.iter().map(|d| (nets::candidate_at(&photo.image, d.bbox, true).grid.data, d.label)).collect())
    })?;
    for (image, digit) in crops.into_iter().flatten() {
        set.push(&image, digit)?;
    }
    Ok(())
}

/// Seed of the training photos of `--numbers` (`eval --numbers` draws its own).
const NUMBER_SEED: u64 = 303;

/// Records the reader in `file` (the `member`-th further one, where given) in the folder's
/// `model.json`, when it has one.
fn update_model_json(dir: &Path, file: &str, member: Option<usize>, results: &Results) -> anyhow::Result<()> {
    let Some(mut card) = im2path::ModelCard::read(dir)? else { return Ok(()) };
    let record = im2path::PartRecord::new(file, nets::reader_table(synth::PATCH), &results.command, &results.training, &results.validation)?;
    match member {
        None => card.reader = Some(record),
        Some(k) if k <= card.reader_members.len() => card.reader_members[k - 1] = record,
        Some(_) => card.reader_members.push(record),
    }
    Ok(card.write(dir)?)
}

fn markdown(r: &Results) -> String {
    let per: Vec<String> = r.validation.per_digit.iter().map(|a| format!("{:.1}", 100.0 * a)).collect();
    format!(
        "# The digit reader\n\nWritten by `{}` on {} in {:.0} s. The reader (`crates/nets/src/read.rs`) labels the crop the tracer reads; \
         it was trained on {} crops of the dataset's training split and scored on its validation split (for a pen dataset, the tuning \
         writers; the report writers are not read here — `eval --numbers` reports on them).\n\n\
         | held-out crops | read right | 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n| {} | {:.2} % | {} |\n",
        r.command,
        r.machine,
        r.seconds,
        r.train_crops,
        r.validation.examples,
        100.0 * r.validation.accuracy,
        per.join(" | ")
    )
}
