//! `cargo xtask ten-digits`: all ten digits, beyond the paper (its future work). A segmented
//! AL-DMP head (`nets::Head`: up to three smooth segments and their count) against two
//! baselines trained the same way on the same data — one AL-DMP for the whole path, and one
//! time DMP (which can turn a corner by slowing down) — each evaluated by DTW over the whole
//! path per digit, on s-MNIST (the paper's data) or on `handwriting` crops (the shipped models'
//! data, `--data handwriting`). Every model is a resumable run folder under
//! `runs/ten-digits/[handwriting-]SCALE/NET/`; the results go to
//! `docs/results/ten_digits_[handwriting_]SCALE_NET.{json,md,png}`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use candle_core::{Device, Tensor};
use dmp::Kind;
use nets::{AdamConfig, LossKind, Model, NetConfig, TrainConfig};
use robot::plot::{Curve, ImagePanel};
use serde::{Deserialize, Serialize};
use synth::{Dataset, DatasetKind, GenOptions};

use crate::fsutil::{DirLock, write_atomic};

/// The settings of `ten-digits` (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// s-MNIST: quick 300 per digit, at most 150 epochs; medium 1000 per digit, at most 200;
    /// full the paper's 5000 per digit, at most 1000 epochs, patience 60. handwriting: quick 300
    /// per digit, 150 epochs; medium 3000 per digit, 150 epochs; full 3000 per digit, 300 epochs
    /// (the ten-digit shipped model's data and schedule).
    pub scale: Scale,
    /// The data all three models learn from.
    pub data: Data,
    /// The network of all three models.
    pub net: nets::Arch,
    /// Where the run folders go (one per model, resumable).
    pub runs: PathBuf,
    /// Where the results files go.
    pub out: PathBuf,
}

impl Default for Options {
    /// A quick run of IMEDNet on s-MNIST, runs under `runs/ten-digits`, results into `docs/results`.
    fn default() -> Options {
        Options {
            scale: Scale::Quick,
            data: Data::Smnist,
            net: nets::Arch::Imednet,
            runs: PathBuf::from("runs/ten-digits"),
            out: PathBuf::from("docs/results"),
        }
    }
}

/// How much data and training.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Minutes per model.
    Quick,
    /// More data, a longer budget.
    Medium,
    /// The paper's sizes (s-MNIST) or the shipped model's (handwriting).
    Full,
}

impl Scale {
    fn name(self) -> &'static str {
        match self {
            Scale::Quick => "quick",
            Scale::Medium => "medium",
            Scale::Full => "full",
        }
    }
    /// (per digit, epoch cap, patience) on `data`.
    fn budget(self, data: Data) -> (usize, usize, usize) {
        match (data, self) {
            (Data::Smnist, Scale::Quick) => (300, 150, 30),
            (Data::Smnist, Scale::Medium) => (1000, 200, 30),
            (Data::Smnist, Scale::Full) => (5000, 1000, 60),
            (Data::Handwriting, Scale::Quick) => (300, 150, 30),
            (Data::Handwriting, Scale::Medium) => (3000, 150, 60),
            (Data::Handwriting, Scale::Full) => (3000, 300, 60),
        }
    }
}

/// The data the three models learn from, each with its own training recipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Data {
    /// s-MNIST patches of digits 0-9, the original Adam settings at a constant rate.
    Smnist,
    /// `handwriting` crops of digits 0-9 (wide shape jitter, thick blurred strokes; what the
    /// shipped models trace), the shipped ten-digit model's recipe: lr 1e-3, warm-up + cosine.
    Handwriting,
}

impl Data {
    fn kind(self) -> DatasetKind {
        match self {
            Data::Smnist => DatasetKind::Smnist,
            Data::Handwriting => DatasetKind::Handwriting,
        }
    }
    /// The prefix of its run folder and results files, and its `--data` value (none for
    /// s-MNIST, the default and the original layout).
    fn prefix(self) -> Option<&'static str> {
        match self {
            Data::Smnist => None,
            Data::Handwriting => Some("handwriting"),
        }
    }
    /// The learning rate and its schedule.
    fn recipe(self) -> (AdamConfig, nets::LrSchedule, &'static str) {
        match self {
            Data::Smnist => (AdamConfig::default(), nets::LrSchedule::Constant, "Adam with the original settings"),
            Data::Handwriting => (
                AdamConfig { lr: 1e-3, ..AdamConfig::default() },
                nets::LrSchedule::WarmupCosine { warmup: 3, floor: 0.01 },
                "Adam at lr 1e-3 with a 3-epoch warm-up and a cosine decay, the shipped ten-digit model's recipe",
            ),
        }
    }
    fn label(self) -> &'static str {
        match self {
            Data::Smnist => "s-MNIST",
            Data::Handwriting => "`handwriting` crops",
        }
    }
}

/// `SCALE`, or `PREFIX-SCALE` / `PREFIX_SCALE` for data other than s-MNIST.
fn tagged(args: &Options, sep: &str) -> String {
    match args.data.prefix() {
        None => args.scale.name().to_string(),
        Some(prefix) => format!("{prefix}{sep}{}", args.scale.name()),
    }
}

/// The three models compared.
const MODELS: [(&str, Kind, usize, &str); 3] = [
    ("segmented", Kind::ArcLength, 3, "AL-DMP segments (up to 3) and their count, path loss per segment"),
    ("aldmp", Kind::ArcLength, 1, "one AL-DMP per path, path loss (eq 25)"),
    ("dmp", Kind::Time, 1, "one time DMP per path, trajectory loss"),
];

/// One model's measured result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelResult {
    /// The model's id.
    pub id: String,
    /// What it is.
    pub what: String,
    /// Epochs trained.
    pub epochs: usize,
    /// The epoch of the best validation loss.
    pub best_epoch: usize,
    /// Whether early stopping ended the training.
    pub early_stopped: bool,
    /// Training time, s.
    pub train_seconds: f64,
    /// `dtw_px` over the test split, all digits.
    pub overall: metrics::Summary,
    /// `dtw_px` over the test split, per digit.
    pub per_digit: BTreeMap<String, metrics::Summary>,
    /// Segmented model only: the share of test images whose segment count is right.
    pub count_accuracy: Option<f64>,
}

/// Trains (or resumes) the three models on the ten-digit dataset and writes the results files.
pub fn run(args: &Options) -> anyhow::Result<()> {
    let (per_digit, epochs, patience) = args.scale.budget(args.data);
    let dir = args.runs.join(tagged(args, "-"));
    let ds = ensure_dataset(&dir.join("dataset"), args.data.kind(), per_digit)?;
    let (adam, schedule, _) = args.data.recipe();
    let mut results = Vec::new();
    let mut predictions = Vec::new();
    for (id, head, segments, what) in MODELS {
        let net = NetConfig {
            arch: args.net.into(),
            head,
            input: ds.manifest.image_size,
            n_basis: ds.manifest.dmp_config.n_basis,
            dim: 2,
            segments,
            code_width: None,
        };
        let cfg = TrainConfig { patience, adam, schedule, ..TrainConfig::paper(net, LossKind::Path, epochs) };
        // One folder per network and model: a run of another --net never reads this one's.
        let (result, paths) = run_model(&dir.join(nets::Arch::from(args.net).name()).join(id), id, what, &cfg, &ds)?;
        println!("{id}: test dtw_px {:.3} ± {:.3} ({} epochs, {:.0} s)", result.overall.mean, result.overall.std, result.epochs, result.train_seconds);
        results.push(result);
        predictions.push(paths);
    }
    write_results(args, &ds, &results, &predictions)
}

/// Reads the ten-digit set of `kind`, generating it first when absent.
fn ensure_dataset(dir: &Path, kind: DatasetKind, per_digit: usize) -> anyhow::Result<Dataset> {
    let want = GenOptions { per_digit, digits: (0..10).collect(), ..GenOptions::new(kind) };
    let lock = DirLock::acquire(dir)?;
    if !dir.join("manifest.json").exists() {
        println!("generating {} ({}, {per_digit} per digit, digits 0-9)", dir.display(), kind.name());
        synth::generate(&want, &|_| {})?.write(dir, synth::IfExists::Refuse)?;
    }
    drop(lock);
    let ds = Dataset::read(dir)?;
    let m = &ds.manifest;
    if m.kind != want.kind || m.per_digit != per_digit || m.digits != want.digits || m.seed != want.seed {
        bail!("{} is not the ten-digit dataset of this scale ({per_digit} per digit); remove it to regenerate", dir.display());
    }
    Ok(ds)
}

/// Trains (or resumes) one model and evaluates it on the test split; a finished model's
/// result is read back. Returns the result and the predicted test paths.
fn run_model(out: &Path, id: &str, what: &str, cfg: &TrainConfig, ds: &Dataset) -> anyhow::Result<(ModelResult, Vec<nalgebra::DMatrix<f64>>)> {
    let _lock = DirLock::acquire(out)?;
    let device = Device::Cpu;
    let result_file = out.join("result.json");
    let cached: Option<ModelResult> = match std::fs::read_to_string(&result_file) {
        Ok(text) => Some(serde_json::from_str(&text).with_context(|| format!("{}: not a result; remove it to re-evaluate", result_file.display()))?),
        Err(_) => None,
    };
    let summary = match cached {
        Some(_) => None,
        None => {
            let start = if out.join("last.safetensors").exists() { nets::Start::Resume } else { nets::Start::Fresh };
            Some(nets::train(out, cfg, ds, start, &device, &mut |event| {
                if let nets::Event::EpochEnd(log) = event {
                    println!(
                        "[{id}] epoch {}/{}: train {:.4} val {:.4}{}",
                        log.epoch,
                        cfg.epochs,
                        log.train_loss,
                        log.val_loss,
                        if log.best { " (best)" } else { "" }
                    );
                }
            })?)
        }
    };
    let model = Model::load(out, nets::Checkpoint::Best, &device)?;
    let test = &ds.manifest.splits.test;
    let data = nets::Data::load(ds, Kind::ArcLength, &device)?;
    let idx = Tensor::from_vec(test.iter().map(|&i| i as u32).collect::<Vec<_>>(), test.len(), &device)?;
    let images = data.images.index_select(&idx, 0)?;
    let params = nets::predict_for(&model, ds, &images)?;
    let head = model.train.net.output();
    let (report, paths) = nets::score(ds, head, &params, test, "test", synth::PATCH)?;
    if let Some(cached) = cached {
        return Ok((cached, paths));
    }
    let summary = summary.expect("trained when there was no result");
    let count_accuracy = (head.segments > 1).then(|| {
        let offsets = ds.i64(synth::Array::SegmentOffsets).unwrap_or_default();
        let right = test
            .iter()
            .enumerate()
            .filter(|&(r, &i)| {
                offsets.get(i + 1).is_some_and(|b| (*b - offsets[i]) as usize == head.count(&params[r * head.outputs()..(r + 1) * head.outputs()]))
            })
            .count();
        right as f64 / test.len() as f64
    });
    let result = ModelResult {
        id: id.into(),
        what: what.into(),
        epochs: summary.epochs,
        best_epoch: summary.best_epoch,
        early_stopped: summary.early_stopped,
        train_seconds: summary.history.iter().map(|l| l.seconds).sum(),
        overall: report.overall.dtw_px.clone(),
        per_digit: report.per_digit.iter().map(|(d, s)| (d.clone(), s.dtw_px.clone())).collect(),
        count_accuracy,
    };
    write_atomic(&result_file, (serde_json::to_string_pretty(&result)? + "\n").as_bytes())?;
    Ok((result, paths))
}

/// What the representations can do at best, per digit over the test split: `dtw_px` of the
/// path-optimal fit of one AL-DMP to the whole path, and of the path-optimal fits of its smooth
/// segments joined at the corners (the targets of the two AL-DMP models).
fn fit_floors(ds: &Dataset) -> anyhow::Result<[BTreeMap<String, metrics::Summary>; 2]> {
    let test = &ds.manifest.splits.test;
    let layout = dmp::Layout { kind: Kind::ArcLength, dim: 2, n_basis: ds.manifest.dmp_config.n_basis };
    let p = layout.len();
    let whole = ds.f64(synth::Array::AldmpOptimal)?;
    let single: Vec<f64> = test.iter().flat_map(|&i| whole[i * p..(i + 1) * p].to_vec()).collect();
    let head = nets::Head { layout, segments: 3 };
    let (fits, offsets) = (ds.f64(synth::Array::SegmentAldmpOptimal)?, ds.i64(synth::Array::SegmentOffsets)?);
    let mut joined = vec![0.0; test.len() * head.outputs()];
    for (r, &i) in test.iter().enumerate() {
        let out = &mut joined[r * head.outputs()..(r + 1) * head.outputs()];
        let rows = offsets[i] as usize..offsets[i + 1] as usize;
        let count = rows.len();
        for (slot, row) in rows.enumerate() {
            out[slot * p..(slot + 1) * p].copy_from_slice(&fits[row * p..(row + 1) * p]);
        }
        out[3 * p + count - 1] = 1.0;
    }
    let per_digit = |head: nets::Head, params: &[f64]| -> anyhow::Result<BTreeMap<String, metrics::Summary>> {
        let (report, _) = nets::score(ds, head, params, test, "test", synth::PATCH)?;
        Ok(report.per_digit.into_iter().map(|(d, s)| (d, s.dtw_px)).collect())
    };
    Ok([per_digit(nets::Head { layout, segments: 1 }, &single)?, per_digit(head, &joined)?])
}

/// The mean `dtw_px` of `r` over the smooth digits 0, 6, 8, 9.
fn smooth_mean(r: &ModelResult) -> f64 {
    let v: Vec<f64> = ["0", "6", "8", "9"].iter().filter_map(|d| r.per_digit.get(*d)).map(|s| s.mean).collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn write_results(args: &Options, ds: &Dataset, results: &[ModelResult], predictions: &[Vec<nalgebra::DMatrix<f64>>]) -> anyhow::Result<()> {
    let stem = format!("ten_digits_{}_{}", tagged(args, "_"), nets::Arch::from(args.net).name());
    let data_flag = args.data.prefix().map_or(String::new(), |p| format!(" --data {p}"));
    let command = format!("cargo xtask ten-digits{data_flag} --scale {} --net {}", args.scale.name(), nets::Arch::from(args.net).name());
    let reference = smooth_mean(&results[1]);
    let [floor_single, floor_segments] = fit_floors(ds)?;
    let floor = |m: &BTreeMap<String, metrics::Summary>| -> BTreeMap<String, f64> { m.iter().map(|(d, s)| (d.clone(), s.mean)).collect() };
    let doc = serde_json::json!({
        "command": command,
        "machine": crate::machine(),
        "dataset": { "kind": ds.manifest.kind.name(), "digits": ds.manifest.digits, "per_digit": ds.manifest.per_digit, "test_samples": ds.manifest.splits.test.len() },
        "goal": "every digit's dtw_px with the segmented model within 1.5x the single-AL-DMP model's mean over 0, 6, 8, 9",
        "reference_dtw_px": reference,
        "models": results,
        "fit_floor_dtw_px": { "one_aldmp": floor(&floor_single), "segments": floor(&floor_segments) },
    });
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    write_atomic(&args.out.join(format!("{stem}.json")), (serde_json::to_string_pretty(&doc)? + "\n").as_bytes())?;
    let mut md = format!(
        "# All ten digits: segmented AL-DMPs against one AL-DMP and one time DMP\n\nWritten by `{command}` on {}. {}, digits 0-9, {} per digit, {} test images; all three models are {} trained the same way ({}, batch 140, early stopping on the validation loss). `dtw_px` (DTW cost / (n + m), px) of the whole predicted path against the whole ground-truth path, test split, mean ± std. Goal: every digit with the segmented model within 1.5 × the single-AL-DMP model's mean over 0, 6, 8, 9 ({reference:.3} px here, so {:.3} px).\n\n",
        crate::machine(),
        args.data.label(),
        ds.manifest.per_digit,
        ds.manifest.splits.test.len(),
        nets::Arch::from(args.net).name(),
        args.data.recipe().2,
        1.5 * reference
    );
    md += "| digit | segmented | one AL-DMP | one time DMP | segmented / reference | goal met | fit floor: one AL-DMP | fit floor: segments |\n|---|---|---|---|---|---|---|---|\n";
    for d in 0..10 {
        let key = d.to_string();
        let cell = |r: &ModelResult| r.per_digit.get(&key).map_or("—".into(), |s| format!("{:.3} ± {:.3}", s.mean, s.std));
        let ratio = results[0].per_digit.get(&key).map(|s| s.mean / reference);
        let (ratio_text, met) = ratio.map_or(("—".into(), "—"), |r| (format!("{r:.2}"), if r <= 1.5 { "yes" } else { "no" }));
        let fl = |m: &BTreeMap<String, metrics::Summary>| m.get(&key).map_or("—".into(), |s| format!("{:.4}", s.mean));
        md += &format!(
            "| {d} | {} | {} | {} | {ratio_text} | {met} | {} | {} |\n",
            cell(&results[0]),
            cell(&results[1]),
            cell(&results[2]),
            fl(&floor_single),
            fl(&floor_segments)
        );
    }
    let all = |r: &ModelResult| format!("{:.3} ± {:.3}", r.overall.mean, r.overall.std);
    md += &format!("| all | {} | {} | {} | | | | |\n\n", all(&results[0]), all(&results[1]), all(&results[2]));
    md += "The fit floors are the path-optimal fits the two AL-DMP models are trained towards (`aldmp_optimal`, and `segment_aldmp_optimal` joined at the corners), scored the same way: what each representation can do at best on these paths.\n\n";
    md += "| model | what | epochs (best) | early stop | train s | segment count right |\n|---|---|---|---|---|---|\n";
    for r in results {
        let acc = r.count_accuracy.map_or("—".into(), |a| format!("{:.1} %", 100.0 * a));
        md += &format!(
            "| {} | {} | {} ({}) | {} | {:.0} | {acc} |\n",
            r.id,
            r.what,
            r.epochs,
            r.best_epoch,
            if r.early_stopped { "yes" } else { "no" },
            r.train_seconds
        );
    }
    md +=
        &format!("\nExamples (two test images per digit, ground truth in green, the segmented model in red, one AL-DMP in blue): [{stem}.png]({stem}.png).\n");
    write_atomic(&args.out.join(format!("{stem}.md")), md.as_bytes())?;
    examples_png(&args.out.join(format!("{stem}.png")), ds, &predictions[0], &predictions[1])?;
    println!("wrote {}", args.out.join(format!("{stem}.{{json,md,png}}")).display());
    write_index(&args.out)
}

/// `ten_digits.{json,md}` in `out`: every `ten_digits_*.json` there, one row per run and model
/// (its command, data, mean `dtw_px` per digit), so the comparisons have one place to be read
/// from; rewritten after each run.
pub fn write_index(out: &Path) -> anyhow::Result<()> {
    let mut runs: Vec<(String, serde_json::Value)> = Vec::new();
    for entry in std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if name.starts_with("ten_digits_") && name.ends_with(".json") {
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            runs.push((name, serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?));
        }
    }
    runs.sort_by(|a, b| a.0.cmp(&b.0));
    let mut md = String::from(
        "# All ten digits: every run\n\nRewritten by each `cargo xtask ten-digits` run from the `ten_digits_*.json` files beside it (each file has its own command, machine, training and fit floors). Mean `dtw_px` of the whole path over the test split, per digit.\n\n",
    );
    md += "| results | data | model | 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | all |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut rows = Vec::new();
    for (name, doc) in &runs {
        let models: Vec<ModelResult> = serde_json::from_value(doc["models"].clone()).with_context(|| format!("{name}: no models"))?;
        let data = doc["dataset"]["kind"].as_str().unwrap_or("?");
        for m in &models {
            let digits: Vec<String> = (0..10).map(|d| m.per_digit.get(&d.to_string()).map_or("—".into(), |s| format!("{:.3}", s.mean))).collect();
            let stem = name.trim_end_matches(".json");
            md += &format!("| [{stem}]({stem}.md) | {data} | {} | {} | {:.3} |\n", m.id, digits.join(" | "), m.overall.mean);
            let per_digit: BTreeMap<&String, f64> = m.per_digit.iter().map(|(d, s)| (d, s.mean)).collect();
            rows.push(serde_json::json!({ "results": name, "command": doc["command"], "data": data, "model": m.id, "epochs": m.epochs, "dtw_px_mean": m.overall.mean, "per_digit_mean": per_digit }));
        }
    }
    write_atomic(&out.join("ten_digits.json"), (serde_json::to_string_pretty(&serde_json::json!({ "runs": rows }))? + "\n").as_bytes())?;
    write_atomic(&out.join("ten_digits.md"), md.as_bytes())?;
    Ok(())
}

/// Two test images per digit with the truth and two models' paths.
fn examples_png(out: &Path, ds: &Dataset, segmented: &[nalgebra::DMatrix<f64>], single: &[nalgebra::DMatrix<f64>]) -> anyhow::Result<()> {
    let test = &ds.manifest.splits.test;
    let (digits, images) = (ds.u8(synth::Array::Digit)?, ds.u8(synth::Array::Images)?);
    let (n, max) = (ds.manifest.image_size, u32::from(ds.manifest.kind.pixel_max()));
    let mut panels = Vec::new();
    for d in 0..10u8 {
        for (r, &i) in test.iter().enumerate().filter(|&(_, &i)| digits[i] == d).take(2) {
            let pixels = images[i * n * n..(i + 1) * n * n].iter().map(|&v| (u32::from(v) * 70 / max) as u8).collect();
            let curve =
                |label: &str, m: &nalgebra::DMatrix<f64>, color| Curve { label: label.into(), points: robot::plot::xy_points(m), color, mark_start: true };
            panels.push(ImagePanel {
                title: format!("{d} (test {i})"),
                width: n,
                height: n,
                pixels,
                curves: vec![
                    curve("truth", &ds.path(i)?, (44, 160, 44)),
                    curve("segmented", &segmented[r], (214, 39, 40)),
                    curve("one AL-DMP", &single[r], (31, 119, 180)),
                ],
            });
        }
    }
    robot::plot::image_grid_png(out, &panels, 5, 200)?;
    Ok(())
}
