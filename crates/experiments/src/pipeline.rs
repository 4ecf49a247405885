//! `cargo xtask eval --model DIR --dataset DIR [--sizes …]` for a model that finds the digit
//! itself (`nets::Frame::Crop`): the whole of `predict` — locate, crop, trace, snap — on a
//! with-background dataset's test images, such as the ones of the paper's Table II, each
//! path measured by DTW against the sample's true path moved into image pixels by the
//! patch offset the dataset records. The truth's frame is the only thing the offset is used
//! for; the model is told nothing about where the patch is.

use std::path::Path;

use anyhow::{Context, bail};
use locate::Gray;
use nets::Model;
use serde::Serialize;

use crate::fsutil::write_atomic;

/// A path further than this (DTW px) from the truth missed the digit.
const LOST_PX: f64 = 2.0;

/// What one image size measured.
#[derive(Debug, Serialize)]
pub struct SizeResult {
    /// The image size, px.
    pub image_px: usize,
    /// Images measured.
    pub n: usize,
    /// DTW to the truth, px.
    pub dtw_px: metrics::Summary,
    /// Images whose DTW is over `LOST_PX`.
    pub lost: usize,
    /// The mean over the others.
    pub dtw_px_found: f64,
    /// The dataset's sample numbers of the lost images.
    pub lost_samples: Vec<usize>,
    /// The test digits whose drawn shape the model's training split holds (`synth::trained_on_draw`)
    /// and the others, apart; absent when the model folder does not say what it was trained on.
    pub seen: Option<Seen>,
}

/// DTW to the truth, apart for the test digits whose draws the model trained on and the rest.
#[derive(Debug, Serialize)]
pub struct Seen {
    /// Test digits whose drawn shape is in the model's training split.
    pub seen_n: usize,
    /// Their mean DTW, px.
    pub seen_dtw_px: f64,
    /// The other test digits.
    pub unseen_n: usize,
    /// Their mean DTW, px.
    pub unseen_dtw_px: f64,
}

/// The manifest of the dataset a model folder's `model.json` says it was trained on (without
/// its split indices, which `synth::trained_on_draw` makes again); none for a run folder.
pub fn training_manifest(model_dir: &Path) -> anyhow::Result<Option<synth::Manifest>> {
    let Some(card) = im2path::ModelCard::read(model_dir)? else { return Ok(None) };
    let manifest =
        card.dataset.manifest().with_context(|| format!("{}: the training dataset's manifest", model_dir.join(im2path::MODEL_CARD_FILE).display()))?;
    Ok(Some(manifest))
}

/// Measures `model` on the test split of `ds` at its own size and at `sizes`, and writes
/// `results/table2_pipeline.{json,md}`.
pub fn run(
    model: &Model,
    model_dir: &Path,
    ds: &synth::Dataset,
    dataset: &Path,
    sizes: &[usize],
    results: &Path,
    snap: Option<nets::SnapOptions>,
) -> anyhow::Result<()> {
    if !ds.manifest.kind.background() {
        bail!("{}: a {} dataset has no background to find the digit in; give a with-background one", dataset.display(), ds.manifest.kind.name());
    }
    let mut all = vec![ds.manifest.image_size];
    all.extend(sizes.iter().copied().filter(|&s| s != ds.manifest.image_size));
    let training = training_manifest(model_dir)?;
    let mut measured = Vec::new();
    for size in all {
        let started = std::time::Instant::now();
        let r = measure(model, training.as_ref(), ds, size, snap).with_context(|| format!("{}: {size} px test images", dataset.display()))?;
        println!(
            "{size} px: dtw_px {:.4} ± {:.4} (median {:.4}), {} of {} lost, {:.0} s",
            r.dtw_px.mean,
            r.dtw_px.std,
            r.dtw_px.median,
            r.lost,
            r.n,
            started.elapsed().as_secs_f64()
        );
        measured.push(r);
    }
    write_results(model_dir, ds, dataset, &measured, results, snap.is_some())
}

/// The test images of `ds` at `size` with their samples and patch offsets.
fn test_images(ds: &synth::Dataset, size: usize) -> anyhow::Result<(Vec<u8>, Vec<usize>, Vec<i32>)> {
    let test = &ds.manifest.splits.test;
    if size == ds.manifest.image_size {
        let (images, offsets) = (ds.u8(synth::Array::Images)?, ds.i32(synth::Array::Offsets)?);
        let px = size * size;
        let pick: Vec<u8> = test.iter().flat_map(|&i| images[i * px..(i + 1) * px].to_vec()).collect();
        let off: Vec<i32> = test.iter().flat_map(|&i| [offsets[2 * i], offsets[2 * i + 1]]).collect();
        return Ok((pick, test.clone(), off));
    }
    if ds.shape(synth::Array::SizedImages(size)).is_none() {
        bail!("the dataset has no {size}×{size} test images (generate it with --sizes {size}); it has {:?}", ds.manifest.sizes);
    }
    let index: Vec<usize> = ds.i64(synth::Array::SizedIndex)?.into_iter().map(|i| i as usize).collect();
    Ok((ds.u8(synth::Array::SizedImages(size))?, index, ds.i32(synth::Array::SizedOffsets(size))?))
}

/// Traces the test images of `ds` at `size` px as `predict` does and measures them against the truth.
/// `training`: the manifest of the model's training data, to tell seen test digits from unseen.
pub fn measure(
    model: &Model,
    training: Option<&synth::Manifest>,
    ds: &synth::Dataset,
    size: usize,
    snap: Option<nets::SnapOptions>,
) -> anyhow::Result<SizeResult> {
    use rayon::prelude::*;
    let (images, index, offsets) = test_images(ds, size)?;
    let (px, scale) = (size * size, 1.0 / ds.manifest.pixel_max as f32);
    let dtw: Vec<f64> = (0..index.len())
        .into_par_iter()
        .map(|k| -> anyhow::Result<f64> {
            let gray = Gray { width: size, height: size, data: images[k * px..(k + 1) * px].iter().map(|&v| v as f32 * scale).collect() };
            let mut truth = ds.path(index[k])?;
            for i in 0..truth.nrows() {
                truth[(i, 0)] += offsets[2 * k] as f64;
                truth[(i, 1)] += offsets[2 * k + 1] as f64;
            }
            let traced = nets::trace(model, &gray, &nets::TraceOptions { points: truth.nrows(), snap, ..Default::default() })?;
            crate::dtw_px(&traced.path, &truth)
        })
        .collect::<anyhow::Result<_>>()?;
    let found: Vec<f64> = dtw.iter().copied().filter(|&d| d <= LOST_PX).collect();
    let lost_samples = (0..dtw.len()).filter(|&k| dtw[k] > LOST_PX).map(|k| index[k]).collect();
    let seen = training.map(|train| {
        let (seen, unseen): (Vec<usize>, Vec<usize>) = (0..dtw.len()).partition(|&k| synth::trained_on_draw(train, &ds.manifest, index[k]));
        let mean = |ks: &[usize]| ks.iter().map(|&k| dtw[k]).sum::<f64>() / ks.len().max(1) as f64;
        Seen { seen_n: seen.len(), seen_dtw_px: mean(&seen), unseen_n: unseen.len(), unseen_dtw_px: mean(&unseen) }
    });
    Ok(SizeResult {
        image_px: size,
        n: dtw.len(),
        dtw_px: metrics::summarize(&dtw)?,
        lost: dtw.len() - found.len(),
        dtw_px_found: found.iter().sum::<f64>() / found.len().max(1) as f64,
        lost_samples,
        seen,
    })
}

fn write_results(model_dir: &Path, ds: &synth::Dataset, dataset: &Path, measured: &[SizeResult], results: &Path, snapped: bool) -> anyhow::Result<()> {
    let sizes: Vec<String> = measured.iter().skip(1).map(|r| r.image_px.to_string()).collect();
    let command = format!(
        "cargo xtask eval --model {} --dataset {}{}{}",
        model_dir.display(),
        dataset.display(),
        if sizes.is_empty() { String::new() } else { format!(" --sizes {}", sizes.join(",")) },
        if snapped { "" } else { " --no-snap" }
    );
    let m = &ds.manifest;
    let mut md = String::from("# The shipped pipeline on the paper's Table II test images\n\n");
    md += &format!(
        "Written by `{command}` on {}. The test split ({} images) of a `{}` dataset ({} per digit, seed {}; `reproduce --scale full` makes the same one for Table II's VIMEDNet rows), \
         each image given whole to `nets::trace` as `predict` does (locate, crop, trace{}), \
         the path measured by DTW (cost / (n + m), image px = patch px here) against the sample's true path moved by the patch offset the dataset records — \
         used for the truth's frame only. Lost: DTW over {LOST_PX} px (the digit missed or traced in part); the last column is the mean over the others. \
         The paper's VIMEDNet and ours under its protocol are in [table2.md](table2.md).\n\n",
        crate::machine(),
        m.splits.test.len(),
        m.kind.name(),
        m.per_digit,
        m.seed,
        if snapped { ", snap onto the ink" } else { "; `--no-snap`: the network's own paths" }
    );
    md += "| image px | n | dtw_px | median | lost | dtw_px of the found | seen: n, dtw_px | unseen: n, dtw_px |\n|---|---|---|---|---|---|---|---|\n";
    for r in measured {
        let (seen, unseen) = r
            .seen
            .as_ref()
            .map_or(("—".into(), "—".into()), |s| (format!("{}, {:.3}", s.seen_n, s.seen_dtw_px), format!("{}, {:.3}", s.unseen_n, s.unseen_dtw_px)));
        md += &format!(
            "| {} | {} | {:.3} ± {:.3} | {:.3} | {} | {:.3} | {seen} | {unseen} |\n",
            r.image_px, r.n, r.dtw_px.mean, r.dtw_px.std, r.dtw_px.median, r.lost, r.dtw_px_found
        );
    }
    md += "\nSeen: test digits whose drawn shape the model's training split holds (`synth::trained_on_draw` on the two manifests; \
           the training data's in the model folder's `model.json`). Data drawn since `handwriting` has a stream of its own holds none.\n";
    let doc = serde_json::json!({ "command": command, "machine": crate::machine(), "model": model_dir, "snapped": snapped, "sizes": measured });
    std::fs::create_dir_all(results).with_context(|| format!("creating {}", results.display()))?;
    let name = if snapped { "table2_pipeline" } else { "table2_pipeline_no_snap" };
    write_atomic(&results.join(format!("{name}.json")), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    write_atomic(&results.join(format!("{name}.md")), md.as_bytes())?;
    print!("{md}");
    Ok(())
}
