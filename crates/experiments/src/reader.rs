//! `cargo xtask reader`: trains the digit reader (`nets::Reader`) of a crop-frame model on a
//! crop dataset's training split (for a `pen` dataset: its training writers), scores it on the
//! validation split (the tuning writers), and writes it into the model folder with
//! `docs/results/reader.{json,md}`. The test split (the report writers) is not read.

use std::path::{Path, PathBuf};

use anyhow::Context;
use locate::{Crop, Gray};
use nets::{Labelled, Reader, ReaderScores, ReaderTraining};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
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
    /// Also learn from real MNIST training digits (`data/mnist-train/`, not the check's):
    /// each drawn this many times in a row of them, dark ink on a lit sheet, JPEG, and cut as
    /// `predict` cuts a number's digits ([`sheet_row`]). 0: none.
    pub mnist_renders: usize,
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
    if args.mnist_renders > 0 {
        let before = train.len();
        mnist_rows(args.mnist_renders, args.seed, &mut train)?;
        eprintln!("{} crops of real MNIST digits in rows on a sheet", train.len() - before);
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
            "cargo xtask reader --model {} --dataset {} --epochs {} --seed {}{}{}{}{}",
            args.model.display(),
            args.dataset.display(),
            args.epochs,
            args.seed,
            args.numbers.as_ref().map_or(String::new(), |d| format!(" --numbers {} --photos {}", d.display(), args.photos)),
            args.warp.map_or(String::new(), |w| format!(" --warp {}", w.amplitude_px)),
            args.member.map_or(String::new(), |k| format!(" --member {k}")),
            if args.mnist_renders > 0 { format!(" --mnist {}", args.mnist_renders) } else { String::new() }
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

/// Adds `renders` crops of every MNIST training digit (`data/mnist-train/`, 200 a class from
/// hundreds of writers, where the pen recordings' training part has 19) to `set`. Each is
/// drawn as the middle of a row of three (its neighbours other MNIST digits), 22–44 px tall
/// as a number's digits are, dark ink (its cell's coverage, × 0.85) on a sheet lit 0.8–0.95
/// with a gradient, through a JPEG of quality 60–95, and cut by [`nets::candidate_at`] around
/// its ink (coverage ≥ 0.5) with the neighbours' ink at the crop's sides: the crops the reader
/// learns from number photos, with more ways of writing each digit.
fn mnist_rows(renders: usize, seed: u64, set: &mut Labelled) -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let grid = crate::real::read_gray(&root.join("data/mnist-train/digits.png"))?;
    let per_class = grid.width / 28;
    anyhow::ensure!(per_class > 0 && grid.height == 280, "data/mnist-train/digits.png: not ten rows of 28 px cells");
    let jobs: Vec<(usize, usize, usize)> = (0..10).flat_map(|d| (0..per_class).flat_map(move |k| (0..renders).map(move |r| (d, k, r)))).collect();
    let crops: Vec<anyhow::Result<(Vec<f32>, u8)>> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, &(d, k, _))| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (MNIST_SEED + i as u64));
            let row = [(rng.random_range(0..10), rng.random_range(0..per_class)), (d, k), (rng.random_range(0..10), rng.random_range(0..per_class))];
            let cells: Vec<Gray> = row.iter().map(|&(d, k)| crate::real::cell(&grid, d, k)).collect();
            let (image, boxes) = sheet_row(&cells, &mut rng);
            let image = crate::real::jpeg_round_trip(&image, rng.random_range(60..=95));
            Ok((nets::candidate_at(&image, boxes[1], true).grid.data, d as u8))
        })
        .collect();
    for c in crops {
        let (image, digit) = c?;
        set.push(&image, digit)?;
    }
    Ok(())
}

/// Seed offset of [`mnist_rows`]'s draws.
const MNIST_SEED: u64 = 505;

/// `cells` (28 px MNIST cells, white ink on black) drawn left to right on one baseline, each
/// scaled so its ink is `h` ±10 % tall (`h` 22–44 px), 0.15–0.5 `h` apart, dark on a lit sheet
/// with a margin of one `h`: the image and each digit's ink box (coverage ≥ 0.5).
pub fn sheet_row(cells: &[Gray], rng: &mut ChaCha8Rng) -> (Gray, Vec<[f64; 4]>) {
    let h = rng.random_range(22.0..44.0f64);
    let mut placed = Vec::with_capacity(cells.len());
    let mut x = h;
    for cell in cells {
        let ink = crate::verifier::ink_box(cell, [0.0, 0.0]).unwrap_or([4.0, 4.0, 24.0, 24.0]);
        let scale = h * rng.random_range(0.9..1.1) / (ink[3] - ink[1]);
        let side = (28.0 * scale).round() as usize;
        let alpha = Crop { origin: [0.0, 0.0], side: 28.0 }.sample(cell, side);
        let at = [x - ink[0] * scale, h * (1.0 + rng.random_range(-0.06..0.06)) - ink[1] * scale];
        x += (ink[2] - ink[0]) * scale + h * rng.random_range(0.15..0.5);
        placed.push((alpha, at));
    }
    let (w, ht) = ((x + h) as usize, (3.2 * h) as usize);
    let (base, slope, angle) = (rng.random_range(0.8..0.95f32), rng.random_range(0.0..0.15f32), rng.random_range(0.0..std::f32::consts::TAU));
    let mut image = Gray::new(w, ht, 0.0);
    for y in 0..ht {
        for x in 0..w {
            let (u, v) = (x as f32 / w as f32 - 0.5, y as f32 / w as f32 - 0.5);
            image.set(x, y, base - slope * (u * angle.cos() + v * angle.sin()));
        }
    }
    let mut boxes = Vec::with_capacity(placed.len());
    for (alpha, at) in &placed {
        let (ox, oy) = (at[0].round().max(0.0) as usize, at[1].round().max(0.0) as usize);
        for y in 0..alpha.height.min(ht.saturating_sub(oy)) {
            for x in 0..alpha.width.min(w.saturating_sub(ox)) {
                let v = image.get(ox + x, oy + y) * (1.0 - 0.85 * alpha.get(x, y));
                image.set(ox + x, oy + y, v);
            }
        }
        boxes.push(crate::verifier::ink_box(alpha, [ox as f64, oy as f64]).unwrap_or([
            ox as f64,
            oy as f64,
            (ox + alpha.width) as f64,
            (oy + alpha.height) as f64,
        ]));
    }
    (image, boxes)
}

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
