//! Synthetic handwritten-digit datasets: s-MNIST and its variants (paper section VI-A).
//!
//! This crate owns the ten digits (lines and elliptic arcs with the original generator's
//! shapes and random ranges, `digits.rs`), turning them into pixel paths sampled every
//! ~0.2 px and split at sharp corners (`geometry.rs`), the random numbers each digit is drawn from and the path
//! drawn again from them (`latent.rs`), rendering (binary disc stamp,
//! antialiased grayscale, compositing, `render.rs`), cluttered backgrounds (`background.rs`),
//! every per-sample target — resampled path, quintic and TS trajectories, AL-DMP and time-DMP
//! parameters fitted with `dmp` (`sample.rs`) — and the dataset folder format
//! (`manifest.json`, `data.safetensors` with the arrays of [`schema::Array`], `preview.png`). Beyond the paper it
//! draws the `handwriting` crops that models for real photos train on (`handwriting.rs`) and
//! test scenes with a known answer (`scene.rs`: a digit at a known place and size), and bends
//! the digit reader's training crops (`warp.rs`).
//!
//! It does not own DMP math (`dmp`), schedules (`robot`), networks or metrics. Generation is
//! deterministic: every sample draws from its own RNG stream keyed by (seed, index), so the
//! bytes written do not depend on the number of threads.
//!
//! ```
//! use synth::{Array, DatasetKind, GenOptions};
//!
//! let opts = GenOptions { per_digit: 2, digits: vec![0, 8], ..GenOptions::new(DatasetKind::Smnist) };
//! let dataset = synth::generate(&opts, &|_| {})?;
//! assert_eq!(dataset.len(), 4);
//! let images = dataset.u8(Array::Images)?; // 4 × 40 × 40, values 0/1
//! assert!(images.iter().all(|&v| v <= 1));
//! let targets = dataset.f64(Array::AldmpOptimal)?; // 4 × 56, flat layout of dmp::Layout
//! assert_eq!(targets.len(), 4 * 56);
//! # Ok::<(), synth::Error>(())
//! ```
#![deny(missing_docs)]

mod background;
mod dataset;
mod digits;
mod folder;
mod generate;
mod geometry;
pub mod handwriting;
mod latent;
pub mod numbers;
mod pchip;
pub mod pen;
mod preview;
pub mod render;
mod sample;
mod scene;
pub mod schema;
pub mod warp;

use std::path::PathBuf;

pub use background::{BackgroundSource, Photo, load_photos};
pub use dataset::{BackgroundKind, Dataset, FORMAT_VERSION, GENERATOR_VERSION, Manifest, Splits, Tensor};
pub use digits::has_corners;
pub use folder::IfExists;
pub use generate::{MAX_GENERATION_BYTES, MAX_IMAGE_SIDE, MAX_PER_DIGIT, check_options, estimated_bytes, generate, split, trained_on_draw};
pub use geometry::{DigitPath, PATCH, PATH_STEP};
pub use latent::{smnist_latent, smnist_latent_len, smnist_path};
pub use scene::{Ink, Scene, SceneOptions, scene, strokes};
pub use schema::Array;

/// The radius of s-MNIST's disc stamp, px: a pixel is ink when its centre lies closer than
/// this to a point of the path.
pub const SMNIST_RADIUS: f64 = 1.0;

/// s-MNIST's 40×40 binary image of a path (`n × 2`, patch pixels, dense along the path: the
/// generator's points are [`PATH_STEP`] apart), exactly as the generator draws it: whether
/// each pixel is ink, row-major.
pub fn smnist_image(points: &nalgebra::DMatrix<f64>) -> Vec<bool> {
    render::binary(points, PATCH, SMNIST_RADIUS).data.iter().map(|&v| v > 0.5).collect()
}

/// The datasets of the paper (section VI-A).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DatasetKind {
    /// 40×40 binary images, quintic schedule.
    Smnist,
    /// s-MNIST with the temporally scaled schedule as primary target (s-MNIST-TS).
    SmnistTs,
    /// Binary digit pasted onto an 80×80 cluttered background.
    SmnistBg,
    /// s-MNIST-TS with background.
    SmnistTsBg,
    /// Grayscale, antialiased digit of varying stroke width (radius 0.5–1.5 px) on background.
    GrayBg,
    /// Beyond the paper, for real photos: a digit drawn at 24–100 px with wider shape
    /// ranges, 1–4 px strokes, blur, noise and uneven contrast, then found and cut out by
    /// `locate` onto the 40×40 grid (targets in that crop's coordinates), exactly as
    /// `predict` cuts a photo. See [`handwriting`].
    Handwriting,
    /// Beyond the paper: real digits from tablet recordings, drawn and cut as `Handwriting`
    /// draws its digits, with the writer's own strokes as targets. See [`pen`].
    Pen,
}

impl DatasetKind {
    /// All kinds, in the order `--dataset all` writes them.
    pub const ALL: [DatasetKind; 5] = [DatasetKind::Smnist, DatasetKind::SmnistTs, DatasetKind::SmnistBg, DatasetKind::SmnistTsBg, DatasetKind::GrayBg];

    /// The command-line and folder name (`smnist`, `smnist-ts`, …).
    pub fn name(self) -> &'static str {
        match self {
            DatasetKind::Smnist => "smnist",
            DatasetKind::SmnistTs => "smnist-ts",
            DatasetKind::SmnistBg => "smnist-bg",
            DatasetKind::SmnistTsBg => "smnist-ts-bg",
            DatasetKind::GrayBg => "gray-bg",
            DatasetKind::Handwriting => "handwriting",
            DatasetKind::Pen => "pen",
        }
    }

    /// Parses [`DatasetKind::name`].
    pub fn from_name(name: &str) -> Option<DatasetKind> {
        DatasetKind::ALL.into_iter().chain([DatasetKind::Handwriting, DatasetKind::Pen]).find(|k| k.name() == name)
    }

    /// Whether the digit sits on a cluttered background.
    pub fn background(self) -> bool {
        matches!(self, DatasetKind::SmnistBg | DatasetKind::SmnistTsBg | DatasetKind::GrayBg)
    }

    /// Whether the primary trajectory targets use the TS warp.
    pub fn temporally_scaled(self) -> bool {
        matches!(self, DatasetKind::SmnistTs | DatasetKind::SmnistTsBg)
    }

    /// Whether the stroke is antialiased grayscale of varying width.
    pub fn grayscale(self) -> bool {
        matches!(self, DatasetKind::GrayBg | DatasetKind::Handwriting | DatasetKind::Pen)
    }

    /// Whether the targets are in the frame of the crop `locate` cuts (the kinds models for
    /// real photos train on), not the 40×40 patch.
    pub fn crop_frame(self) -> bool {
        matches!(self, DatasetKind::Handwriting | DatasetKind::Pen)
    }

    /// Largest pixel value: 1 for plain binary images, 255 otherwise.
    pub fn pixel_max(self) -> u8 {
        if self.background() || self.grayscale() { 255 } else { 1 }
    }
}

/// What to generate.
#[derive(Clone, Debug)]
pub struct GenOptions {
    /// Which dataset.
    pub kind: DatasetKind,
    /// Samples per digit (the paper: 5000).
    pub per_digit: usize,
    /// Digits to include (the paper: 0, 6, 8, 9).
    pub digits: Vec<u8>,
    /// Seed of every random choice.
    pub seed: u64,
    /// Side of background images (the paper: 80).
    pub image_size: usize,
    /// Extra square sizes of the test split's images (the paper: 60, 80, 120, 200, 360, 680).
    pub sizes: Vec<usize>,
    /// Background source.
    pub backgrounds: BackgroundSource,
    /// Points of the uniformly resampled path used by the path loss (default 200).
    pub resample_points: usize,
    /// DMP constants for the fitted targets.
    pub dmp: dmp::Config,
    /// How the digit goes onto a background (the paper: the whole patch, opaquely).
    pub composite: Composite,
}

/// How a digit patch is put onto a background.
///
/// The targets are in the 40×40 patch's coordinates, so the patch's frame must be visible
/// for them to be observable: [`Composite::Patch`] pastes the whole rendered digit image,
/// its own black background included, as the paper pastes s-MNIST images (section VI-A).
/// [`Composite::Strokes`] blends only the strokes in (`out = α + (1 − α)·background`); the
/// digit's place inside its invisible patch is then not in the image, which costs a
/// patch-coordinate target an irreducible path loss of about 3 px² (the variance of the
/// ±3 px translation). It is meant for targets in image coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Composite {
    /// The 40×40 digit image pasted opaquely.
    #[default]
    Patch,
    /// Only the strokes, alpha-blended over the background.
    Strokes,
}

impl Composite {
    /// The command-line name (`patch`, `strokes`).
    pub fn name(self) -> &'static str {
        match self {
            Composite::Patch => "patch",
            Composite::Strokes => "strokes",
        }
    }

    /// Parses [`Composite::name`].
    pub fn from_name(name: &str) -> Option<Composite> {
        [Composite::Patch, Composite::Strokes].into_iter().find(|c| c.name() == name)
    }
}

impl GenOptions {
    /// The paper's defaults for `kind`: 5000 per digit of 0, 6, 8, 9, seed 1.
    pub fn new(kind: DatasetKind) -> GenOptions {
        GenOptions {
            kind,
            per_digit: 5000,
            digits: vec![0, 6, 8, 9],
            seed: 1,
            image_size: 80,
            sizes: Vec::new(),
            backgrounds: BackgroundSource::default(),
            resample_points: 200,
            dmp: dmp::Config::default(),
            composite: Composite::Patch,
        }
    }
}

/// What can go wrong while generating, writing or reading a dataset.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option is out of range.
    #[error("invalid option: {0}")]
    Options(String),
    /// The background folder is unusable.
    #[error("backgrounds: {0}")]
    Backgrounds(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// A dataset file is malformed or does not match its manifest.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The dataset folder exists and `force` was not given.
    #[error("{} already exists (it is replaced only when asked to: IfExists::Replace)", .0.display())]
    Exists(PathBuf),
    /// An array asked for is not in the dataset or has another type.
    #[error("dataset has no {dtype} array named {name:?}")]
    MissingArray {
        /// Array name.
        name: String,
        /// Expected element type.
        dtype: &'static str,
    },
    /// DMP fitting failed on a generated path (a generator bug).
    #[error(transparent)]
    Dmp(#[from] dmp::Error),
    /// Any other invariant broke (a generator bug).
    #[error("internal error: {0}")]
    Internal(String),
}
