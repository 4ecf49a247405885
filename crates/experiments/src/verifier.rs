//! `cargo xtask verifier`: trains the digit verifier (`nets::Verifier`) a crop-frame model
//! ranks the locator's candidates with, and writes it into the model folder.
//!
//! Its examples are the very crops `nets::trace` cuts: every candidate (`nets::candidates`,
//! both ways round) in generated scenes — a generated digit (`synth::strokes`) as light strokes
//! on a dimmed crop of a real photo, as dark ink on a lit sheet of paper lying in a photo
//! (JPEG-compressed), on procedural clutter, and photos with no digit at all. A candidate
//! whose crop frames the digit (the squares overlap by IoU ≥ [`DIGIT_IOU`], the right way
//! round) is a digit; one that misses it (IoU < [`CLUTTER_IOU`], or the wrong way round) is
//! clutter; those in between are left out. To these go, as digits, `handwriting` crops like
//! the ones the model was trained on (`synth`'s widened shapes, stroke widths and blur).
//! With `--numbers`, every candidate `nets::trace_every` reads in number photos
//! (`synth::numbers`) by the pen recordings' training writers joins them ([`number_label`]):
//! there a digit's neighbours stand at its crop's sides, and two touching digits make one box,
//! which is clutter. The photos are `data/photos-train/`, disjoint from the check photos of
//! `cargo xtask eval --real` (`data/photos/`), so the check stays unseen. A tenth of the scenes is held out: the verifier's figures there, and how often
//! `nets::trace` picks the digit's candidate with and without it, go to
//! `docs/results/verifier.{json,md}`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use locate::{Crop, Found, Gray};
use nets::{Examples, Model, Polarity, TraceOptions, Verifier, VerifierTraining};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::fsutil::write_atomic;
use crate::real::read_gray;

/// The settings of `verifier` (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// The model folder (a crop-frame model); the verifier is written into it
    /// (`verifier.safetensors`).
    pub model: PathBuf,
    /// Generated scenes (a tenth held out).
    pub scenes: usize,
    /// The digits it accepts (those the model traces), comma-separated.
    pub digits: Vec<u8>,
    /// `handwriting` crops per digit added as digits (the crops the model was trained on).
    pub crops_per_digit: usize,
    /// Training epochs.
    pub epochs: usize,
    /// Seed of the scenes and of the training.
    pub seed: u64,
    /// Also learn from number photos (`synth::numbers`) by the training writers of this folder
    /// of pen recordings: every candidate `nets::trace_every` reads there, a digit where it
    /// frames one digit of the number, clutter where it frames none or holds two.
    pub numbers: Option<PathBuf>,
    /// With `numbers`: photos drawn (a tenth held out).
    pub photos: usize,
    /// Whether the single-digit search's windows join the examples.
    pub windows: Windows,
    /// Where the figures go.
    pub results: PathBuf,
}

/// Whether the windows of the single-digit search (`nets::search_windows`) join a verifier's
/// examples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Windows {
    /// The locator's candidates only.
    #[default]
    Off,
    /// Also the windows the search keeps in every scene, read with the model folder's present
    /// verifier and labelled as the candidates are: the windows it wrongly accepts on a
    /// photo's texture are clutter the candidates never showed it (hard negatives mined by
    /// the verifier before).
    Mined,
}

/// A candidate whose crop overlaps the digit's own crop at least this much frames it.
pub const DIGIT_IOU: f64 = 0.5;
/// A candidate whose crop overlaps the digit's own crop less than this misses it.
pub const CLUTTER_IOU: f64 = 0.25;

/// How a training scene shows its digit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
enum Show {
    LightOnPhoto,
    SheetInPhoto,
    LightOnClutter,
    NoDigit,
}

const SHOWS: [Show; 5] = [Show::LightOnPhoto, Show::SheetInPhoto, Show::LightOnClutter, Show::NoDigit, Show::SheetInPhoto];

/// One generated scene: its image, and the digit's crop and polarity if it has one.
struct Scene {
    show: Show,
    /// Whether its digit is a real (MNIST) one.
    real: bool,
    image: Gray,
    /// The crop `locate` would cut around the digit's own ink, and whether it is dark ink.
    truth: Option<(Crop, bool)>,
}

/// What scenes are made of: the digits, the training photos, and real digits per digit.
struct Sources {
    digits: Vec<u8>,
    photos: Vec<Gray>,
    mnist: Vec<Vec<Gray>>,
}

/// A digit's stroke coverage on a `room × room` canvas at a random place: a generated one
/// (`synth::strokes`, patch side `40 · scale`) or a real one (an MNIST cell resized to that
/// side, its digit about 0.7 of it).
fn digit_alpha(src: &Sources, real: bool, d: usize, room: usize, scale: f64, seed: u64, rng: &mut ChaCha8Rng) -> anyhow::Result<Gray> {
    if !real {
        let opts = synth::SceneOptions { digit: src.digits[d], image_size: room, digit_scale: scale, ink: synth::Ink::LightOnClutter, seed };
        return Ok(synth::strokes(&opts)?.image);
    }
    let cells = &src.mnist[d];
    let side = ((synth::PATCH as f64 * scale).round() as usize).clamp(16, room);
    let alpha = Crop { origin: [0.0, 0.0], side: 28.0 }.sample(&cells[rng.random_range(0..cells.len())], side);
    let at = [rng.random_range(0..=room - side), rng.random_range(0..=room - side)];
    let mut canvas = Gray::new(room, room, 0.0);
    for y in 0..side {
        for x in 0..side {
            canvas.set(at[0] + x, at[1] + y, alpha.get(x, y));
        }
    }
    Ok(canvas)
}

fn scene(index: usize, seed: u64, src: &Sources) -> anyhow::Result<Scene> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let show = SHOWS[index % SHOWS.len()];
    // Every other run of the kinds has real digits (clutter scenes keep generated ones).
    let real = (index / SHOWS.len()) % 2 == 0 && show != Show::LightOnClutter;
    let photo = &src.photos[rng.random_range(0..src.photos.len())];
    let size = rng.random_range(60..=photo.width.min(photo.height).min(360));
    let (ox, oy) = (rng.random_range(0..=photo.width - size), rng.random_range(0..=photo.height - size));
    let mut image = Gray::new(size, size, 0.0);
    let dim = if matches!(show, Show::LightOnPhoto) || (show == Show::NoDigit && rng.random::<bool>()) { rng.random_range(0.4..0.8) } else { 1.0 };
    for y in 0..size {
        for x in 0..size {
            image.set(x, y, dim * photo.get(ox + x, oy + y));
        }
    }
    let d = rng.random_range(0..src.digits.len());
    // The digit's patch: 0.6–2.5 × 40 px, within the image (a sheet is 1.7–2.4 × the patch).
    let room = if show == Show::SheetInPhoto { size as f64 / 2.4 } else { size as f64 };
    let scale = (rng.random_range(0.6f64.ln()..2.5f64.ln()).exp()).min(room / synth::PATCH as f64 * 0.95);
    let digit_seed = seed.wrapping_add(index as u64);
    let truth = match show {
        Show::NoDigit => None,
        Show::LightOnClutter => {
            let opts = synth::SceneOptions { digit: src.digits[d], image_size: size, digit_scale: scale, ink: synth::Ink::LightOnClutter, seed: digit_seed };
            image = synth::scene(&opts)?.image;
            Some((truth_crop(&synth::strokes(&opts)?.image, [0, 0])?, false))
        }
        Show::LightOnPhoto => {
            let alpha = digit_alpha(src, real, d, size, scale, digit_seed, &mut rng)?;
            for (v, a) in image.data.iter_mut().zip(&alpha.data) {
                *v = a + (1.0 - a) * *v;
            }
            Some((truth_crop(&alpha, [0, 0])?, false))
        }
        Show::SheetInPhoto => {
            let sheet = ((synth::PATCH as f64 * scale * rng.random_range(1.7..2.4)) as usize).min(size);
            let at = [rng.random_range(0..=size - sheet), rng.random_range(0..=size - sheet)];
            let alpha = digit_alpha(src, real, d, sheet, scale, digit_seed, &mut rng)?;
            let top = rng.random_range(0.85..0.97);
            for y in 0..sheet {
                for x in 0..sheet {
                    let lit = top - 0.2 * (x + y) as f32 / (2 * sheet) as f32;
                    image.set(at[0] + x, at[1] + y, lit * (1.0 - 0.85 * alpha.get(x, y)));
                }
            }
            image = crate::real::jpeg_round_trip(&image, rng.random_range(60..95));
            Some((truth_crop(&alpha, at)?, true))
        }
    };
    Ok(Scene { show, real, image, truth })
}

/// The crop `locate` cuts around the ink (coverage ≥ 0.5) of `strokes`, drawn at `at`.
fn truth_crop(strokes: &Gray, at: [usize; 2]) -> anyhow::Result<Crop> {
    let bbox = ink_box(strokes, [at[0] as f64, at[1] as f64]).context("a generated digit without ink")?;
    Ok(Crop::around(&Found { bbox, ink_pixels: 0, pieces: 1 }))
}

/// The box of `g`'s pixels with coverage ≥ 0.5, offset by `at`; None without any.
pub(crate) fn ink_box(g: &Gray, at: [f64; 2]) -> Option<[f64; 4]> {
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for y in 0..g.height {
        for x in 0..g.width {
            if g.get(x, y) >= 0.5 {
                let (px, py) = (at[0] + x as f64, at[1] + y as f64);
                b = [b[0].min(px), b[1].min(py), b[2].max(px + 1.0), b[3].max(py + 1.0)];
            }
        }
    }
    (b[0] < b[2]).then_some(b)
}

/// Whether scene `i` is held out: every tenth pair of runs of [`SHOWS`] (one with real
/// digits, one with generated), so that every kind is.
fn held_out(i: usize) -> bool {
    (i / (2 * SHOWS.len())) % 10 == 0
}

/// Whether `c` frames the scene's digit (`Some(true)`), misses it (`Some(false)`), or is in
/// between (`None`).
fn label(c: &nets::Candidate, truth: Option<(Crop, bool)>) -> Option<bool> {
    let Some((crop, dark)) = truth else { return Some(false) };
    let overlap = c.crop.iou(&crop);
    if c.inverted != dark || overlap < CLUTTER_IOU {
        Some(false)
    } else if overlap >= DIGIT_IOU {
        Some(true)
    } else {
        None
    }
}

fn load_photos(dir: &Path) -> anyhow::Result<Vec<Gray>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    paths.sort();
    anyhow::ensure!(!paths.is_empty(), "{} holds no PNG photos", dir.display());
    paths.iter().map(|p| read_gray(p)).collect()
}

#[derive(Serialize)]
struct Choice {
    show: Show,
    /// Real (MNIST) digits or generated ones.
    real: bool,
    scenes: usize,
    /// Scenes whose digit is among the candidates.
    among_candidates: usize,
    /// Scenes where `trace` keeps the digit's candidate, without and with the verifier.
    chosen_without: usize,
    chosen_with: usize,
}

#[derive(Serialize)]
struct Results {
    command: String,
    machine: String,
    scenes: usize,
    train_examples: usize,
    train_digits: usize,
    validation: nets::VerifierScores,
    choice: Vec<Choice>,
    training: VerifierTraining,
    seconds: f64,
}

impl Default for Options {
    /// The shipped model's settings: `models/vimednet-pen`, 6000 scenes, the real-handwriting
    /// check's digits, 1000 crops per digit, 12 epochs, seed 1, figures into `docs/results`.
    fn default() -> Options {
        Options {
            model: PathBuf::from("models/vimednet-pen"),
            scenes: 6000,
            digits: crate::real::DIGITS.to_vec(),
            crops_per_digit: 1000,
            epochs: 12,
            seed: 1,
            numbers: None,
            photos: 600,
            windows: Windows::Off,
            results: PathBuf::from("docs/results"),
        }
    }
}

/// Largest number of scenes: their candidates' crops are held in memory (about 70 KB a scene).
pub const MAX_SCENES: usize = 50_000;

/// The scenes with their candidates, and the labelled training and held-out crops.
type Built = (Vec<(Scene, Vec<nets::Candidate>)>, Examples, Examples);

/// `miner`: the verifier that reads the search's windows ([`Windows::Mined`]), if any.
fn examples(args: &Options, src: &Sources, miner: Option<&Verifier>) -> anyhow::Result<Built> {
    anyhow::ensure!((10..=MAX_SCENES).contains(&args.scenes), "{} scenes: give 10 to {MAX_SCENES}", args.scenes);
    eprintln!("generating {} scenes and their candidates{}…", args.scenes, if miner.is_some() { " and search windows" } else { "" });
    let built: Vec<((Scene, Vec<nets::Candidate>), Vec<nets::Candidate>)> = (0..args.scenes)
        .into_par_iter()
        .map(|i| {
            let mut s = scene(i, args.seed, src)?;
            let c = nets::candidates(&s.image, Polarity::Auto).unwrap_or_default();
            let w = match miner {
                Some(v) => nets::search_windows(&s.image, Polarity::Auto, v)?,
                None => Vec::new(),
            };
            if !held_out(i) {
                // Only the held-out scenes are traced again (`choices`).
                s.image = Gray::new(1, 1, 0.0);
            }
            Ok(((s, c), w))
        })
        .collect::<anyhow::Result<_>>()?;
    let grid = synth::PATCH;
    let (mut train, mut held) = (Examples { grid, ..Examples::default() }, Examples { grid, ..Examples::default() });
    let mut scenes = Vec::with_capacity(built.len());
    for (i, ((s, cands), windows)) in built.into_iter().enumerate() {
        for c in cands.iter().chain(&windows) {
            if let Some(l) = label(c, s.truth) {
                if held_out(i) { &mut held } else { &mut train }.push(&c.grid.data, l)?;
            }
        }
        scenes.push((s, cands));
    }
    // The model's own kind of training crop, the digit framed as in training: what the
    // verifier must accept above all (the scenes' digits alone are one renderer's strokes).
    let crops = synth::generate(
        &synth::GenOptions {
            per_digit: args.crops_per_digit,
            digits: src.digits.clone(),
            seed: args.seed.wrapping_add(100),
            ..synth::GenOptions::new(synth::DatasetKind::Handwriting)
        },
        &|_| {},
    )?;
    let images: Vec<f32> = nets::Data::load(&crops, dmp::Kind::ArcLength, &candle_core::Device::Cpu)?.images.flatten_all()?.to_vec1()?;
    for (k, image) in images.chunks_exact(grid * grid).enumerate() {
        if k % 10 == 0 { &mut held } else { &mut train }.push(image, true)?;
    }
    if let Some(dir) = &args.numbers {
        let before = (train.len(), held.len());
        number_examples(dir, args.photos, &mut train, &mut held)?;
        eprintln!("{} training and {} held-out crops from number photos by the training writers", train.len() - before.0, held.len() - before.1);
    }
    Ok((scenes, train, held))
}

/// Seed of the number photos of `--numbers` (`eval --numbers` and `reader --numbers` draw
/// their own).
const NUMBER_SEED: u64 = 404;

/// Whether a candidate at `bbox` in a number photo frames one of its digits (`Some(true)`: the
/// boxes' IoU ≥ [`DIGIT_IOU`]), is clutter (`Some(false)`: IoU under [`CLUTTER_IOU`] with every
/// digit, or most of two digits inside it, or the wrong way round), or is in between.
pub fn number_label(bbox: &[f64; 4], inverted: bool, digits: &[[f64; 4]]) -> Option<bool> {
    let best = digits.iter().map(|t| crate::numbers::iou(bbox, t)).fold(0.0, f64::max);
    let holds = digits.iter().filter(|t| nets::overlap(bbox, t) > 0.6 && area(t) <= area(bbox)).count();
    if !inverted || best < CLUTTER_IOU || holds >= 2 {
        Some(false)
    } else if best >= DIGIT_IOU {
        Some(true)
    } else {
        None
    }
}

fn area(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

/// Adds the labelled candidates of `photos` number photos by the training writers of `dir`,
/// every tenth photo to `held`.
fn number_examples(dir: &Path, photos: usize, train: &mut Examples, held: &mut Examples) -> anyhow::Result<()> {
    let every = nets::EveryOptions::default();
    let per_photo: Vec<Vec<(Vec<f32>, bool)>> = crate::numbers::training_photos(dir, photos, NUMBER_SEED, |photo| {
        let truth: Vec<[f64; 4]> = photo.digits.iter().map(|d| d.bbox).collect();
        let cands = nets::every_candidates(&photo.image, Polarity::Auto, &every)?;
        Ok(cands.into_iter().filter_map(|c| number_label(&c.found.bbox, c.inverted, &truth).map(|l| (c.grid.data, l))).collect())
    })?;
    for (i, crops) in per_photo.into_iter().enumerate() {
        for (image, l) in crops {
            if i % 10 == 0 { &mut *held } else { &mut *train }.push(&image, l)?;
        }
    }
    Ok(())
}

/// Builds the verifier's examples, trains it into the model folder and writes `verifier.{json,md}`.
pub fn run(args: &Options) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mnist = read_gray(&root.join("data/mnist-train/digits.png"))?;
    let per_class = mnist.width / 28;
    anyhow::ensure!(!args.digits.is_empty() && args.digits.iter().all(|&d| d <= 9), "the digits accepted: give digits 0 to 9, not {:?}", args.digits);
    let src = Sources {
        photos: load_photos(&root.join("data/photos-train"))?,
        mnist: args.digits.iter().map(|&d| (0..per_class).map(|k| crate::real::cell(&mnist, d as usize, k)).collect()).collect(),
        digits: args.digits.clone(),
    };
    let mut model = Model::load(&args.model, nets::Checkpoint::Best, &candle_core::Device::Cpu).with_context(|| format!("loading {}", args.model.display()))?;
    anyhow::ensure!(
        model.dataset_kind.crop_frame(),
        "{} reads whole images (the paper's frame); only a crop-frame model has candidates to verify",
        args.model.display()
    );
    let before = model.verifier.take();
    let miner = match args.windows {
        Windows::Off => None,
        Windows::Mined => Some(before.as_ref().with_context(|| format!("mining the search's windows needs a verifier in {} already", args.model.display()))?),
    };
    let _lock = crate::fsutil::DirLock::acquire(&args.model)?;
    let (scenes, train, held) = examples(args, &src, miner)?;
    let train_digits = train.labels.iter().filter(|&&l| l).count();
    eprintln!("{} training crops ({train_digits} digits), {} held out", train.len(), held.len());
    let training = VerifierTraining { epochs: args.epochs, seed: args.seed, ..VerifierTraining::default() };
    let verifier = Verifier::train(&train, &held, training.clone(), &mut |e, loss| eprintln!("epoch {:>3}: loss {loss:.4}", e + 1))?;
    let validation = verifier.doc().validation.clone().context("no held-out examples")?;
    eprintln!(
        "held out: {:.1} % of digits accepted, {:.1} % of clutter rejected, ROC area {:.4}",
        100.0 * validation.digits_accepted,
        100.0 * validation.clutter_rejected,
        validation.auc
    );
    verifier.save(&args.model.join(nets::VERIFIER_FILE))?;
    model.verifier = Some(verifier);
    let choice = choices(&model, &scenes)?;
    let results = Results {
        command: format!(
            "cargo xtask verifier --model {} --digits {} --scenes {} --crops-per-digit {} --epochs {} --seed {}{}{}",
            args.model.display(),
            args.digits.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(","),
            args.scenes,
            args.crops_per_digit,
            args.epochs,
            args.seed,
            args.numbers.as_ref().map_or(String::new(), |d| format!(" --numbers {} --photos {}", d.display(), args.photos)),
            if args.windows == Windows::Mined { " --mine-windows" } else { "" }
        ),
        machine: crate::machine(),
        scenes: args.scenes,
        train_examples: train.len(),
        train_digits,
        validation,
        choice,
        training,
        seconds: started.elapsed().as_secs_f64(),
    };
    update_model_json(&args.model, &model, &results)?;
    write_atomic(&args.results.join("verifier.json"), serde_json::to_string_pretty(&results)?.as_bytes())?;
    write_atomic(&args.results.join("verifier.md"), markdown(&results).as_bytes())?;
    eprintln!("wrote {} and verifier.{{json,md}} in {}", args.model.join(nets::VERIFIER_FILE).display(), args.results.display());
    Ok(())
}

/// Records the verifier in the folder's `model.json` (when it has one) and measures the
/// scenes there again, as `ship` does, since the verifier changes which candidate is traced.
fn update_model_json(dir: &Path, model: &Model, results: &Results) -> anyhow::Result<()> {
    let Some(mut card) = im2path::ModelCard::read(dir)? else { return Ok(()) };
    let scenes: Vec<crate::scenes::CellResult> = crate::scenes::cells()
        .into_iter()
        .map(|c| crate::scenes::measure(model, c, 25, crate::Part::Tuning, Some(nets::SnapOptions::default())))
        .collect::<anyhow::Result<_>>()?;
    card.scenes = scenes.iter().map(serde_json::to_value).collect::<Result<_, _>>()?;
    card.verifier =
        Some(im2path::PartRecord::new(nets::VERIFIER_FILE, nets::verifier_table(synth::PATCH), &results.command, &results.training, &results.validation)?);
    Ok(card.write(dir)?)
}

/// On the held-out scenes with a digit: how often `trace`'s choice frames it, with and
/// without the verifier.
fn choices(model: &Model, scenes: &[(Scene, Vec<nets::Candidate>)]) -> anyhow::Result<Vec<Choice>> {
    let solver = dmp::Solver::new(model.dmp.clone())?;
    let held: Vec<&(Scene, Vec<nets::Candidate>)> = scenes.iter().enumerate().filter(|(i, (s, _))| held_out(*i) && s.truth.is_some()).map(|(_, s)| s).collect();
    let rows: Vec<((Show, bool), bool, bool, bool)> = held
        .par_iter()
        .map(|(s, _)| {
            let scored = nets::score_candidates(model, &solver, &s.image, &TraceOptions::default())?;
            let hits: Vec<bool> = scored.iter().map(|c| label(&c.candidate, s.truth) == Some(true)).collect();
            let agreements: Vec<f64> = scored.iter().map(|c| c.agreement).collect();
            let logits: Option<Vec<f64>> = scored.iter().map(|c| c.logit).collect();
            let without = nets::choose(&agreements, None);
            let with = nets::choose(&agreements, logits.as_deref());
            Ok(((s.show, s.real), hits.iter().any(|&h| h), hits[without], hits[with]))
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = Vec::new();
    type Row = ((Show, bool), bool, bool, bool);
    for kind in
        [(Show::LightOnPhoto, true), (Show::LightOnPhoto, false), (Show::SheetInPhoto, true), (Show::SheetInPhoto, false), (Show::LightOnClutter, false)]
    {
        let r: Vec<&Row> = rows.iter().filter(|r| r.0 == kind).collect();
        let count = |f: fn(&&Row) -> bool| r.iter().filter(|x| f(x)).count();
        let (show, real) = kind;
        out.push(Choice { show, real, scenes: r.len(), among_candidates: count(|x| x.1), chosen_without: count(|x| x.2), chosen_with: count(|x| x.3) });
    }
    Ok(out)
}

fn markdown(r: &Results) -> String {
    let v = &r.validation;
    let mut md = format!(
        "# The digit verifier\n\nWritten by `{}` on {} in {:.0} s. See `crates/experiments/src/verifier.rs` for how the scenes are made and labelled, `crates/nets/src/verify.rs` for the network.\n\n\
         {} scenes (a tenth held out), {} training crops of which {} frame a digit.\n\n\
         Held out ({} crops, {} digits): {:.1} % of the digits accepted, {:.1} % of the clutter rejected, ROC area {:.4}.\n\n\
         How often `nets::trace` keeps the candidate that frames the digit, on the held-out scenes with one:\n\n\
         | scene | digits | n | digit among the candidates | kept without the verifier | kept with it |\n|---|---|---|---|---|---|\n",
        r.command,
        r.machine,
        r.seconds,
        r.scenes,
        r.train_examples,
        r.train_digits,
        v.examples,
        v.digits,
        100.0 * v.digits_accepted,
        100.0 * v.clutter_rejected,
        v.auc
    );
    for c in &r.choice {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            serde_json::to_value(c.show).unwrap().as_str().unwrap_or(""),
            if c.real { "MNIST" } else { "generated" },
            c.scenes,
            c.among_candidates,
            c.chosen_without,
            c.chosen_with
        );
    }
    md
}
