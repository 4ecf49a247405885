//! How close to the truth can any AL-DMP predictor get from Table I's images?
//!
//! s-MNIST's images are binary: a pixel is ink when its centre lies within
//! [`synth::SMNIST_RADIUS`] of the path. Many paths draw the same image, and no network can
//! tell them apart. For a test sample this walks through the AL-DMPs that draw exactly its
//! image (a random walk from the sample's path-optimal fit that only takes steps keeping
//! every pixel), and measures how far those paths lie from their mean, by the metric of the
//! tables. A predictor that knows only that the image was drawn by some AL-DMP near the fit
//! can do no better on average than that mean; one that knows more of how the digits are
//! made (the generator's shapes) can. The walk explores only the neighbourhood it can reach
//! in its steps, so the spread is a lower bound on the ambiguity of the image.

use anyhow::Context;
use dmp::{Kind, Layout, Solver};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use synth::Dataset;

/// The walk's size.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct FloorOptions {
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
        FloorOptions { samples: 200, burn_in: 400, steps: 2000, thin: 10, seed: 1 }
    }
}

/// One sample's walk.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleFloor {
    pub index: usize,
    pub digit: u8,
    /// Mean `dtw_px` of the kept paths from their pointwise mean: what the mean predictor
    /// scores against a truth drawn among them.
    pub spread_px: f64,
    /// Mean `dtw_px` of the kept paths from the fit the walk started at.
    pub from_fit_px: f64,
    /// `spread_px` of the walk's first eighth, quarter and half (the paths kept by then):
    /// whether it still grows with the walk's length.
    pub spread_prefix_px: [f64; 3],
    /// Share of the proposed steps that kept the image.
    pub acceptance: f64,
    /// Paths kept.
    pub kept: usize,
}

/// Measures and writes `floor.{json,md}` into `results`.
pub fn write(results: &std::path::Path, ds: &Dataset, scale: &super::Scale, opts: &FloorOptions) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let samples = measure(ds, opts)?;
    let stat = |f: fn(&SampleFloor) -> f64| -> super::Stat {
        let v: Vec<f64> = samples.iter().map(f).collect();
        let s = metrics::summarize(&v).expect("at least one sample");
        super::Stat { mean: s.mean, std: s.std, n: Some(s.count) }
    };
    let (spread, from_fit, acceptance) = (stat(|s| s.spread_px), stat(|s| s.from_fit_px), stat(|s| s.acceptance));
    let prefixes = [stat(|s| s.spread_prefix_px[0]), stat(|s| s.spread_prefix_px[1]), stat(|s| s.spread_prefix_px[2])];
    let seconds = started.elapsed().as_secs_f64();
    let command = format!("cargo xtask reproduce --floor --scale {} --floor-samples {} --floor-steps {}", scale.name, opts.samples, opts.steps);
    println!(
        "floor: spread {:.4} ± {:.4} px, from the fit {:.4} ± {:.4} px, acceptance {:.2}, {seconds:.0} s",
        spread.mean, spread.std, from_fit.mean, from_fit.std, acceptance.mean
    );
    let doc = serde_json::json!({
        "command": command, "machine": crate::reproduce::machine(), "scale": scale.name, "options": opts, "seconds": seconds,
        "spread_px": spread, "spread_prefix_px": prefixes, "from_fit_px": from_fit, "acceptance": acceptance, "samples": samples,
    });
    crate::fsutil::write_atomic(&results.join("floor.json"), (serde_json::to_string_pretty(&doc)? + "\n").as_bytes())?;
    write_md(results)
}

/// What `floor.md` is made of, read back from `floor.json`.
#[derive(Deserialize)]
struct FloorFile {
    command: String,
    machine: String,
    seconds: f64,
    options: FloorOptions,
    samples: Vec<SampleFloor>,
}

/// Rewrites `floor.md` from `floor.json` beside the current `table1.json` (the tables call
/// this too, so its comparison follows them); nothing when no floor was measured.
pub fn write_md(results: &std::path::Path) -> anyhow::Result<()> {
    let path = results.join("floor.json");
    if !path.exists() {
        return Ok(());
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let file: FloorFile = serde_json::from_str(&text).with_context(|| format!("{}: not a floor file (rerun `reproduce --floor`)", path.display()))?;
    anyhow::ensure!(!file.samples.is_empty(), "{}: holds no samples", path.display());
    let table1 = super::tables::read_table(&results.join("table1.json"))?;
    crate::fsutil::write_atomic(&results.join("floor.md"), markdown(&file, table1.as_ref()).as_bytes())
}

/// `floor.md`: the spread per digit and overall, beside Table I's AL-DMP path-loss cells.
fn markdown(file: &FloorFile, table1: Option<&super::tables::TableFile>) -> String {
    use std::fmt::Write as _;
    let (command, samples, opts, seconds) = (&file.command, &file.samples[..], &file.options, file.seconds);
    let mut md = format!(
        "# How far apart are the AL-DMPs that draw the same image?\n\n\
         Written by `{command}` on {} ({seconds:.0} s). s-MNIST's images are binary (a pixel is ink when its centre lies \
         within {} px of the path), so many paths draw exactly the same image and no network can tell them apart. For each \
         of {} test samples, a random walk starts at the sample's path-optimal AL-DMP fit and takes only steps that keep \
         every pixel of its image ({} steps to tune the step size, then {}, keeping every {}th state). `spread`: the mean \
         `dtw_px` of the kept paths from their pointwise mean, what the best single guess scores against a truth drawn \
         among them; `from fit`: from the fit the walk started at. The walk explores only what it reaches in its steps, so \
         both are lower bounds on how ambiguous the image is for a predictor that knows only that an AL-DMP drew it; one \
         that knows how the generator makes its digits can do better. docs/results/README.md discusses it.\n\n\
         | digit | samples | spread, px | from fit, px | steps accepted |\n|---|---|---|---|---|\n",
        file.machine,
        synth::SMNIST_RADIUS,
        samples.len(),
        opts.burn_in,
        opts.steps,
        opts.thin
    );
    let row = |label: &str, of: &[&SampleFloor]| {
        let stat = |f: fn(&SampleFloor) -> f64| metrics::summarize(&of.iter().map(|s| f(s)).collect::<Vec<_>>()).expect("a digit with samples");
        let (a, b, c) = (stat(|s| s.spread_px), stat(|s| s.from_fit_px), stat(|s| s.acceptance));
        format!("| {label} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.0} % |\n", of.len(), a.mean, a.std, b.mean, b.std, 100.0 * c.mean)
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
    if let Some(t) = table1 {
        md += "\nTable I's AL-DMP path-loss cells at full scale (table1.json), for comparison:\n\n| cell | recipe | dtw_px |\n|---|---|---|\n";
        for c in t.rows.iter().filter(|c| c.scale == "full" && c.head == "aldmp" && c.loss == "path" && c.same_as.is_none()) {
            let _ = writeln!(md, "| {} | {} | {:.3} ± {:.3} |", c.id, c.recipe, c.dtw_px.mean, c.dtw_px.std);
        }
    }
    md
}

/// Walks `opts.samples` test samples of `ds` (an s-MNIST set: binary images, one AL-DMP each).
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
    let train = &ds.manifest.splits.train;
    // Each parameter's spread over the training split scales its steps.
    let scale: Vec<f64> = (0..p)
        .map(|j| {
            let v: Vec<f64> = train.iter().map(|&i| fits[i * p + j]).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt().max(1e-9)
        })
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let test = &ds.manifest.splits.test;
    let mut chosen: Vec<usize> = test.clone();
    for k in 0..chosen.len().min(opts.samples) {
        let j = rng.random_range(k..chosen.len());
        chosen.swap(k, j);
    }
    chosen.truncate(opts.samples.min(test.len()));
    let solver = Solver::new(ds.manifest.dmp_config.clone())?;
    chosen
        .par_iter()
        .enumerate()
        .map(|(k, &i)| {
            let truth_points = ds.path(i)?.nrows();
            let walk = Walk { layout, solver: &solver, scale: &scale, points: truth_points };
            let seed = opts.seed ^ (k as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            let result = walk.run(&fits[i * p..(i + 1) * p], opts, seed)?;
            let (spread_px, from_fit_px, acceptance, kept) = result.summary(result.kept.len())?;
            let mut spread_prefix_px = [0.0; 3];
            for (k, part) in [8, 4, 2].into_iter().enumerate() {
                spread_prefix_px[k] = result.summary(result.kept.len().div_ceil(part))?.0;
            }
            Ok(SampleFloor { index: i, digit: digits[i], spread_px, from_fit_px, spread_prefix_px, acceptance, kept })
        })
        .collect()
}

/// One sample's walk through the AL-DMPs that draw its image.
struct Walk<'a> {
    layout: Layout,
    solver: &'a Solver,
    /// Step scale of each parameter.
    scale: &'a [f64],
    /// Points of the paths compared (the truth's count, as evaluation samples them).
    points: usize,
}

impl Walk<'_> {
    /// The path of `params` at the truth's point count: about [`synth::PATH_STEP`] apart, as
    /// the generator's points are when it draws the image.
    fn path(&self, params: &[f64]) -> anyhow::Result<DMatrix<f64>> {
        Ok(nets::Head { layout: self.layout, segments: 1 }.path(self.solver, params, self.points)?)
    }

    /// Walks from `fit` through the AL-DMPs that draw the image `fit` draws.
    fn run(&self, fit: &[f64], opts: &FloorOptions, seed: u64) -> anyhow::Result<WalkResult> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let start = self.path(fit)?;
        let image = synth::smnist_image(&start);
        let mut state = fit.to_vec();
        let mut current = start.clone();
        // Relative step size, tuned during the burn-in towards a quarter of steps accepted
        // (the multipliers balance at 24 %).
        let mut sigma = 1e-3;
        let (mut accepted, mut proposed) = (0usize, 0usize);
        let mut kept = Vec::new();
        for step in 0..opts.burn_in + opts.steps {
            let proposal: Vec<f64> = state.iter().zip(self.scale).map(|(x, s)| x + sigma * s * normal(&mut rng)).collect();
            let path = self.path(&proposal)?;
            let ok = path.iter().all(|v| v.is_finite()) && synth::smnist_image(&path) == image;
            if ok {
                state = proposal;
                current = path;
            }
            if step < opts.burn_in {
                sigma *= if ok { 1.1 } else { 0.97 };
            } else {
                proposed += 1;
                accepted += ok as usize;
                if (step - opts.burn_in) % opts.thin.max(1) == 0 {
                    kept.push((state.clone(), current.clone()));
                }
            }
        }
        Ok(WalkResult { start, kept, acceptance: accepted as f64 / proposed.max(1) as f64 })
    }
}

/// What one walk found.
struct WalkResult {
    /// The fit's path, at the truth's point count.
    start: DMatrix<f64>,
    /// The kept states: parameters and their path at the truth's point count.
    kept: Vec<(Vec<f64>, DMatrix<f64>)>,
    /// Share of the proposed steps after the burn-in that kept the image.
    acceptance: f64,
}

impl WalkResult {
    /// (spread, distance from the fit, acceptance, paths) of the first `n` paths kept.
    fn summary(&self, n: usize) -> anyhow::Result<(f64, f64, f64, usize)> {
        let kept = &self.kept[..n.min(self.kept.len())];
        let n = kept.len();
        anyhow::ensure!(n > 0, "the walk kept no paths");
        let mean = kept.iter().fold(DMatrix::zeros(self.start.nrows(), 2), |acc, (_, k)| acc + k) / n as f64;
        let spread = kept.iter().map(|(_, k)| dtw_px(k, &mean)).sum::<anyhow::Result<f64>>()? / n as f64;
        let from_fit = kept.iter().map(|(_, k)| dtw_px(k, &self.start)).sum::<anyhow::Result<f64>>()? / n as f64;
        Ok((spread, from_fit, self.acceptance, n))
    }
}

/// The tables' metric between two paths.
fn dtw_px(a: &DMatrix<f64>, b: &DMatrix<f64>) -> anyhow::Result<f64> {
    let (fa, fb) = (dmp::path::flat_rows(a), dmp::path::flat_rows(b));
    Ok(metrics::dtw(metrics::Points::new(&fa, 2)?, metrics::Points::new(&fb, 2)?, &Default::default())?.px())
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut impl RngExt) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a small s-MNIST set: every path the walk keeps draws exactly its sample's image
    /// (checked by integrating its parameters and drawing it again), the walk moves (the paths differ from the fit),
    /// and the image pins them: a path shifted by half a pixel draws another image, and no
    /// kept path is that far from the fit.
    #[test]
    fn the_walk_keeps_only_paths_that_draw_the_same_image() {
        let ds =
            synth::generate(&synth::GenOptions { per_digit: 2, digits: vec![0, 8], ..synth::GenOptions::new(synth::DatasetKind::Smnist) }, &|_| {}).unwrap();
        let layout = Layout { kind: Kind::ArcLength, dim: 2, n_basis: ds.manifest.dmp_config.n_basis };
        let p = layout.len();
        let fits = ds.f64(synth::Array::AldmpOptimal).unwrap();
        let solver = Solver::new(ds.manifest.dmp_config.clone()).unwrap();
        let scale: Vec<f64> = (0..p).map(|j| (0..ds.len()).map(|i| fits[i * p + j].abs()).fold(0.0, f64::max).max(1e-9) / 4.0).collect();
        let opts = FloorOptions { samples: 1, burn_in: 100, steps: 300, thin: 10, seed: 3 };
        for i in 0..ds.len() {
            let walk = Walk { layout, solver: &solver, scale: &scale, points: ds.path(i).unwrap().nrows() };
            let fit = &fits[i * p..(i + 1) * p];
            let image = synth::smnist_image(&walk.path(fit).unwrap());
            let result = walk.run(fit, &opts, 11 + i as u64).unwrap();
            assert_eq!(result.kept.len(), 30);
            for (params, path) in &result.kept {
                let again = walk.path(params).unwrap();
                assert_eq!(synth::smnist_image(&again), image, "sample {i}: a kept path draws another image");
                assert_eq!(&again, path);
            }
            let (spread, from_fit, acceptance, _) = result.summary(result.kept.len()).unwrap();
            assert!(spread > 1e-3 && from_fit > 1e-3, "sample {i}: the walk did not move ({spread}, {from_fit})");
            assert!((0.05..0.9).contains(&acceptance), "sample {i}: acceptance {acceptance}");
            let shifted = result.start.map(|v| v + 0.5);
            let mut moved = result.start.clone();
            moved.column_mut(0).add_scalar_mut(0.5);
            assert_ne!(synth::smnist_image(&moved), image, "sample {i}: half a pixel must show");
            let worst = result.kept.iter().map(|(_, k)| dtw_px(k, &result.start).unwrap()).fold(0.0, f64::max);
            assert!(worst < dtw_px(&shifted, &result.start).unwrap(), "sample {i}: a kept path {worst} px from the fit");
        }
    }
}
