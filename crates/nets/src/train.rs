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
use synth::Dataset;

use crate::checkpoint;
use crate::loss::{PathLoss, Standardizer, parameter_loss};
use crate::model::{Net, NetConfig};
use crate::optim::{Adam, AdamConfig};
use crate::{Data, Error, Head, Tape};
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

impl TrainConfig {
    /// The paper's protocol for `net` and `loss`, at most `epochs` epochs: Adam with the
    /// original's settings ([`AdamConfig::default`]: lr 5e-4, eps 1e-3, weight decay 2.5e-5),
    /// batch 140, early stopping after 60 epochs without a better validation loss, a constant
    /// rate, the dataset's fixed training split, seed 1. Recipes and front ends change fields
    /// of it (`TrainConfig { epochs: 80, ..TrainConfig::paper(net, loss, 1000) }`).
    pub fn paper(net: NetConfig, loss: LossKind, epochs: usize) -> TrainConfig {
        TrainConfig { net, loss, epochs, patience: 60, batch: 140, adam: AdamConfig::default(), seed: 1, schedule: LrSchedule::Constant, fresh: None }
    }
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
pub(crate) struct State {
    epoch: usize,
    steps: u64,
    best_val: f64,
    best_epoch: usize,
    stale_epochs: usize,
    history: Vec<EpochLog>,
}

/// What a run was trained with and on: `config.json`, and the `run` part of every
/// checkpoint (a model folder's included), from which [`crate::Model::load`] rebuilds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    /// The training settings.
    pub train: TrainConfig,
    /// The output standardization fitted on the training split.
    pub standardizer: Standardizer,
    /// DMP constants of the training data.
    pub dmp_config: dmp::Config,
    /// [`dataset_hash`] of the training data.
    pub dataset_hash: String,
    /// The dataset kind trained on (it says which frame the paths are in).
    pub dataset_kind: synth::DatasetKind,
    /// Side of the training images.
    pub image_size: usize,
    /// The checkpoint the first weights came from ([`Start::FineTune`]); none when they were
    /// drawn from the seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

impl RunMeta {
    fn new(cfg: &TrainConfig, standardizer: &Standardizer, ds: &Dataset) -> RunMeta {
        RunMeta {
            train: cfg.clone(),
            standardizer: standardizer.clone(),
            dmp_config: ds.manifest.dmp_config.clone(),
            dataset_hash: dataset_hash(ds),
            dataset_kind: ds.manifest.kind,
            image_size: ds.manifest.image_size,
            init: None,
        }
    }

    /// The names of the fields in which `self` and `other` differ.
    fn differences(&self, other: &RunMeta) -> Vec<&'static str> {
        let fields = [
            ("train", self.train != other.train),
            ("standardizer", self.standardizer != other.standardizer),
            ("dmp_config", self.dmp_config != other.dmp_config),
            ("dataset_hash", self.dataset_hash != other.dataset_hash),
            ("dataset_kind", self.dataset_kind != other.dataset_kind),
            ("image_size", self.image_size != other.image_size),
        ];
        fields.into_iter().filter(|(_, differs)| *differs).map(|(name, _)| name).collect()
    }
}

/// The JSON document of a checkpoint file: the run, and the training state after its epoch
/// (absent in a model folder's export).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct CheckpointDoc {
    pub(crate) run: RunMeta,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) state: Option<State>,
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
    /// A segmented head: eq 25 on each slot the sample has, plus the count's cross-entropy.
    Segments(PathLoss, Head),
}

/// The run description stored in `config.json` and every checkpoint.
/// The seed of epoch `epoch`'s random choices (its shuffle, its fresh samples): the whole RNG
/// state of a run is its seeds and the epoch number, which is what makes resume exact.
fn epoch_seed(seed: u64, epoch: usize) -> u64 {
    seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Epoch `epoch`'s fresh samples (see [`FreshData`]).
fn fresh_dataset(ds: &Dataset, fresh: FreshData, epoch: usize) -> Result<Dataset, Error> {
    let m = &ds.manifest;
    let backgrounds = match m.backgrounds.source {
        synth::BackgroundKind::None => synth::BackgroundSource::default(),
        synth::BackgroundKind::Procedural => synth::BackgroundSource::Procedural { count: m.backgrounds.train_ids.len() + m.backgrounds.test_ids.len() },
        synth::BackgroundKind::Photos => return Err(Error::Config("fresh samples need procedural backgrounds; this dataset's are photos".into())),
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
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new run in an empty (or absent) folder; a folder holding a run is refused.
    Fresh,
    /// Continue the run in the folder from its `last.safetensors`, exactly where it stopped;
    /// refused when its settings differ.
    Resume,
    /// A new run (as `Fresh`) whose first weights are read from this checkpoint, another
    /// run's or model's `best.safetensors`, instead of drawn from the seed: fine-tuning. The
    /// network must be the same (layer for layer); the file is named in the run's
    /// [`RunMeta::init`].
    FineTune(PathBuf),
}

/// Settings a run cannot start with are refused before anything is read or written.
fn check_settings(cfg: &TrainConfig, ds: &Dataset) -> Result<(), Error> {
    cfg.net.validate()?;
    if cfg.batch == 0 || cfg.epochs == 0 || cfg.patience == 0 {
        return Err(Error::Config("the batch, the epochs and the patience must each be at least 1".into()));
    }
    // A batch's activations grow with its size (CIMEDNet at 120 px holds ~20 MB per sample):
    // checked here rather than found out by the out-of-memory killer.
    if cfg.batch > MAX_BATCH {
        return Err(Error::Config(format!("a batch of {} is over the limit of {MAX_BATCH} (the original uses 140)", cfg.batch)));
    }
    let a = &cfg.adam;
    if !(a.lr.is_finite() && a.lr > 0.0) {
        return Err(Error::Config(format!("the learning rate must be finite and positive, got {}", a.lr)));
    }
    if !(a.weight_decay.is_finite() && a.weight_decay >= 0.0) {
        return Err(Error::Config(format!("the weight decay must be finite and at least 0, got {}", a.weight_decay)));
    }
    let m = &ds.manifest;
    if m.splits.train.is_empty() || m.splits.validation.is_empty() {
        return Err(Error::Config(format!(
            "the dataset's training and validation splits must both hold samples (they hold {} and {}); generate more per digit",
            m.splits.train.len(),
            m.splits.validation.len()
        )));
    }
    if cfg.net.input != m.image_size {
        return Err(Error::Config(format!("the network is configured for {0}×{0} inputs but the dataset's images are {1}×{1}", cfg.net.input, m.image_size)));
    }
    if cfg.net.n_basis != m.dmp_config.n_basis {
        return Err(Error::Config("the network's basis size differs from the dataset's DMP constants".into()));
    }
    if cfg.net.segments > 1 && cfg.loss != LossKind::Path {
        return Err(Error::Config("a segmented head trains on the path loss only".into()));
    }
    if cfg.net.segments > 1 && cfg.fresh.is_some() {
        return Err(Error::Config("fresh samples every epoch are not available for a segmented head yet".into()));
    }
    if let Some(f) = cfg.fresh {
        if cfg.loss != LossKind::Path {
            return Err(Error::Config("fresh samples every epoch are for the path loss only".into()));
        }
        if f.per_digit == 0 {
            return Err(Error::Config("fresh samples: per_digit must be at least 1".into()));
        }
    }
    Ok(())
}

/// The dataset's arrays on the device and what the loss compares with.
struct Setup {
    data: Data,
    standardizer: Standardizer,
    objective: Objective,
    meta: RunMeta,
}

impl Setup {
    fn new(cfg: &TrainConfig, ds: &Dataset, device: &Device) -> Result<Setup, Error> {
        let data = Data::load_for(ds, cfg.net.output(), device)?;
        if data.p != cfg.net.output().outputs() {
            return Err(Error::Config(format!("dataset targets have {} parameters, the head outputs {}", data.p, cfg.net.output().outputs())));
        }
        let standardizer = Standardizer::fit(&data.params, data.p, &ds.manifest.splits.train)?;
        let objective = match cfg.loss {
            LossKind::Param => {
                let raw = Tensor::from_vec(data.params.iter().map(|&v| v as f32).collect::<Vec<_>>(), (data.len(), data.p), device)?;
                Objective::Param(standardizer.standardize(&raw)?, raw)
            }
            LossKind::Path => {
                let solver = dmp::Solver::new(data.dmp.clone())?;
                let path = PathLoss::new(&solver.sensitivities(cfg.net.head, &data.grid, cfg.net.dim)?, device)?;
                if cfg.net.segments > 1 { Objective::Segments(path, cfg.net.output()) } else { Objective::Path(path) }
            }
        };
        let meta = RunMeta::new(cfg, &standardizer, ds);
        Ok(Setup { data, standardizer, objective, meta })
    }

    /// The loss of `pred` for rows `idx`: `paths` are the path targets those rows index (the
    /// dataset's, or an epoch's fresh samples'); parameter targets are always the dataset's.
    fn loss(&self, pred: &Tensor, paths: &Tensor, idx: &Tensor) -> Result<Tensor, Error> {
        match &self.objective {
            Objective::Param(targets, _) => parameter_loss(pred, &targets.index_select(idx, 0)?),
            Objective::Path(pl) => pl.loss(&self.standardizer.raw(pred)?, &paths.index_select(idx, 0)?),
            Objective::Segments(pl, head) => {
                let targets = self.data.segments.as_ref().ok_or_else(|| Error::Data("a segmented head without segment targets".into()))?;
                let (mask, count) = (targets.mask.index_select(idx, 0)?, targets.count.index_select(idx, 0)?);
                pl.segmented_loss(*head, &self.standardizer.raw(pred)?, &paths.index_select(idx, 0)?, &mask, &count)
            }
        }
    }
}

/// The network, its optimizer and the training state in run folder `dir`: what a checkpoint
/// restores.
struct Trainer {
    dir: PathBuf,
    net: Net,
    adam: Adam,
    state: State,
}

impl Trainer {
    /// A new run in `dir`, which must not hold one.
    fn fresh(dir: &Path, cfg: &TrainConfig, device: &Device) -> Result<Trainer, Error> {
        Trainer::start(dir, Net::new(cfg.net.clone(), cfg.seed, device)?, cfg)
    }

    /// A run at epoch 0 in `dir` (which must not hold one) with first weights `net`.
    fn start(dir: &Path, net: Net, cfg: &TrainConfig) -> Result<Trainer, Error> {
        if dir.join(LAST).exists() {
            return Err(Error::RunExists(dir.to_path_buf()));
        }
        std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
        let adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), cfg.adam)?;
        let state = State { epoch: 0, steps: 0, best_val: f64::INFINITY, best_epoch: 0, stale_epochs: 0, history: Vec::new() };
        Ok(Trainer { dir: dir.to_path_buf(), net, adam, state })
    }

    /// A new run in `dir` (as [`Trainer::fresh`]) from the weights of checkpoint `init`.
    fn fine_tune(dir: &Path, cfg: &TrainConfig, init: &Path, device: &Device) -> Result<Trainer, Error> {
        let (tensors, _): (_, serde_json::Value) = checkpoint::load(init, device)?;
        let (weights, _, _) = split_optimizer_state(tensors);
        let net = Net::from_tensors(cfg.net.clone(), weights)
            .map_err(|e| Error::Checkpoint(format!("{}: not weights of this network to start from ({e})", init.display())))?;
        Trainer::start(dir, net, cfg)
    }

    /// The run in `dir` as its last checkpoint left it, refused if it was trained otherwise
    /// than `meta` says (only the epoch budget may change, unless a schedule depends on it).
    fn resume(dir: &Path, cfg: &TrainConfig, meta: &RunMeta, device: &Device) -> Result<(Trainer, Option<String>), Error> {
        let last = dir.join(LAST);
        if !last.exists() {
            return Err(Error::Checkpoint(format!("nothing to resume: {} does not exist (start a new run)", last.display())));
        }
        let (tensors, doc) = checkpoint::load::<CheckpointDoc>(&last, device)?;
        let mut saved = doc.run;
        if cfg.schedule == LrSchedule::Constant {
            saved.train.epochs = meta.train.epochs;
        }
        let differs = saved.differences(meta);
        if !differs.is_empty() {
            return Err(Error::Checkpoint(format!("{} was trained with other settings ({} differ); refusing to resume", last.display(), differs.join(", "))));
        }
        let state = doc.state.ok_or_else(|| Error::Checkpoint(format!("{}: no training state (a model export cannot be resumed)", last.display())))?;
        let (weights, m, v) = split_optimizer_state(tensors);
        let net = Net::from_tensors(cfg.net.clone(), weights)?;
        let mut adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), cfg.adam)?;
        let order = |list: Vec<(String, Tensor)>| -> Result<Vec<Tensor>, Error> {
            let find = |name: &String| list.iter().find(|(n, _)| n == name).map(|(_, t)| t.clone());
            net.params().iter().map(|(name, _)| find(name).ok_or_else(|| Error::Checkpoint(format!("no optimizer state for {name}")))).collect()
        };
        adam.restore(order(m)?, order(v)?, state.steps)?;
        Ok((Trainer { dir: dir.to_path_buf(), net, adam, state }, saved.init))
    }

    /// Writes `last` (weights, Adam moments, state) and, after a new best, `best` (weights).
    fn save(&self, meta: &RunMeta, best: bool) -> Result<(), Error> {
        let dir = &self.dir;
        let weights: Vec<(String, Tensor)> = self.net.params().iter().map(|(n, v)| (n.clone(), v.as_tensor().clone())).collect();
        let doc = CheckpointDoc { run: meta.clone(), state: Some(self.state.clone()) };
        if best {
            checkpoint::save(&dir.join(BEST), &weights, &doc)?;
        }
        let (m, v) = self.adam.state();
        let mut all = weights;
        for ((name, _), (mt, vt)) in self.net.params().iter().zip(m.iter().zip(v)) {
            all.push((format!("{ADAM_M}{name}"), mt.clone()));
            all.push((format!("{ADAM_V}{name}"), vt.clone()));
        }
        checkpoint::save(&dir.join(LAST), &all, &doc)?;
        let lines: String = self.state.history.iter().map(|l| serde_json::to_string(l).unwrap_or_default() + "\n").collect();
        Ok(write_atomic(&dir.join("log.jsonl"), lines.as_bytes())?)
    }
}

/// File names in a run folder.
pub(crate) const LAST: &str = "last.safetensors";
pub(crate) const BEST: &str = "best.safetensors";
/// Name prefixes of Adam's first and second moments in `last.safetensors`.
const ADAM_M: &str = "adam.m.";
const ADAM_V: &str = "adam.v.";

/// A checkpoint's tensors split into the network's weights and Adam's two moments (named
/// after their weights).
fn split_optimizer_state(tensors: Vec<(String, Tensor)>) -> (Vec<(String, Tensor)>, Vec<(String, Tensor)>, Vec<(String, Tensor)>) {
    let (mut weights, mut m, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for (name, t) in tensors {
        if let Some(rest) = name.strip_prefix(ADAM_M) {
            m.push((rest.to_string(), t));
        } else if let Some(rest) = name.strip_prefix(ADAM_V) {
            v.push((rest.to_string(), t));
        } else {
            weights.push((name, t));
        }
    }
    (weights, m, v)
}

/// Whether `name` is an optimizer tensor of a checkpoint rather than a weight.
pub(crate) fn is_optimizer_state(name: &str) -> bool {
    name.starts_with(ADAM_M) || name.starts_with(ADAM_V)
}

/// One epoch's training pass: its mean training loss and samples per second.
fn train_epoch(
    setup: &Setup,
    t: &mut Trainer,
    cfg: &TrainConfig,
    ds: &Dataset,
    epoch: usize,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<(f64, usize, f64), Error> {
    let device = setup.data.images.device();
    let start = Instant::now();
    t.adam.set_lr(cfg.adam.lr * cfg.schedule.factor(epoch, cfg.epochs));
    let fresh = cfg.fresh.map(|f| Data::load(&fresh_dataset(ds, f, epoch)?, cfg.net.head, device)).transpose()?;
    let (images, paths, mut order) = match &fresh {
        Some(d) => (&d.images, &d.paths, (0..d.len()).collect::<Vec<_>>()),
        None => (&setup.data.images, &setup.data.paths, ds.manifest.splits.train.clone()),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(epoch_seed(cfg.seed, epoch));
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let batches: Vec<&[usize]> = order.chunks(cfg.batch).collect();
    observe(Event::EpochStart { epoch, batches: batches.len() });
    // The step runs on a tape (`tape.rs`): no autograd graph, buffers reused across steps.
    let targets = HostTargets::new(setup, paths)?;
    let mut tape = Tape::new(&t.net, &t.adam)?;
    let &[_, _, h, w] = images.dims() else { return Err(Error::Data(format!("images of shape {:?}", images.dims()))) };
    let mut grad = Vec::new();
    let mut total = 0.0;
    for (b, rows) in batches.iter().enumerate() {
        crate::cpu::with_host(images, |all| gather(all, h * w, rows, tape.input(rows.len(), h, w)))?;
        let value = targets.gradient(setup, tape.forward()?, rows, &mut grad)?;
        if !value.is_finite() {
            let last = match t.state.epoch {
                0 => "no checkpoint was written yet".to_string(),
                e => format!("the last good checkpoint is {} (epoch {e})", t.dir.join(LAST).display()),
            };
            return Err(Error::NonFinite(format!("training loss became {value} at epoch {epoch}, batch {}; stopped: {last}", b + 1)));
        }
        tape.backward(&grad)?;
        tape.step(&mut t.adam);
        total += value * rows.len() as f64;
        observe(Event::Batch { done: b + 1, loss: value });
    }
    tape.write_back(&t.net, &mut t.adam)?;
    Ok((total / order.len().max(1) as f64, order.len(), start.elapsed().as_secs_f64()))
}

/// Rows `rows` of `src` (rows of `width` values) one after another in `out`.
fn gather(src: &[f32], width: usize, rows: &[usize], out: &mut [f32]) {
    for (dst, &r) in out.chunks_exact_mut(width).zip(rows) {
        dst.copy_from_slice(&src[r * width..][..width]);
    }
}

/// An epoch's loss targets on the host, for the tape's loss gradient: the same targets as
/// [`Setup::loss`] compares with.
struct HostTargets {
    /// Path targets `(n, M·d)` (a segmented head: `(n, K·M·d)`), with the row width (as
    /// every field).
    paths: (Vec<f32>, usize),
    /// Standardized parameter targets `(n, P)` (parameter loss only).
    params: (Vec<f32>, usize),
    /// A segmented head's length shares and one-hot counts, `(n, K)` each.
    mask: (Vec<f32>, usize),
    count: (Vec<f32>, usize),
}

impl HostTargets {
    fn new(setup: &Setup, paths: &Tensor) -> Result<HostTargets, Error> {
        let host = |t: &Tensor| -> Result<(Vec<f32>, usize), Error> { Ok((t.flatten_all()?.to_vec1::<f32>()?, t.dims().iter().skip(1).product())) };
        let none = || (Vec::new(), 0);
        let mut targets = HostTargets { paths: none(), params: none(), mask: none(), count: none() };
        match &setup.objective {
            Objective::Param(standardized, _) => targets.params = host(standardized)?,
            Objective::Path(_) => targets.paths = host(paths)?,
            Objective::Segments(..) => {
                let segments = setup.data.segments.as_ref().ok_or_else(|| Error::Data("a segmented head without segment targets".into()))?;
                (targets.paths, targets.mask, targets.count) = (host(paths)?, host(&segments.mask)?, host(&segments.count)?);
            }
        }
        Ok(targets)
    }

    /// The loss of the standardized outputs `pred` (`(B, P)`) of rows `rows`, and its
    /// gradient with respect to `pred` in `grad`.
    fn gradient(&self, setup: &Setup, pred: &[f32], rows: &[usize], grad: &mut Vec<f32>) -> Result<f64, Error> {
        let b = rows.len();
        grad.resize(pred.len(), 0.0);
        let picked = |(all, per_row): &(Vec<f32>, usize)| {
            let mut out = vec![0f32; b * per_row];
            gather(all, *per_row, rows, &mut out);
            out
        };
        match &setup.objective {
            Objective::Param(..) => {
                // Eq 24 on standardized parameters: ½ Σ (p − p*)² / B.
                let mut sum = 0.0;
                for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(&picked(&self.params)) {
                    sum += ((p - t) as f64).powi(2);
                    *g = (p - t) / b as f32;
                }
                Ok(0.5 * sum / b as f64)
            }
            Objective::Path(pl) => {
                let mut raw = vec![0f32; pred.len()];
                setup.standardizer.raw_rows(pred, &mut raw);
                let value = pl.gradient(&raw, &picked(&self.paths), None, b, grad)?;
                setup.standardizer.chain_rows(grad);
                Ok(value)
            }
            Objective::Segments(pl, head) => {
                let mut raw = vec![0f32; pred.len()];
                setup.standardizer.raw_rows(pred, &mut raw);
                let value = pl.segmented_gradient(*head, &raw, &picked(&self.paths), &picked(&self.mask), &picked(&self.count), grad)?;
                setup.standardizer.chain_rows(grad);
                Ok(value)
            }
        }
    }
}

/// The validation loss, and the raw eq 24 loss for a parameter-loss run.
fn validate(setup: &Setup, t: &Trainer, cfg: &TrainConfig, ds: &Dataset, epoch: usize) -> Result<(f64, Option<f64>), Error> {
    let rows_all = &ds.manifest.splits.validation;
    let (mut total, mut raw_total) = (0.0, 0.0);
    for rows in rows_all.chunks(cfg.batch.max(256)) {
        let idx = index_tensor(rows, setup.data.images.device())?;
        let pred = t.net.infer(&setup.data.images.index_select(&idx, 0)?)?;
        total += setup.loss(&pred, &setup.data.paths, &idx)?.to_scalar::<f32>()? as f64 * rows.len() as f64;
        if let Objective::Param(_, raw) = &setup.objective {
            let loss = parameter_loss(&setup.standardizer.raw(&pred)?, &raw.index_select(&idx, 0)?)?;
            raw_total += loss.to_scalar::<f32>()? as f64 * rows.len() as f64;
        }
    }
    let n = rows_all.len().max(1) as f64;
    let val = total / n;
    if !val.is_finite() {
        return Err(Error::NonFinite(format!("validation loss became {val} at epoch {epoch}; last good checkpoint {}", t.dir.join(LAST).display())));
    }
    Ok((val, matches!(setup.objective, Objective::Param(..)).then(|| raw_total / n)))
}

fn index_tensor(rows: &[usize], device: &Device) -> Result<Tensor, Error> {
    Ok(Tensor::from_vec(rows.iter().map(|&r| r as u32).collect::<Vec<_>>(), rows.len(), device)?)
}

/// Trains (or, with [`Start::Resume`], continues) a run in `dir`.
pub fn train(dir: &Path, cfg: &TrainConfig, ds: &Dataset, start: Start, device: &Device, observe: &mut dyn FnMut(Event<'_>)) -> Result<Summary, Error> {
    check_settings(cfg, ds)?;
    let mut setup = Setup::new(cfg, ds, device)?;
    let mut t = match start {
        Start::Fresh => Trainer::fresh(dir, cfg, device)?,
        Start::Resume => {
            let (t, init) = Trainer::resume(dir, cfg, &setup.meta, device)?;
            setup.meta.init = init;
            t
        }
        Start::FineTune(init) => {
            setup.meta.init = Some(init.display().to_string());
            Trainer::fine_tune(dir, cfg, &init, device)?
        }
    };
    write_atomic(&dir.join("config.json"), serde_json::to_string_pretty(&setup.meta).unwrap_or_default().as_bytes())?;
    let mut early_stopped = false;
    while t.state.epoch < cfg.epochs {
        if t.state.stale_epochs >= cfg.patience {
            early_stopped = true;
            break;
        }
        let epoch = t.state.epoch + 1;
        let start = Instant::now();
        let (train_loss, samples, train_seconds) = train_epoch(&setup, &mut t, cfg, ds, epoch, observe)?;
        let (val_loss, val_param_raw) = validate(&setup, &t, cfg, ds, epoch)?;
        let best = val_loss < t.state.best_val;
        let s = &mut t.state;
        if best {
            (s.best_val, s.best_epoch, s.stale_epochs) = (val_loss, epoch, 0);
        } else {
            s.stale_epochs += 1;
        }
        let seconds = start.elapsed().as_secs_f64();
        let log = EpochLog { epoch, train_loss, val_loss, val_param_raw, best, seconds, samples_per_second: samples as f64 / train_seconds.max(1e-9) };
        (s.epoch, s.steps) = (epoch, t.adam.steps());
        s.history.push(log.clone());
        t.save(&setup.meta, best)?;
        observe(Event::EpochEnd(&log));
    }
    let s = t.state;
    Ok(Summary {
        dir: dir.to_path_buf(),
        epochs: s.epoch,
        best_val: s.best_val,
        best_epoch: s.best_epoch,
        early_stopped: early_stopped || s.stale_epochs >= cfg.patience,
        history: s.history,
    })
}
