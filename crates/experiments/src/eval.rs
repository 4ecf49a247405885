//! `cargo xtask eval`: DTW of a trained run on a dataset split (and at extra image sizes),
//! written as JSON and Markdown into the run folder, with a PNG of the best, median and
//! worst examples.

use crate::Part;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use candle_core::Tensor;
use nets::Model;
use robot::plot::{Curve, Panel};

use crate::fsutil::write_atomic;
use crate::{Device, Split};

/// What `eval` measures and where it writes (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// Run folder (from train) or model folder (models/…); for the checks of a model that
    /// finds the digit itself, `None` is the shipped model ([`crate::default_model_dir`]).
    pub run: Option<PathBuf>,
    /// Dataset folder (with `run`, when no check is asked for).
    pub dataset: Option<PathBuf>,
    /// Measure on real handwriting instead (MNIST digits on real photos, built from data/ in
    /// the repository; path-to-ink precision and coverage) and write
    /// docs/results/real_handwriting.{json,md,png}.
    pub real: bool,
    /// Measure on generated scenes with a known answer instead (the digit at a random place
    /// and size; DTW, locator error) and write docs/results/scenes.{json,md}.
    pub scenes: bool,
    /// Measure the motion on real writers instead: their tablet recordings in this folder
    /// ([`crate::pen::DEFAULT_DIR`] by default; not part of the repository), drawn in two renderings and traced as
    /// `predict` traces them, against the writer's own pen path (DTW, shape, start, strokes);
    /// writes docs/results/pen.{json,md,png} (pen_tuning.* for the tuning part).
    pub pen: Option<PathBuf>,
    /// Photos of numbers (2–6 digits by one held-out writer of this folder of pen recordings
    /// on a sheet in a cluttered 480×320 photo), read as `predict`
    /// reads them; writes docs/results/numbers.{json,md,png} (numbers_tuning.* for the tuning part).
    pub numbers: Option<PathBuf>,
    /// With `numbers`: how many photos (the first of the part's fixed sequence).
    pub photos: usize,
    /// With `pen`, `numbers` or `real`: the part measured (writers; for `real`, MNIST examples,
    /// photos and seed), the tuning part (every decision is made on it) or the report part
    /// (nothing is decided on it).
    pub part: Part,
    /// With `pen`: more model folders measured beside `run`, as baselines.
    pub baseline: Vec<PathBuf>,
    /// With `real`: the digits to measure (the check has 50 of each of 0–9;
    /// the images of a digit depend on which digits are listed before it).
    pub digits: Vec<u8>,
    /// With `real`, `scenes` or a model that finds the digit itself: keep the network's own
    /// paths, not snapped onto the ink (what `predict --no-snap` does).
    pub no_snap: bool,
    /// Where the checks and a model that finds the digit itself (on `dataset`'s test split:
    /// table2_pipeline.{json,md}) write their results.
    pub results: PathBuf,
    /// Which split.
    pub split: Split,
    /// Extra image sizes of the test split to evaluate (needs a dataset generated with these
    /// sizes).
    pub sizes: Vec<usize>,
    /// Use the last checkpoint instead of the best.
    pub last: bool,
    /// More runs of the same head, DMP constants and input size: the networks' raw outputs
    /// are averaged with `run`'s and the mean is scored (an ensemble); reports are named
    /// `…_ensemble_K`.
    pub ensemble: Vec<PathBuf>,
    /// With `pen`, `numbers` or `real`: how each measured model's ensemble networks are
    /// joined, in place of their own ([`nets::Combine::default`]).
    pub combine: Option<nets::Combine>,
    /// Where the networks run.
    pub device: Device,
}

impl Default for Options {
    /// Nothing chosen yet (no run, dataset or check), the best checkpoint of the test split on
    /// the CPU, the real-handwriting check's digits, results into `docs/results`.
    fn default() -> Options {
        Options {
            run: None,
            dataset: None,
            real: false,
            scenes: false,
            pen: None,
            numbers: None,
            photos: crate::numbers::PHOTOS,
            part: Part::Report,
            baseline: Vec::new(),
            digits: crate::real::DIGITS.to_vec(),
            no_snap: false,
            results: PathBuf::from("docs/results"),
            split: Split::Test,
            sizes: Vec::new(),
            last: false,
            ensemble: Vec::new(),
            combine: None,
            device: Device::Cpu,
        }
    }
}

impl Options {
    fn checkpoint(&self) -> nets::Checkpoint {
        if self.last { nets::Checkpoint::Last } else { nets::Checkpoint::Best }
    }

    /// `path`'s model as the checks measure it: its `combine` set where one is asked for.
    fn load(&self, path: &Path, device: &candle_core::Device) -> anyhow::Result<Model> {
        let mut model = Model::load(path, self.checkpoint(), device).with_context(|| format!("loading the model {}", path.display()))?;
        if let Some(c) = self.combine {
            c.check()?;
            model.combine = c;
        }
        Ok(model)
    }
}

/// Runs the measurement `args` asks for and writes its reports.
pub fn run(args: &Options) -> anyhow::Result<()> {
    let device = args.device.open()?;
    let part = match args.part {
        Part::Tuning => synth::pen::WriterPart::Validation,
        Part::Report => synth::pen::WriterPart::Test,
    };
    if let Some(dir) = &args.numbers {
        let path = args.run.clone().unwrap_or_else(crate::default_model_dir);
        let predictor = im2path::Predictor::from_model(args.load(&path, &device)?, path.display().to_string());
        return crate::numbers::run(&predictor, dir, part, args.photos, &args.results);
    }
    if let Some(dir) = &args.pen {
        let first = args.run.clone().unwrap_or_else(crate::default_model_dir);
        let mut models = Vec::new();
        for path in std::iter::once(first).chain(args.baseline.iter().cloned()) {
            let model = args.load(&path, &device)?;
            if !model.dataset_kind.crop_frame() {
                bail!("{}: the pen check needs a model that finds the digit itself; this one was trained on {}", path.display(), model.dataset_kind.name());
            }
            let name = path.display().to_string();
            models.push((path, im2path::Predictor::from_model(model, name)));
        }
        return crate::pen::run(&models, dir, part, &args.results, (!args.no_snap).then(nets::SnapOptions::default));
    }
    if args.real || args.scenes {
        let dir = args.run.clone().unwrap_or_else(crate::default_model_dir);
        let model = args.load(&dir, &device)?;
        if !model.dataset_kind.crop_frame() {
            bail!(
                "{}: the real-handwriting and scene checks need a model that finds the digit itself (trained on handwriting crops); this one was trained on {}",
                dir.display(),
                model.dataset_kind.name()
            );
        }
        let snap = (!args.no_snap).then(nets::SnapOptions::default);
        return if args.real {
            crate::real::run(&im2path::Predictor::from_model(model, dir.display().to_string()), &dir, &args.results, &args.digits, args.part, snap)
        } else {
            crate::scenes::run(&model, &dir, &args.results, args.part, snap)
        };
    }
    let (Some(run_dir), Some(dataset)) = (&args.run, &args.dataset) else {
        bail!("a run folder and a dataset folder are needed (or one of the real, scene, pen or number checks)")
    };
    let trained_on = Model::trained_on(run_dir, args.checkpoint())?;
    if nets::Frame::of(trained_on) == nets::Frame::Crop {
        // A model that finds the digit itself is measured as `predict` runs it, on whole
        // images; nothing is written into its folder.
        if args.split != Split::Test {
            bail!("a model that finds the digit itself is measured on the test split only");
        }
        let model = Model::load(run_dir, args.checkpoint(), &device)?;
        let ds = synth::Dataset::read(dataset)?;
        return crate::pipeline::run(&model, run_dir, &ds, dataset, &args.sizes, &args.results, (!args.no_snap).then(nets::SnapOptions::default));
    }
    // Reports go into the run folder: not while a training writes its checkpoints there.
    let _lock = crate::fsutil::DirLock::acquire(run_dir)?;
    // Loaded under the lock: not mid-write.
    let mut model = Model::load(run_dir, args.checkpoint(), &device)?;
    add_members(&mut model, run_dir, &args.ensemble, args.checkpoint(), &device)?;
    let ds = synth::Dataset::read(dataset)?;
    let sizes = args.sizes.clone();
    let mut jobs: Vec<(String, Tensor, Vec<usize>)> = Vec::new();
    if sizes.is_empty() {
        let indices = match args.split {
            Split::Train => ds.manifest.splits.train.clone(),
            Split::Validation => ds.manifest.splits.validation.clone(),
            Split::Test => ds.manifest.splits.test.clone(),
        };
        let data = nets::Data::load(&ds, model.train.net.head, &device)?;
        let idx = Tensor::from_vec(indices.iter().map(|&i| i as u32).collect::<Vec<_>>(), indices.len(), &device)?;
        jobs.push((format!("eval_{}", args.split.name()), data.images.index_select(&idx, 0)?, indices));
    } else {
        if args.split != Split::Test {
            bail!("extra image sizes are evaluated on the test split only");
        }
        for size in sizes {
            let (images, indices) = nets::sized_images(&ds, size, &device)?;
            jobs.push((format!("eval_test_{size}"), images, indices));
        }
    }
    println!("| images | samples | dtw_px (mean ± std) | dtw_mean_aligned_px (mean ± std) |\n|---|---|---|---|");
    for (name, images, indices) in jobs {
        let params = nets::predict_for(&model, &ds, &images)?;
        let (report, predicted) = nets::score(&ds, model.train.net.output(), &params, &indices, args.split.name(), images.dim(3)?)?;
        let name = if model.members.is_empty() { name } else { format!("{name}_ensemble_{}", model.members.len() + 1) };
        write_report_of(run_dir, &args.ensemble, &name, &report, &model, dataset)?;
        examples_png(&run_dir.join(format!("{name}.png")), &ds, &report, &predicted)?;
        let (a, b) = (&report.overall.dtw_px, &report.overall.dtw_mean_aligned_px);
        println!("| {0}×{0} | {1} | {2:.4} ± {3:.4} | {4:.4} ± {5:.4} |", report.image_size, report.samples.len(), a.mean, a.std, b.mean, b.std);
    }
    println!("reports in {}", run_dir.display());
    Ok(())
}

/// Adds the ensemble's other members to `model` (of `run`, whose lock the caller holds;
/// `Model::add_member` checks that their raw outputs mean the same thing).
fn add_members(model: &mut Model, run: &Path, runs: &[PathBuf], checkpoint: nets::Checkpoint, device: &candle_core::Device) -> anyhow::Result<()> {
    let same = |a: &Path, b: &Path| a.canonicalize().ok().is_some_and(|a| b.canonicalize().ok() == Some(a));
    for dir in runs {
        let _lock = if same(dir, run) { None } else { Some(crate::fsutil::DirLock::acquire(dir)?) };
        let m = Model::load(dir, checkpoint, device).with_context(|| format!("loading the ensemble member {}", dir.display()))?;
        model.add_member(m, &dir.display().to_string())?;
    }
    Ok(())
}

/// The images at `indices` of a batch of images (`index_select` along the first axis).
pub fn select(images: &Tensor, indices: &[usize]) -> anyhow::Result<Tensor> {
    let idx = Tensor::from_vec(indices.iter().map(|&i| i as u32).collect::<Vec<_>>(), indices.len(), images.device())?;
    Ok(images.index_select(&idx, 0)?)
}

/// Writes `run/NAME.{json,md}`: `report` of `model` on `dataset`.
pub fn write_report(run: &Path, name: &str, report: &nets::Report, model: &Model, dataset: &Path) -> anyhow::Result<()> {
    write_report_of(run, &[], name, report, model, dataset)
}

/// [`write_report`] of the ensemble of `run` and `members`.
fn write_report_of(run: &Path, members: &[PathBuf], name: &str, report: &nets::Report, model: &Model, dataset: &Path) -> anyhow::Result<()> {
    let t = &model.train;
    let mut command = format!("cargo xtask eval --run {} --dataset {}", run.display(), dataset.display());
    if !members.is_empty() {
        command += &format!(" --ensemble {}", members.iter().map(|m| m.display().to_string()).collect::<Vec<_>>().join(","));
    }
    let doc = serde_json::json!({
        "command": command,
        "net": t.net.arch.name(), "head": t.net.head, "loss": t.loss,
        "report": report,
    });
    write_atomic(&run.join(format!("{name}.json")), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let mut md = format!(
        "# {} ({:?} head, {:?} loss) on {} — {} split, {}×{} images\n\n| digit | samples | dtw_px | dtw_mean_aligned_px |\n|---|---|---|---|\n",
        t.net.arch.name(),
        t.net.head,
        t.loss,
        dataset.display(),
        report.split,
        report.image_size,
        report.image_size
    );
    let row = |label: &str, s: &metrics::DtwSummary| {
        format!(
            "| {label} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} |\n",
            s.dtw_px.count, s.dtw_px.mean, s.dtw_px.std, s.dtw_mean_aligned_px.mean, s.dtw_mean_aligned_px.std
        )
    };
    for (digit, s) in &report.per_digit {
        md += &row(digit, s);
    }
    md += &row("**all**", &report.overall);
    write_atomic(&run.join(format!("{name}.md")), md.as_bytes())?;
    Ok(())
}

/// Draws the best, median and worst of `report`'s samples (truth and prediction) into `out`.
pub fn examples_png(out: &Path, ds: &synth::Dataset, report: &nets::Report, predicted: &[nalgebra::DMatrix<f64>]) -> anyhow::Result<()> {
    let mut order: Vec<usize> = (0..report.samples.len()).collect();
    order.sort_by(|&a, &b| report.samples[a].dtw_px.total_cmp(&report.samples[b].dtw_px));
    let picks = [("best", order[0]), ("median", order[order.len() / 2]), ("worst", order[order.len() - 1])];
    let panels: Vec<Panel> = picks
        .iter()
        .map(|&(label, k)| {
            let s = &report.samples[k];
            let truth = ds.path(s.index)?;
            Ok(Panel {
                title: format!("{label}: digit {} #{}, {:.3} px", s.digit, s.index, s.dtw_px),
                curves: vec![
                    Curve { label: "ground truth".into(), points: robot::plot::xy_points(&truth), color: (150, 150, 150), mark_start: true },
                    Curve { label: "prediction".into(), points: robot::plot::xy_points(&predicted[k]), color: (214, 39, 40), mark_start: false },
                ],
                y_down: true,
            })
        })
        .collect::<anyhow::Result<_>>()
        .context("drawing examples")?;
    robot::plot::paths_png(out, &panels, 360)?;
    Ok(())
}
