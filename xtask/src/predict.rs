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

/// Largest input predict accepts, in pixels: VIMEDNet's activations at 2048×2048 take about
/// 1.6 GB; a 4000×4000 photo took 6.3 GB. Larger photos are refused with a message (crop
/// them around the digit: the network expects digits of about 40 px anyway).
pub const MAX_PIXELS: u64 = 2048 * 2048;

/// Reads an image as a `(1, 1, H, W)` tensor with values in [0, 1]. The format comes from
/// the content, not the extension; the size is checked from the header before decoding; an
/// alpha channel is composited onto white (paper), and `invert` turns dark ink light.
pub fn load_image(path: &Path, invert: bool) -> anyhow::Result<Tensor> {
    let open = || -> anyhow::Result<image::ImageReader<std::io::BufReader<std::fs::File>>> {
        let file = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
        if file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
            bail!("{}: the file is empty", path.display());
        }
        // No path given to the reader, so the format comes from the content alone.
        let reader = image::ImageReader::new(std::io::BufReader::new(file));
        let reader = reader.with_guessed_format().with_context(|| format!("reading {}", path.display()))?;
        if !matches!(reader.format(), Some(image::ImageFormat::Png | image::ImageFormat::Jpeg)) {
            bail!("{}: not a PNG or JPEG image", path.display());
        }
        Ok(reader)
    };
    let (w, h) = open()?.into_dimensions().with_context(|| format!("{}: unreadable image header", path.display()))?;
    if w as u64 * h as u64 > MAX_PIXELS {
        bail!("{}: {w}×{h} is larger than the {} megapixel limit; crop it around the digit", path.display(), MAX_PIXELS / 1_000_000);
    }
    let img = open()?.decode().with_context(|| format!("{}: cannot decode the image (truncated or corrupt?)", path.display()))?;
    let values: Vec<f32> = if img.color().has_alpha() {
        img.to_luma_alpha32f()
            .pixels()
            .map(|p| {
                let [v, a] = p.0;
                a * v + (1.0 - a)
            })
            .collect()
    } else {
        img.to_luma32f().into_raw()
    };
    let values = values.into_iter().map(|v| if invert { 1.0 - v } else { v }).collect();
    Ok(Tensor::from_vec(values, (1, 1, h as usize, w as usize), &candle_core::Device::Cpu)?)
}

/// The predicted parameters and the path integrated at 400 points.
pub fn predict(model: &Model, image: &Tensor) -> anyhow::Result<(Vec<f64>, nalgebra::DMatrix<f64>)> {
    let solver = Solver::new(model.dmp.clone())?;
    let params = model.predict(image, 1)?;
    if params.iter().any(|v| !v.is_finite()) {
        bail!("the network's output is not finite (are its weights?); nothing was written");
    }
    let path = model.path(&solver, &params, 400)?;
    Ok((params, path))
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    // Every option is checked, and everything computed, before the first file is written:
    // a failure leaves the output folder as it was.
    let model = Model::load(&args.run, false, &candle_core::Device::Cpu)?;
    if args.trajectory {
        if model.train.net.head != Kind::ArcLength {
            bail!("--trajectory needs an AL-DMP head; this run predicts time DMPs");
        }
        check_trajectory_flags(args)?;
    }
    let image = load_image(&args.image, args.invert)?;
    let (params, path) = predict(&model, &image)?;
    let trajectory = if args.trajectory {
        let solver = Solver::new(model.dmp.clone())?;
        let aldmp = AlDmp::from_vec(&params, 2, model.dmp.n_basis)?;
        let limits = Limits::from_metres(args.max_speed, args.max_accel, args.scale);
        Some(build_trajectory(&solver, &aldmp, args.duration, limits, args.dt, args.scale)?)
    } else {
        None
    };
    let _lock = crate::fsutil::DirLock::acquire(&args.out)?;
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
    if let Some((trajectory, t)) = trajectory {
        write_trajectory_files(&args.out, &trajectory, t, args.dt)?;
    }
    Ok(())
}

/// The trajectory flags, each named in its own message and in the units it was given in.
fn check_trajectory_flags(args: &Args) -> anyhow::Result<()> {
    let positive = |name: &str, v: f64, unit: &str| -> anyhow::Result<()> {
        if !(v.is_finite() && v > 0.0) {
            bail!("--{name} must be finite and positive, got {v} {unit}");
        }
        Ok(())
    };
    positive("scale", args.scale, "m/px")?;
    positive("dt", args.dt, "s")?;
    positive("max-speed", args.max_speed, "m/s")?;
    positive("max-accel", args.max_accel, "m/s²")?;
    if let Some(t) = args.duration {
        positive("duration", t, "s")?;
    }
    Ok(())
}

/// Samples `aldmp` on a quintic schedule at `dt` (duration `duration`, or the shortest within
/// `limits`) and maps it to the default writing plane at `scale` m/px. An explicit duration
/// shorter than the limits allow is kept, with a warning naming the limit it breaks.
pub fn build_trajectory(
    solver: &Solver,
    aldmp: &AlDmp,
    duration: Option<f64>,
    limits: Limits,
    dt: f64,
    scale: f64,
) -> anyhow::Result<(robot::Trajectory, f64)> {
    let shortest = robot::shortest_duration(solver, aldmp, limits)?;
    let t = match duration {
        Some(t) => {
            if t < shortest {
                eprintln!(
                    "warning: --duration {t} s is shorter than {shortest:.3} s, the shortest within --max-speed and --max-accel; the trajectory exceeds them"
                );
            }
            t
        }
        None => shortest,
    };
    robot::ticks(t, dt)?;
    let plane = WritingPlane { scale, ..WritingPlane::default() };
    Ok((plane.map(&robot::sample(solver, aldmp, &Quintic::new(t)?, dt)?)?, t))
}

/// Writes `trajectory.{csv,json,png}` into `out`.
pub fn write_trajectory_files(out: &Path, trajectory: &robot::Trajectory, t: f64, dt: f64) -> anyhow::Result<()> {
    let mut csv = Vec::new();
    robot::export::write_csv(trajectory, &mut csv)?;
    write_atomic(&out.join("trajectory.csv"), &csv)?;
    write_atomic(&out.join("trajectory.json"), serde_json::to_string_pretty(&robot::export::to_json(trajectory))?.as_bytes())?;
    robot::plot::trajectory_png(&out.join("trajectory.png"), trajectory)?;
    println!(
        "trajectory: T = {t:.3} s, {} samples at {dt} s → {}",
        trajectory.len(),
        ["trajectory.csv", "trajectory.json", "trajectory.png"].map(|f| out.join(f).display().to_string()).join(", ")
    );
    Ok(())
}
