//! `cargo xtask ship`: a trained run → a model folder under `models/` that `predict` can use
//! without a run folder: the weights without optimizer state (`best.safetensors`, with the
//! run's metadata) and `model.json` with what a user needs to trust it — the layer table,
//! DMP constants, standardization, training configuration, dataset manifest and hash, the
//! test DTW per digit, the scenes per input and digit size, and a check figure that the
//! test suite re-measures.

use std::path::PathBuf;

use anyhow::{Context, bail};
use nets::Model;
use synth::{DatasetKind, GenOptions};

/// The settings of `ship` (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// The run folder (from train).
    pub run: PathBuf,
    /// The dataset it was trained on (its test split is measured).
    pub dataset: PathBuf,
    /// The model folder to write.
    pub out: PathBuf,
    /// More runs of the same head, input and data (other seeds): shipped beside the first as
    /// an ensemble ([`nets::member_file`]), their raw outputs averaged.
    pub members: Vec<PathBuf>,
}

/// The small generated set whose DTW `model.json` records and the test suite re-measures:
/// `handwriting`, digits 0, 6, 8, 9, this many per digit, this seed, every sample.
pub const CHECK_PER_DIGIT: usize = 10;
/// Seed of the check set (not the training seed, 1).
pub const CHECK_SEED: u64 = 7;

/// The mean DTW (px, crop grid) of `model` on the check set.
pub fn check_dtw(model: &Model) -> anyhow::Result<nets::Report> {
    let opts = GenOptions { per_digit: CHECK_PER_DIGIT, seed: CHECK_SEED, ..GenOptions::new(DatasetKind::Handwriting) };
    let ds = synth::generate(&opts, &|_| {})?;
    let data = nets::Data::load(&ds, model.train.net.head, &candle_core::Device::Cpu)?;
    let all: Vec<usize> = (0..ds.len()).collect();
    Ok(nets::evaluate(model, &ds, &data.images, &all, "check")?.0)
}

/// The epochs `run` trained: its log's lines, or where it is a model folder shipped before (to
/// be shipped again with members, say), its card's record.
fn epochs_run(run: &std::path::Path) -> anyhow::Result<usize> {
    let log = run.join("log.jsonl");
    if !log.is_file() {
        if let Some(card) = im2path::ModelCard::read(run)? {
            return Ok(card.epochs_run);
        }
    }
    let text = std::fs::read_to_string(&log).with_context(|| format!("reading {}", log.display()))?;
    Ok(text.lines().filter(|l| serde_json::from_str::<serde_json::Value>(l).is_ok()).count())
}

/// Exports each of `args.members`' best checkpoints into the model folder as an ensemble
/// member (trained on the data of hash `hash`), and removes the folder's members beyond them.
fn export_members(args: &Options, hash: &str) -> anyhow::Result<Vec<im2path::MemberRecord>> {
    let mut records = Vec::new();
    for (k, run) in args.members.iter().enumerate() {
        let member = Model::load(run, nets::Checkpoint::Best, &candle_core::Device::Cpu).with_context(|| format!("loading the member {}", run.display()))?;
        if member.dataset_hash != hash {
            bail!("{} was not trained on {} (dataset hashes differ)", run.display(), args.dataset.display());
        }
        let file = nets::member_file(k + 1);
        Model::export(run, &args.out.join(&file))?;
        records.push(im2path::MemberRecord { file, run: run.clone(), train: member.train.clone(), dataset_hash: member.dataset_hash.clone() });
    }
    for k in args.members.len() + 1.. {
        let stale = args.out.join(nets::member_file(k));
        if !stale.is_file() {
            break;
        }
        std::fs::remove_file(&stale).with_context(|| format!("removing {}", stale.display()))?;
    }
    Ok(records)
}

/// Exports the run's best checkpoint into the model folder, measures it and writes its `model.json`.
pub fn run(args: &Options) -> anyhow::Result<()> {
    let ds = synth::Dataset::read(&args.dataset)?;
    let run_model = Model::load(&args.run, nets::Checkpoint::Best, &candle_core::Device::Cpu)?;
    if run_model.dataset_hash != nets::dataset_hash(&ds) {
        bail!("{} was not trained on {} (dataset hashes differ)", args.run.display(), args.dataset.display());
    }
    let _lock = crate::fsutil::DirLock::acquire(&args.out)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    Model::export(&args.run, &args.out.join("best.safetensors"))?;
    let members = export_members(args, &run_model.dataset_hash)?;
    let model = Model::load(&args.out, nets::Checkpoint::Best, &candle_core::Device::Cpu)?;
    let data = nets::Data::load(&ds, model.train.net.head, &candle_core::Device::Cpu)?;
    let test = ds.manifest.splits.test.clone();
    let idx = candle_core::Tensor::from_vec(test.iter().map(|&i| i as u32).collect::<Vec<_>>(), test.len(), &candle_core::Device::Cpu)?;
    let (report, _) = nets::evaluate(&model, &ds, &data.images.index_select(&idx, 0)?, &test, "test")?;
    let scenes: Vec<crate::scenes::CellResult> = if model.dataset_kind.crop_frame() {
        crate::scenes::cells()
            .into_iter()
            .map(|c| crate::scenes::measure(&model, c, 25, crate::Part::Tuning, Some(nets::SnapOptions::default())))
            .collect::<anyhow::Result<_>>()?
    } else {
        Vec::new()
    };
    let check = check_dtw(&model)?;
    // The manifest without its split indices (tens of thousands of numbers; the dataset's
    // own manifest has them).
    let mut manifest = serde_json::to_value(&ds.manifest)?;
    manifest.as_object_mut().map(|m| m.remove("splits"));
    let epochs_run = epochs_run(&args.run)?;
    // Shipping new weights into a folder with a verifier or a reader keeps them (they read
    // crops, not the network) and their records.
    let old = im2path::ModelCard::read(&args.out).ok().flatten();
    let kept = |file: &str, record: Option<im2path::PartRecord>| record.filter(|_| args.out.join(file).is_file());
    let card = im2path::ModelCard {
        format: im2path::MODEL_CARD_FORMAT.into(),
        format_version: im2path::MODEL_CARD_VERSION,
        name: args.out.file_name().map(|n| n.to_string_lossy().to_string()),
        weights: "best.safetensors (f32; the same metadata as a run's checkpoint, without optimizer state)".into(),
        frame: nets::Frame::of(model.dataset_kind),
        net: model.train.net.clone(),
        parameters: model.net.parameter_count(),
        layers: model.train.net.layers(),
        dmp_config: model.dmp.clone(),
        standardizer: model.standardizer.clone(),
        train: model.train.clone(),
        epochs_run,
        dataset: im2path::TrainingData { folder: args.dataset.clone(), hash: model.dataset_hash.clone(), manifest },
        test_split: im2path::TestSplit { dtw_px: report.overall, per_digit: report.per_digit.clone(), unit: "pixels of the 40×40 crop grid".into() },
        scenes: scenes.iter().map(serde_json::to_value).collect::<Result<_, _>>()?,
        check: im2path::Check { kind: synth::DatasetKind::Handwriting, per_digit: CHECK_PER_DIGIT, seed: CHECK_SEED, dtw_px_mean: check.overall.dtw_px.mean },
        machine: crate::machine(),
        verifier: kept(nets::VERIFIER_FILE, old.as_ref().and_then(|c| c.verifier.clone())),
        reader: kept(nets::READER_FILE, old.as_ref().and_then(|c| c.reader.clone())),
        reader_members: old.map_or(Vec::new(), |c| c.reader_members).into_iter().filter(|r| args.out.join(&r.file).is_file()).collect(),
        members,
    };
    card.write(&args.out)?;
    let size = std::fs::metadata(args.out.join("best.safetensors"))?.len();
    println!(
        "shipped {} ({} KB): test dtw_px {:.4} ± {:.4} on {} samples; check set {:.4}",
        args.out.display(),
        size / 1024,
        report.overall.dtw_px.mean,
        report.overall.dtw_px.std,
        test.len(),
        check.overall.dtw_px.mean
    );
    Ok(())
}
