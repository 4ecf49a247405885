//! `cargo xtask predict`: images (files or folders) → trained network → AL-DMP (or DMP) →
//! path, and with `--trajectory` a robot trajectory (quintic schedule, writing plane,
//! CSV/JSON, profile plot). One bad image is one line and does not stop the others.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, bail};
use dmp::{AlDmp, Kind, Solver};
use nets::{Model, Polarity, TraceOptions};
use rayon::prelude::*;
use robot::plot::{Curve, ImagePanel};
use robot::{Limits, WritingPlane};

use crate::fsutil::write_atomic;

/// Flags of `predict`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Images (PNG or JPEG, any size VIMEDNet accepts; colour is converted to gray) or
    /// folders of them.
    pub inputs: Vec<PathBuf>,
    /// One more input image (the same as a positional one).
    #[arg(long)]
    pub image: Vec<PathBuf>,
    /// Model folder: a run folder from train, or a shipped model under models/ (default: the
    /// shipped models/vimednet-aldmp, which finds the digit at any place and size).
    #[arg(long, visible_alias = "run")]
    pub model: Option<PathBuf>,
    /// Output folder: NAME.path.json and NAME.overlay.png (and NAME.trajectory.*) per image.
    #[arg(long, default_value = "target/predict")]
    pub out: PathBuf,
    /// Dark ink on light paper: invert every image (the networks see light strokes). By
    /// default both are tried and the path that agrees better with the ink wins.
    #[arg(long, conflicts_with = "no_invert")]
    pub invert: bool,
    /// Never invert (light strokes on a dark background), whatever the detection says.
    #[arg(long)]
    pub no_invert: bool,
    /// Keep the network's own path: do not snap it onto the ink (by default each primitive is
    /// moved onto the strokes and fitted again; docs/nets.md "Snapping onto the ink").
    #[arg(long)]
    pub no_snap: bool,
    /// Also write a robot trajectory (AL-DMP heads only).
    #[arg(long)]
    pub trajectory: bool,
    /// Trajectory duration in seconds (default: the shortest within --max-speed/--max-accel),
    /// rounded up to a whole number of --dt steps.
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
    /// Frame id written into the trajectory JSON (the frame the writing plane is given in).
    #[arg(long, default_value = "base_link")]
    pub frame_id: String,
}

/// Largest input the network is run on ([`nets::MAX_PIXELS`]; a 4000×4000 photo took 6.3 GB):
/// larger images are downscaled to this size, with a note.
const MAX_PIXELS: u64 = nets::MAX_PIXELS as u64;
/// Largest image decoded at all (64 megapixels, 256 MB as gray f32); larger ones are refused.
pub const MAX_DECODE_PIXELS: u64 = 64_000_000;

/// The shipped model `predict` uses without `--model`.
pub fn default_model_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map_or_else(|| PathBuf::from("models"), |root| root.join("models")).join("vimednet-aldmp")
}

/// Loads the model in `dir` (a model or run folder), or the shipped one without a folder;
/// errors say which was meant.
pub fn load_model(dir: Option<&Path>) -> anyhow::Result<(PathBuf, Model)> {
    let path = dir.map_or_else(default_model_dir, Path::to_path_buf);
    let model = Model::load(&path, nets::Checkpoint::Best, &candle_core::Device::Cpu).with_context(|| {
        if dir.is_none() {
            format!("loading the shipped model {} (or give --model DIR)", path.display())
        } else {
            format!("loading the model {}", path.display())
        }
    })?;
    Ok((path, model))
}

/// An input image as the networks see it.
#[derive(Debug)]
pub struct Loaded {
    /// Values in [0, 1], as the file has them (`nets::trace` decides the polarity).
    pub gray: locate::Gray,
    /// Network pixels per input pixel: 1, or less when the image was downscaled.
    pub scale: f64,
}

/// Reads an image for the networks. The format comes from the content, not the extension;
/// the size is checked from the header before decoding (refused over [`MAX_DECODE_PIXELS`],
/// downscaled over [`MAX_PIXELS`]); an alpha channel is composited onto white (paper).
pub fn load_image(path: &Path) -> anyhow::Result<Loaded> {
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
    if w as u64 * h as u64 > MAX_DECODE_PIXELS {
        bail!("{}: {w}×{h} is larger than the {} megapixel limit; crop it around the digit", path.display(), MAX_DECODE_PIXELS / 1_000_000);
    }
    let img = open()?.decode().with_context(|| format!("{}: cannot decode the image (truncated or corrupt?)", path.display()))?;
    let mut gray: image::ImageBuffer<image::Luma<f32>, Vec<f32>> = if img.color().has_alpha() {
        let la = img.to_luma_alpha32f();
        image::ImageBuffer::from_fn(w, h, |x, y| {
            let [v, a] = la.get_pixel(x, y).0;
            image::Luma([a * v + (1.0 - a)])
        })
    } else {
        img.to_luma32f()
    };
    drop(img);
    let mut scale = 1.0;
    if w as u64 * h as u64 > MAX_PIXELS {
        scale = (MAX_PIXELS as f64 / (w as f64 * h as f64)).sqrt();
        let (nw, nh) = (((w as f64 * scale).floor() as u32).max(1), ((h as f64 * scale).floor() as u32).max(1));
        eprintln!(
            "note: {}: {w}×{h} downscaled to {nw}×{nh} (×{scale:.3}) to bound memory; the digit shrinks by the same factor, and the path is given back in input pixels",
            path.display()
        );
        gray = image::imageops::resize(&gray, nw, nh, image::imageops::FilterType::Triangle);
        scale = nw as f64 / w as f64;
    }
    let (w, h) = gray.dimensions();
    let gray = locate::Gray::from_vec(w as usize, h as usize, gray.into_raw()).with_context(|| path.display().to_string())?;
    Ok(Loaded { gray, scale })
}

/// The image files of `inputs`: files as given, and the PNG/JPEG files of folders (by
/// extension, sorted by name; their content is checked when read).
fn expand(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let is_image = |p: &Path| p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"));
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("reading {}", input.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file() && is_image(p))
                .collect();
            found.sort();
            if found.is_empty() {
                bail!("{} holds no PNG or JPEG file", input.display());
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    if files.is_empty() {
        bail!("no input image: give image files or folders (cargo xtask predict IMAGE...)");
    }
    let mut stems: Vec<String> = files.iter().map(|f| stem(f)).collect();
    stems.sort();
    if let Some(w) = stems.windows(2).find(|w| w[0] == w[1]) {
        bail!("two inputs are named {:?}; their outputs would overwrite each other", w[0]);
    }
    Ok(files)
}

fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(|| "image".into(), |s| s.to_string_lossy().to_string())
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    // Every option is checked before the first image is read, and each image's files are
    // written only once its prediction (and trajectory) has been computed.
    let (dir, model) = load_model(args.model.as_deref())?;
    if args.trajectory {
        if model.train.net.head != Kind::ArcLength {
            bail!("--trajectory needs an AL-DMP head; this run predicts time DMPs");
        }
        check_trajectory_flags(args)?;
    }
    let inputs: Vec<PathBuf> = args.inputs.iter().chain(&args.image).cloned().collect();
    let files = expand(&inputs)?;
    let polarity = match (args.invert, args.no_invert) {
        (true, _) => Polarity::DarkInk,
        (_, true) => Polarity::LightStrokes,
        _ => Polarity::Auto,
    };
    let _lock = crate::fsutil::DirLock::acquire(&args.out)?;
    let bar = indicatif::ProgressBar::new(files.len() as u64);
    if files.len() == 1 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let done = AtomicU64::new(0);
    let failures: Vec<String> = files
        .par_iter()
        .filter_map(|file| {
            let result = predict_file(&model, &dir, file, polarity, args);
            bar.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
            result.err().map(|e| format!("{e:#}"))
        })
        .collect();
    bar.finish_and_clear();
    match (failures.len(), files.len()) {
        (0, 1) => Ok(()),
        (0, n) => {
            println!("predicted {n} images into {}", args.out.display());
            Ok(())
        }
        // One image: its error is the one line.
        (_, 1) => bail!("{}", failures[0]),
        (k, n) => {
            for f in &failures {
                eprintln!("error: {f}");
            }
            bail!("{k} of {n} images failed (each named above); the others' outputs are in {}", args.out.display())
        }
    }
}

/// One image: the prediction (and trajectory), then its files, named after the image.
fn predict_file(model: &Model, dir: &Path, file: &Path, polarity: Polarity, args: &Args) -> anyhow::Result<()> {
    let Loaded { gray, scale } = load_image(file)?;
    let traced = nets::trace(model, &gray, &TraceOptions { polarity, snap: (!args.no_snap).then(nets::SnapOptions::default), ..TraceOptions::default() })
        .with_context(|| file.display().to_string())?;
    let inverted = traced.inverted;
    if traced.doubtful() {
        let why = match traced.digit_logit {
            Some(z) => format!("the verifier takes nothing in it for a digit (logit {z:.1} < 0)"),
            None => format!("the path agrees poorly with the image (agreement {:.2} < {})", traced.agreement.unwrap_or(0.0), nets::LOW_AGREEMENT),
        };
        eprintln!("warning: {}: {why}; the digit was probably not found", file.display());
    }
    // The network works in the pixels of its (possibly downscaled) input; a metre on the
    // writing plane stays `--scale` per input pixel, and the parameters are in the network's
    // frame, whose unit is `traced.scale()` network-input pixels.
    let metres_per_unit = args.scale * traced.scale() / scale;
    let trajectory = if args.trajectory {
        let solver = Solver::new(model.dmp.clone())?;
        let segments: Vec<AlDmp> =
            model.train.net.output().segment_params(&traced.params).into_iter().map(|p| AlDmp::from_vec(p, 2, model.dmp.n_basis)).collect::<Result<_, _>>()?;
        let limits = Limits::from_metres(args.max_speed, args.max_accel, metres_per_unit);
        Some(build_trajectory(&solver, &segments, args.duration, limits, args.dt, metres_per_unit).with_context(|| file.display().to_string())?)
    } else {
        None
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let name = stem(file);
    let points = robot::plot::xy_points(&traced.path);
    let input_points = robot::plot::xy_points(&(&traced.path / scale));
    let (w, h) = (gray.width, gray.height);
    let in_input = |p: [f64; 2]| [p[0] / scale, p[1] / scale];
    let localization = traced.found.as_ref().zip(traced.crop).map(|(f, c)| {
        serde_json::json!({
            "bbox_px": [f.bbox[0] / scale, f.bbox[1] / scale, f.bbox[2] / scale, f.bbox[3] / scale],
            "centre_px": in_input(f.centre()), "digit_size_px": f.size() / scale,
            "crop": { "origin_px": in_input(c.origin), "side_px": c.side / scale, "grid": synth::PATCH },
            "agreement": traced.agreement, "digit_logit": traced.digit_logit, "doubtful": traced.doubtful(),
        })
    });
    let frame = match traced.frame {
        nets::Frame::Crop => "input-image pixels (x right, y down, origin at the top-left corner of the top-left pixel; pixel centres at +0.5)",
        nets::Frame::Patch => {
            "pixels of the 40×40 digit patch (x right, y down, origin at its top-left corner); this model does not locate the patch in a larger image"
        }
    };
    let doc = serde_json::json!({
        "image": file, "image_size": [(w as f64 / scale).round(), (h as f64 / scale).round()], "downscale": scale, "inverted": inverted,
        "model": dir, "net": model.train.net.arch.name(), "head": model.train.net.head, "trained_on": model.dataset_kind.name(),
        "frame": frame, "path_px": input_points, "localization": localization,
        "layout": "dmp::Layout (AL-DMP: y0, y0', g, w column-major; time DMP: y0, g, w)",
        "dmp_config": model.dmp,
        "parameters": traced.params,
        "snapped": traced.snapped,
        "segments": model.train.net.output().count(&traced.params),
        "parameters_frame": "the network's frame: the crop's 40×40 grid (input pixels = crop origin + grid × side / 40), or the patch",
    });
    write_atomic(&args.out.join(format!("{name}.path.json")), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let pixels: Vec<u8> = gray.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    let panel = ImagePanel {
        title: format!("{} ({w}×{h}{})", file.display(), if inverted { ", dark ink" } else { "" }),
        width: w,
        height: h,
        pixels,
        curves: vec![Curve { label: "predicted path".into(), points, color: (214, 39, 40), mark_start: true }],
    };
    let mut panels = vec![panel];
    // A small digit in a large image: a second panel zoomed onto the square the network read.
    if let Some(c) = traced.crop.filter(|c| c.side < 0.5 * w.min(h) as f64) {
        panels.push(zoomed(&panels[0], c, &format!("zoom: the {:.0} px square around the digit", c.side / scale)));
    }
    robot::plot::image_grid_png(&args.out.join(format!("{name}.overlay.png")), &panels, panels.len(), 480)?;
    match trajectory {
        Some((trajectory, t)) => write_trajectory_files(&args.out, &name, &trajectory, t, args.dt, &args.frame_id)?,
        None => println!("{}: wrote {name}.path.json and {name}.overlay.png in {}", file.display(), args.out.display()),
    }
    Ok(())
}

/// The part of `panel` inside `crop` (clipped to the image), its curves shifted with it.
fn zoomed(panel: &ImagePanel, crop: locate::Crop, title: &str) -> ImagePanel {
    let x0 = crop.origin[0].floor().clamp(0.0, panel.width as f64 - 1.0) as usize;
    let y0 = crop.origin[1].floor().clamp(0.0, panel.height as f64 - 1.0) as usize;
    let x1 = ((crop.origin[0] + crop.side).ceil() as usize).clamp(x0 + 1, panel.width);
    let y1 = ((crop.origin[1] + crop.side).ceil() as usize).clamp(y0 + 1, panel.height);
    let pixels = (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y))).map(|(x, y)| panel.pixels[y * panel.width + x]).collect();
    let curves = panel.curves.iter().map(|c| Curve { points: c.points.iter().map(|p| [p[0] - x0 as f64, p[1] - y0 as f64]).collect(), ..c.clone() }).collect();
    ImagePanel { title: title.into(), width: x1 - x0, height: y1 - y0, pixels, curves }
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

/// Samples each of `segments` (one AL-DMP, or a segmented model's segments in order) on its
/// own quintic schedule at `dt`, so the robot rests at every corner, and maps them onto the
/// default writing plane at `scale` m/px, the pen down across the corners of one stroke
/// ([`robot::Compose`]). Each segment takes the shortest duration within `limits`; an explicit
/// `duration` is the whole trajectory's writing time, shared in that proportion, and one
/// shorter than the limits allow is kept, with a warning naming the limit it breaks. Returns
/// the trajectory and its duration.
pub fn build_trajectory(
    solver: &Solver,
    segments: &[AlDmp],
    duration: Option<f64>,
    limits: Limits,
    dt: f64,
    scale: f64,
) -> anyhow::Result<(robot::Trajectory, f64)> {
    let (pieces, shortest) = robot::sample_segments(solver, segments, limits, duration, dt)?;
    if let Some(t) = duration.filter(|&t| t < shortest) {
        eprintln!("warning: --duration {t} s is shorter than {shortest:.3} s, the shortest within --max-speed and --max-accel; the trajectory exceeds them");
    }
    let plane = WritingPlane { scale, ..WritingPlane::default() };
    // Segments of one stroke meet at its corners to within the fit (a fraction of a pixel):
    // within a pixel the pen stays down.
    let trajectory = plane.compose(&pieces, &robot::Compose { transit: 0.3, dt, touch: scale })?;
    let t = trajectory.duration();
    Ok((trajectory, t))
}

/// Writes `NAME.trajectory.{csv,json,png}` into `out`.
pub fn write_trajectory_files(out: &Path, name: &str, trajectory: &robot::Trajectory, t: f64, dt: f64, frame_id: &str) -> anyhow::Result<()> {
    let mut csv = Vec::new();
    robot::export::write_csv(trajectory, &mut csv)?;
    let files = ["csv", "json", "png"].map(|ext| out.join(format!("{name}.trajectory.{ext}")));
    write_atomic(&files[0], &csv)?;
    write_atomic(&files[1], serde_json::to_string_pretty(&robot::export::to_json(trajectory, frame_id))?.as_bytes())?;
    robot::plot::trajectory_png(&files[2], trajectory)?;
    println!("trajectory: T = {t:.3} s, {} samples at {dt} s → {}", trajectory.len(), files.map(|f| f.display().to_string()).join(", "));
    Ok(())
}
