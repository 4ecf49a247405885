//! The paper's figures from finished rows: Fig. 3 (one VIMEDNet's paths on test images of
//! six sizes) and a Fig. 1-style comparison on temporally scaled data (the DMP and the AL-DMP
//! prediction against the ground truth).

use std::path::Path;

use anyhow::Context;
use candle_core::{Device, Tensor};
use dmp::Solver;
use nets::Model;
use robot::plot::{Curve, ImagePanel, Panel};
use synth::Dataset;

use super::{Scale, rows};

const TRUTH: (u8, u8, u8) = (40, 200, 60);
const PREDICTION: (u8, u8, u8) = (230, 40, 40);

/// Writes `fig3_SCALE.png` and `fig1_SCALE.png` into `results` when their rows are finished.
pub fn write(results: &Path, scale_dir: &Path, scale: &Scale) -> anyhow::Result<()> {
    let vimednet = scale_dir.join("t2-vimednet-80-aldmp-path-ts");
    if vimednet.join("result.json").exists() {
        let ds = Dataset::read(&scale_dir.join("datasets").join("smnist-ts-bg-80"))?;
        let out = results.join(format!("fig3_{}.png", scale.name));
        fig3(&out, &Model::load(&vimednet, nets::Checkpoint::Best, &Device::Cpu)?, &ds).with_context(|| format!("drawing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    for net in ["imednet", "cimednet"] {
        let dmp_run = scale_dir.join(format!("t1-{net}-dmp-path-ts"));
        if let (true, Some((aldmp_weights, recipe))) = (dmp_run.join("result.json").exists(), aldmp_weights(scale_dir, net)) {
            let ds = Dataset::read(&scale_dir.join("datasets").join("smnist-ts-40"))?;
            let models = [Model::load(&dmp_run, nets::Checkpoint::Best, &Device::Cpu)?, Model::load(&aldmp_weights, nets::Checkpoint::Best, &Device::Cpu)?];
            let out = results.join(format!("fig1_{}.png", scale.name));
            fig1(&out, net, &models, recipe, &ds).with_context(|| format!("drawing {}", out.display()))?;
            println!("wrote {}", out.display());
            break;
        }
    }
    Ok(())
}

/// The AL-DMP path-loss model Fig. 1 draws for `net`, with its recipe: the paper protocol's TS
/// row where it is finished, else the first of our recipes' (`Recipe::OURS`, the last first:
/// the most accurate) whose run folder is here. A TS row taken from its plain twin (`same_as`)
/// has no weights of its own: the twin's, trained on the same inputs, stand in.
fn aldmp_weights(scale_dir: &Path, net: &str) -> Option<(std::path::PathBuf, super::Recipe)> {
    let rows = super::rows::all();
    let ts = rows.iter().find(|r| r.id == format!("t1-{net}-aldmp-path-ts"))?;
    let plain = rows.iter().find(|r| r.id == format!("t1-{net}-aldmp-path"))?;
    std::iter::once(super::Recipe::Paper).chain(super::Recipe::OURS.into_iter().rev()).find_map(|recipe| {
        let finished = scale_dir.join(recipe.folder(ts)).join("result.json").exists();
        let weights = [recipe.folder(ts), recipe.folder(plain)].into_iter().map(|f| scale_dir.join(f)).find(|d| d.join("best.safetensors").exists());
        weights.filter(|_| finished).map(|w| (w, recipe))
    })
}

/// The path `model` predicts for one `(1, 1, H, W)` image, at `points` samples.
fn predict_one(model: &Model, solver: &Solver, image: &Tensor, points: usize) -> anyhow::Result<nalgebra::DMatrix<f64>> {
    let params = model.predict(image, 1)?;
    Ok(model.path(solver, &params, points)?)
}

fn shifted(m: &nalgebra::DMatrix<f64>, dx: f64, dy: f64) -> Vec<[f64; 2]> {
    (0..m.nrows()).map(|i| [m[(i, 0)] + dx, m[(i, 1)] + dy]).collect()
}

/// Two test samples, each at every Table II size: the prediction (red) over the ground truth
/// (green), drawn on the input image.
fn fig3(out: &Path, model: &Model, ds: &Dataset) -> anyhow::Result<()> {
    let solver = Solver::new(model.dmp.clone())?;
    let index: Vec<usize> = ds.i64(synth::Array::SizedIndex)?.into_iter().map(|i| i as usize).collect();
    let mut panels = Vec::new();
    for row in [0, index.len() / 2] {
        let i = index[row];
        let truth = ds.path(i)?;
        for &size in &rows::VIMEDNET_SIZES {
            let (pixels, offset) = if size == ds.manifest.image_size {
                let all = ds.u8(synth::Array::Images)?;
                let o = ds.i32(synth::Array::Offsets)?;
                (all[i * size * size..(i + 1) * size * size].to_vec(), [o[2 * i], o[2 * i + 1]])
            } else {
                let all = ds.u8(synth::Array::SizedImages(size))?;
                let o = ds.i32(synth::Array::SizedOffsets(size))?;
                (all[row * size * size..(row + 1) * size * size].to_vec(), [o[2 * row], o[2 * row + 1]])
            };
            let values: Vec<f32> = pixels.iter().map(|&v| v as f32 / ds.manifest.pixel_max as f32).collect();
            let image = Tensor::from_vec(values, (1, 1, size, size), &Device::Cpu)?;
            let predicted = predict_one(model, &solver, &image, truth.nrows())?;
            let (dx, dy) = (offset[0] as f64, offset[1] as f64);
            panels.push(ImagePanel {
                title: format!("{size}×{size}, test #{i}"),
                width: size,
                height: size,
                pixels,
                curves: vec![
                    Curve { label: "ground truth".into(), points: shifted(&truth, dx, dy), color: TRUTH, mark_start: false },
                    Curve { label: "VIMEDNet".into(), points: shifted(&predicted, dx, dy), color: PREDICTION, mark_start: true },
                ],
            });
        }
    }
    robot::plot::image_grid_png(out, &panels, rows::VIMEDNET_SIZES.len(), 220)?;
    Ok(())
}

/// Four test samples of s-MNIST-TS: the DMP network's and the AL-DMP network's paths against
/// the ground truth (the paper's Fig. 1 point: a time DMP cannot follow varying speed).
fn fig1(out: &Path, net: &str, models: &[Model; 2], recipe: super::Recipe, ds: &Dataset) -> anyhow::Result<()> {
    let aldmp_label = match recipe {
        super::Recipe::Paper => "AL-DMP (path loss)".to_string(),
        other => format!("AL-DMP (path loss, recipe {})", other.name()),
    };
    let solver = Solver::new(models[0].dmp.clone())?;
    let size = ds.manifest.image_size;
    let images = ds.u8(synth::Array::Images)?;
    let test = &ds.manifest.splits.test;
    let mut panels = Vec::new();
    for k in 0..4 {
        let i = test[k * test.len() / 4];
        let values: Vec<f32> = images[i * size * size..(i + 1) * size * size].iter().map(|&v| v as f32 / ds.manifest.pixel_max as f32).collect();
        let image = Tensor::from_vec(values, (1, 1, size, size), &Device::Cpu)?;
        let truth = ds.path(i)?;
        let [dmp_path, aldmp_path] = [&models[0], &models[1]].map(|m| predict_one(m, &solver, &image, truth.nrows()));
        panels.push(Panel {
            title: format!("{net}, TS test #{i}"),
            curves: vec![
                Curve { label: "ground truth".into(), points: robot::plot::xy_points(&truth), color: (120, 120, 120), mark_start: true },
                Curve { label: "DMP (trajectory loss)".into(), points: robot::plot::xy_points(&dmp_path?), color: (31, 119, 180), mark_start: false },
                Curve { label: aldmp_label.clone(), points: robot::plot::xy_points(&aldmp_path?), color: PREDICTION, mark_start: false },
            ],
            y_down: true,
        });
    }
    robot::plot::paths_png(out, &panels, 320)?;
    Ok(())
}
