//! `cargo xtask demo`: the whole pipeline on a small built-in default, in 5.5–9.3 s after the
//! build on two cores (measured this session, the slower runs beside a training) —
//! 1. built-in curves → AL-DMP (eqs 16–20 and the path-optimal fit) → DTW error;
//! 2. a small s-MNIST (100 each of 0, 6, 8, 9) → VIMEDNet with an AL-DMP head trained briefly
//!    with the path loss → DTW on its test split;
//! 3. one test image written as a PNG → the trained network → AL-DMP → quintic robot
//!    trajectory on a writing plane → CSV/JSON and figures;
//! 4. the shipped default model (`models/vimednet-pen`) on built-in scenes — a digit of a few sizes
//!    at unknown places, light on clutter and dark ink on a sheet — through `predict`:
//!    overlays and robot trajectories.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use dmp::{AlDmp, Config, Kind, Solver, path, shapes::Shape};
use experiments::dtw_px;
use indicatif::{ProgressBar, ProgressStyle};
use nets::{AdamConfig, Arch, Event, LossKind, Model, NetConfig, TrainConfig};
use robot::plot::{Curve, Panel, xy_points as xy};
use synth::{DatasetKind, GenOptions};

pub fn run(out: &Path) -> anyhow::Result<()> {
    let start = Instant::now();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let solver = Solver::new(Config::default())?;
    println!("1. built-in curves sampled at 0.2 px, fitted and integrated at their own s-values:");
    println!("{:<6} {:>6} {:>8} {:>18} {:>18}", "shape", "points", "L [px]", "dtw_px eqs 16-20", "dtw_px optimal");
    let mut panels = Vec::new();
    for shape in Shape::ALL {
        let points = shape.sample(0.2);
        let (length, s) = path::arc_length_parameters(&points);
        let eq20 = AlDmp::fit(&solver, &points)?;
        let optimal = AlDmp::fit_path_optimal(&solver, &points)?;
        let y20 = eq20.integrate(&solver, &s)?.y;
        let yopt = optimal.integrate(&solver, &s)?.y;
        let (e20, eopt) = (dtw_px(&y20, &points)?, dtw_px(&yopt, &points)?);
        println!("{:<6} {:>6} {:>8.2} {:>18.5} {:>18.5}", shape.name(), points.nrows(), length, e20, eopt);
        panels.push(Panel {
            title: format!("{}: eqs 16-20 {e20:.3} px, optimal {eopt:.4} px", shape.name()),
            curves: vec![
                Curve { mark_start: true, ..curve("ground truth", xy(&points), (160, 160, 160)) },
                curve("eqs 16-20", xy(&y20), (214, 39, 40)),
                curve("path-optimal", xy(&yopt), (31, 119, 180)),
            ],
            y_down: true,
        });
    }
    let figure = out.join("paths.png");
    robot::plot::paths_png(&figure, &panels, 380)?;

    println!("wrote {}", figure.display());

    // 2. A small dataset and a briefly trained network.
    let dataset_dir = out.join("dataset");
    let opts = GenOptions { per_digit: 100, ..GenOptions::new(DatasetKind::Smnist) };
    let dataset = synth::generate(&opts, &|_| {})?;
    dataset.write(&dataset_dir, synth::IfExists::Replace)?;
    println!("\ngenerated {} s-MNIST samples into {}", dataset.len(), dataset_dir.display());
    let run_dir = out.join("run");
    if run_dir.exists() {
        std::fs::remove_dir_all(&run_dir).with_context(|| format!("removing the previous {}", run_dir.display()))?;
    }
    let net = NetConfig { arch: Arch::Vimednet, head: Kind::ArcLength, input: 40, n_basis: 25, dim: 2, segments: 1, code_width: None };
    let cfg = TrainConfig {
        patience: 40,
        batch: 35,
        // Higher than the original's 5e-4 so that a demo-sized run gets somewhere in 40 epochs.
        adam: AdamConfig { lr: 3e-3, ..AdamConfig::default() },
        ..TrainConfig::paper(net, LossKind::Path, 40)
    };
    let cpu = experiments::Device::Cpu.open()?;
    let bar = ProgressBar::new(cfg.epochs as u64)
        .with_style(ProgressStyle::with_template("training VIMEDNet [{bar:30}] epoch {pos}/{len} {msg}").expect("valid template").progress_chars("=> "));
    let summary = nets::train(&run_dir, &cfg, &dataset, nets::Start::Fresh, &cpu, &mut |e| {
        if let Event::EpochEnd(log) = e {
            bar.set_position(log.epoch as u64);
            bar.set_message(format!("path loss {:.3} px² (validation {:.3})", log.train_loss, log.val_loss));
        }
    })?;
    bar.finish_and_clear();
    println!("trained VIMEDNet for {} epochs: validation path loss {:.3} → {:.3} px²", summary.epochs, summary.history[0].val_loss, summary.best_val);
    let model = Model::load(&run_dir, nets::Checkpoint::Best, &cpu)?;
    let data = nets::Data::load(&dataset, Kind::ArcLength, &cpu)?;
    let test = dataset.manifest.splits.test.clone();
    let (report, predicted) = nets::evaluate(&model, &dataset, &experiments::eval::select(&data.images, &test)?, &test, "test")?;
    experiments::eval::write_report(&run_dir, "eval_test", &report, &model, &dataset_dir)?;
    experiments::eval::examples_png(&run_dir.join("eval_test.png"), &dataset, &report, &predicted)?;
    println!(
        "test split ({} images): dtw_px {:.3} ± {:.3}, dtw_mean_aligned_px {:.3} ± {:.3}",
        report.samples.len(),
        report.overall.dtw_px.mean,
        report.overall.dtw_px.std,
        report.overall.dtw_mean_aligned_px.mean,
        report.overall.dtw_mean_aligned_px.std
    );

    // 3. One image → network → AL-DMP → robot trajectory.
    let input = out.join("input.png");
    let pixels: Vec<u8> = dataset.u8(synth::Array::Images)?[test[0] * 1600..(test[0] + 1) * 1600].iter().map(|&v| v * 255).collect();
    let png = image::GrayImage::from_raw(40, 40, pixels).context("building the input image")?;
    png.save(&input).with_context(|| format!("writing {}", input.display()))?;
    let predictor = im2path::Predictor::from_model(model, run_dir.display().to_string());
    let light = im2path::PredictOptions { polarity: nets::Polarity::LightStrokes, ..im2path::PredictOptions::default() };
    let prediction = predictor.predict(&crate::predict::load_image(&input, nets::MAX_PIXELS)?.gray, &light)?;
    let path = prediction.path_px.clone();
    let truth = dataset.path(test[0])?;
    let panel = Panel {
        title: format!("{}: network prediction vs ground truth", input.display()),
        curves: vec![Curve { mark_start: true, ..curve("ground truth", xy(&truth), (160, 160, 160)) }, curve("VIMEDNet → AL-DMP", xy(&path), (214, 39, 40))],
        y_down: true,
    };
    robot::plot::paths_png(&out.join("prediction.png"), &[panel], 480)?;
    let (trajectory, _) = prediction.trajectory(&im2path::TrajectoryOptions::default())?;
    let t = trajectory.duration();
    crate::predict::write_trajectory_files(out, "demo", &trajectory, t, 0.01, "base_link")?;
    println!("wrote {} and {}", out.join("prediction.png").display(), run_dir.join("eval_test.png").display());

    // 4. The shipped model on built-in scenes: it finds the digit at any place and size.
    scenes(&out.join("scenes"))?;
    println!("done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// Built-in scenes (a digit of a few sizes at unknown places, light on clutter and dark ink on
/// a sheet), written as PNGs and run through `predict` with the shipped model.
fn scenes(dir: &Path) -> anyhow::Result<()> {
    use synth::{Ink, SceneOptions};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let made = [(0, 120, 1.0, Ink::LightOnClutter), (8, 200, 0.7, Ink::LightOnClutter), (6, 360, 2.0, Ink::LightOnClutter), (9, 480, 3.0, Ink::DarkOnSheet)];
    let mut files = Vec::new();
    for (digit, image_size, digit_scale, ink) in made {
        let s = synth::scene(&SceneOptions { digit, image_size, digit_scale, ink, seed: 3 })?;
        let px: Vec<u8> = s.image.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
        let file = dir.join(format!("scene-{digit}-{image_size}px.png"));
        image::GrayImage::from_raw(image_size as u32, image_size as u32, px)
            .context("building a scene")?
            .save(&file)
            .with_context(|| format!("writing {}", file.display()))?;
        files.push(file);
    }
    println!(
        "
4. the shipped model ({}) on {} built-in scenes:",
        crate::predict::default_model_dir().display(),
        files.len()
    );
    let limits = im2path::TrajectoryOptions::default();
    let args = crate::predict::Args {
        inputs: files,
        image: Vec::new(),
        model: None,
        out: dir.join("predicted"),
        invert: false,
        no_invert: false,
        no_snap: false,
        read_once: false,
        trajectory: true,
        duration: None,
        max_speed: limits.max_speed,
        max_accel: limits.max_accel,
        travel_speed: limits.travel_speed,
        travel_accel: limits.travel_accel,
        lift: limits.lift_height,
        dt: limits.dt,
        scale: 0.0005,
        frame_id: "base_link".into(),
        max_digits: 32,
        max_pixels: im2path::SEARCH_PIXELS,
    };
    crate::predict::run(&args)?;
    println!("look at {}/*.overlay.png (the path drawn on each scene) and *.trajectory.png", args.out.display());
    Ok(())
}

/// A curve without a start mark (`Curve { mark_start: true, ..curve(…) }` adds one).
fn curve(label: &str, points: Vec<[f64; 2]>, color: (u8, u8, u8)) -> Curve {
    Curve { label: label.into(), points, color, mark_start: false }
}
