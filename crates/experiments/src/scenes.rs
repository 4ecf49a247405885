//! `cargo xtask eval --scenes`: a model that finds the digit itself, on generated scenes
//! whose answer is known (`synth::scene`): the digit at a random place of images of
//! 60…680 px, at digit sizes 0.6–2.5× the patch, light on clutter and dark on a sheet.
//! Reported per cell: DTW against the true path in image pixels (and divided by the digit's
//! scale, comparable with the paper's patch-pixel figures), the locator's error (found box
//! centre against the true path's box centre) and precision / coverage against the true path.

use std::path::Path;

use anyhow::Context;
use nets::Model;
use serde::Serialize;
use synth::{Ink, SceneOptions};

use crate::Part;
use crate::fsutil::write_atomic;

/// Scenes per digit and cell.
const PER_DIGIT: usize = 25;
const DIGITS: [u8; 4] = [0, 6, 8, 9];

/// One row of the results: a way of drawing scenes.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Cell {
    /// Image side, px.
    pub image: usize,
    /// Patch side / 40.
    pub scale: f64,
    /// How the digit is shown.
    pub ink: Ink,
}

/// What one cell measured.
#[derive(Debug, Serialize)]
pub struct CellResult {
    /// The cell.
    pub cell: Cell,
    /// Scenes.
    pub n: usize,
    /// DTW cost / (n + m) in image pixels.
    pub dtw_px: metrics::Summary,
    /// The same divided by the scale (patch pixels, as in the paper's tables).
    pub dtw_patch_px: metrics::Summary,
    /// |found box centre − true box centre|, image pixels.
    pub locator_px: metrics::Summary,
    /// Mean distance from predicted points to the true path, image pixels.
    pub precision_px: metrics::Summary,
    /// Mean distance from true points to the predicted path, image pixels.
    pub coverage_px: metrics::Summary,
    /// Scenes where the locator's centre was off by more than the digit's size.
    pub lost: usize,
}

/// The cells of `eval --scenes`.
pub fn cells() -> Vec<Cell> {
    let mut cells: Vec<Cell> = [60, 80, 120, 200, 360, 680].map(|image| Cell { image, scale: 1.0, ink: Ink::LightOnClutter }).to_vec();
    cells.extend([0.6, 1.5, 2.5].map(|scale| Cell { image: 200, scale, ink: Ink::LightOnClutter }));
    cells.extend([(80, 1.0), (200, 1.0), (200, 2.5)].map(|(image, scale)| Cell { image, scale, ink: Ink::DarkOnSheet }));
    cells
}

/// The first scene seed of each part: the snap settings were chosen on the tuning scenes
/// (seeds 1000 +); the report scenes (2000 +) decide nothing.
pub fn first_seed(part: Part) -> u64 {
    match part {
        Part::Tuning => 1000,
        Part::Report => 2000,
    }
}

/// Measures `model` on one cell's scenes of `part` (seeded, so every model sees the same scenes).
pub fn measure(model: &Model, cell: Cell, per_digit: usize, part: Part, snap: Option<nets::SnapOptions>) -> anyhow::Result<CellResult> {
    use rayon::prelude::*;
    let jobs: Vec<(u8, u64)> = DIGITS.iter().flat_map(|&d| (0..per_digit as u64).map(move |k| (d, k))).collect();
    let rows: Vec<[f64; 5]> = jobs
        .par_iter()
        .map(|&(digit, k)| -> anyhow::Result<[f64; 5]> {
            let opts = SceneOptions { digit, image_size: cell.image, digit_scale: cell.scale, ink: cell.ink, seed: first_seed(part) + k };
            let s = synth::scene(&opts)?;
            let traced = nets::trace(model, &s.image, &nets::TraceOptions { points: s.path.nrows(), snap, ..Default::default() })
                .with_context(|| format!("scene {opts:?}"))?;
            let flat = dmp::path::flat_rows;
            let (p, t) = (flat(&traced.path), flat(&s.path));
            let (pp, tp) = (metrics::Points::new(&p, 2)?, metrics::Points::new(&t, 2)?);
            let dtw = metrics::dtw(pp, tp, &Default::default())?.px();
            let (xs, ys) = (s.path.column(0), s.path.column(1));
            let truth = [(xs.min() + xs.max()) / 2.0, (ys.min() + ys.max()) / 2.0];
            let found = traced.found.as_ref().map_or(f64::NAN, |f| (f.centre()[0] - truth[0]).hypot(f.centre()[1] - truth[1]));
            Ok([dtw, found, metrics::mean_nearest(pp, tp)?, metrics::mean_nearest(tp, pp)?, 40.0 * cell.scale])
        })
        .collect::<anyhow::Result<_>>()?;
    let col = |j: usize| -> Vec<f64> { rows.iter().map(|r| r[j]).collect() };
    let patch: Vec<f64> = col(0).iter().map(|d| d / cell.scale).collect();
    Ok(CellResult {
        cell,
        n: rows.len(),
        dtw_px: metrics::summarize(&col(0))?,
        dtw_patch_px: metrics::summarize(&patch)?,
        locator_px: metrics::summarize(&col(1))?,
        precision_px: metrics::summarize(&col(2))?,
        coverage_px: metrics::summarize(&col(3))?,
        lost: rows.iter().filter(|r| r[1] > 0.7 * r[4]).count(),
    })
}

/// Every cell, written to `results/scenes.{json,md}` (`scenes_tuning.*` for the tuning part).
pub fn run(model: &Model, model_dir: &Path, results: &Path, part: Part, snap: Option<nets::SnapOptions>) -> anyhow::Result<()> {
    let measured: Vec<CellResult> = cells().into_iter().map(|c| measure(model, c, PER_DIGIT, part, snap)).collect::<anyhow::Result<_>>()?;
    let mut md = String::from("# Generated scenes: the digit at an unknown place and size\n\n");
    let model_flag = format!(" --model {}", crate::real::repo_relative(model_dir));
    let command = format!(
        "cargo xtask eval --scenes{model_flag}{}{}",
        if part == Part::Tuning { " --part tuning" } else { "" },
        if snap.is_some() { "" } else { " --no-snap" }
    );
    md += &format!(
        "Written by `{command}` on {}. {} part: scene seeds {}–{} per digit and cell{}. ",
        crate::machine(),
        if part == Part::Tuning { "Tuning" } else { "Report" },
        first_seed(part),
        first_seed(part) + PER_DIGIT as u64 - 1,
        if part == Part::Tuning { ", where the snap settings were chosen" } else { ", nothing decided on them" }
    );
    md += if snap.is_some() { crate::real::SNAPPED } else { crate::real::UNSNAPPED };
    md += " ";
    md += "Each row: 100 scenes (25 each of 0, 6, 8, 9) drawn by `synth::scene` with the paper's shape ranges, the digit at a random place; the model finds, crops and traces it (`nets::trace`). ";
    md += "DTW is against the true path in image pixels, and divided by the digit's scale (patch pixels, the unit of the paper's tables); the locator error is the distance between the found and the true box centres; lost = the found centre off by more than 0.7 × the patch side.\n\n";
    md += "| image px | digit patch px | ink | DTW px | DTW median px | DTW patch px | locator px | precision px | coverage px | lost |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for r in &measured {
        let ink = match r.cell.ink {
            Ink::LightOnClutter => "light on clutter",
            Ink::DarkOnSheet => "dark on a sheet",
        };
        md += &format!(
            "| {} | {:.0} | {ink} | {:.3} ± {:.3} | {:.3} | {:.3} | {:.2} | {:.2} | {:.2} | {} / {} |\n",
            r.cell.image,
            40.0 * r.cell.scale,
            r.dtw_px.mean,
            r.dtw_px.std,
            r.dtw_px.median,
            r.dtw_patch_px.mean,
            r.locator_px.mean,
            r.precision_px.mean,
            r.coverage_px.mean,
            r.lost,
            r.n
        );
    }
    let doc = serde_json::json!({ "command": command, "snapped": snap.is_some(), "model": crate::real::repo_relative(model_dir), "machine": crate::machine(), "cells": measured });
    std::fs::create_dir_all(results).with_context(|| format!("creating {}", results.display()))?;
    let stem = if part == Part::Tuning { "scenes_tuning" } else { "scenes" };
    write_atomic(&results.join(format!("{stem}.json")), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    write_atomic(&results.join(format!("{stem}.md")), md.as_bytes())?;
    print!("{md}");
    Ok(())
}
