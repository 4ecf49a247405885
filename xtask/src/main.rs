//! The project's one runner, `cargo xtask <command>` (alias in `.cargo/config.toml`).
//!
//! The command tree is declared here, one module per command; modules are thin: parse,
//! call library crates, report. Logic a user of a single crate would want lives in that
//! crate, not here.

mod bench;
mod demo;
mod eval;
mod flags;
mod gen_data;
mod predict;
mod reader;
mod reproduce;
mod ship;
mod ten_digits;
mod train;
mod verifier;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// im2path: one image of a handwritten digit → AL-DMP → robot trajectory.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the pipeline on built-in examples and write figures and trajectories.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "target/demo")]
        out: PathBuf,
    },
    /// Run the benchmarks and record them in docs/results/.
    Bench {
        /// Where the JSON and Markdown results go.
        #[arg(long, default_value = "docs/results")]
        out: PathBuf,
        /// Which: micro (criterion), gen-data (full s-MNIST generation), train (training steps per net), infer, dtw, or all.
        #[arg(long, value_enum, default_value_t = flags::Suite::All)]
        suite: flags::Suite,
        /// Also run these peers on identical work, side by side (a Python with them: $IM2PATH_PYTHON, else python3).
        #[arg(long, value_enum, value_delimiter = ',')]
        peer: Vec<bench::Peer>,
    },
    /// Generate the paper's datasets (s-MNIST and variants) into datasets/.
    GenData(gen_data::Args),
    /// Train IMEDNet, CIMEDNet or VIMEDNet with a DMP or AL-DMP head.
    Train(train::Args),
    /// Turn a trained run into a model folder under models/ (weights, model.json).
    Ship(ship::Args),
    /// Evaluate a trained run by DTW on a dataset split.
    Eval(eval::Args),
    /// Predict a path (and with --trajectory a robot trajectory) from one image.
    Predict(predict::Args),
    /// Reproduce the paper's Tables I and II and Fig. 3, one resumable folder per row.
    Reproduce(reproduce::Args),
    /// All ten digits: segmented AL-DMPs against one AL-DMP and one time DMP per digit.
    TenDigits(ten_digits::Args),
    /// Train the digit verifier that ranks a crop-frame model's candidates, into its folder.
    Verifier(verifier::Args),
    /// Train the digit reader that labels a crop-frame model's digits, into its folder.
    Reader(reader::Args),
}

fn main() -> std::process::ExitCode {
    // One line, cause chain included, whatever RUST_BACKTRACE says: errors here are for
    // users (a bad flag, a missing folder), not for debugging.
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Sizes rayon's global pool from `--threads` (default: all cores). More than four threads a
/// core only adds switching, and a huge count can stall the machine, so it is refused.
pub(crate) fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    let Some(t) = threads else { return Ok(()) };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if t == 0 || t > 4 * cores {
        anyhow::bail!("--threads {t}: give 1 to {} (four per core; this machine has {cores})", 4 * cores);
    }
    rayon::ThreadPoolBuilder::new().num_threads(t).build_global().map_err(|e| anyhow::anyhow!("setting --threads: {e}"))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo { out } => demo::run(&out),
        Command::Bench { out, suite, peer } => bench::run(&out, suite, &peer),
        Command::GenData(args) => gen_data::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Ship(args) => ship::run(&args),
        Command::Reproduce(args) => reproduce::run(&args),
        Command::TenDigits(args) => ten_digits::run(&args),
        Command::Verifier(args) => verifier::run(&args),
        Command::Reader(args) => reader::run(&args),
    }
}
