//! A dataset in memory: its manifest and arrays, typed access, and the checks every reader
//! relies on. Writing and reading its folder is `folder.rs`, its preview `preview.rs`,
//! generating it `generate.rs`, the arrays' names, types and shapes `schema.rs`.
//!
//! A dataset is a folder holding
//! - `manifest.json` ([`Manifest`]): generator version, seed, options, DMP constants, counts
//!   per digit, the 70/15/15 split indices, background set ids, and a description of every
//!   array;
//! - `data.safetensors`: the arrays, one row per sample unless noted, each named, typed and
//!   shaped as [`crate::schema::Array`] says (the table is in `docs/datasets.md`);
//! - `preview.png`: a grid of samples with their paths drawn over the images, start in green.
//!
use std::collections::BTreeMap;

use safetensors::Dtype;
use serde::{Deserialize, Serialize};

use crate::schema::{Array, Dims, Elem};
use crate::{Composite, DatasetKind, Error};

/// Version of this generator, recorded in every manifest.
pub const GENERATOR_VERSION: &str = concat!("im2path-synth ", env!("CARGO_PKG_VERSION"));
/// Version of the folder format.
///
/// 2: the manifest records `composite`; with-background images paste the whole patch
/// (version 1 folders blended only the strokes, so their targets were not observable).
pub const FORMAT_VERSION: u32 = 2;

fn stream_before_the_field() -> u64 {
    1
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always "im2path-dataset".
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// [`GENERATOR_VERSION`].
    pub generator_version: String,
    /// The dataset kind.
    pub kind: DatasetKind,
    /// Seed of the generator.
    pub seed: u64,
    /// The random stream each sample's digit is drawn from (with `seed` and the sample's
    /// index): two datasets with the same stream and seed hold the same drawn digit at the same
    /// index. Folders written before this field drew every kind's digits from stream 1.
    #[serde(default = "stream_before_the_field")]
    pub digit_stream: u64,
    /// Digits included.
    pub digits: Vec<u8>,
    /// Samples per digit.
    pub per_digit: usize,
    /// Total samples n.
    pub samples: usize,
    /// Count of each digit.
    pub counts_per_digit: BTreeMap<String, usize>,
    /// Side of `images`.
    pub image_size: usize,
    /// Largest pixel value (1 for binary images).
    pub pixel_max: u8,
    /// Side of the digit patch (40).
    pub patch_size: usize,
    /// Nominal arc-length step of stored paths (px).
    pub path_step_px: f64,
    /// Points M of `paths_resampled`.
    pub resample_points: usize,
    /// Whether the primary trajectory target is `trajectories_ts` (s-MNIST-TS).
    pub temporally_scaled: bool,
    /// DMP constants of the fitted targets and of the trajectory time grid.
    pub dmp_config: dmp::Config,
    /// Sample indices of the 70/15/15 split.
    pub splits: Splits,
    /// Background source and the disjoint id sets of train/validation and test.
    pub backgrounds: BackgroundInfo,
    /// Extra test image sizes (`images_{N}`).
    pub sizes: Vec<usize>,
    /// How the digit was put onto the background (meaningful with background only).
    pub composite: Composite,
    /// Shape and element type of every array in `data.safetensors`.
    pub arrays: BTreeMap<String, ArrayInfo>,
    /// For real pen data (`DatasetKind::Pen`): the source, the writers of each part and the
    /// renders per instance; absent for generated digits.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pen: Option<crate::pen::PenInfo>,
}

/// The split indices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    /// 70 %.
    pub train: Vec<usize>,
    /// 15 %.
    pub validation: Vec<usize>,
    /// 15 %.
    pub test: Vec<usize>,
}

/// Which backgrounds each part of the split uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BackgroundInfo {
    /// Where the backgrounds came from.
    pub source: BackgroundKind,
    /// Ids used by training and validation samples.
    pub train_ids: Vec<usize>,
    /// Ids used by test samples (disjoint from `train_ids`).
    pub test_ids: Vec<usize>,
    /// Photo files, for the "photos" source.
    pub photos: Vec<String>,
}

/// Where a dataset's backgrounds came from, as its manifest says ([`crate::BackgroundSource`]
/// without its contents).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundKind {
    /// No background (the digit on black).
    None,
    /// Procedural clutter.
    Procedural,
    /// Crops of photos.
    Photos,
}

/// One array's element type and shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArrayInfo {
    /// "u8", "i32", "i64", "f32" or "f64".
    pub dtype: String,
    /// Shape.
    pub shape: Vec<usize>,
}

/// An array as stored: element type, shape and little-endian bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    /// Element type.
    pub dtype: Dtype,
    /// Shape.
    pub shape: Vec<usize>,
    /// Little-endian bytes.
    pub bytes: Vec<u8>,
}

/// A dataset in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The manifest.
    pub manifest: Manifest,
    /// The arrays.
    pub arrays: BTreeMap<Array, Tensor>,
}

macro_rules! typed_accessor {
    ($name:ident, $t:ty, $elem:expr) => {
        #[doc = concat!("The array `a` of element type `", stringify!($t), "`, flattened.")]
        pub fn $name(&self, a: Array) -> Result<Vec<$t>, Error> {
            let t = self.tensor(a, $elem)?;
            Ok(t.bytes.chunks_exact(size_of::<$t>()).map(|c| <$t>::from_le_bytes(c.try_into().expect("exact chunks"))).collect())
        }
    };
}

impl Dataset {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.manifest.samples
    }

    /// True for a dataset of no samples (never generated).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The shape of array `a`.
    pub fn shape(&self, a: Array) -> Option<&[usize]> {
        self.arrays.get(&a).map(|t| t.shape.as_slice())
    }

    /// Array `a`, asked for as `elem`: an error if the dataset lacks it or the format types it
    /// otherwise.
    fn tensor(&self, a: Array, elem: Elem) -> Result<&Tensor, Error> {
        match self.arrays.get(&a) {
            Some(t) if a.elem() == elem && t.dtype == elem.dtype() => Ok(t),
            _ => Err(Error::MissingArray { name: a.name(), dtype: elem.name() }),
        }
    }

    typed_accessor!(u8, u8, Elem::U8);
    typed_accessor!(i32, i32, Elem::I32);
    typed_accessor!(i64, i64, Elem::I64);
    typed_accessor!(f32, f32, Elem::F32);
    typed_accessor!(f64, f64, Elem::F64);

    /// Checks what every reader relies on, so that a corrupt or hand-edited folder is one
    /// error naming the array and the index, never a panic later: the arrays every sample
    /// has, with one row per sample; the splits in range, disjoint, covering every sample
    /// and matching `split`; `path_offsets` starting at 0, never decreasing and ending at
    /// the number of path points; the per-digit counts adding up.
    pub fn validate(&self) -> Result<(), String> {
        let m = &self.manifest;
        let n = m.samples;
        // A pen dataset's count follows its recordings (`Manifest::pen`), not a fixed number per digit.
        if m.digits.is_empty() || (m.pen.is_none() && m.per_digit.checked_mul(m.digits.len()) != Some(n)) {
            return Err(format!("samples = {n} is not per_digit ({}) × {} digits", m.per_digit, m.digits.len()));
        }
        if m.counts_per_digit.values().sum::<usize>() != n {
            return Err(format!("counts_per_digit add up to {}, not {n} samples", m.counts_per_digit.values().sum::<usize>()));
        }
        self.check_schema()?;
        let sp = &m.splits;
        let mut seen = vec![u8::MAX; n];
        for (part, indices) in [(0u8, &sp.train), (1, &sp.validation), (2, &sp.test)] {
            for &i in indices {
                let slot = seen.get_mut(i).ok_or_else(|| format!("split {part} holds sample {i}, out of range ({n} samples)"))?;
                if *slot != u8::MAX {
                    return Err(format!("sample {i} is in two splits ({} and {part})", *slot));
                }
                *slot = part;
            }
        }
        if let Some(i) = seen.iter().position(|&p| p == u8::MAX) {
            return Err(format!("sample {i} is in no split"));
        }
        let split = self.u8(Array::Split).map_err(|e| e.to_string())?;
        if let Some(i) = (0..n).find(|&i| split[i] != seen[i]) {
            return Err(format!("split[{i}] = {} but the manifest puts sample {i} in split {}", split[i], seen[i]));
        }
        let offsets = self.i64(Array::PathOffsets).map_err(|e| e.to_string())?;
        let points = self.shape(Array::PathPoints).map_or(0, |s| s[0]) as i64;
        if offsets.first() != Some(&0) || offsets.last() != Some(&points) {
            return Err(format!("path_offsets must run from 0 to {points} (the path points), got {:?}..{:?}", offsets.first(), offsets.last()));
        }
        if let Some(i) = (0..n).find(|&i| offsets[i + 1] < offsets[i] + 2) {
            return Err(format!("path_offsets[{i}..={}] = {}..{}: sample {i}'s path has fewer than 2 points", i + 1, offsets[i], offsets[i + 1]));
        }
        Ok(())
    }

    /// Every array the format names present (and no other), of its element type and shape
    /// ([`Array::shape`]; totals set by offsets arrays are checked with them).
    fn check_schema(&self) -> Result<(), String> {
        let m = &self.manifest;
        let dims = Dims {
            samples: m.samples,
            image: m.image_size,
            resampled: m.resample_points,
            steps: m.dmp_config.time_samples(),
            aldmp: dmp::Layout { kind: dmp::Kind::ArcLength, dim: 2, n_basis: m.dmp_config.n_basis }.len(),
            dmp: dmp::Layout { kind: dmp::Kind::Time, dim: 2, n_basis: m.dmp_config.n_basis }.len(),
            test: m.splits.test.len(),
        };
        let expected: Vec<Array> = Array::ALWAYS.into_iter().chain(Array::sized(&m.sizes)).collect();
        if let Some(a) = self.arrays.keys().find(|a| !expected.contains(a)) {
            return Err(format!("array {:?} is not part of this dataset's format", a.name()));
        }
        for a in expected {
            let name = a.name();
            let t = self.arrays.get(&a).ok_or_else(|| format!("array {name:?} is missing"))?;
            if t.dtype != a.elem().dtype() {
                return Err(format!("array {name:?} is {}, expected {}", Elem::label(t.dtype), a.elem().name()));
            }
            let rule = a.shape();
            let fits = t.shape.len() == rule.len() && t.shape.iter().zip(&rule).all(|(&k, d)| d.size(&dims).is_none_or(|want| want == k));
            if !fits {
                let want: Vec<String> = rule.iter().map(|d| d.size(&dims).map_or_else(|| "any".to_string(), |k| k.to_string())).collect();
                return Err(format!("array {name:?} has shape {:?}, expected [{}]", t.shape, want.join(", ")));
            }
        }
        Ok(())
    }

    /// Sample `i`'s path as an n × 2 matrix (f64 of the stored f32).
    ///
    /// Reads only sample `i`'s rows: evaluation calls this once per test sample, so decoding
    /// the whole points array here would make it quadratic in the dataset size.
    pub fn path(&self, i: usize) -> Result<nalgebra::DMatrix<f64>, Error> {
        let offsets = self.tensor(Array::PathOffsets, Elem::I64)?;
        let points = self.tensor(Array::PathPoints, Elem::F32)?;
        let bad = |message: String| Error::Format { path: "data.safetensors".into(), message };
        let at = |k: usize| -> Option<i64> { offsets.bytes.get(k * 8..k * 8 + 8).map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes"))) };
        let (Some(a), Some(b)) = (at(i), at(i + 1)) else {
            return Err(bad(format!("path_offsets has no entries {i} and {} ({} samples)", i + 1, self.len())));
        };
        let rows = points.bytes.len() / 8;
        if a < 0 || b < a || b as usize > rows {
            return Err(bad(format!("path_offsets[{i}..={}] = {a}..{b} is not a range of the {rows} path points", i + 1)));
        }
        let (a, b) = (a as usize, b as usize);
        let value = |k: usize| f32::from_le_bytes(points.bytes[k * 4..k * 4 + 4].try_into().expect("4 bytes")) as f64;
        Ok(nalgebra::DMatrix::from_fn(b - a, 2, |r, c| value((a + r) * 2 + c)))
    }
}
