//! The arrays of a dataset folder's `data.safetensors`, in one table: each one's name,
//! element type, shape and meaning ([`Array`]). Generation writes these names, reading checks
//! a folder against them (every array present, none unknown, each of its type and shape), the
//! accessors of [`crate::Dataset`] take an [`Array`] rather than a string, and the table in
//! `docs/datasets.md` is [`markdown_table`]'s output (a test keeps the two equal).

use safetensors::Dtype;

/// One array of a dataset folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Array {
    /// The digit of each sample.
    Digit,
    /// The split of each sample.
    Split,
    /// The input images.
    Images,
    /// Where the 40×40 patch is in each image.
    Offsets,
    /// The background of each sample.
    BackgroundId,
    /// All paths, concatenated.
    PathPoints,
    /// Where each sample's path starts in `path_points`.
    PathOffsets,
    /// The corners of every path.
    CornerIndices,
    /// Where each sample's corners start in `corner_indices`.
    CornerOffsets,
    /// Each path at uniform arc length.
    PathsResampled,
    /// Each path in time, under the quintic schedule.
    Trajectories,
    /// The same under the temporal scaling warp.
    TrajectoriesTs,
    /// The warp parameter of each sample.
    TsA,
    /// AL-DMP fitted by eqs 16–20.
    AldmpFit,
    /// AL-DMP by the path-optimal fit.
    AldmpOptimal,
    /// The path-optimal AL-DMP of each smooth segment.
    SegmentAldmpOptimal,
    /// Where each sample's segments start.
    SegmentOffsets,
    /// Time DMP fitted to `trajectories`.
    DmpFit,
    /// Time DMP fitted to `trajectories_ts`.
    DmpFitTs,
    /// The sample index of each row of the extra-size test images.
    SizedIndex,
    /// Test images at an extra size.
    SizedImages(usize),
    /// Patch offsets of the test images at an extra size.
    SizedOffsets(usize),
}

/// The element types the format uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elem {
    /// Unsigned byte.
    U8,
    /// 32-bit signed integer.
    I32,
    /// 64-bit signed integer.
    I64,
    /// 32-bit float.
    F32,
    /// 64-bit float.
    F64,
}

impl Elem {
    /// The name used in manifests and docs.
    pub fn name(self) -> &'static str {
        match self {
            Elem::U8 => "u8",
            Elem::I32 => "i32",
            Elem::I64 => "i64",
            Elem::F32 => "f32",
            Elem::F64 => "f64",
        }
    }

    /// The element type of a safetensors type, if it is one of ours.
    pub fn from_dtype(dtype: Dtype) -> Option<Elem> {
        [Elem::U8, Elem::I32, Elem::I64, Elem::F32, Elem::F64].into_iter().find(|e| e.dtype() == dtype)
    }

    /// The manifest name of a safetensors type: ours by [`Elem::name`], any other `"other"`.
    pub fn label(dtype: Dtype) -> &'static str {
        Elem::from_dtype(dtype).map_or("other", Elem::name)
    }

    /// The safetensors type.
    pub fn dtype(self) -> Dtype {
        match self {
            Elem::U8 => Dtype::U8,
            Elem::I32 => Dtype::I32,
            Elem::I64 => Dtype::I64,
            Elem::F32 => Dtype::F32,
            Elem::F64 => Dtype::F64,
        }
    }
}

/// One dimension of an array's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// The samples, n.
    Samples,
    /// n + 1 (offsets into a concatenated array).
    SamplesPlusOne,
    /// The image side S (40, or `image_size` with background).
    Image,
    /// A fixed size.
    Fixed(usize),
    /// Points M of `paths_resampled` (`resample_points`).
    Resampled,
    /// Time steps T of the trajectories (`dmp_config`'s duration / dt + 1).
    Steps,
    /// AL-DMP parameters P (`dmp::Layout`, 56 with 25 basis functions in 2-D).
    AldmpParams,
    /// Time DMP parameters (54).
    DmpParams,
    /// The test split's samples t.
    Test,
    /// A total set by an offsets array (path points P, corners C, segments G).
    Total(&'static str),
}

/// What the shape rules need to know of one dataset.
#[derive(Clone, Copy, Debug)]
pub struct Dims {
    /// Samples n.
    pub samples: usize,
    /// Image side S.
    pub image: usize,
    /// Points M of `paths_resampled`.
    pub resampled: usize,
    /// Time steps T.
    pub steps: usize,
    /// AL-DMP parameters.
    pub aldmp: usize,
    /// Time DMP parameters.
    pub dmp: usize,
    /// Test samples t.
    pub test: usize,
}

impl Dim {
    /// The size this dimension has in a dataset of `dims`; `None` for totals, which the
    /// offsets arrays check.
    pub fn size(self, dims: &Dims) -> Option<usize> {
        Some(match self {
            Dim::Samples => dims.samples,
            Dim::SamplesPlusOne => dims.samples + 1,
            Dim::Image => dims.image,
            Dim::Fixed(k) => k,
            Dim::Resampled => dims.resampled,
            Dim::Steps => dims.steps,
            Dim::AldmpParams => dims.aldmp,
            Dim::DmpParams => dims.dmp,
            Dim::Test => dims.test,
            Dim::Total(_) => return None,
        })
    }

    fn label(self) -> String {
        match self {
            Dim::Samples => "n".into(),
            Dim::SamplesPlusOne => "n + 1".into(),
            Dim::Image => "S".into(),
            Dim::Fixed(k) => k.to_string(),
            Dim::Resampled => "M".into(),
            Dim::Steps => "T".into(),
            Dim::AldmpParams => "56".into(),
            Dim::DmpParams => "54".into(),
            Dim::Test => "t".into(),
            Dim::Total(name) => name.into(),
        }
    }
}

use Dim::*;

impl Array {
    /// The arrays every dataset holds, in the order of the docs' table.
    pub const ALWAYS: [Array; 19] = [
        Array::Digit,
        Array::Split,
        Array::Images,
        Array::Offsets,
        Array::BackgroundId,
        Array::PathPoints,
        Array::PathOffsets,
        Array::CornerIndices,
        Array::CornerOffsets,
        Array::PathsResampled,
        Array::Trajectories,
        Array::TrajectoriesTs,
        Array::TsA,
        Array::AldmpFit,
        Array::AldmpOptimal,
        Array::SegmentAldmpOptimal,
        Array::SegmentOffsets,
        Array::DmpFit,
        Array::DmpFitTs,
    ];

    /// The arrays a dataset with extra test sizes `sizes` holds beyond [`Array::ALWAYS`].
    pub fn sized(sizes: &[usize]) -> Vec<Array> {
        if sizes.is_empty() {
            return Vec::new();
        }
        std::iter::once(Array::SizedIndex).chain(sizes.iter().flat_map(|&s| [Array::SizedImages(s), Array::SizedOffsets(s)])).collect()
    }

    /// The name in `data.safetensors`.
    pub fn name(self) -> String {
        let fixed = match self {
            Array::Digit => "digit",
            Array::Split => "split",
            Array::Images => "images",
            Array::Offsets => "offsets",
            Array::BackgroundId => "background_id",
            Array::PathPoints => "path_points",
            Array::PathOffsets => "path_offsets",
            Array::CornerIndices => "corner_indices",
            Array::CornerOffsets => "corner_offsets",
            Array::PathsResampled => "paths_resampled",
            Array::Trajectories => "trajectories",
            Array::TrajectoriesTs => "trajectories_ts",
            Array::TsA => "ts_a",
            Array::AldmpFit => "aldmp_fit",
            Array::AldmpOptimal => "aldmp_optimal",
            Array::SegmentAldmpOptimal => "segment_aldmp_optimal",
            Array::SegmentOffsets => "segment_offsets",
            Array::DmpFit => "dmp_fit",
            Array::DmpFitTs => "dmp_fit_ts",
            Array::SizedIndex => "sized_index",
            Array::SizedImages(s) => return format!("images_{s}"),
            Array::SizedOffsets(s) => return format!("offsets_{s}"),
        };
        fixed.into()
    }

    /// The array named `name`, if the format has one.
    pub fn parse(name: &str) -> Option<Array> {
        let size = |prefix: &str| name.strip_prefix(prefix).and_then(|s| s.parse::<usize>().ok()).filter(|s| s.to_string() == name[prefix.len()..]);
        if let Some(s) = size("images_") {
            return Some(Array::SizedImages(s));
        }
        if let Some(s) = size("offsets_") {
            return Some(Array::SizedOffsets(s));
        }
        Array::ALWAYS.into_iter().chain([Array::SizedIndex]).find(|a| a.name() == name)
    }

    /// Its element type.
    pub fn elem(self) -> Elem {
        match self {
            Array::Digit | Array::Split | Array::Images | Array::SizedImages(_) => Elem::U8,
            Array::Offsets | Array::BackgroundId | Array::SizedOffsets(_) => Elem::I32,
            Array::PathOffsets | Array::CornerIndices | Array::CornerOffsets | Array::SegmentOffsets | Array::SizedIndex => Elem::I64,
            Array::PathPoints | Array::PathsResampled | Array::Trajectories | Array::TrajectoriesTs => Elem::F32,
            Array::TsA | Array::AldmpFit | Array::AldmpOptimal | Array::SegmentAldmpOptimal | Array::DmpFit | Array::DmpFitTs => Elem::F64,
        }
    }

    /// Its shape, one rule per dimension.
    pub fn shape(self) -> Vec<Dim> {
        match self {
            Array::Digit | Array::Split | Array::BackgroundId | Array::TsA => vec![Samples],
            Array::Images => vec![Samples, Image, Image],
            Array::Offsets => vec![Samples, Fixed(2)],
            Array::PathPoints => vec![Total("P"), Fixed(2)],
            Array::PathOffsets | Array::CornerOffsets | Array::SegmentOffsets => vec![SamplesPlusOne],
            Array::CornerIndices => vec![Total("C")],
            Array::PathsResampled => vec![Samples, Resampled, Fixed(2)],
            Array::Trajectories | Array::TrajectoriesTs => vec![Samples, Steps, Fixed(2)],
            Array::AldmpFit | Array::AldmpOptimal => vec![Samples, AldmpParams],
            Array::SegmentAldmpOptimal => vec![Total("G"), AldmpParams],
            Array::DmpFit | Array::DmpFitTs => vec![Samples, DmpParams],
            Array::SizedIndex => vec![Test],
            Array::SizedImages(s) => vec![Test, Fixed(s), Fixed(s)],
            Array::SizedOffsets(_) => vec![Test, Fixed(2)],
        }
    }

    /// What it holds.
    pub fn doc(self) -> &'static str {
        match self {
            Array::Digit => "the digit",
            Array::Split => "0 train, 1 validation, 2 test",
            Array::Images => "the input images (S = 40, or `image_size` with background); values up to `pixel_max`",
            Array::Offsets => "(x, y) of the 40×40 patch in the image (0, 0 without background)",
            Array::BackgroundId => "background (or photo) index, −1 without background",
            Array::PathPoints => "all paths concatenated, patch pixels (x right, y down), ~0.2 px steps",
            Array::PathOffsets => "sample i's path is rows `path_offsets[i]..path_offsets[i+1]`",
            Array::CornerIndices => "corner points, as indices into the sample's own path",
            Array::CornerOffsets => "sample i's corners are `corner_indices[corner_offsets[i]..corner_offsets[i+1]]`",
            Array::PathsResampled => "the path at M points of uniform normalized arc length (M = 200)",
            Array::Trajectories => "positions at `t = i·dt` under the quintic schedule (T = 301)",
            Array::TrajectoriesTs => "the same under the TS warp `g(s) = a s² + (1 − a) s`",
            Array::TsA => "the warp parameter a, uniform in [−1, 1]",
            Array::AldmpFit => "AL-DMP by eqs 16–20 (layout of `dmp::Layout`)",
            Array::AldmpOptimal => "AL-DMP by the path-optimal fit",
            Array::SegmentAldmpOptimal => "path-optimal AL-DMP of every smooth segment",
            Array::SegmentOffsets => "sample i's segments are rows `segment_offsets[i]..segment_offsets[i+1]`",
            Array::DmpFit => "time DMP fitted to `trajectories`",
            Array::DmpFitTs => "time DMP fitted to `trajectories_ts`",
            Array::SizedIndex => "the sample index of each row of `images_{N}` (the test split)",
            Array::SizedImages(_) => "test images at extra size N",
            Array::SizedOffsets(_) => "patch offsets of the test images at extra size N",
        }
    }
}

/// The format's table (name, element type, shape, content) in Markdown, as
/// `docs/datasets.md` shows it.
pub fn markdown_table() -> String {
    let mut md = String::from("| name | dtype | shape | content |\n|---|---|---|---|\n");
    let row = |name: String, a: Array, shape: &[Dim]| {
        let shape: Vec<String> = shape.iter().map(|d| d.label()).collect();
        format!("| `{name}` | {} | {} | {} |\n", a.elem().name(), shape.join(" × "), a.doc())
    };
    for a in Array::ALWAYS.into_iter().chain([Array::SizedIndex]) {
        md += &row(a.name(), a, &a.shape());
    }
    md += &row("images_{N}".into(), Array::SizedImages(0), &[Test, Dim::Total("N"), Dim::Total("N")]);
    md += &row("offsets_{N}".into(), Array::SizedOffsets(0), &Array::SizedOffsets(0).shape());
    md
}
