//! `cargo xtask reproduce`: the paper's Tables I and II, one folder per row, resumable.
//!
//! Every row (one training; `rows.rs`) lives in `ROOT/SCALE/ROW_ID/`: the `nets` run folder
//! (checkpoints, log) and, once evaluated, `result.json` with the row's cells. Datasets are
//! shared by the rows of a scale under `ROOT/SCALE/datasets/`. A rerun skips rows with a
//! `result.json`, resumes rows with a checkpoint (bit for bit, see `nets::train`) and starts
//! the others, so a run killed at any moment and rerun gives the same tables. The tables
//! (`tables.rs`) are rebuilt from every finished row of the scale and merged with the cells
//! of other scales already in the results files.

pub mod figures;
pub mod floor;
pub mod rows;
pub mod small;
pub mod tables;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use candle_core::{Device, Tensor};
use nets::{Arch, LossKind, Model, NetConfig, TrainConfig};
use serde::{Deserialize, Serialize};
use synth::{Dataset, GenOptions};

pub use rows::Row;

use crate::fsutil::{DirLock, write_atomic};

/// What a reproduction trains and where it writes (see [`run`]).
#[derive(Clone, Debug)]
pub struct Options {
    /// Which tables' rows: 1, 2 or both.
    pub tables: Vec<u8>,
    /// The size of the reproduction.
    pub scale: Scale,
    /// The paper's protocol, or a recipe of ours for the AL-DMP path-loss rows.
    pub recipe: Recipe,
    /// Only these row ids (empty: every row of the tables).
    pub only: Vec<String>,
    /// Where the rows' folders go (`ROOT/SCALE/ROW_ID/`).
    pub root: PathBuf,
    /// Where table{1,2}.{json,md} and the figures go.
    pub results: PathBuf,
    /// A time budget for the paper's protocol: stop each row after at most N epochs (when
    /// its early stopping has not come first); the cap is recorded in each cell.
    pub max_epochs: Option<usize>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            tables: vec![1, 2],
            scale: Scale::of(ScaleName::Quick),
            recipe: Recipe::Paper,
            only: Vec::new(),
            root: PathBuf::from("runs/reproduce"),
            results: PathBuf::from("docs/results"),
            max_epochs: None,
        }
    }
}

/// Which size a reproduction runs at (its name in results files and folders).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScaleName {
    /// The paper's sizes.
    Full,
    /// Minutes per row.
    Quick,
    /// A few samples and one epoch, for the test suite.
    Tiny,
}

impl ScaleName {
    /// Its name in results files, folders and flags.
    pub fn name(self) -> &'static str {
        match self {
            ScaleName::Full => "full",
            ScaleName::Quick => "quick",
            ScaleName::Tiny => "tiny",
        }
    }
}

impl std::fmt::Display for ScaleName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The size of a reproduction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    /// quick, full or tiny.
    pub name: ScaleName,
    /// Samples per digit of Table I's datasets.
    pub t1_per_digit: usize,
    /// Samples per digit of Table II's datasets.
    pub t2_per_digit: usize,
    /// Epoch cap of Table I rows.
    pub t1_epochs: usize,
    /// Epoch cap of Table II rows.
    pub t2_epochs: usize,
    /// Epoch cap of the 120-px CIMEDNet rows (~150 M parameters).
    pub large_epochs: usize,
    /// Early-stopping patience.
    pub patience: usize,
    /// Epoch budget of our recipes in Table I (no early stop: the schedule runs out).
    pub recipe_t1_epochs: usize,
    /// Epoch budget of our recipes in Table II.
    pub recipe_t2_epochs: usize,
    /// Epoch budget of `--recipe long` (both tables): `ours` run longer.
    pub long_epochs: usize,
}

impl Scale {
    /// `quick`, `full`, or `tiny` (a few samples and one epoch, for the test suite).
    pub fn from_name(name: &str) -> Option<Scale> {
        [ScaleName::Full, ScaleName::Quick, ScaleName::Tiny].into_iter().find(|s| s.name() == name).map(Scale::of)
    }

    /// The scale `name`.
    pub fn of(name: ScaleName) -> Scale {
        match name {
            ScaleName::Quick => Scale {
                name,
                t1_per_digit: 500,
                t2_per_digit: 150,
                t1_epochs: 50,
                t2_epochs: 30,
                large_epochs: 5,
                patience: 60,
                recipe_t1_epochs: 50,
                recipe_t2_epochs: 30,
                long_epochs: 150,
            },
            ScaleName::Full => Scale {
                name,
                t1_per_digit: 5000,
                t2_per_digit: 5000,
                t1_epochs: 1000,
                t2_epochs: 80,
                large_epochs: 30,
                patience: 60,
                recipe_t1_epochs: 80,
                recipe_t2_epochs: 80,
                long_epochs: 300,
            },
            ScaleName::Tiny => Scale {
                name,
                t1_per_digit: 4,
                t2_per_digit: 4,
                t1_epochs: 2,
                t2_epochs: 1,
                large_epochs: 1,
                patience: 60,
                recipe_t1_epochs: 2,
                recipe_t2_epochs: 1,
                long_epochs: 3,
            },
        }
    }

    pub(crate) fn per_digit(&self, row: &Row) -> usize {
        if row.table == 1 { self.t1_per_digit } else { self.t2_per_digit }
    }

    /// The epoch cap of `row`.
    pub fn epochs(&self, row: &Row) -> usize {
        match (row.table, row.net, row.train_size) {
            (1, _, _) => self.t1_epochs,
            (_, Arch::Cimednet, s) if s >= 120 => self.large_epochs,
            _ => self.t2_epochs,
        }
    }
}

/// How a row is trained: the paper's protocol, or one of our levers (`docs/results/recipe.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Recipe {
    /// The original settings: the dataset's fixed training split, constant lr 5e-4, patience 60.
    Paper,
    /// Fresh samples from the generator every epoch (as many as the training split holds).
    Fresh,
    /// lr 1e-3 with a 3-epoch warm-up and a cosine decay to 1 % over the epoch budget.
    Cosine,
    /// Both levers.
    Ours,
    /// `ours` over a longer epoch budget (the scale's `long_epochs`), the cosine stretched
    /// to it: whether `ours` stopped short of what the network can learn.
    Long,
    /// `long` with the decoder's narrow layers widened to [`WIDE_CODE`] (`nets::table`): whether
    /// the paper's 20-wide bottleneck limits the accuracy once overfitting is gone.
    Wide,
    /// `wide` with the code [`WIDER_CODE`] wide and mini-batches of [`WIDER_BATCH`] (twice
    /// the steps per epoch): how far a wider decoder and more steps take it.
    Wider,
}

/// The code width of [`Recipe::Wide`]: as wide as the layer before the bottleneck.
pub const WIDE_CODE: usize = 200;

/// The code width of [`Recipe::Wider`].
pub const WIDER_CODE: usize = 600;

/// The mini-batch of [`Recipe::Wider`] (the paper's is 140).
pub const WIDER_BATCH: usize = 70;

impl std::fmt::Display for Recipe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Recipe {
    /// All, in the order the ablation table lists them.
    pub const ALL: [Recipe; 7] = [Recipe::Paper, Recipe::Fresh, Recipe::Cosine, Recipe::Ours, Recipe::Long, Recipe::Wide, Recipe::Wider];

    /// The recipes the tables' "our recipe" columns choose the best of.
    pub const OURS: [Recipe; 4] = [Recipe::Ours, Recipe::Long, Recipe::Wide, Recipe::Wider];

    /// The name in flags, folders and results files.
    pub fn name(self) -> &'static str {
        match self {
            Recipe::Paper => "paper",
            Recipe::Fresh => "fresh",
            Recipe::Cosine => "cosine",
            Recipe::Ours => "ours",
            Recipe::Long => "long",
            Recipe::Wide => "wide",
            Recipe::Wider => "wider",
        }
    }

    /// Whether the recipe is defined for `row`: ours are for the AL-DMP path-loss rows.
    pub fn applies(self, row: &Row) -> bool {
        self == Recipe::Paper || (row.head == dmp::Kind::ArcLength && row.loss == LossKind::Path)
    }

    /// The row's folder name.
    pub fn folder(self, row: &Row) -> String {
        if self == Recipe::Paper { row.id.clone() } else { format!("{}-{}", row.id, self.name()) }
    }

    /// Whether each epoch trains on fresh samples from the generator.
    fn fresh_samples(self) -> bool {
        matches!(self, Recipe::Fresh | Recipe::Ours | Recipe::Long | Recipe::Wide | Recipe::Wider)
    }

    /// Whether the learning rate is 1e-3 with a warm-up and a cosine decay.
    fn cosine_lr(self) -> bool {
        matches!(self, Recipe::Cosine | Recipe::Ours | Recipe::Long | Recipe::Wide | Recipe::Wider)
    }

    /// The epoch budget of a recipe of ours for `row` (no early stop: the schedule runs out).
    fn epoch_budget(self, row: &Row, scale: &Scale) -> usize {
        match (self, row.table) {
            (Recipe::Long | Recipe::Wide | Recipe::Wider, _) => scale.long_epochs,
            (_, 1) => scale.recipe_t1_epochs,
            _ => scale.recipe_t2_epochs,
        }
    }

    /// The decoder's code width (`nets::table`); `None` keeps the paper's.
    fn code_width(self) -> Option<usize> {
        match self {
            Recipe::Wide => Some(WIDE_CODE),
            Recipe::Wider => Some(WIDER_CODE),
            _ => None,
        }
    }

    /// The mini-batch size; `None` keeps the paper's.
    fn batch(self) -> Option<usize> {
        (self == Recipe::Wider).then_some(WIDER_BATCH)
    }

    /// `cfg` (the paper's settings for this row) changed by the recipe; `train_samples` is
    /// the size of the dataset's training split (each epoch draws as many fresh ones).
    pub fn apply(self, mut cfg: TrainConfig, row: &Row, scale: &Scale, train_samples: usize, digits: usize) -> TrainConfig {
        if self == Recipe::Paper {
            return cfg;
        }
        cfg.epochs = self.epoch_budget(row, scale);
        // The schedule runs to its end; the best validation epoch is kept.
        cfg.patience = cfg.epochs;
        if self.fresh_samples() {
            cfg.fresh = Some(nets::FreshData { per_digit: train_samples.div_ceil(digits.max(1)), seed: cfg.seed ^ crate::FRESH_SEED });
        }
        if self.cosine_lr() {
            cfg.adam.lr = 1e-3;
            cfg.schedule = nets::LrSchedule::WarmupCosine { warmup: 3, floor: 0.01 };
        }
        cfg.net.code_width = self.code_width();
        cfg.batch = self.batch().unwrap_or(cfg.batch);
        cfg
    }
}

/// One cell of a table, the layout of `docs/results/table{1,2}.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The cell's id (row id and test size).
    pub id: String,
    /// Table I or II.
    pub table: u8,
    /// The network.
    pub net: Arch,
    /// The head's primitive.
    pub head: dmp::Kind,
    /// `path` is the trajectory loss for the DMP head.
    pub loss: nets::LossKind,
    /// Temporally scaled trajectories.
    pub ts: bool,
    /// Training image size, px.
    pub train_size: usize,
    /// Test image size, px.
    pub test_size: usize,
    /// The scale it ran at.
    pub scale: ScaleName,
    /// The recipe it was trained with.
    pub recipe: Recipe,
    /// Epochs trained.
    pub epochs: usize,
    /// The epoch cap of this scale.
    pub epoch_cap: usize,
    /// Epoch of the best validation loss (the weights evaluated).
    pub best_epoch: usize,
    /// Whether early stopping ended the training.
    pub early_stopped: bool,
    /// Training samples.
    pub train_samples: usize,
    /// Sum of the epochs' wall times (training and validation), s.
    pub train_seconds: f64,
    /// The best validation loss of the run (at `best_epoch`), what the "our recipe" column
    /// chooses among recipes by; absent in cells recorded before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_val_loss: Option<f64>,
    /// `dtw_px` over the test split.
    pub dtw_px: Stat,
    /// `dtw_mean_aligned_px` over the test split.
    pub dtw_mean_aligned_px: Stat,
    /// `dtw_px` of the same predictions snapped onto the test image's ink, as `predict` does
    /// ([`snapped`]); AL-DMP cells of Table I only, whose images are the network's grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub snapped_dtw_px: Option<Stat>,
    /// Eq 24 on the test split, raw (the paper's figure) and on standardized parameters
    /// (what the network is trained on); parameter-loss rows only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eq24: Option<Eq24>,
    /// The paper's figure for this cell, where it gives one.
    pub paper: Option<Stat>,
    /// The row whose training and evaluation this cell's are, bit for bit: its dataset holds
    /// the same inputs (`aldmp_inputs`), so its result was taken instead of training again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub same_as: Option<String>,
}

/// A results file: `{"format_version", "command", "machine", "rows": [...]}`.
#[derive(Debug, Serialize, Deserialize)]
pub struct TableFile {
    /// The layout: 2 (typed cells: `head` spelled `arc_length` / `time`); 1 where the field is
    /// absent (`aldmp` / `dmp`, which read the same).
    #[serde(default = "first_version")]
    pub format_version: u32,
    /// The command that writes it.
    pub command: String,
    /// The machine it was measured on.
    pub machine: String,
    /// The cells.
    pub rows: Vec<Cell>,
}

/// The layout [`TableFile`] writes.
pub const TABLE_FILE_VERSION: u32 = 2;

fn first_version() -> u32 {
    1
}

/// A results file `table{1,2}.json`, or `None` where there is none yet.
pub(crate) fn read_table(path: &Path) -> anyhow::Result<Option<TableFile>> {
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).map(Some).with_context(|| format!("{}: not a table file (move it away to start anew)", path.display()))
}

/// Mean ± std over n samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    /// Samples, where known.
    pub n: Option<usize>,
}

/// Eq 24 on the test split.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eq24 {
    /// On the raw parameters.
    pub raw: f64,
    /// On the standardized parameters.
    pub standardized: f64,
}

/// Checks `opts` against the rows: every `only` id names a row, and the recipe applies to each.
pub fn check(opts: &Options) -> anyhow::Result<()> {
    if opts.max_epochs == Some(0) {
        bail!("an epoch cap of 0: a row needs at least one epoch");
    }
    // Our recipes' learning rate follows the epoch budget (cosine decay), so a cap would
    // change the schedule rather than stop it early.
    if opts.max_epochs.is_some() && opts.recipe != Recipe::Paper {
        bail!("an epoch cap is for the paper's recipe (recipe {} schedules its learning rate over its whole budget)", opts.recipe.name());
    }
    let all = rows::all();
    if let Some(bad) = opts.only.iter().find(|id| !all.iter().any(|r| &r.id == *id)) {
        bail!("no row {bad:?} (`cargo xtask reproduce --list` prints the ids)");
    }
    if let Some(bad) = all.iter().find(|r| opts.only.contains(&r.id) && !opts.recipe.applies(r)) {
        bail!("recipe {} is for the AL-DMP path-loss rows; {} is not one", opts.recipe.name(), bad.id);
    }
    Ok(())
}

/// The rows `opts` selects, in table order.
pub fn selected(opts: &Options) -> Vec<Row> {
    rows::all()
        .into_iter()
        .filter(|r| opts.tables.contains(&r.table) && (opts.only.is_empty() || opts.only.contains(&r.id)) && opts.recipe.applies(r))
        .collect()
}

/// Prints the selected rows with their ids and epoch budgets.
pub fn list(opts: &Options) {
    let budget = Budget { max_epochs: opts.max_epochs };
    for r in &selected(opts) {
        println!("{:<32} table {}  {:<8} {:<40} train {} px, epochs ≤ {}", r.id, r.table, r.net.name(), r.label(), r.train_size, budget.epochs(&opts.scale, r));
    }
}

/// Measures the floor of Table I's task (`floor::write`) on the s-MNIST test split of
/// `scale` (its dataset made under `root/SCALE/datasets/` where missing), into `results`.
pub fn floor(root: &Path, results: &Path, scale: &Scale, opts: &floor::FloorOptions) -> anyhow::Result<()> {
    if opts.samples == 0 || opts.steps == 0 {
        bail!("the floor needs at least one sample and one step ({} samples, {} steps)", opts.samples, opts.steps);
    }
    let all = rows::all();
    let row = all.iter().find(|r| r.table == 1 && !r.ts).expect("Table I has plain s-MNIST rows");
    let ds = ensure_dataset(&root.join(scale.name.name()), row, scale, "[floor]")?;
    floor::write(results, &ds, scale, opts)
}

/// Rewrites the tables from the cells `opts.results` records and the finished rows of
/// `opts.scale` under `opts.root`, training nothing.
pub fn rewrite_tables(opts: &Options) -> anyhow::Result<()> {
    tables::write(&opts.results, &opts.root.join(opts.scale.name.name()), &rows::all())
}

/// Trains, evaluates and tabulates every selected row (resuming what an earlier run left),
/// then rewrites the tables and figures. The worker pool is the caller's (rayon's global).
pub fn run(opts: &Options) -> anyhow::Result<()> {
    check(opts)?;
    let args = opts;
    let scale = opts.scale;
    let tables = &opts.tables;
    let recipe = opts.recipe;
    let budget = Budget { max_epochs: opts.max_epochs };
    let all = rows::all();
    let selected = selected(opts);
    if selected.is_empty() {
        bail!("no row of table {tables:?} is selected");
    }
    let dir = args.root.join(scale.name.name());
    let start = Instant::now();
    let mut failed = Vec::new();
    for (k, row) in selected.iter().enumerate() {
        let tag = format!("[{}/{} {}]", k + 1, selected.len(), row.id);
        let row_start = Instant::now();
        // A row that fails (a diverged training, a full disk) is reported and the others go
        // on: a reproduction runs unattended for hours.
        let cells = match run_row(row, recipe, &scale, budget, (&dir, &args.results), &tag) {
            Ok(cells) => cells,
            Err(e) => {
                eprintln!("{tag} failed: {e:#}");
                failed.push(row.id.clone());
                continue;
            }
        };
        let summary: Vec<String> = cells.iter().map(|c| format!("{} px: {:.4} ± {:.4}", c.test_size, c.dtw_px.mean, c.dtw_px.std)).collect();
        println!("{tag} done in {:.0} s: dtw_px {}", row_start.elapsed().as_secs_f64(), summary.join(", "));
        // Tables after every row, so an interrupted reproduction still leaves what it has.
        tables::write(&args.results, &dir, &all)?;
    }
    figures::write(&args.results, &dir, &scale)?;
    if !failed.is_empty() {
        bail!("{} row(s) failed: {} (rerun to retry them; finished rows are kept)", failed.len(), failed.join(", "));
    }
    println!(
        "reproduce --scale {} finished {} row(s) in {:.0} s; tables in {}",
        scale.name,
        selected.len(),
        start.elapsed().as_secs_f64(),
        args.results.display()
    );
    Ok(())
}

/// The options of `row`'s dataset: the paper's defaults at this scale's size, with every
/// extra test size of the rows that share it (one dataset per kind and training size).
fn dataset_options(row: &Row, scale: &Scale) -> GenOptions {
    let mut sizes: Vec<usize> = rows::all()
        .iter()
        .filter(|r| r.kind() == row.kind() && r.train_size == row.train_size)
        .flat_map(|r| r.cells.iter().map(|&(s, _)| s))
        .filter(|&s| s != row.train_size)
        .collect();
    sizes.sort_unstable();
    sizes.dedup();
    let mut o = GenOptions { per_digit: scale.per_digit(row), sizes, ..GenOptions::new(row.kind()) };
    if row.kind().background() {
        o.image_size = row.train_size;
    }
    o
}

/// Where `row`'s dataset lives under a scale's folder (one per dataset kind and training size).
pub(crate) fn dataset_dir(scale_dir: &Path, row: &Row) -> PathBuf {
    scale_dir.join("datasets").join(format!("{}-{}", row.kind().name(), row.train_size))
}

/// Reads `row`'s dataset, generating it first when absent. A folder made with other options
/// (another scale's, or by hand) is an error rather than silently used.
fn ensure_dataset(scale_dir: &Path, row: &Row, scale: &Scale, tag: &str) -> anyhow::Result<Dataset> {
    let dir = dataset_dir(scale_dir, row);
    let want = dataset_options(row, scale);
    let lock = DirLock::acquire(&dir)?;
    if !dir.join("manifest.json").exists() {
        println!("{tag} generating {} ({} per digit, test sizes {:?})", dir.display(), want.per_digit, want.sizes);
        let ds = synth::generate(&want, &|_| {})?;
        match ds.write(&dir, synth::IfExists::Refuse) {
            // Another reproduce process may have written it first: theirs is checked below.
            Ok(()) | Err(synth::Error::Exists(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    drop(lock);
    let ds = Dataset::read(&dir)?;
    let m = &ds.manifest;
    let image_size = if want.kind.background() { want.image_size } else { synth::PATCH };
    if m.kind != want.kind || m.per_digit != want.per_digit || m.image_size != image_size || m.sizes != want.sizes || m.seed != want.seed {
        bail!("{} is not the dataset of row {} at scale {} ({} per digit); remove it to regenerate", dir.display(), row.id, scale.name, want.per_digit);
    }
    Ok(ds)
}

/// `--max-epochs`: how many epochs a row may train in this run.
#[derive(Clone, Copy, Debug, Default)]
struct Budget {
    max_epochs: Option<usize>,
}

impl Budget {
    /// The epoch cap of `row` under this budget.
    fn epochs(self, scale: &Scale, row: &Row) -> usize {
        scale.epochs(row).min(self.max_epochs.unwrap_or(usize::MAX))
    }
}

/// Whether a finished row's `cells` stopped at a cap that `cap` lifts: trained to their cap,
/// not stopped early, and the cap below `cap` (the row then resumes from its checkpoint).
fn budget_lifted(cells: &[Cell], cap: usize) -> bool {
    cells.first().is_some_and(|c| !c.early_stopped && c.epochs == c.epoch_cap && c.epoch_cap < cap)
}

/// Trains (or resumes) and evaluates one row, or reads its finished result.
fn run_row(row: &Row, recipe: Recipe, scale: &Scale, budget: Budget, (scale_dir, results): (&Path, &Path), tag: &str) -> anyhow::Result<Vec<Cell>> {
    let out = scale_dir.join(recipe.folder(row));
    let _lock = DirLock::acquire(&out)?;
    let result = out.join("result.json");
    let cap = budget.epochs(scale, row);
    if result.exists() {
        let cells = tables::read_cells(&result)?;
        // A capped row trains on from its checkpoint; a TS twin's copy is taken again below.
        let resumable = out.join("last.safetensors").exists() || cells.first().is_some_and(|c| c.same_as.is_some());
        if !(recipe == Recipe::Paper && budget_lifted(&cells, cap) && resumable) {
            return Ok(cells);
        }
        println!("{tag} was capped at {} epochs; training on to {cap}", cells[0].epoch_cap);
    }
    let ds = ensure_dataset(scale_dir, row, scale, tag)?;
    if let Some(cells) = twin_result(row, recipe, scale, (scale_dir, results), &ds, tag)? {
        write_atomic(&result, (serde_json::to_string_pretty(&cells)? + "\n").as_bytes())?;
        return Ok(cells);
    }
    let device = Device::Cpu;
    let net =
        NetConfig { arch: row.net, head: row.head, input: row.train_size, n_basis: ds.manifest.dmp_config.n_basis, dim: 2, segments: 1, code_width: None };
    let cfg = TrainConfig { patience: scale.patience, ..TrainConfig::paper(net, row.loss, cap) };
    let cfg = recipe.apply(cfg, row, scale, ds.manifest.splits.train.len(), ds.manifest.digits.len());
    let start = if out.join("last.safetensors").exists() { nets::Start::Resume } else { nets::Start::Fresh };
    if start == nets::Start::Resume {
        println!("{tag} resuming from {}", out.join("last.safetensors").display());
    }
    let started = Instant::now();
    let mut done_before: Option<usize> = None;
    let summary = nets::train(&out, &cfg, &ds, start, &device, &mut |event| {
        if let nets::Event::EpochEnd(log) = event {
            let first = *done_before.get_or_insert(log.epoch - 1);
            let per_epoch = started.elapsed().as_secs_f64() / (log.epoch - first) as f64;
            println!(
                "{tag} epoch {}/{}: train {:.5} val {:.5}{} {:.1} s, eta ≤ {:.0} s",
                log.epoch,
                cfg.epochs,
                log.train_loss,
                log.val_loss,
                if log.best { " (best)" } else { "" },
                log.seconds,
                per_epoch * (cfg.epochs - log.epoch) as f64
            );
        }
    })?;
    let model = Model::load(&out, nets::Checkpoint::Best, &device)?;
    let data = nets::Data::load(&ds, row.head, &device)?;
    let test = &ds.manifest.splits.test;
    let mut cells = Vec::new();
    for &(size, paper) in &row.cells {
        let (images, indices) = if size == row.train_size {
            let idx = Tensor::from_vec(test.iter().map(|&i| i as u32).collect::<Vec<_>>(), test.len(), &device)?;
            (data.images.index_select(&idx, 0)?, test.clone())
        } else {
            nets::sized_images(&ds, size, &device)?
        };
        let params = nets::predict_for(&model, &ds, &images)?;
        let (report, _) = nets::score(&ds, model.train.net.output(), &params, &indices, "test", size)?;
        let eq24 = if row.loss == LossKind::Param { Some(eq24(&model, &params, &data, &indices)) } else { None };
        let stat = |s: &metrics::Summary| Stat { mean: s.mean, std: s.std, n: Some(s.count) };
        let snapped_dtw_px = if row.table == 1 && row.head == dmp::Kind::ArcLength {
            let moved = snapped(model.train.net.output(), &model.dmp, &images, &params)?;
            Some(stat(&nets::score(&ds, model.train.net.output(), &moved, &indices, "test", size)?.0.overall.dtw_px))
        } else {
            None
        };
        cells.push(Cell {
            id: row.cell_id(size),
            table: row.table,
            net: row.net,
            head: row.head,
            loss: row.loss,
            ts: row.ts,
            train_size: row.train_size,
            test_size: size,
            scale: scale.name,
            recipe,
            epochs: summary.epochs,
            epoch_cap: cfg.epochs,
            best_epoch: summary.best_epoch,
            early_stopped: summary.early_stopped,
            train_samples: ds.manifest.splits.train.len(),
            train_seconds: summary.history.iter().map(|l| l.seconds).sum(),
            best_val_loss: Some(summary.best_val),
            dtw_px: stat(&report.overall.dtw_px),
            dtw_mean_aligned_px: stat(&report.overall.dtw_mean_aligned_px),
            snapped_dtw_px,
            eq24,
            paper: paper.map(|(mean, std)| Stat { mean, std, n: None }),
            same_as: None,
        });
    }
    write_atomic(&result, (serde_json::to_string_pretty(&cells)? + "\n").as_bytes())?;
    Ok(cells)
}

/// The AL-DMP outputs `params` (raw, `head`'s) of `images` (`n × 1 × 40 × 40`: Table I's s-MNIST images, the
/// network's own grid, their strokes the only ink) each snapped onto its image's ink and fitted
/// again (`nets::snap_params` with its defaults, what `predict` does after choosing a crop): how
/// close a refinement that reads the image again takes the network's paths to the truth.
pub fn snapped(head: nets::Head, dmp: &dmp::Config, images: &Tensor, params: &[f64]) -> anyhow::Result<Vec<f64>> {
    use rayon::prelude::*;
    let n = synth::PATCH;
    anyhow::ensure!(images.dims()[1..] == [1, n, n], "snapping reads {n}×{n} images, not {:?}", images.dims());
    let solver = dmp::Solver::new(dmp.clone())?;
    let pixels: Vec<f32> = images.flatten_all()?.to_vec1()?;
    let p = head.outputs();
    let opts = nets::SnapOptions::default();
    let moved: Vec<Vec<f64>> = (0..params.len() / p)
        .into_par_iter()
        .map(|k| {
            let grid = locate::Gray { width: n, height: n, data: pixels[k * n * n..(k + 1) * n * n].to_vec() };
            nets::snap_params(head, &solver, &grid, n, &params[k * p..(k + 1) * p], nets::TraceOptions::default().points, &opts)
        })
        .collect::<Result<_, _>>()?;
    Ok(moved.concat())
}

/// What an AL-DMP row reads from its dataset: for training, what `nets::Data::load` reads
/// (`nets::Data::arrays`), and for the DTW evaluation the stored paths; the splits are in the
/// manifest.
fn aldmp_inputs() -> impl Iterator<Item = synth::Array> {
    nets::Data::arrays(dmp::Kind::ArcLength, false).into_iter().chain([synth::Array::PathPoints, synth::Array::PathOffsets])
}

/// A TS AL-DMP row's cells taken from its plain twin ([`Row::plain_twin`]) when the twin is
/// finished (its folder, or its cells in the results file), this row has not started training, and the two datasets hold the same
/// [`aldmp_inputs`] and splits: the same computation, so the same result, without the hours.
fn twin_result(row: &Row, recipe: Recipe, scale: &Scale, (scale_dir, results): (&Path, &Path), ds: &Dataset, tag: &str) -> anyhow::Result<Option<Vec<Cell>>> {
    let Some(twin) = row.plain_twin() else { return Ok(None) };
    if scale_dir.join(recipe.folder(row)).join("last.safetensors").exists() {
        return Ok(None);
    }
    // The twin's result from its folder, or, where that is gone, from the results file.
    let twin_file = scale_dir.join(recipe.folder(&twin)).join("result.json");
    let (cells, source): (Vec<Cell>, String) = if twin_file.exists() {
        (tables::read_cells(&twin_file)?, twin_file.display().to_string())
    } else {
        (tables::recorded(results, &twin, scale.name, recipe)?, results.join(format!("table{}.json", twin.table)).display().to_string())
    };
    if cells.is_empty() {
        return Ok(None);
    }
    let twin_ds = ensure_dataset(scale_dir, &twin, scale, tag)?;
    let same =
        ds.manifest.splits == twin_ds.manifest.splits && aldmp_inputs().all(|a| ds.arrays.get(&a).is_some() && ds.arrays.get(&a) == twin_ds.arrays.get(&a));
    if !same {
        return Ok(None);
    }
    println!(
        "{tag} the same computation as {} ({source}): the two datasets hold the same images, paths and splits (only the time schedule differs), so its result is this row's",
        twin.id
    );
    let paper = |size: usize| row.cells.iter().find(|c| c.0 == size).and_then(|c| c.1).map(|(mean, std)| Stat { mean, std, n: None });
    Ok(Some(
        cells.into_iter().map(|c| Cell { id: row.cell_id(c.test_size), ts: row.ts, paper: paper(c.test_size), same_as: Some(twin.id.clone()), ..c }).collect(),
    ))
}

/// Eq 24, `mean_b ½ Σ_a (p_ba − p*_ba)²`, of predicted raw parameters (rows in the order of
/// `indices`) against the targets of samples `indices`, raw and standardized.
fn eq24(model: &Model, predicted: &[f64], data: &nets::Data, indices: &[usize]) -> Eq24 {
    let p = data.p;
    let std = &model.standardizer.std;
    let (mut raw, mut standardized) = (0.0, 0.0);
    for (k, &i) in indices.iter().enumerate() {
        for a in 0..p {
            let d = predicted[k * p + a] - data.params[i * p + a];
            raw += 0.5 * d * d;
            standardized += 0.5 * (d / std[a]).powi(2);
        }
    }
    let n = indices.len().max(1) as f64;
    Eq24 { raw: raw / n, standardized: standardized / n }
}
