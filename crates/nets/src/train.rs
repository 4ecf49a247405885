//! The training loop: mini-batch Adam, early stopping on the validation loss, atomic
//! checkpoints every epoch, exact resume.
//!
//! A run folder holds `config.json` (what was asked), `last.safetensors` (weights, Adam
//! moments and the training state after the last finished epoch), `best.safetensors` (the
//! weights of the best validation loss) and `log.jsonl` (one line per epoch). The shuffle of
//! epoch `e` is drawn from `(seed, e)`, so the whole RNG state is the seed and the epoch
//! number, and a resumed run retraces the uninterrupted one exactly.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use synth::Dataset;

use crate::checkpoint;
use crate::loss::{PathLoss, Standardizer, parameter_loss};
use crate::model::{Net, NetConfig};
use crate::optim::{Adam, AdamConfig};
use crate::{Data, Error};
use files::write_atomic;

/// Largest mini-batch a training accepts.
pub const MAX_BATCH: usize = 4096;

/// Which loss to train with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LossKind {
    /// Eq 24 on standardized parameters (or its time-DMP twin).
    Param,
    /// Eq 25, `Φ·p` against the resampled path (or the trajectory loss for time DMPs).
    Path,
}

/// How the learning rate moves over a run, epoch by epoch (so a resumed run follows it
/// exactly).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum LrSchedule {
    /// The configured rate throughout (the original).
    #[default]
    Constant,
    /// A linear warm-up over the first `warmup` epochs, then a cosine decay to `floor` × the
    /// configured rate at the last epoch of the budget (`TrainConfig::epochs`).
    WarmupCosine {
        /// Warm-up epochs.
        warmup: usize,
        /// Final rate as a fraction of the configured one.
        floor: f64,
    },
}

impl LrSchedule {
    /// The factor on the configured rate in `epoch` (from 1) of `epochs`.
    pub fn factor(&self, epoch: usize, epochs: usize) -> f64 {
        match *self {
            LrSchedule::Constant => 1.0,
            LrSchedule::WarmupCosine { warmup, floor } => {
                if epoch <= warmup {
                    return epoch as f64 / (warmup + 1) as f64;
                }
                let span = epochs.saturating_sub(warmup).max(1) as f64;
                let t = ((epoch - warmup - 1) as f64 / (span - 1.0).max(1.0)).min(1.0);
                floor + (1.0 - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

/// Fresh training samples every epoch, drawn from the generator that made the dataset
/// (same kind, digits, image size, DMP constants, composite, procedural backgrounds), instead
/// of the dataset's fixed training split; path loss only. Epoch `e`'s samples come from the
/// seed `(seed, e)`, so a resumed run sees the same data. The validation split (the model
/// selection) and the test split stay the dataset's own. Procedural backgrounds are drawn
/// from each epoch's seed too, so they are new images, never the dataset's test backgrounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FreshData {
    /// Samples per digit generated for each epoch (all of them are trained on).
    pub per_digit: usize,
    /// Seed of the epochs' samples (disjoint from the dataset's own seed by construction).
    pub seed: u64,
}

/// Everything that defines a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The network (its input size is the dataset's image size).
    pub net: NetConfig,
    /// The loss.
    pub loss: LossKind,
    /// Largest number of epochs.
    pub epochs: usize,
    /// Stop after this many epochs without a better validation loss (the original: 60).
    pub patience: usize,
    /// Mini-batch size (the original: 140).
    pub batch: usize,
    /// Optimizer settings.
    pub adam: AdamConfig,
    /// Seed of the initialization and of every shuffle.
    pub seed: u64,
    /// Learning-rate schedule (default: constant, the original).
    #[serde(default)]
    pub schedule: LrSchedule,
    /// Fresh samples every epoch instead of the fixed training split (default: none).
    #[serde(default)]
    pub fresh: Option<FreshData>,
}

/// One finished epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training loss over the epoch's batches.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// With the parameter loss: eq 24 on the validation split on raw (not standardized)
    /// parameters, the paper's figure; `val_loss` is eq 24 on standardized ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_param_raw: Option<f64>,
    /// Whether this epoch improved on the best validation loss.
    pub best: bool,
    /// Wall time of the epoch (training and validation), seconds.
    pub seconds: f64,
    /// Training samples per second.
    pub samples_per_second: f64,
}

/// Training state saved with every checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct State {
    epoch: usize,
    steps: u64,
    best_val: f64,
    best_epoch: usize,
    stale_epochs: usize,
    history: Vec<EpochLog>,
}

/// Progress reports for a caller's progress bar.
#[derive(Debug)]
pub enum Event<'a> {
    /// An epoch begins with this many batches.
    EpochStart {
        /// Epoch number.
        epoch: usize,
        /// Batches in it.
        batches: usize,
    },
    /// A batch finished with this loss.
    Batch {
        /// Batches done in this epoch.
        done: usize,
        /// Its loss.
        loss: f64,
    },
    /// An epoch finished.
    EpochEnd(&'a EpochLog),
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The run folder.
    pub dir: PathBuf,
    /// Epochs finished.
    pub epochs: usize,
    /// Best validation loss and its epoch.
    pub best_val: f64,
    /// Epoch of the best validation loss.
    pub best_epoch: usize,
    /// Whether early stopping ended it.
    pub early_stopped: bool,
    /// Per-epoch log.
    pub history: Vec<EpochLog>,
}

/// Hash of a dataset's manifest (FNV-1a of its JSON), recorded in checkpoints.
pub fn dataset_hash(ds: &Dataset) -> String {
    let text = serde_json::to_string(&ds.manifest).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// What the loss compares the network's output with.
enum Objective {
    /// Standardized and raw targets.
    Param(Tensor, Tensor),
    Path(PathLoss),
}

/// The run description stored in `config.json` and every checkpoint.
pub(crate) fn run_meta(cfg: &TrainConfig, standardizer: &Standardizer, ds: &Dataset) -> serde_json::Value {
    json!({
        "train": cfg,
        "standardizer": standardizer,
        "dmp_config": ds.manifest.dmp_config,
        "dataset_hash": dataset_hash(ds),
        "dataset_kind": ds.manifest.kind,
        "image_size": ds.manifest.image_size,
    })
}

/// The seed of epoch `epoch`'s random choices (its shuffle, its fresh samples): the whole RNG
/// state of a run is its seeds and the epoch number, which is what makes resume exact.
fn epoch_seed(seed: u64, epoch: usize) -> u64 {
    seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Epoch `epoch`'s fresh samples (see [`FreshData`]).
fn fresh_dataset(ds: &Dataset, fresh: FreshData, epoch: usize) -> Result<Dataset, Error> {
    let m = &ds.manifest;
    let backgrounds = match m.backgrounds.source.as_str() {
        "none" => synth::BackgroundSource::default(),
        "procedural" => synth::BackgroundSource::Procedural { count: m.backgrounds.train_ids.len() + m.backgrounds.test_ids.len() },
        other => return Err(Error::Config(format!("fresh samples need procedural backgrounds; this dataset's are {other}"))),
    };
    let opts = synth::GenOptions {
        kind: m.kind,
        per_digit: fresh.per_digit,
        digits: m.digits.clone(),
        seed: epoch_seed(fresh.seed, epoch),
        image_size: m.image_size,
        sizes: Vec::new(),
        backgrounds,
        resample_points: m.resample_points,
        dmp: m.dmp_config.clone(),
        composite: m.composite,
    };
    Ok(synth::generate(&opts, &|_| {})?)
}

/// Whether [`train`] starts a run or continues one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new run in an empty (or absent) folder; a folder holding a run is refused.
    Fresh,
    /// Continue the run in the folder from its `last.safetensors`, exactly where it stopped;
    /// refused when its settings differ.
    Resume,
}

/// Trains (or, with [`Start::Resume`], continues) a run in `dir`.
pub fn train(dir: &Path, cfg: &TrainConfig, ds: &Dataset, start: Start, device: &Device, observe: &mut dyn FnMut(Event<'_>)) -> Result<Summary, Error> {
    let resume = start == Start::Resume;
    cfg.net.validate()?;
    if cfg.batch == 0 || cfg.epochs == 0 || cfg.patience == 0 {
        return Err(Error::Config("--batch, --epochs and --patience must be at least 1".into()));
    }
    // A batch's activations grow with its size (CIMEDNet at 120 px holds ~20 MB per sample):
    // checked here rather than found out by the out-of-memory killer.
    if cfg.batch > MAX_BATCH {
        return Err(Error::Config(format!("--batch {} is over the limit of {MAX_BATCH} (the original uses 140)", cfg.batch)));
    }
    let a = &cfg.adam;
    if !(a.lr.is_finite() && a.lr > 0.0) {
        return Err(Error::Config(format!("--lr must be finite and positive, got {}", a.lr)));
    }
    if !(a.weight_decay.is_finite() && a.weight_decay >= 0.0) {
        return Err(Error::Config(format!("--weight-decay must be finite and at least 0, got {}", a.weight_decay)));
    }
    if ds.manifest.splits.train.is_empty() || ds.manifest.splits.validation.is_empty() {
        return Err(Error::Config(format!(
            "the dataset's training and validation splits must both hold samples (they hold {} and {}); generate more per digit",
            ds.manifest.splits.train.len(),
            ds.manifest.splits.validation.len()
        )));
    }
    if cfg.net.input != ds.manifest.image_size {
        return Err(Error::Config(format!(
            "the network is configured for {0}×{0} inputs but the dataset's images are {1}×{1}",
            cfg.net.input, ds.manifest.image_size
        )));
    }
    if cfg.net.n_basis != ds.manifest.dmp_config.n_basis {
        return Err(Error::Config("the network's basis size differs from the dataset's DMP constants".into()));
    }
    if let Some(f) = cfg.fresh {
        if cfg.loss != LossKind::Path {
            return Err(Error::Config("fresh samples every epoch are for the path loss only".into()));
        }
        if f.per_digit == 0 {
            return Err(Error::Config("fresh samples: per_digit must be at least 1".into()));
        }
    }
    let data = Data::load(ds, cfg.net.head, device)?;
    if data.p != cfg.net.layout().len() {
        return Err(Error::Config(format!("dataset targets have {} parameters, the head outputs {}", data.p, cfg.net.layout().len())));
    }
    let splits = &ds.manifest.splits;
    let standardizer = Standardizer::fit(&data.params, data.p, &splits.train)?;
    let objective = match cfg.loss {
        LossKind::Param => {
            let raw = Tensor::from_vec(data.params.iter().map(|&v| v as f32).collect::<Vec<_>>(), (data.len(), data.p), device)?;
            Objective::Param(standardizer.standardize(&raw)?, raw)
        }
        LossKind::Path => {
            let solver = dmp::Solver::new(data.dmp.clone())?;
            Objective::Path(PathLoss::new(&solver.sensitivities(cfg.net.head, &data.grid, cfg.net.dim)?, device)?)
        }
    };
    let meta = run_meta(cfg, &standardizer, ds);
    let last_path = dir.join("last.safetensors");
    let best_path = dir.join("best.safetensors");

    let (net, mut adam, mut state) = if resume {
        if !last_path.exists() {
            return Err(Error::Checkpoint(format!("nothing to resume: {} does not exist (start without --resume)", last_path.display())));
        }
        let (tensors, saved) = checkpoint::load(&last_path, device)?;
        let mut saved_run = saved["run"].clone();
        // Read back through the current type, so that settings added since (with defaults,
        // such as the schedule) compare equal to what older checkpoints meant.
        if let Ok(saved_train) = serde_json::from_value::<TrainConfig>(saved_run["train"].clone()) {
            saved_run["train"] = json!(saved_train);
        }
        let mut expected = meta.clone();
        // The epoch budget may change between sessions (unless a schedule depends on it);
        // nothing else may.
        if cfg.schedule == LrSchedule::Constant {
            saved_run["train"]["epochs"] = json!(cfg.epochs);
            expected["train"]["epochs"] = json!(cfg.epochs);
        }
        if saved_run != expected {
            let differs: Vec<String> = ["train", "standardizer", "dmp_config", "dataset_hash", "dataset_kind", "image_size"]
                .iter()
                .filter(|k| saved_run[**k] != expected[**k])
                .map(|k| k.to_string())
                .collect();
            return Err(Error::Checkpoint(format!(
                "{} was trained with other settings ({} differ); refusing to resume",
                last_path.display(),
                differs.join(", ")
            )));
        }
        let (mut weights, mut m, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for (name, t) in tensors {
            if let Some(rest) = name.strip_prefix("adam.m.") {
                m.push((rest.to_string(), t));
            } else if let Some(rest) = name.strip_prefix("adam.v.") {
                v.push((rest.to_string(), t));
            } else {
                weights.push((name, t));
            }
        }
        let net = Net::from_tensors(cfg.net.clone(), weights)?;
        let mut adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), cfg.adam)?;
        let order = |list: Vec<(String, Tensor)>| -> Result<Vec<Tensor>, Error> {
            net.params()
                .iter()
                .map(|(name, _)| {
                    list.iter().find(|(n, _)| n == name).map(|(_, t)| t.clone()).ok_or_else(|| Error::Checkpoint(format!("no optimizer state for {name}")))
                })
                .collect()
        };
        let state: State = serde_json::from_value(saved["state"].clone()).map_err(|e| Error::Checkpoint(e.to_string()))?;
        adam.restore(order(m)?, order(v)?, state.steps)?;
        (net, adam, state)
    } else {
        if last_path.exists() {
            return Err(Error::Config(format!("{} already holds a run; pass --resume or choose another folder", dir.display())));
        }
        std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
        let net = Net::new(cfg.net.clone(), cfg.seed, device)?;
        let adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), cfg.adam)?;
        let state = State { epoch: 0, steps: 0, best_val: f64::INFINITY, best_epoch: 0, stale_epochs: 0, history: Vec::new() };
        (net, adam, state)
    };
    write_atomic(&dir.join("config.json"), serde_json::to_string_pretty(&meta).unwrap_or_default().as_bytes())?;

    // `paths` are the path targets of the rows `idx` index (the dataset's, or an epoch's
    // fresh samples'); parameter targets are always the dataset's.
    let loss_of = |pred: &Tensor, paths: &Tensor, idx: &Tensor| -> Result<Tensor, Error> {
        match &objective {
            Objective::Param(targets, _) => parameter_loss(pred, &targets.index_select(idx, 0)?),
            Objective::Path(pl) => pl.loss(&standardizer.raw(pred)?, &paths.index_select(idx, 0)?),
        }
    };
    let index_tensor = |rows: &[usize]| Tensor::from_vec(rows.iter().map(|&r| r as u32).collect::<Vec<_>>(), rows.len(), device);
    let mut early_stopped = false;
    while state.epoch < cfg.epochs {
        if state.stale_epochs >= cfg.patience {
            early_stopped = true;
            break;
        }
        let epoch = state.epoch + 1;
        let start = Instant::now();
        adam.set_lr(cfg.adam.lr * cfg.schedule.factor(epoch, cfg.epochs));
        let fresh = match cfg.fresh {
            Some(f) => {
                let d = Data::load(&fresh_dataset(ds, f, epoch)?, cfg.net.head, device)?;
                let rows: Vec<usize> = (0..d.len()).collect();
                Some((d, rows))
            }
            None => None,
        };
        let (train_images, train_paths, mut order) = match &fresh {
            Some((d, rows)) => (&d.images, &d.paths, rows.clone()),
            None => (&data.images, &data.paths, splits.train.clone()),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(epoch_seed(cfg.seed, epoch));
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let batches: Vec<&[usize]> = order.chunks(cfg.batch).collect();
        observe(Event::EpochStart { epoch, batches: batches.len() });
        let mut total = 0.0;
        for (b, rows) in batches.iter().enumerate() {
            let idx = index_tensor(rows)?;
            let x = train_images.index_select(&idx, 0)?;
            let loss = loss_of(&net.forward(&x)?, train_paths, &idx)?;
            let value = loss.to_scalar::<f32>()? as f64;
            if !value.is_finite() {
                let last = if state.epoch == 0 {
                    "no checkpoint was written yet".to_string()
                } else {
                    format!("the last good checkpoint is {} (epoch {})", last_path.display(), state.epoch)
                };
                return Err(Error::NonFinite(format!("training loss became {value} at epoch {epoch}, batch {}; stopped: {last}", b + 1)));
            }
            adam.step(&loss.backward()?)?;
            total += value * rows.len() as f64;
            observe(Event::Batch { done: b + 1, loss: value });
        }
        let train_loss = total / order.len().max(1) as f64;
        let train_seconds = start.elapsed().as_secs_f64();
        let (mut val_total, mut val_raw) = (0.0, 0.0);
        for rows in splits.validation.chunks(cfg.batch.max(256)) {
            let idx = index_tensor(rows)?;
            let pred = net.forward(&data.images.index_select(&idx, 0)?)?.detach();
            val_total += loss_of(&pred, &data.paths, &idx)?.to_scalar::<f32>()? as f64 * rows.len() as f64;
            if let Objective::Param(_, raw) = &objective {
                let loss = parameter_loss(&standardizer.raw(&pred)?, &raw.index_select(&idx, 0)?)?;
                val_raw += loss.to_scalar::<f32>()? as f64 * rows.len() as f64;
            }
        }
        let val_loss = val_total / splits.validation.len().max(1) as f64;
        let val_param_raw = matches!(objective, Objective::Param(..)).then(|| val_raw / splits.validation.len().max(1) as f64);
        if !val_loss.is_finite() {
            return Err(Error::NonFinite(format!("validation loss became {val_loss} at epoch {epoch}; last good checkpoint {}", last_path.display())));
        }
        let best = val_loss < state.best_val;
        if best {
            state.best_val = val_loss;
            state.best_epoch = epoch;
            state.stale_epochs = 0;
        } else {
            state.stale_epochs += 1;
        }
        let log = EpochLog {
            epoch,
            train_loss,
            val_loss,
            val_param_raw,
            best,
            seconds: start.elapsed().as_secs_f64(),
            samples_per_second: order.len() as f64 / train_seconds.max(1e-9),
        };
        state.epoch = epoch;
        state.steps = adam.steps();
        state.history.push(log.clone());
        let weights: Vec<(String, Tensor)> = net.params().iter().map(|(n, v)| (n.clone(), v.as_tensor().clone())).collect();
        let doc = json!({ "run": meta, "state": state });
        if best {
            checkpoint::save(&best_path, &weights, &doc)?;
        }
        let (m, v) = adam.state();
        let mut all = weights.clone();
        for ((name, _), (mt, vt)) in net.params().iter().zip(m.iter().zip(v)) {
            all.push((format!("adam.m.{name}"), mt.clone()));
            all.push((format!("adam.v.{name}"), vt.clone()));
        }
        checkpoint::save(&last_path, &all, &doc)?;
        let lines: String = state.history.iter().map(|l| serde_json::to_string(l).unwrap_or_default() + "\n").collect();
        write_atomic(&dir.join("log.jsonl"), lines.as_bytes())?;
        observe(Event::EpochEnd(&log));
    }
    Ok(Summary {
        dir: dir.to_path_buf(),
        epochs: state.epoch,
        best_val: state.best_val,
        best_epoch: state.best_epoch,
        early_stopped: early_stopped || state.stale_epochs >= cfg.patience,
        history: state.history,
    })
}
