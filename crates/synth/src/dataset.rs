//! The dataset folder: generation of all samples, and the on-disk format.
//!
//! A dataset is a folder holding
//! - `manifest.json` ([`Manifest`]): generator version, seed, options, DMP constants, counts
//!   per digit, the 70/15/15 split indices, background set ids, and a description of every
//!   array;
//! - `data.safetensors`: the arrays, one row per sample unless noted, each named, typed and
//!   shaped as [`crate::schema::Array`] says (the table is in `docs/datasets.md`);
//! - `preview.png`: a grid of samples with their paths drawn over the images, start in green.
//!
//! Writing goes to a temporary folder that is renamed into place, so a dataset folder is
//! either complete or absent.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

use crate::background::{BackgroundSource, procedural};
use crate::geometry::{PATCH, PATH_STEP};
use crate::render::Canvas;
use crate::sample::{self, Context, Sample, rng_for};
use crate::schema::{Array, Dims, Elem};
use crate::{Composite, DatasetKind, Error, GenOptions};

/// Version of this generator, recorded in every manifest.
pub const GENERATOR_VERSION: &str = concat!("im2path-synth ", env!("CARGO_PKG_VERSION"));
/// Version of the folder format.
///
/// 2: the manifest records `composite`; with-background images paste the whole patch
/// (version 1 folders blended only the strokes, so their targets were not observable).
pub const FORMAT_VERSION: u32 = 2;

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
    /// "none", "procedural" or "photos".
    pub source: String,
    /// Ids used by training and validation samples.
    pub train_ids: Vec<usize>,
    /// Ids used by test samples (disjoint from `train_ids`).
    pub test_ids: Vec<usize>,
    /// Photo files, for the "photos" source.
    pub photos: Vec<String>,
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

    /// Writes the dataset folder `dir` atomically; an existing folder is replaced only with `force`.
    ///
    /// `force` replaces only a folder that is a dataset (its `manifest.json` says so, of any
    /// format version): anything else at `dir`, a user's folder or a file, is refused.
    pub fn write(&self, dir: &Path, force: bool) -> Result<(), Error> {
        if dir.exists() && !force {
            return Err(Error::Exists(dir.to_path_buf()));
        }
        if dir.exists() && !is_dataset_folder(dir) {
            return Err(Error::Options(format!("{} is not a dataset folder (no im2path manifest.json in it); --force replaces only datasets", dir.display())));
        }
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source: std::io::Error| Error::Io { path, source }
        };
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(io(parent))?;
        let name = dir.file_name().ok_or_else(|| Error::Options(format!("{} has no folder name", dir.display())))?;
        remove_stale_temporaries(parent, &name.to_string_lossy());
        let tmp = parent.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir(&tmp).map_err(io(&tmp))?;
        let result = (|| {
            let manifest = serde_json::to_string_pretty(&self.manifest).map_err(|e| Error::Internal(e.to_string()))?;
            std::fs::write(tmp.join("manifest.json"), manifest + "\n").map_err(io(&tmp.join("manifest.json")))?;
            let views: Vec<(String, TensorView<'_>)> = self
                .arrays
                .iter()
                .map(|(a, t)| TensorView::new(t.dtype, t.shape.clone(), &t.bytes).map(|v| (a.name(), v)))
                .collect::<Result<_, _>>()
                .map_err(|e| Error::Internal(e.to_string()))?;
            let bytes = safetensors::serialize(views, None).map_err(|e| Error::Internal(e.to_string()))?;
            std::fs::write(tmp.join("data.safetensors"), bytes).map_err(io(&tmp.join("data.safetensors")))?;
            std::fs::write(tmp.join("preview.png"), self.preview_png()?).map_err(io(&tmp.join("preview.png")))?;
            Ok(())
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
        if dir.exists() {
            let old = parent.join(format!(".{}.old-{}", name.to_string_lossy(), std::process::id()));
            std::fs::rename(dir, &old).map_err(io(dir))?;
            std::fs::rename(&tmp, dir).map_err(io(dir))?;
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        } else {
            std::fs::rename(&tmp, dir).map_err(io(dir))?;
        }
        Ok(())
    }

    /// Reads a dataset folder, checking every array against the manifest.
    pub fn read(dir: &Path) -> Result<Dataset, Error> {
        let manifest_path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&manifest_path).map_err(|source| Error::Io { path: manifest_path.clone(), source })?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| Error::Format { path: manifest_path.clone(), message: e.to_string() })?;
        if manifest.format != "im2path-dataset" || manifest.format_version != FORMAT_VERSION {
            return Err(Error::Format { path: manifest_path, message: format!("not an im2path dataset of format version {FORMAT_VERSION}") });
        }
        let data_path = dir.join("data.safetensors");
        let bytes = std::fs::read(&data_path).map_err(|source| Error::Io { path: data_path.clone(), source })?;
        let st = SafeTensors::deserialize(&bytes).map_err(|e| Error::Format { path: data_path.clone(), message: e.to_string() })?;
        let mut arrays = BTreeMap::new();
        for (name, info) in &manifest.arrays {
            let view = st.tensor(name).map_err(|e| Error::Format { path: data_path.clone(), message: format!("array {name:?}: {e}") })?;
            let dtype = view.dtype();
            if dtype_name(dtype) != info.dtype || view.shape() != info.shape.as_slice() {
                return Err(Error::Format {
                    path: data_path.clone(),
                    message: format!("array {name:?} is {} {:?}, the manifest says {} {:?}", dtype_name(dtype), view.shape(), info.dtype, info.shape),
                });
            }
            let a =
                Array::parse(name).ok_or_else(|| Error::Format { path: data_path.clone(), message: format!("array {name:?} is not part of the format") })?;
            arrays.insert(a, Tensor { dtype, shape: view.shape().to_vec(), bytes: view.data().to_vec() });
        }
        let ds = Dataset { manifest, arrays };
        ds.validate().map_err(|message| Error::Format { path: dir.to_path_buf(), message })?;
        Ok(ds)
    }

    /// Checks what every reader relies on, so that a corrupt or hand-edited folder is one
    /// error naming the array and the index, never a panic later: the arrays every sample
    /// has, with one row per sample; the splits in range, disjoint, covering every sample
    /// and matching `split`; `path_offsets` starting at 0, never decreasing and ending at
    /// the number of path points; the per-digit counts adding up.
    pub fn validate(&self) -> Result<(), String> {
        let m = &self.manifest;
        let n = m.samples;
        if m.digits.is_empty() || m.per_digit.checked_mul(m.digits.len()) != Some(n) {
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
                return Err(format!("array {name:?} is {}, expected {}", dtype_name(t.dtype), a.elem().name()));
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

    /// A PNG grid of up to 32 samples (evenly spread), 3× magnified, paths drawn over images.
    pub fn preview_png(&self) -> Result<Vec<u8>, Error> {
        const ZOOM: usize = 3;
        const COLS: usize = 8;
        let n = self.len();
        let shown: Vec<usize> = (0..n.min(32)).map(|k| k * n / n.min(32)).collect();
        let size = self.manifest.image_size;
        let images = self.u8(Array::Images)?;
        let offsets = self.i32(Array::Offsets)?;
        let cell = size * ZOOM + 4;
        let rows = shown.len().div_ceil(COLS).max(1);
        let (w, h) = (cell * COLS.min(shown.len().max(1)), cell * rows);
        let mut rgb = vec![40u8; w * h * 3];
        let scale = 255.0 / self.manifest.pixel_max as f32;
        for (k, &i) in shown.iter().enumerate() {
            let (ox, oy) = ((k % COLS) * cell + 2, (k / COLS) * cell + 2);
            for y in 0..size * ZOOM {
                for x in 0..size * ZOOM {
                    let v = (images[i * size * size + (y / ZOOM) * size + x / ZOOM] as f32 * scale) as u8;
                    let at = ((oy + y) * w + ox + x) * 3;
                    rgb[at..at + 3].copy_from_slice(&[v, v, v]);
                }
            }
            let path = self.path(i)?;
            let (dx, dy) = (offsets[2 * i] as f64, offsets[2 * i + 1] as f64);
            let mut plot = |px: f64, py: f64, color: [u8; 3], r: isize| {
                let (cx, cy) = (((px + dx) * ZOOM as f64) as isize, ((py + dy) * ZOOM as f64) as isize);
                for yy in cy - r..=cy + r {
                    for xx in cx - r..=cx + r {
                        if xx >= 0 && yy >= 0 && (xx as usize) < size * ZOOM && (yy as usize) < size * ZOOM {
                            let at = ((oy + yy as usize) * w + ox + xx as usize) * 3;
                            rgb[at..at + 3].copy_from_slice(&color);
                        }
                    }
                }
            };
            for r in 0..path.nrows() {
                plot(path[(r, 0)], path[(r, 1)], [230, 40, 40], 0);
            }
            plot(path[(0, 0)], path[(0, 1)], [40, 220, 60], 2);
        }
        let mut out = Vec::new();
        image::write_buffer_with_format(&mut std::io::Cursor::new(&mut out), &rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8, image::ImageFormat::Png)
            .map_err(|e| Error::Internal(e.to_string()))?;
        Ok(out)
    }
}

/// Removes `.NAME.tmp-PID` and `.NAME.old-PID` folders in `parent` left by writers that were
/// killed (their process no longer runs). Where `/proc` is not available nothing is removed.
fn remove_stale_temporaries(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().to_string();
        let pid = [".tmp-", ".old-"].iter().find_map(|tag| file.strip_prefix(&format!(".{name}{tag}")));
        if let Some(pid) = pid.and_then(|p| p.parse::<u32>().ok())
            && files::process_alive(pid) == Some(false)
        {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether `dir` is a folder holding an im2path `manifest.json` (any format version).
fn is_dataset_folder(dir: &Path) -> bool {
    dir.is_dir()
        && std::fs::read_to_string(dir.join("manifest.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v["format"] == "im2path-dataset")
}

fn dtype_name(d: Dtype) -> &'static str {
    match d {
        Dtype::U8 => "u8",
        Dtype::I32 => "i32",
        Dtype::I64 => "i64",
        Dtype::F32 => "f32",
        Dtype::F64 => "f64",
        _ => "other",
    }
}

/// Builders of little-endian tensors.
trait Le: Copy {
    const DTYPE: Dtype;
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! le {
    ($t:ty, $d:expr) => {
        impl Le for $t {
            const DTYPE: Dtype = $d;
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
le!(u8, Dtype::U8);
le!(i32, Dtype::I32);
le!(i64, Dtype::I64);
le!(f32, Dtype::F32);
le!(f64, Dtype::F64);

fn tensor<T: Le>(values: impl IntoIterator<Item = T>, shape: Vec<usize>) -> Tensor {
    let mut bytes = Vec::new();
    for v in values {
        v.put(&mut bytes);
    }
    debug_assert_eq!(bytes.len(), shape.iter().product::<usize>() * size_of::<T>());
    Tensor { dtype: T::DTYPE, shape, bytes }
}

/// Largest `per_digit` (the paper uses 5000).
pub const MAX_PER_DIGIT: usize = 100_000;
/// Largest side of background images and of the extra test sizes (the paper's largest: 680).
pub const MAX_IMAGE_SIDE: usize = 2048;
/// Largest memory a generation may plan to hold, bytes: half of a 24 GiB machine.
pub const MAX_GENERATION_BYTES: u64 = 12 << 30;

/// What generating `opts` holds in memory at its peak, roughly: every sample's images and
/// targets (twice: as generated, then as arrays), and the procedural backgrounds of every
/// size (f32).
pub fn estimated_bytes(opts: &GenOptions) -> u64 {
    // In u128, so that absurd options give a large number rather than an overflow.
    let n = opts.per_digit as u128 * opts.digits.len() as u128;
    let side = if opts.kind.background() { opts.image_size as u128 } else { PATCH as u128 };
    let extra: u128 = opts.sizes.iter().map(|&s| s as u128 * s as u128).sum();
    let test = n.div_ceil(100) * 15;
    // Paths (~600 points), resampled paths, two trajectories and five fitted vectors, in f64.
    let targets = 30_000;
    let pool = match opts.backgrounds {
        BackgroundSource::Procedural { count } if opts.kind.background() => count as u128 * (side * side + extra) * 4,
        _ => 0,
    };
    u64::try_from(2 * (n * (side * side + targets) + test * extra) + pool).unwrap_or(u64::MAX)
}

/// Checks generation options without generating anything (what [`generate`] checks first):
/// ranges, duplicates, sizes, and the memory the generation would need.
pub fn check_options(opts: &GenOptions) -> Result<(), Error> {
    let bad = |m: String| Err(Error::Options(m));
    if opts.per_digit == 0 || opts.per_digit > MAX_PER_DIGIT {
        return bad(format!("--per-digit {} is out of range: 1 to {MAX_PER_DIGIT} (the paper uses 5000)", opts.per_digit));
    }
    if let Some((k, d)) = opts.digits.iter().enumerate().find(|(k, d)| opts.digits[..*k].contains(d)) {
        return bad(format!("--digits lists {d} twice (at positions {} and {})", opts.digits.iter().position(|x| x == d).unwrap_or(0) + 1, k + 1));
    }
    if let Some((k, s)) = opts.sizes.iter().enumerate().find(|(k, s)| opts.sizes[..*k].contains(s)) {
        return bad(format!("--sizes lists {s} twice (entry {})", k + 1));
    }
    if let Some(&s) = opts.sizes.iter().chain(opts.kind.background().then_some(&opts.image_size)).find(|&&s| s > MAX_IMAGE_SIDE) {
        return bad(format!("image size {s} is over the limit of {MAX_IMAGE_SIDE} px (the paper's largest test size is 680)"));
    }
    if opts.digits.is_empty() {
        return bad("--digits must name at least one digit".into());
    }
    if let Some(d) = opts.digits.iter().find(|&&d| d > 9) {
        return bad(format!("unknown digit {d}: digits are 0-9"));
    }
    if opts.kind.background() && opts.image_size < PATCH {
        return bad(format!("image size {} is smaller than the {PATCH}-px digit patch", opts.image_size));
    }
    if let Some(s) = opts.sizes.iter().find(|&&s| s < PATCH) {
        return bad(format!("size {s} is smaller than the {PATCH}-px digit patch"));
    }
    if !opts.sizes.is_empty() && !opts.kind.background() {
        return bad("--sizes needs a dataset with background".into());
    }
    if opts.resample_points < 2 {
        return bad("resample_points must be at least 2".into());
    }
    if let BackgroundSource::Procedural { count } = opts.backgrounds
        && count < 2
    {
        return bad("at least 2 procedural backgrounds are needed".into());
    }
    let bytes = estimated_bytes(opts);
    if bytes > MAX_GENERATION_BYTES {
        return bad(format!(
            "this dataset would hold about {:.1} GiB in memory while generating, over the limit of {} GiB; use fewer samples or smaller images",
            bytes as f64 / (1u64 << 30) as f64,
            MAX_GENERATION_BYTES >> 30
        ));
    }
    Ok(())
}

/// The 70/15/15 split: a seeded permutation cut at 70 % and 85 %.
fn split(n: usize, seed: u64) -> Splits {
    use rand::RngExt;
    let mut rng = rng_for(seed, 2, 0);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let (a, b) = ((n * 70).div_ceil(100), (n * 85).div_ceil(100));
    let mut parts = [order[..a].to_vec(), order[a..b].to_vec(), order[b..].to_vec()];
    for p in &mut parts {
        p.sort_unstable();
    }
    let [train, validation, test] = parts;
    Splits { train, validation, test }
}

/// Generates a dataset in memory; `progress` is called with the number of samples finished.
pub fn generate(opts: &GenOptions, progress: &(dyn Fn(u64) + Sync)) -> Result<Dataset, Error> {
    check_options(opts)?;
    let solver = dmp::Solver::new(opts.dmp.clone())?;
    let n = opts.per_digit * opts.digits.len();
    let splits = split(n, opts.seed);
    let mut split_of = vec![0u8; n];
    for &i in &splits.validation {
        split_of[i] = 1;
    }
    for &i in &splits.test {
        split_of[i] = 2;
    }
    let kind = opts.kind;
    let image_size = if kind.background() { opts.image_size } else { PATCH };

    // Background sets: the first three quarters for training and validation, the rest for test.
    let (source_name, pool_len, photos) = match (&opts.backgrounds, kind.background()) {
        (_, false) => ("none", 0, Vec::new()),
        (BackgroundSource::Procedural { count }, true) => ("procedural", *count, Vec::new()),
        (BackgroundSource::Photos(p), true) => ("photos", p.len(), p.iter().map(|p| p.path.display().to_string()).collect()),
    };
    let cut = (pool_len * 3).div_ceil(4).min(pool_len.saturating_sub(1));
    let train_ids: Vec<usize> = (0..cut).collect();
    let test_ids: Vec<usize> = (cut..pool_len).collect();
    let mut pool: Vec<(usize, Vec<Canvas>)> = Vec::new();
    if source_name == "procedural" {
        let mut sizes = vec![image_size];
        sizes.extend(opts.sizes.iter().filter(|&&s| s != image_size));
        for size in sizes {
            let needed = |id: usize| size == image_size || id >= cut;
            let canvases: Vec<Canvas> = (0..pool_len)
                .into_par_iter()
                .map(|id| if needed(id) { procedural(size, &mut rng_for(opts.seed, 3, (size as u64) << 32 | id as u64)) } else { Canvas::new(0, 0) })
                .collect();
            pool.push((size, canvases));
        }
    }
    let ctx = Context {
        kind,
        composite: opts.composite,
        seed: opts.seed,
        solver: &solver,
        resample_points: opts.resample_points,
        image_size,
        sizes: &opts.sizes,
        source: &opts.backgrounds,
        pool: &pool,
        train_ids: &train_ids,
        test_ids: &test_ids,
    };
    let done = AtomicU64::new(0);
    let samples: Vec<Sample> = (0..n)
        .into_par_iter()
        .map(|i| {
            let s = sample::generate(&ctx, i, opts.digits[i % opts.digits.len()], split_of[i] == 2);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            s
        })
        .collect::<Result<_, _>>()?;

    let mut arrays = BTreeMap::new();
    let mut put = |a: Array, t: Tensor| {
        debug_assert_eq!(t.dtype, a.elem().dtype(), "{a:?}");
        arrays.insert(a, t);
    };
    put(Array::Digit, tensor(samples.iter().map(|s| s.digit), vec![n]));
    put(Array::Split, tensor(split_of.iter().copied(), vec![n]));
    put(Array::Images, tensor(samples.iter().flat_map(|s| s.image.iter().copied()), vec![n, image_size, image_size]));
    put(Array::Offsets, tensor(samples.iter().flat_map(|s| s.offset), vec![n, 2]));
    put(Array::BackgroundId, tensor(samples.iter().map(|s| s.background), vec![n]));
    let offsets_of = |lens: Vec<usize>| {
        let mut acc = vec![0i64];
        for l in lens {
            acc.push(acc.last().unwrap() + l as i64);
        }
        acc
    };
    let path_offsets = offsets_of(samples.iter().map(|s| s.path.points.nrows()).collect());
    let total = *path_offsets.last().unwrap() as usize;
    put(Array::PathPoints, tensor(samples.iter().flat_map(|s| rows_f32(&s.path.points)), vec![total, 2]));
    put(Array::PathOffsets, tensor(path_offsets, vec![n + 1]));
    let corners: Vec<i64> = samples.iter().flat_map(|s| s.path.corners.iter().map(|&c| c as i64)).collect();
    put(Array::CornerOffsets, tensor(offsets_of(samples.iter().map(|s| s.path.corners.len()).collect()), vec![n + 1]));
    put(Array::CornerIndices, tensor(corners.iter().copied(), vec![corners.len()]));
    let m = opts.resample_points;
    let t = opts.dmp.time_samples();
    put(Array::PathsResampled, tensor(samples.iter().flat_map(|s| rows_f32(&s.resampled)), vec![n, m, 2]));
    put(Array::Trajectories, tensor(samples.iter().flat_map(|s| rows_f32(&s.trajectory)), vec![n, t, 2]));
    put(Array::TrajectoriesTs, tensor(samples.iter().flat_map(|s| rows_f32(&s.trajectory_ts)), vec![n, t, 2]));
    put(Array::TsA, tensor(samples.iter().map(|s| s.ts_a), vec![n]));
    let p_al = samples[0].aldmp_fit.len();
    let p_t = samples[0].dmp_fit.len();
    put(Array::AldmpFit, tensor(samples.iter().flat_map(|s| s.aldmp_fit.iter().copied()), vec![n, p_al]));
    put(Array::AldmpOptimal, tensor(samples.iter().flat_map(|s| s.aldmp_optimal.iter().copied()), vec![n, p_al]));
    let segments = offsets_of(samples.iter().map(|s| s.segment_aldmp_optimal.len()).collect());
    let g = *segments.last().unwrap() as usize;
    put(Array::SegmentAldmpOptimal, tensor(samples.iter().flat_map(|s| s.segment_aldmp_optimal.iter().flatten().copied()), vec![g, p_al]));
    put(Array::SegmentOffsets, tensor(segments, vec![n + 1]));
    put(Array::DmpFit, tensor(samples.iter().flat_map(|s| s.dmp_fit.iter().copied()), vec![n, p_t]));
    put(Array::DmpFitTs, tensor(samples.iter().flat_map(|s| s.dmp_fit_ts.iter().copied()), vec![n, p_t]));
    if !opts.sizes.is_empty() {
        let test = &splits.test;
        put(Array::SizedIndex, tensor(test.iter().map(|&i| i as i64), vec![test.len()]));
        for (k, &size) in opts.sizes.iter().enumerate() {
            let images = test.iter().flat_map(|&i| samples[i].sized[k].1.iter().copied());
            put(Array::SizedImages(size), tensor(images, vec![test.len(), size, size]));
            put(Array::SizedOffsets(size), tensor(test.iter().flat_map(|&i| samples[i].sized[k].2), vec![test.len(), 2]));
        }
    }

    let mut counts_per_digit = BTreeMap::new();
    for s in &samples {
        *counts_per_digit.entry(s.digit.to_string()).or_insert(0) += 1;
    }
    let manifest = Manifest {
        format: "im2path-dataset".into(),
        format_version: FORMAT_VERSION,
        generator_version: GENERATOR_VERSION.into(),
        kind,
        seed: opts.seed,
        digits: opts.digits.clone(),
        per_digit: opts.per_digit,
        samples: n,
        counts_per_digit,
        image_size,
        pixel_max: kind.pixel_max(),
        patch_size: PATCH,
        path_step_px: PATH_STEP,
        resample_points: m,
        temporally_scaled: kind.temporally_scaled(),
        dmp_config: opts.dmp.clone(),
        splits,
        backgrounds: BackgroundInfo { source: source_name.into(), train_ids, test_ids, photos },
        sizes: opts.sizes.clone(),
        composite: opts.composite,
        arrays: arrays.iter().map(|(k, t)| (k.name(), ArrayInfo { dtype: dtype_name(t.dtype).into(), shape: t.shape.clone() })).collect(),
    };
    Ok(Dataset { manifest, arrays })
}

fn rows_f32(m: &nalgebra::DMatrix<f64>) -> impl Iterator<Item = f32> + '_ {
    (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)] as f32))
}
