//! `cargo xtask train`: train a network on a dataset folder (the `nets` crate), with a
//! progress bar, a per-epoch log and a loss-curve PNG in the run folder.

use std::path::PathBuf;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use nets::{AdamConfig, Arch, Event, FreshData, LossKind, LrSchedule, NetConfig, TrainConfig};

use crate::flags::{Device, Head, Loss, Net, Schedule};

use experiments::FRESH_SEED;

/// Flags of `train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The network.
    #[arg(long, value_enum, default_value_t = Net::Cimednet)]
    pub net: Net,
    /// The output head: aldmp (normalized arc-length DMP, P = 56) or dmp (time DMP, P = 54).
    #[arg(long, value_enum, default_value_t = Head::Aldmp)]
    pub head: Head,
    /// The loss: param (eq 24) or path (eq 25; the trajectory loss for dmp).
    #[arg(long, value_enum, default_value_t = Loss::Path)]
    pub loss: Loss,
    /// AL-DMP segments per path (beyond the paper: more than 1 predicts a path with sharp
    /// corners as up to this many smooth segments and their count; 3 covers every digit).
    #[arg(long, default_value_t = 1)]
    pub segments: usize,
    /// Width of the decoder's narrow layers (beyond the paper: IMEDNet's 200-20-35-P becomes
    /// 200-W-W-P; docs/nets.md). Default: the paper's sizes.
    #[arg(long)]
    pub code_width: Option<usize>,
    /// Dataset folder (from gen-data).
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Run folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Largest number of epochs.
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Early-stopping patience in epochs (the original: 60).
    #[arg(long, default_value_t = 60)]
    pub patience: usize,
    /// Mini-batch size (the original: 140).
    #[arg(long, default_value_t = 140)]
    pub batch: usize,
    /// Adam learning rate (the original: 5e-4).
    #[arg(long, default_value_t = 5e-4)]
    pub lr: f64,
    /// L2 weight decay (the original: 2.5e-5).
    #[arg(long, default_value_t = 2.5e-5)]
    pub weight_decay: f64,
    /// Adam's epsilon, added to the root of the second moment (the original: 1e-3; PyTorch's
    /// default is 1e-8). Once the gradients are smaller than it, it shrinks every step.
    #[arg(long, default_value_t = 1e-3)]
    pub adam_eps: f64,
    /// Seed of the initialization and shuffles.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Learning-rate schedule: constant (the original) or warmup-cosine (linear warm-up over
    /// --warmup epochs, then a cosine decay to 1 % at --epochs).
    #[arg(long, value_enum, default_value_t = Schedule::Constant)]
    pub lr_schedule: Schedule,
    /// Warm-up epochs of --lr-schedule warmup-cosine.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Train on this many fresh samples per digit every epoch, drawn from the dataset's
    /// generator, instead of its fixed training split (path loss only).
    #[arg(long)]
    pub fresh_per_digit: Option<usize>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long, conflicts_with = "init")]
    pub resume: bool,
    /// Start from these weights (another run's or model's best.safetensors, the same
    /// network) instead of drawing them from --seed: fine-tuning.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Print the layer table and parameter counts, then exit.
    #[arg(long)]
    pub dry_run: bool,
    /// Input side for --dry-run without a dataset.
    #[arg(long, default_value_t = 40)]
    pub input: usize,
    /// cpu (the default; cuda needs building nets with its `cuda` feature).
    #[arg(long, value_enum, default_value_t = Device::Cpu)]
    pub device: Device,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    args.device.check_for_training()?;
    let device = experiments::Device::from(args.device).open_for_training()?;
    let (arch, head, loss) = (Arch::from(args.net), dmp::Kind::from(args.head), LossKind::from(args.loss));
    let dataset = match &args.dataset {
        Some(dir) => Some(synth::Dataset::read(dir)?),
        None if args.dry_run => None,
        None => bail!("--dataset DIR is required (make one with `cargo xtask gen-data`)"),
    };
    let (input, n_basis) = dataset.as_ref().map_or((args.input, 25), |d| (d.manifest.image_size, d.manifest.dmp_config.n_basis));
    let net = NetConfig { arch, head, input, n_basis, dim: 2, segments: args.segments, code_width: args.code_width };
    net.validate()?;
    if args.dry_run {
        print_table(&net);
        return Ok(());
    }
    let dataset = dataset.expect("checked above");
    let out = args.out.clone().context("--out DIR is required")?;
    let _lock = experiments::fsutil::DirLock::acquire(&out)?;
    crate::set_threads(args.threads)?;
    let cfg = TrainConfig {
        net,
        loss,
        epochs: args.epochs,
        patience: args.patience,
        batch: args.batch,
        adam: AdamConfig { lr: args.lr, weight_decay: args.weight_decay, eps: args.adam_eps, ..AdamConfig::default() },
        seed: args.seed,
        schedule: match args.lr_schedule {
            Schedule::Constant => LrSchedule::Constant,
            Schedule::WarmupCosine => LrSchedule::WarmupCosine { warmup: args.warmup, floor: 0.01 },
        },
        fresh: args.fresh_per_digit.map(|per_digit| FreshData { per_digit, seed: args.seed ^ FRESH_SEED }),
    };
    println!(
        "training {} ({} parameters) with a {} head and the {} loss on {} ({} train / {} validation samples)",
        arch.name(),
        nets::parameter_count(&cfg.net.layers()),
        rows_name(args.head),
        rows_name(args.loss),
        args.dataset.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
        dataset.manifest.splits.train.len(),
        dataset.manifest.splits.validation.len()
    );
    let bar = ProgressBar::new(0)
        .with_style(ProgressStyle::with_template("epoch {prefix:>4} [{bar:30}] {pos}/{len} {msg} eta {eta}").expect("valid template").progress_chars("=> "));
    let mut last_epoch_msg = String::new();
    let plot = |out: &std::path::Path, history: &[nets::EpochLog]| -> anyhow::Result<()> {
        let series = |label: &str, f: fn(&nets::EpochLog) -> f64, color| robot::plot::Series {
            label: label.into(),
            points: history.iter().map(|l| (l.epoch as f64, f(l))).collect(),
            color,
        };
        robot::plot::line_chart_png(
            &out.join("loss.png"),
            &format!("{} / {} / {} loss", arch.name(), rows_name(args.head), rows_name(args.loss)),
            "epoch",
            &[series("train", |l| l.train_loss, (31, 119, 180)), series("validation", |l| l.val_loss, (214, 39, 40))],
            robot::plot::YScale::Log,
        )?;
        Ok(())
    };
    let start = match (&args.init, args.resume) {
        (Some(file), _) => nets::Start::FineTune(file.clone()),
        (None, true) => nets::Start::Resume,
        (None, false) => nets::Start::Fresh,
    };
    let mut history = Vec::new();
    let trained = nets::train(&out, &cfg, &dataset, start, &device, &mut |event| match event {
        Event::EpochStart { epoch, batches } => {
            bar.reset();
            bar.set_length(batches as u64);
            bar.set_prefix(epoch.to_string());
            bar.set_message(last_epoch_msg.clone());
        }
        Event::Batch { done, loss } => {
            bar.set_position(done as u64);
            bar.set_message(format!("loss {loss:.4} {last_epoch_msg}"));
        }
        Event::EpochEnd(log) => {
            last_epoch_msg = format!(
                "| last: train {:.4} val {:.4}{} {:.0} samples/s",
                log.train_loss,
                log.val_loss,
                if log.best { " *" } else { "" },
                log.samples_per_second
            );
            let line = format!(
                "epoch {:>4}: train {:.5}  val {:.5}{}{}  {:.1} s  {:.0} samples/s",
                log.epoch,
                log.train_loss,
                log.val_loss,
                log.val_param_raw.map_or(String::new(), |r| format!(" (eq 24 raw {r:.3})")),
                if log.best { "  (best)" } else { "" },
                log.seconds,
                log.samples_per_second
            );
            // The bar prints nothing when output is not a terminal (a log file, nohup).
            if bar.is_hidden() {
                println!("{line}")
            } else {
                bar.println(line)
            }
            history.push(log.clone());
            if let Err(e) = plot(&out, &history) {
                bar.println(format!("warning: loss curve not drawn: {e:#}"));
            }
        }
    });
    bar.finish_and_clear();
    let summary = match trained {
        Err(nets::Error::RunExists(dir)) => anyhow::bail!("{} already holds a run: pass --resume to continue it, or choose another --out", dir.display()),
        r => r?,
    };
    plot(&out, &summary.history)?;
    println!(
        "{} after {} epochs: best validation loss {:.5} at epoch {}; run in {} (best.safetensors, last.safetensors, log.jsonl, loss.png)",
        if summary.early_stopped { "stopped early" } else { "finished" },
        summary.epochs,
        summary.best_val,
        summary.best_epoch,
        out.display()
    );
    Ok(())
}

/// The command-line spelling of a flag value (`aldmp`, `path`, …).
fn rows_name(v: impl clap::ValueEnum) -> String {
    v.to_possible_value().map_or_else(String::new, |p| p.get_name().to_string())
}

fn print_table(net: &NetConfig) {
    println!("{} with a {:?} head, {}×{} input:", net.arch.name(), net.head, net.input, net.input);
    let (mut c, mut h) = (1usize, net.input);
    for (i, layer) in net.layers().iter().enumerate() {
        let (shape, params) = match *layer {
            nets::Layer::Conv { cin, cout, k, pad } => {
                (c, h) = (cout, h + 2 * pad - k + 1);
                (format!("{c}×{h}×{h}"), cout * cin * k * k + cout)
            }
            nets::Layer::MaxPool2 => {
                h /= 2;
                (format!("{c}×{h}×{h}"), 0)
            }
            nets::Layer::GlobalMaxPool => (format!("{c}"), 0),
            nets::Layer::Flatten => (format!("{}", c * h * h), 0),
            nets::Layer::Linear { fin, fout } => (format!("{fout}"), fin * fout + fout),
            nets::Layer::Tanh => (String::from("same"), 0),
        };
        println!("  {i:>2}  {:<44} → {:<12} {:>10} params", format!("{layer:?}"), shape, params);
    }
    println!("  total {} parameters", nets::parameter_count(&net.layers()));
}
