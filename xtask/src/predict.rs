//! `cargo xtask predict`: one image → trained network → AL-DMP (or DMP) → path, and with
//! `--trajectory` a robot trajectory (quintic schedule, writing plane, CSV/JSON, profile plot).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use candle_core::Tensor;
use dmp::{AlDmp, Kind, Solver};
use nets::Model;
use robot::plot::{Curve, Panel};
use robot::{Limits, Quintic, WritingPlane};

use crate::fsutil::write_atomic;

/// Flags of `predict`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run folder (from train).
    #[arg(long)]
    pub run: PathBuf,
    /// Input image (PNG or JPEG; converted to grayscale).
    #[arg(long)]
    pub image: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "target/predict")]
    pub out: PathBuf,
    /// Dark ink on light paper: invert the image first (the networks see light strokes).
    #[arg(long)]
    pub invert: bool,
    /// Also write a robot trajectory (AL-DMP heads only).
    #[arg(long)]
    pub trajectory: bool,
    /// Trajectory duration in seconds (default: the shortest within --max-speed/--max-accel).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Speed limit on the writing plane, m/s.
    #[arg(long, default_value_t = 0.05)]
    pub max_speed: f64,
    /// Acceleration limit on the writing plane, m/s².
    #[arg(long, default_value_t = 0.5)]
    pub max_accel: f64,
    /// Controller step, s.
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
    /// Metres per pixel on the writing plane.
    #[arg(long, default_value_t = 0.002)]
    pub scale: f64,
}

/// Reads an image as a `(1, 1, H, W)` tensor with values in [0, 1].
pub fn load_image(path: &Path, invert: bool) -> anyhow::Result<Tensor> {
    let img = image::open(path).with_context(|| format!("reading {}", path.display()))?.to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let values: Vec<f32> = img.as_raw().iter().map(|&v| if invert { 1.0 - v as f32 / 255.0 } else { v as f32 / 255.0 }).collect();
    Ok(Tensor::from_vec(values, (1, 1, h, w), &candle_core::Device::Cpu)?)
}

/// The predicted parameters and the path integrated at 400 points.
pub fn predict(model: &Model, image: &Tensor) -> anyhow::Result<(Vec<f64>, nalgebra::DMatrix<f64>)> {
    let solver = Solver::new(model.dmp.clone())?;
    let params = model.predict(image, 1)?;
    let path = model.path(&solver, &params, 400)?;
    Ok((params, path))
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = Model::load(&args.run, false, &candle_core::Device::Cpu)?;
    let image = load_image(&args.image, args.invert)?;
    let (params, path) = predict(&model, &image)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let points = robot::plot::xy_points(&path);
    let doc = serde_json::json!({
        "run": args.run, "image": args.image, "head": model.train.net.head,
        "layout": "dmp::Layout (AL-DMP: y0, y0', g, w column-major; time DMP: y0, g, w)",
        "parameters": params, "path_px": points,
    });
    write_atomic(&args.out.join("prediction.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let panel = Panel {
        title: format!("{} prediction for {}", model.train.net.arch.name(), args.image.display()),
        curves: vec![Curve { label: "predicted path".into(), points, color: (214, 39, 40), mark_start: true }],
        y_down: true,
    };
    robot::plot::paths_png(&args.out.join("path.png"), &[panel], 480)?;
    println!("wrote {} and {}", args.out.join("prediction.json").display(), args.out.join("path.png").display());
    if args.trajectory {
        if model.train.net.head != Kind::ArcLength {
            bail!("--trajectory needs an AL-DMP head; this run predicts time DMPs");
        }
        let solver = Solver::new(model.dmp.clone())?;
        let aldmp = AlDmp::from_vec(&params, 2, model.dmp.n_basis)?;
        write_trajectory(&solver, &aldmp, &args.out, args.duration, Limits::from_metres(args.max_speed, args.max_accel, args.scale), args.dt, args.scale)?;
    }
    Ok(())
}

/// Samples `aldmp` on a quintic schedule at `dt`, maps it to the default writing plane at
/// `scale` m/px and writes `trajectory.{csv,json,png}` into `out`.
pub fn write_trajectory(solver: &Solver, aldmp: &AlDmp, out: &Path, duration: Option<f64>, limits: Limits, dt: f64, scale: f64) -> anyhow::Result<f64> {
    let t = match duration {
        Some(t) => t,
        None => robot::shortest_duration(solver, aldmp, limits)?,
    };
    let plane = WritingPlane { scale, ..WritingPlane::default() };
    let trajectory = plane.map(&robot::sample(solver, aldmp, &Quintic::new(t)?, dt)?)?;
    let mut csv = Vec::new();
    robot::export::write_csv(&trajectory, &mut csv)?;
    write_atomic(&out.join("trajectory.csv"), &csv)?;
    write_atomic(&out.join("trajectory.json"), serde_json::to_string_pretty(&robot::export::to_json(&trajectory))?.as_bytes())?;
    robot::plot::trajectory_png(&out.join("trajectory.png"), &trajectory)?;
    println!(
        "trajectory: T = {t:.3} s, {} samples at {dt} s → {}",
        trajectory.len(),
        ["trajectory.csv", "trajectory.json", "trajectory.png"].map(|f| out.join(f).display().to_string()).join(", ")
    );
    Ok(t)
}
