//! How close to the truth can any predictor get from Table I's images?
//!
//! s-MNIST's images are binary: a pixel is ink when its centre lies within
//! [`synth::SMNIST_RADIUS`] of the path. Many paths draw the same image, and no network can
//! tell them apart. For a test sample this walks through the states that draw exactly its
//! image (a random walk that only takes steps keeping every pixel), and measures how far their
//! paths lie from their mean, by the metric of the tables. What the walk moves through is the
//! prior ([`FloorPrior`]):
//! - `aldmp`: every AL-DMP, from the sample's path-optimal fit. A predictor that knows only
//!   that an AL-DMP near the fit drew the image can do no better on average than the mean.
//! - `generator`: the generator's own random numbers (`synth::smnist_latent`), from the
//!   sample's own. Its prior is uniform, so the walk keeps a flat sample of the digits that
//!   s-MNIST could have drawn for this image, and the truth is one of them: the mean is the
//!   best guess (for squared error; near it for DTW) of a predictor that knows exactly how
//!   the digits are made, and the spread is what that guess scores. It is the floor of the
//!   task itself, which no network trained on these digits goes below.
//!
//! A walk explores only what it reaches in its steps, so each spread is a lower bound; the
//! spread over the walk's first eighth, quarter and half shows whether it is still growing.

use crate::dtw_px;
use anyhow::Context;
use dmp::{Kind, Layout, Solver};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use synth::Dataset;

/// What the walk moves through (module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FloorPrior {
    /// Every AL-DMP near the sample's fit.
    #[default]
    Aldmp,
    /// The digits s-MNIST's generator draws.
    Generator,
}

impl FloorPrior {
    /// The name in results files and commands: `aldmp` or `generator`.
    pub fn name(self) -> &'static str {
        match self {
            FloorPrior::Aldmp => "aldmp",
            FloorPrior::Generator => "generator",
        }
    }

    /// The results file's stem: `floor` (the first floor measured keeps its name) or
    /// `floor_generator`.
    fn stem(self) -> &'static str {
        match self {
            FloorPrior::Aldmp => "floor",
            FloorPrior::Generator => "floor_generator",
        }
    }
}

/// The walk's size.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct FloorOptions {
    /// What the walk moves through (absent in files written before there was a choice).
    #[serde(default)]
    pub prior: FloorPrior,
    /// Test samples walked.
    pub samples: usize,
    /// Steps spent tuning the step size before any path is kept.
    pub burn_in: usize,
    /// Steps after the burn-in; every `thin`-th state is kept.
    pub steps: usize,
    /// Keep every `thin`-th state.
    pub thin: usize,
    /// Seed of the sample choice and the walks.
    pub seed: u64,
}

impl Default for FloorOptions {
    fn default() -> FloorOptions {
        FloorOptions { prior: FloorPrior::Aldmp, samples: 200, burn_in: 2000, steps: 2000, thin: 10, seed: 1 }
    }
}

/// One sample's walk.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleFloor {
    /// The test sample.
    pub index: usize,
    /// Its digit.
    pub digit: u8,
    /// Mean `dtw_px` of the kept paths from their pointwise mean: what the mean predictor
    /// scores against a truth drawn among them.
    pub spread_px: f64,
    /// Guesses made from half the kept paths, scored on the other half (absent in files
    /// written before they were measured).
    #[serde(default)]
    pub held_out_px: Option<HeldOut>,
    /// Mean `dtw_px` of the kept paths from the path the walk started at (the fit for
    /// `aldmp`, the truth for `generator`).
    pub from_fit_px: f64,
    /// `spread_px` of the walk's first eighth, quarter and half (the paths kept by then):
    /// whether it still grows with the walk's length.
    pub spread_prefix_px: [f64; 3],
    /// Share of the proposed steps that kept the image.
    pub acceptance: f64,
    /// Paths kept.
    pub kept: usize,
}

/// Two guesses made from the even-numbered kept paths, each scored by its mean `dtw_px` from
/// the odd-numbered ones.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct HeldOut {
    /// Their pointwise mean (the best guess for squared error).
    pub mean: f64,
    /// The mean refined by DTW barycentre averaging (a better guess for DTW).
    pub barycentre: f64,
}

/// Measures and writes `floor.{json,md}` (`floor_generator.json` under the generator's
/// prior) into `results`.
pub fn write(results: &std::path::Path, ds: &Dataset, scale: &super::Scale, opts: &FloorOptions) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let samples = measure(ds, opts)?;
    let stat = |f: fn(&SampleFloor) -> f64| stat_of(&samples.iter().map(f).collect::<Vec<_>>());
    let (spread, from_fit, acceptance) = (stat(|s| s.spread_px), stat(|s| s.from_fit_px), stat(|s| s.acceptance));
    let prefixes = [stat(|s| s.spread_prefix_px[0]), stat(|s| s.spread_prefix_px[1]), stat(|s| s.spread_prefix_px[2])];
    let held_out = |f: fn(&HeldOut) -> f64| stat_of(&samples.iter().filter_map(|s| s.held_out_px.as_ref().map(f)).collect::<Vec<_>>());
    let (held_mean, held_barycentre) = (held_out(|h| h.mean), held_out(|h| h.barycentre));
    let seconds = started.elapsed().as_secs_f64();
    let prior = match opts.prior {
        FloorPrior::Aldmp => String::new(),
        other => format!(" --floor-prior {}", other.name()),
    };
    let command = format!("cargo xtask reproduce --floor{prior} --scale {} --floor-samples {} --floor-steps {}", scale.name, opts.samples, opts.steps);
    println!(
        "floor ({:?}): spread {:.4} ± {:.4} px, held out {:.4} (mean) {:.4} (barycentre), from the start {:.4} ± {:.4} px, acceptance {:.2}, {seconds:.0} s",
        opts.prior, spread.mean, spread.std, held_mean.mean, held_barycentre.mean, from_fit.mean, from_fit.std, acceptance.mean
    );
    let doc = serde_json::json!({
        "command": command, "machine": crate::machine(), "scale": scale.name, "options": opts, "seconds": seconds,
        "spread_px": spread, "held_out_mean_px": held_mean, "held_out_barycentre_px": held_barycentre, "spread_prefix_px": prefixes, "from_fit_px": from_fit, "acceptance": acceptance, "samples": samples,
    });
    let file = results.join(format!("{}.json", opts.prior.stem()));
    crate::fsutil::write_atomic(&file, (serde_json::to_string_pretty(&doc)? + "\n").as_bytes())?;
    write_md(results)
}

/// Mean and spread of one figure over the samples (walks keep at least one path each).
fn stat_of(v: &[f64]) -> super::Stat {
    let s = metrics::summarize(v).expect("at least one sample");
    super::Stat { mean: s.mean, std: s.std, n: Some(s.count) }
}

/// What `floor.md` is made of, read back from a floor file.
#[derive(Deserialize)]
struct FloorFile {
    command: String,
    machine: String,
    seconds: f64,
    options: FloorOptions,
    samples: Vec<SampleFloor>,
}

/// Rewrites `floor.md` from the floor files beside the current `table1.json` (the tables call
/// this too, so its comparison follows them); nothing when no floor was measured.
pub fn write_md(results: &std::path::Path) -> anyhow::Result<()> {
    let mut files = Vec::new();
    for prior in [FloorPrior::Aldmp, FloorPrior::Generator] {
        files.extend(read(results, prior)?);
    }
    if files.is_empty() {
        return Ok(());
    }
    let table1 = super::read_table(&results.join("table1.json"))?;
    crate::fsutil::write_atomic(&results.join("floor.md"), markdown(&files, table1.as_ref()).as_bytes())
}

/// The floor file of `prior` in `results`, if one was written.
fn read(results: &std::path::Path, prior: FloorPrior) -> anyhow::Result<Option<FloorFile>> {
    let path = results.join(format!("{}.json", prior.stem()));
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let file: FloorFile = serde_json::from_str(&text).with_context(|| format!("{}: not a floor file (rerun `reproduce --floor`)", path.display()))?;
    anyhow::ensure!(!file.samples.is_empty(), "{}: holds no samples", path.display());
    anyhow::ensure!(file.options.prior == prior, "{}: holds the {:?} floor", path.display(), file.options.prior);
    Ok(Some(file))
}

/// The floor of the task where it was measured: the generator walk's best guess (the refined
/// one, held out), averaged over its samples; `None` without `floor_generator.json` or where
/// that file predates the held-out guesses.
pub fn task_floor(results: &std::path::Path) -> anyhow::Result<Option<f64>> {
    let Some(file) = read(results, FloorPrior::Generator)? else { return Ok(None) };
    let guesses: Option<Vec<f64>> = file.samples.iter().map(|s| s.held_out_px.map(|h| h.barycentre)).collect();
    Ok(guesses.map(|g| g.iter().sum::<f64>() / g.len() as f64))
}

/// `floor.md`: per prior, the spread per digit and overall; then Table I's AL-DMP path-loss
/// cells beside them.
fn markdown(files: &[FloorFile], table1: Option<&super::TableFile>) -> String {
    use std::fmt::Write as _;
    let mut md = format!(
        "# How far apart are the paths that draw the same image?\n\n\
         s-MNIST's images are binary (a pixel is ink when its centre lies within {} px of the path), so many paths draw \
         exactly the same image and no network can tell them apart. For each test sample, a random walk takes only steps \
         that keep every pixel of its image. `spread`: the mean `dtw_px` of the kept paths from their pointwise mean, what \
         the best single guess scores against a truth drawn among them; `from start`: from the path the walk started at. \
         A walk explores only what it reaches in its steps, so both are lower bounds. docs/results/README.md discusses it.\n",
        synth::SMNIST_RADIUS,
    );
    for file in files {
        md += &section(file);
    }
    if let Some(t) = table1 {
        md += "\nTable I's AL-DMP path-loss cells at full scale (table1.json), for comparison:\n\n| cell | recipe | dtw_px |\n|---|---|---|\n";
        for c in t
            .rows
            .iter()
            .filter(|c| c.scale == super::ScaleName::Full && c.head == dmp::Kind::ArcLength && c.loss == nets::LossKind::Path && c.same_as.is_none())
        {
            let _ = writeln!(md, "| {} | {} | {:.3} ± {:.3} |", c.id, c.recipe, c.dtw_px.mean, c.dtw_px.std);
        }
    }
    md
}

/// One prior's part of `floor.md`.
fn section(file: &FloorFile) -> String {
    use std::fmt::Write as _;
    let (command, samples, opts, seconds) = (&file.command, &file.samples[..], &file.options, file.seconds);
    let (title, what) = match opts.prior {
        FloorPrior::Aldmp => (
            "Any AL-DMP",
            "The walk starts at the sample's path-optimal AL-DMP fit and moves through AL-DMP parameters: the floor of a \
             predictor that knows only that an AL-DMP drew the image; one that knows how the generator makes its digits can \
             do better.",
        ),
        FloorPrior::Generator => (
            "The digits s-MNIST draws",
            "The walk starts at the sample's own random numbers (its shape's and its affine jitter's, 8–12 uniforms in [0, 1), \
             synth's latent.rs) and moves through them. Their prior is flat, so the walk keeps a fair sample of the digits the \
             generator could have drawn for this image, the truth among them: `spread` is what the best guess of a predictor \
             that knows exactly how the digits are made scores, the floor of the task itself.",
        ),
    };
    let mut md = format!(
        "\n## {title}\n\nWritten by `{command}` on {} ({seconds:.0} s). {what} {} test samples, {} steps to tune the step size, \
         then {}, keeping every {}th state. `held out`: a guess made from the even-numbered kept paths, scored on the \
         odd-numbered ones, either their mean or the mean refined by DTW barycentre averaging (each of its points moved, five \
         times, to the mean of the points DTW aligns with it), which suits the DTW metric better.\n\n\
         | digit | samples | spread, px | held out: mean, px | held out: barycentre, px | from start, px | steps accepted |\n\
         |---|---|---|---|---|---|---|\n",
        file.machine,
        samples.len(),
        opts.burn_in,
        opts.steps,
        opts.thin
    );
    let row = |label: &str, of: &[&SampleFloor]| {
        let stat = |f: fn(&SampleFloor) -> f64| metrics::summarize(&of.iter().map(|s| f(s)).collect::<Vec<_>>()).expect("a digit with samples");
        let (a, b, c) = (stat(|s| s.spread_px), stat(|s| s.from_fit_px), stat(|s| s.acceptance));
        let held = |f: fn(&HeldOut) -> f64| match of.iter().map(|s| s.held_out_px.as_ref().map(f)).collect::<Option<Vec<f64>>>() {
            Some(v) => metrics::summarize(&v).map(|h| format!("{:.4} ± {:.4}", h.mean, h.std)).expect("a digit with samples"),
            None => "—".to_string(),
        };
        format!(
            "| {label} | {} | {:.4} ± {:.4} | {} | {} | {:.4} ± {:.4} | {:.0} % |\n",
            of.len(),
            a.mean,
            a.std,
            held(|h| h.mean),
            held(|h| h.barycentre),
            b.mean,
            b.std,
            100.0 * c.mean
        )
    };
    let mut digits: Vec<u8> = samples.iter().map(|s| s.digit).collect();
    digits.sort_unstable();
    digits.dedup();
    for d in digits {
        md += &row(&d.to_string(), &samples.iter().filter(|s| s.digit == d).collect::<Vec<_>>());
    }
    md += &row("**all**", &samples.iter().collect::<Vec<_>>());
    let mean = |f: &dyn Fn(&SampleFloor) -> f64| samples.iter().map(f).sum::<f64>() / samples.len().max(1) as f64;
    let _ = writeln!(
        md,
        "\nThe spread over the first eighth, quarter and half of each walk and over all of it: {:.4}, {:.4}, {:.4}, {:.4} px \
         (each the mean over the samples). Where it still grows, longer walks reach paths farther apart that draw the same image.",
        mean(&|s| s.spread_prefix_px[0]),
        mean(&|s| s.spread_prefix_px[1]),
        mean(&|s| s.spread_prefix_px[2]),
        mean(&|s| s.spread_px)
    );
    md
}

/// Walks `opts.samples` test samples of `ds` (an s-MNIST set: binary images, one AL-DMP each)
/// through the space `opts.prior` names.
pub fn measure(ds: &Dataset, opts: &FloorOptions) -> anyhow::Result<Vec<SampleFloor>> {
    let kind = ds.manifest.kind;
    anyhow::ensure!(
        matches!(kind, synth::DatasetKind::Smnist | synth::DatasetKind::SmnistTs),
        "the floor is measured on s-MNIST's own 40×40 binary images, not {}",
        kind.name()
    );
    let layout = Layout { kind: Kind::ArcLength, dim: 2, n_basis: ds.manifest.dmp_config.n_basis };
    let p = layout.len();
    let fits = ds.f64(synth::Array::AldmpOptimal).context("reading the path-optimal AL-DMP fits")?;
    anyhow::ensure!(fits.len() == ds.len() * p, "aldmp_optimal holds {} values, not {} samples of {p}", fits.len(), ds.len());
    let digits = ds.u8(synth::Array::Digit)?;
    let images = ds.u8(synth::Array::Images)?;
    anyhow::ensure!(images.len() == ds.len() * 1600, "images hold {} values, not {} images of 40×40", images.len(), ds.len());
    // Each AL-DMP parameter's spread over the training split scales its steps.
    let scale = nets::Standardizer::fit(&fits, p, &ds.manifest.splits.train)?.std;
    let test = &ds.manifest.splits.test;
    anyhow::ensure!(!test.is_empty(), "the dataset's test split is empty: nothing to walk");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let chosen: Vec<usize> = rand::seq::index::sample(&mut rng, test.len(), opts.samples.min(test.len())).into_iter().map(|k| test[k]).collect();
    let solver = Solver::new(ds.manifest.dmp_config.clone())?;
    chosen
        .par_iter()
        .enumerate()
        .map(|(k, &i)| {
            let points = ds.path(i)?.nrows();
            let seed = opts.seed ^ (k as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            let result = match opts.prior {
                FloorPrior::Aldmp => {
                    Walk { space: &AlDmpSpace { layout, solver: &solver, scale: &scale, points } }.run(&fits[i * p..(i + 1) * p], opts, seed)?
                }
                FloorPrior::Generator => {
                    let latent = synth::smnist_latent(ds.manifest.seed, i, digits[i])?;
                    // The walk must start at the image the dataset holds, not one an older
                    // generator would have drawn from the same seed.
                    let stored = &images[i * 1600..(i + 1) * 1600];
                    let drawn = synth::smnist_image(&synth::smnist_path(digits[i], &latent)?.points);
                    anyhow::ensure!(
                        drawn.iter().zip(stored).all(|(&d, &s)| d == (s > 0)),
                        "test sample {i}: its seed's numbers draw another image than the dataset holds (made by another generator version?)"
                    );
                    let unit = vec![1.0; latent.len()];
                    Walk { space: &GeneratorSpace { digit: digits[i], scale: &unit, points } }.run(&latent, opts, seed)?
                }
            };
            let (spread_px, from_fit_px, acceptance, kept) = result.summary(result.kept.len())?;
            let (mean, barycentre) = result.held_out()?;
            let held_out_px = Some(HeldOut { mean, barycentre });
            let mut spread_prefix_px = [0.0; 3];
            for (k, part) in [8, 4, 2].into_iter().enumerate() {
                spread_prefix_px[k] = result.summary(result.kept.len().div_ceil(part))?.0;
            }
            Ok(SampleFloor { index: i, digit: digits[i], spread_px, held_out_px, from_fit_px, spread_prefix_px, acceptance, kept })
        })
        .collect()
}

/// How a walk proposes its steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Proposal {
    /// Along each coordinate, by its scale.
    Scaled,
    /// After the burn-in's first quarter, along the covariance of the states visited so far
    /// (adaptive Metropolis): for a few coordinates whose posterior is much narrower in some
    /// directions than in others. With many coordinates the burn-in cannot estimate the
    /// covariance: on the 56 AL-DMP parameters it shrank the steps to the few directions the
    /// burn-in had moved in, and the walk stalled (a spread of 0.018 px, 0.042 from the fit).
    Adaptive,
}

/// The states a walk steps through, and what each draws.
pub trait Space {
    /// Step scale of each coordinate.
    fn scale(&self) -> &[f64];
    /// How the walk proposes its steps.
    fn proposal(&self) -> Proposal;
    /// The binary image `state` draws and its path at the compared point count; `None` where
    /// the state lies outside the space or draws no finite path.
    fn draw(&self, state: &[f64]) -> anyhow::Result<Option<(Vec<bool>, DMatrix<f64>)>>;
}

/// AL-DMP parameters: every AL-DMP is allowed.
#[derive(Debug)]
pub struct AlDmpSpace<'a> {
    /// The parameters' layout (one AL-DMP).
    pub layout: Layout,
    /// Integrates the parameters.
    pub solver: &'a Solver,
    /// Step scale of each parameter.
    pub scale: &'a [f64],
    /// Points of the paths compared (the truth's count, as evaluation samples them).
    pub points: usize,
}

impl Space for AlDmpSpace<'_> {
    fn scale(&self) -> &[f64] {
        self.scale
    }

    fn proposal(&self) -> Proposal {
        Proposal::Scaled
    }

    /// The path at the truth's point count is about [`synth::PATH_STEP`] apart, as the
    /// generator's points are when it draws the image, so it draws the image itself.
    fn draw(&self, params: &[f64]) -> anyhow::Result<Option<(Vec<bool>, DMatrix<f64>)>> {
        let path = nets::Head { layout: self.layout, segments: 1 }.path(self.solver, params, self.points)?;
        Ok(path.iter().all(|v| v.is_finite()).then(|| (synth::smnist_image(&path), path)))
    }
}

/// The generator's own random numbers (`synth::smnist_latent`): only the digits s-MNIST
/// draws, each as likely as the generator makes it (uniform numbers, so a flat prior).
#[derive(Debug)]
pub struct GeneratorSpace<'a> {
    /// The digit drawn.
    pub digit: u8,
    /// Step scale of each number.
    pub scale: &'a [f64],
    /// Points of the paths compared: the generator's path resampled to the truth's count.
    pub points: usize,
}

impl Space for GeneratorSpace<'_> {
    fn scale(&self) -> &[f64] {
        self.scale
    }

    fn proposal(&self) -> Proposal {
        Proposal::Adaptive
    }

    fn draw(&self, latent: &[f64]) -> anyhow::Result<Option<(Vec<bool>, DMatrix<f64>)>> {
        if latent.iter().any(|u| !(0.0..1.0).contains(u)) {
            return Ok(None);
        }
        let drawn = synth::smnist_path(self.digit, latent)?.points;
        let clean = dmp::path::dedup_consecutive(&drawn)?;
        let (_, s) = dmp::path::arc_length_parameters(&clean);
        let compared = dmp::path::interpolate_at(&clean, &s, &dmp::path::uniform_grid(self.points));
        Ok(Some((synth::smnist_image(&drawn), compared)))
    }
}

/// One sample's walk through the states of `space` that draw its image.
#[derive(Debug)]
pub struct Walk<'a, S: Space> {
    /// The states walked through.
    pub space: &'a S,
}

impl<S: Space> Walk<'_, S> {
    /// Walks from `start` through the states that draw the image `start` draws.
    ///
    /// The proposal adapts during the burn-in only, so the kept states are a Metropolis walk
    /// of their own: the step size is tuned towards a quarter of steps accepted (the
    /// multipliers balance at 24 %), and for [`Proposal::Adaptive`] the steps follow the
    /// covariance of the states visited, refreshed after each quarter of the burn-in.
    pub fn run(&self, start: &[f64], opts: &FloorOptions, seed: u64) -> anyhow::Result<WalkResult> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (image, start_path) = self.space.draw(start)?.context("the walk's start draws no path")?;
        let d = start.len();
        let mut state = start.to_vec();
        let mut current = start_path.clone();
        let mut factor = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(self.space.scale()));
        let mut sigma = 1e-3;
        let round = (opts.burn_in / 4).max(1);
        let adaptive = self.space.proposal() == Proposal::Adaptive;
        let mut visited: Vec<Vec<f64>> = Vec::with_capacity(if adaptive { opts.burn_in } else { 0 });
        let (mut accepted, mut proposed) = (0usize, 0usize);
        let mut kept = Vec::new();
        for step in 0..opts.burn_in + opts.steps {
            if adaptive && step > 0 && step < opts.burn_in && step % round == 0 {
                if let Some(l) = covariance_factor(&visited[visited.len() / 2..]) {
                    if step == round {
                        sigma = 2.38 / (d as f64).sqrt();
                    }
                    factor = l;
                }
            }
            let z = nalgebra::DVector::from_fn(d, |_, _| normal(&mut rng));
            let delta = &factor * z;
            let proposal: Vec<f64> = state.iter().zip(delta.iter()).map(|(x, dx)| x + sigma * dx).collect();
            let drawn = self.space.draw(&proposal)?;
            let ok = drawn.as_ref().is_some_and(|(im, _)| *im == image);
            if let (true, Some((_, path))) = (ok, drawn) {
                state = proposal;
                current = path;
            }
            if step < opts.burn_in {
                sigma *= if ok { 1.1 } else { 0.97 };
                if adaptive {
                    visited.push(state.clone());
                }
            } else {
                proposed += 1;
                accepted += ok as usize;
                if (step - opts.burn_in) % opts.thin.max(1) == 0 {
                    kept.push((state.clone(), current.clone()));
                }
            }
        }
        Ok(WalkResult { start: start_path, kept, acceptance: accepted as f64 / proposed.max(1) as f64 })
    }
}

/// The lower Cholesky factor of the covariance of `states`, with a small ridge so that
/// directions they did not move in still get steps; `None` where there are too few states or
/// they did not move at all.
fn covariance_factor(states: &[Vec<f64>]) -> Option<DMatrix<f64>> {
    let (n, d) = (states.len(), states.first()?.len());
    if n < 2 {
        return None;
    }
    let x = DMatrix::from_fn(n, d, |i, j| states[i][j]);
    let mean = x.row_mean();
    let centred = DMatrix::from_fn(n, d, |i, j| x[(i, j)] - mean[j]);
    let mut cov = centred.transpose() * &centred / (n - 1) as f64;
    let ridge = 1e-6 * cov.diagonal().max();
    if ridge <= 0.0 || !ridge.is_finite() {
        return None;
    }
    for j in 0..d {
        cov[(j, j)] += ridge;
    }
    Some(nalgebra::Cholesky::new(cov)?.l())
}

/// What one walk found.
#[derive(Debug)]
pub struct WalkResult {
    /// The start's path, at the compared point count.
    pub start: DMatrix<f64>,
    /// The kept states: their coordinates and their path at the compared point count.
    pub kept: Vec<(Vec<f64>, DMatrix<f64>)>,
    /// Share of the proposed steps after the burn-in that kept the image.
    pub acceptance: f64,
}

impl WalkResult {
    /// (spread, distance from the start, acceptance, paths) of the first `n` paths kept.
    pub fn summary(&self, n: usize) -> anyhow::Result<(f64, f64, f64, usize)> {
        let kept = &self.kept[..n.min(self.kept.len())];
        let n = kept.len();
        anyhow::ensure!(n > 0, "the walk kept no paths");
        let paths: Vec<&DMatrix<f64>> = kept.iter().map(|(_, p)| p).collect();
        let mean = pointwise_mean(&paths);
        Ok((mean_dtw_px(&paths, &mean)?, mean_dtw_px(&paths, &self.start)?, self.acceptance, n))
    }

    /// Guesses made from the even-numbered kept paths, scored on the odd ones (so a guess
    /// cannot fit the paths it is scored on): (their pointwise mean, the mean refined by DTW
    /// barycentre averaging).
    pub fn held_out(&self) -> anyhow::Result<(f64, f64)> {
        let (fit, score): (Vec<_>, Vec<_>) = self.kept.iter().enumerate().partition(|(k, _)| k % 2 == 0);
        let fit: Vec<&DMatrix<f64>> = fit.into_iter().map(|(_, (_, p))| p).collect();
        let score: Vec<&DMatrix<f64>> = score.into_iter().map(|(_, (_, p))| p).collect();
        anyhow::ensure!(!score.is_empty(), "too few paths kept to hold any out");
        let mean = pointwise_mean(&fit);
        let refined = barycentre(&mean, &fit, 5)?;
        Ok((mean_dtw_px(&score, &mean)?, mean_dtw_px(&score, &refined)?))
    }
}

/// The pointwise mean of paths of one point count (at least one path).
fn pointwise_mean(paths: &[&DMatrix<f64>]) -> DMatrix<f64> {
    paths.iter().fold(DMatrix::zeros(paths[0].nrows(), 2), |acc, k| acc + *k) / paths.len() as f64
}

/// The mean `dtw_px` of `paths` from `guess`: what the guess scores against them.
fn mean_dtw_px(paths: &[&DMatrix<f64>], guess: &DMatrix<f64>) -> anyhow::Result<f64> {
    Ok(paths.iter().map(|k| dtw_px(k, guess)).sum::<anyhow::Result<f64>>()? / paths.len() as f64)
}

/// DTW barycentre averaging of planar paths (`metrics::barycentre`): `rounds` times, each
/// point of the guess moves to the mean of the points of `paths` that DTW aligns with it.
pub fn barycentre(guess: &DMatrix<f64>, paths: &[&DMatrix<f64>], rounds: usize) -> anyhow::Result<DMatrix<f64>> {
    let fg = dmp::path::flat_rows(guess);
    let flat: Vec<Vec<f64>> = paths.iter().map(|p| dmp::path::flat_rows(p)).collect();
    let sequences = flat.iter().map(|f| metrics::Points::new(f, 2)).collect::<Result<Vec<_>, _>>()?;
    let g = metrics::barycentre(metrics::Points::new(&fg, 2)?, &sequences, rounds)?;
    Ok(DMatrix::from_row_slice(guess.nrows(), 2, &g))
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut impl RngExt) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
