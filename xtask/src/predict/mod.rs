//! `cargo xtask predict`: images (files or folders) → trained network → AL-DMP (or DMP) →
//! path, and with `--trajectory` a robot trajectory (quintic schedule, writing plane,
//! CSV/JSON, profile plot). One bad image is one line and does not stop the others.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, bail};
use dmp::Kind;
use im2path::{PredictOptions, Predictor, ReadOptions, TrajectoryOptions};
use nets::Polarity;
use rayon::prelude::*;

use experiments::fsutil::write_atomic;

mod inputs;
mod output;

pub use inputs::load_image;
use inputs::{expand, stem};

use output::overlay;
pub use output::write_trajectory_files;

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
    /// shipped models/vimednet-pen, which finds any digit at any place and size and writes it in the writer's strokes).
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
    /// Read each digit's crop once: a poorly traced digit is not read again with its crop
    /// seen smaller, then closer (by default a pen-trained model's is; docs/nets.md "Reading a
    /// poor trace again, smaller").
    #[arg(long)]
    pub read_once: bool,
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
    /// Speed limit of the pen-up moves between strokes and digits (lift, across, lower), m/s.
    #[arg(long, default_value_t = TrajectoryOptions::default().travel_speed)]
    pub travel_speed: f64,
    /// Acceleration limit of the pen-up moves, m/s².
    #[arg(long, default_value_t = TrajectoryOptions::default().travel_accel)]
    pub travel_accel: f64,
    /// How high the pen lifts off the writing plane between strokes, m.
    #[arg(long, default_value_t = TrajectoryOptions::default().lift_height)]
    pub lift: f64,
    /// Controller step, s.
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
    /// Metres per pixel on the writing plane.
    #[arg(long, default_value_t = 0.002)]
    pub scale: f64,
    /// Frame id written into the trajectory JSON (the frame the writing plane is given in).
    #[arg(long, default_value = "base_link")]
    pub frame_id: String,
    /// Most digits read per image (a hint: the most digit-like are kept; fewer where fewer are found).
    #[arg(long, visible_alias = "digits", default_value_t = 32)]
    pub max_digits: usize,
    /// Largest image, in pixels, the search reads at its own size; a larger one is downscaled
    /// to it (the paths come back in its own pixels). Raise it for a small digit in a large
    /// photo; at most 4194304 (2048×2048).
    #[arg(long, default_value_t = im2path::SEARCH_PIXELS)]
    pub max_pixels: usize,
}

/// The shipped model `predict` uses without `--model` (`im2path::DEFAULT_MODEL`).
pub fn default_model_dir() -> PathBuf {
    im2path::default_model_dir()
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    // Every option is checked before the first image is read, and each image's files are
    // written only once its prediction (and trajectory) has been computed.
    let dir = args.model.clone().unwrap_or_else(default_model_dir);
    let predictor = Predictor::load(Some(&dir))
        .with_context(|| if args.model.is_none() { "the shipped model (or give --model DIR)".to_string() } else { "--model".to_string() })?;
    let trajectory = trajectory_options(args);
    if args.trajectory {
        if predictor.model().train.net.head != Kind::ArcLength {
            bail!("--trajectory needs an AL-DMP head; this run predicts time DMPs");
        }
        trajectory.check().map_err(|e| anyhow::anyhow!("{}", flag_message(&e.to_string())))?;
    }
    let inputs: Vec<PathBuf> = args.inputs.iter().chain(&args.image).cloned().collect();
    let files = expand(&inputs)?;
    let polarity = match (args.invert, args.no_invert) {
        (true, _) => Polarity::DarkInk,
        (_, true) => Polarity::LightStrokes,
        _ => Polarity::Auto,
    };
    let reframe = if args.read_once { nets::Reframe::Never } else { nets::Reframe::ByModel };
    let predict = PredictOptions { polarity, snap: (!args.no_snap).then(nets::SnapOptions::default), reframe, ..PredictOptions::default() };
    let every = nets::EveryOptions { max_digits: args.max_digits, ..Default::default() };
    let opts = ReadOptions { predict, every, max_pixels: args.max_pixels, ..ReadOptions::default() };
    opts.every.check().map_err(|e| anyhow::anyhow!("--max-digits: {e}"))?;
    opts.check_max_pixels().map_err(|e| anyhow::anyhow!("--max-pixels: {e}"))?;
    let _lock = experiments::fsutil::DirLock::acquire(&args.out)?;
    let bar = indicatif::ProgressBar::new(files.len() as u64);
    if files.len() == 1 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let done = AtomicU64::new(0);
    let failures: Vec<String> = files
        .par_iter()
        .filter_map(|file| {
            let result = predict_file(&predictor, &dir, file, &opts, args.trajectory.then_some(&trajectory), args);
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
            if k == n {
                bail!("all {n} images failed (each named above); nothing was written");
            }
            bail!("{k} of {n} images failed (each named above); the others' outputs are in {}", args.out.display())
        }
    }
}

/// The trajectory flags as the library's options.
fn trajectory_options(args: &Args) -> TrajectoryOptions {
    TrajectoryOptions {
        duration: args.duration,
        max_speed: args.max_speed,
        max_accel: args.max_accel,
        dt: args.dt,
        metres_per_px: args.scale,
        travel_speed: args.travel_speed,
        travel_accel: args.travel_accel,
        lift_height: args.lift,
    }
}

/// A library message about an option, with the flag it came from.
fn flag_message(message: &str) -> String {
    // The travel limits first: "the speed limit" is part of "the travel speed limit".
    let flags = [
        ("the travel speed limit", "--travel-speed"),
        ("the travel acceleration limit", "--travel-accel"),
        ("the lift height", "--lift"),
        ("the pixel size", "--scale"),
        ("the controller step", "--dt"),
        ("the speed limit", "--max-speed"),
        ("the acceleration limit", "--max-accel"),
        ("the duration", "--duration"),
    ];
    flags.iter().fold(message.to_string(), |m, (what, flag)| m.replace(what, flag))
}

/// The document `predict` writes for `file` (also what the Python module's
/// `Reading.document` gives for the same image and model).
pub fn document(reading: &im2path::Reading, file: &Path, original: (u32, u32), dir: &Path, opts: &ReadOptions) -> im2path::PathDocument {
    im2path::PathDocument::new(reading, &file.display().to_string(), [original.0, original.1], &dir.display().to_string(), opts.min_label_probability)
}

/// One image: the reading (and trajectory), then its files, named after the image.
fn predict_file(predictor: &Predictor, dir: &Path, file: &Path, opts: &ReadOptions, trajectory: Option<&TrajectoryOptions>, args: &Args) -> anyhow::Result<()> {
    let loaded = load_image(file, opts.max_pixels)?;
    let reading = predictor.read_loaded(&loaded, opts).with_context(|| file.display().to_string())?;
    for (k, d) in reading.digits.iter().enumerate().filter(|(_, d)| d.traced.doubtful()) {
        let why = match d.traced.digit_logit {
            Some(z) => format!("the verifier doubts it (logit {z:.1} < 0)"),
            None => format!("the path agrees poorly with the image (agreement {:.2} < {})", d.traced.agreement.unwrap_or(0.0), nets::LOW_AGREEMENT),
        };
        eprintln!("warning: {}: digit {}: {why}; it was probably not found", file.display(), k + 1);
    }
    let doc = document(&reading, file, loaded.original, dir, opts);
    if let Some(note) = &doc.note {
        eprintln!("note: {}: {note}", file.display());
    }
    let trajectory = match trajectory.filter(|_| !reading.digits.is_empty()) {
        Some(t) => {
            let (trajectory, shortest) = reading.trajectory(t).with_context(|| file.display().to_string())?;
            if let Some(d) = t.duration.filter(|&d| d < shortest) {
                eprintln!(
                    "warning: --duration {d} s is shorter than {shortest:.3} s, the shortest within --max-speed and --max-accel; the trajectory exceeds them"
                );
            }
            Some(trajectory)
        }
        None => None,
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let name = stem(file);
    // The two files side by side: the figure takes a few milliseconds, a cold start's largest
    // part after the search.
    let (json, figure) = rayon::join(
        || write_atomic(&args.out.join(format!("{name}.path.json")), doc.to_json().as_bytes()),
        || overlay(&args.out.join(format!("{name}.overlay.png")), file, &loaded, &reading),
    );
    json?;
    figure?;
    match trajectory {
        Some(trajectory) => write_trajectory_files(&args.out, &name, &trajectory, trajectory.duration(), args.dt, &args.frame_id)?,
        None => println!(
            "{}: read {:?} ({} digit{}); wrote {name}.path.json and {name}.overlay.png in {}",
            file.display(),
            doc.text,
            doc.digits.len(),
            if doc.digits.len() == 1 { "" } else { "s" },
            args.out.display()
        ),
    }
    Ok(())
}
