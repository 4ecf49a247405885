//! Typed command-line values shared by several commands: clap lists the possible values in
//! `--help` and refuses others with its usual exit code 2. Each maps onto a library type.

use dmp::Kind;
use nets::{Arch, LossKind};
use synth::{Composite, DatasetKind};

/// `--net`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Net {
    /// Fully connected (40×40 inputs only).
    Imednet,
    /// Two convolutions, then fully connected (one input size).
    Cimednet,
    /// Convolutions and global max pooling (any input size).
    Vimednet,
}

impl From<Net> for Arch {
    fn from(n: Net) -> Arch {
        match n {
            Net::Imednet => Arch::Imednet,
            Net::Cimednet => Arch::Cimednet,
            Net::Vimednet => Arch::Vimednet,
        }
    }
}

/// `--head`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Head {
    /// Normalized arc-length DMP, P = 56.
    Aldmp,
    /// Time DMP, P = 54.
    Dmp,
}

impl From<Head> for Kind {
    fn from(h: Head) -> Kind {
        match h {
            Head::Aldmp => Kind::ArcLength,
            Head::Dmp => Kind::Time,
        }
    }
}

/// `--loss`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Loss {
    /// Eq 24 on standardized parameters.
    Param,
    /// Eq 25 (the trajectory loss for the DMP head).
    Path,
}

impl From<Loss> for LossKind {
    fn from(l: Loss) -> LossKind {
        match l {
            Loss::Param => LossKind::Param,
            Loss::Path => LossKind::Path,
        }
    }
}

/// `--device`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Device {
    /// The CPU (built and tested).
    Cpu,
    /// CUDA device 0 (needs building nets with its `cuda` feature).
    Cuda,
}

impl From<Device> for experiments::Device {
    fn from(d: Device) -> experiments::Device {
        match d {
            Device::Cpu => experiments::Device::Cpu,
            Device::Cuda => experiments::Device::Cuda,
        }
    }
}

impl Device {
    /// Refuses CUDA for training, naming the flag (as `experiments::Device::open_for_training`
    /// refuses it, without the flag).
    pub fn check_for_training(self) -> anyhow::Result<()> {
        if self == Device::Cuda {
            anyhow::bail!(
                "--device cuda is refused for training: candle's max-pool backward on CUDA scales gradients by 1/4, and the fixed kernels run on the CPU only"
            );
        }
        Ok(())
    }
}

/// `--split`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Split {
    /// 70 %.
    Train,
    /// 15 %.
    Validation,
    /// 15 %.
    Test,
}

impl From<Split> for experiments::Split {
    fn from(s: Split) -> experiments::Split {
        match s {
            Split::Train => experiments::Split::Train,
            Split::Validation => experiments::Split::Validation,
            Split::Test => experiments::Split::Test,
        }
    }
}

/// `--lr-schedule`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Schedule {
    /// The configured rate throughout (the original).
    Constant,
    /// Linear warm-up, then a cosine decay to 1 % at the last epoch.
    WarmupCosine,
}

/// `bench --suite`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// Criterion micro-benchmarks.
    Micro,
    /// Full s-MNIST generation.
    GenData,
    /// Training steps per network and input size (peer: PyTorch).
    Train,
    /// VIMEDNet inference latency per input size, batch 1 and 32 (peer: PyTorch).
    Infer,
    /// DTW of 500-point pairs (peer: dtaidistance).
    Dtw,
    /// `predict`'s time per photo: one digit at 200 and 640 px, a cold start, numbers.
    Predict,
    /// All of them.
    All,
}

/// `gen-data --dataset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Dataset {
    /// Binary s-MNIST, 40×40.
    Smnist,
    /// s-MNIST with temporally scaled trajectories.
    SmnistTs,
    /// s-MNIST on cluttered backgrounds.
    SmnistBg,
    /// s-MNIST-TS on cluttered backgrounds.
    SmnistTsBg,
    /// Grayscale digits of varying stroke width on backgrounds.
    GrayBg,
    /// The five above, each in its own folder.
    All,
    /// Beyond the paper: the crops `predict` cuts from photos.
    Handwriting,
    /// Beyond the paper: real digits from tablet recordings (--pen-dir), split by writer, with
    /// the writer's strokes as targets.
    Pen,
}

impl Dataset {
    /// The kinds this value stands for.
    pub fn kinds(self) -> Vec<DatasetKind> {
        match self {
            Dataset::Smnist => vec![DatasetKind::Smnist],
            Dataset::SmnistTs => vec![DatasetKind::SmnistTs],
            Dataset::SmnistBg => vec![DatasetKind::SmnistBg],
            Dataset::SmnistTsBg => vec![DatasetKind::SmnistTsBg],
            Dataset::GrayBg => vec![DatasetKind::GrayBg],
            Dataset::All => DatasetKind::ALL.to_vec(),
            Dataset::Handwriting => vec![DatasetKind::Handwriting],
            Dataset::Pen => vec![DatasetKind::Pen],
        }
    }
}

/// `gen-data --composite`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CompositeArg {
    /// The whole 40×40 digit image pasted opaquely, as the paper pastes s-MNIST images.
    Patch,
    /// Only the strokes blended in (the patch-coordinate targets are then not observable).
    Strokes,
}

impl From<CompositeArg> for Composite {
    fn from(c: CompositeArg) -> Composite {
        match c {
            CompositeArg::Patch => Composite::Patch,
            CompositeArg::Strokes => Composite::Strokes,
        }
    }
}
