//! Generating a whole dataset: the options' limits, the split, every sample in parallel
//! (each from its own random stream, so the bytes do not depend on the thread count), and the
//! arrays of the schema.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use safetensors::Dtype;

use crate::background::{BackgroundSource, procedural};
use crate::dataset::{ArrayInfo, BackgroundInfo, BackgroundKind, Dataset, FORMAT_VERSION, GENERATOR_VERSION, Manifest, Splits, Tensor};
use crate::geometry::{PATCH, PATH_STEP};
use crate::render::Canvas;
use crate::sample::{self, Context, Sample, rng_for};
use crate::schema::{Array, Elem};
use crate::{Error, GenOptions};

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
    let mut bytes = Vec::with_capacity(shape.iter().product::<usize>() * size_of::<T>());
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
        return bad(format!("per_digit {} is out of range: 1 to {MAX_PER_DIGIT} (the paper uses 5000)", opts.per_digit));
    }
    if let Some((k, d)) = opts.digits.iter().enumerate().find(|(k, d)| opts.digits[..*k].contains(d)) {
        return bad(format!("digits lists {d} twice (at positions {} and {})", opts.digits.iter().position(|x| x == d).unwrap_or(0) + 1, k + 1));
    }
    if let Some((k, s)) = opts.sizes.iter().enumerate().find(|(k, s)| opts.sizes[..*k].contains(s)) {
        return bad(format!("sizes lists {s} twice (entry {})", k + 1));
    }
    if let Some(&s) = opts.sizes.iter().chain(opts.kind.background().then_some(&opts.image_size)).find(|&&s| s > MAX_IMAGE_SIDE) {
        return bad(format!("image size {s} is over the limit of {MAX_IMAGE_SIDE} px (the paper's largest test size is 680)"));
    }
    if opts.digits.is_empty() {
        return bad("digits must name at least one digit".into());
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
        return bad("sizes needs a dataset with background".into());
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

/// The 70/15/15 split of `n` samples made with `seed`: a seeded permutation cut at 70 % and 85 %.
pub fn split(n: usize, seed: u64) -> Splits {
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

/// Whether sample `index` of the dataset `test` holds a digit that the dataset `train` drew for
/// its training split: the same stream and seed draw the same digit at the same index, and the
/// digits cycle alike. `train` may be a manifest without its split indices (a model card's):
/// its split is made again from its size and seed.
pub fn trained_on_draw(train: &Manifest, test: &Manifest, index: usize) -> bool {
    if train.kind == crate::DatasetKind::Pen || test.kind == crate::DatasetKind::Pen {
        return false;
    }
    let same_draws = train.digit_stream == test.digit_stream && train.seed == test.seed && index < train.samples;
    let same_digit = || train.digits[index % train.digits.len()] == test.digits[index % test.digits.len()];
    let in_train = || {
        let splits = if train.splits.train.is_empty() { split(train.samples, train.seed) } else { train.splits.clone() };
        splits.train.binary_search(&index).is_ok()
    };
    same_draws && same_digit() && in_train()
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
        (_, false) => (BackgroundKind::None, 0, Vec::new()),
        (BackgroundSource::Procedural { count }, true) => (BackgroundKind::Procedural, *count, Vec::new()),
        (BackgroundSource::Photos(p), true) => (BackgroundKind::Photos, p.len(), p.iter().map(|p| p.path.display().to_string()).collect()),
    };
    let cut = (pool_len * 3).div_ceil(4).min(pool_len.saturating_sub(1));
    let train_ids: Vec<usize> = (0..cut).collect();
    let test_ids: Vec<usize> = (cut..pool_len).collect();
    let mut pool: Vec<(usize, Vec<Canvas>)> = Vec::new();
    if source_name == BackgroundKind::Procedural {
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

    let arrays = assemble(&samples, &split_of, &splits, image_size, &opts.sizes, opts.resample_points, opts.dmp.time_samples());
    let manifest = Manifest {
        format: "im2path-dataset".into(),
        format_version: FORMAT_VERSION,
        generator_version: GENERATOR_VERSION.into(),
        kind,
        seed: opts.seed,
        digit_stream: sample::digit_stream(kind),
        digits: opts.digits.clone(),
        per_digit: opts.per_digit,
        samples: n,
        counts_per_digit: counts_per_digit(&samples),
        image_size,
        pixel_max: kind.pixel_max(),
        patch_size: PATCH,
        path_step_px: PATH_STEP,
        resample_points: opts.resample_points,
        temporally_scaled: kind.temporally_scaled(),
        dmp_config: opts.dmp.clone(),
        splits,
        backgrounds: BackgroundInfo { source: source_name, train_ids, test_ids, photos },
        sizes: opts.sizes.clone(),
        composite: opts.composite,
        arrays: describe(&arrays),
        pen: None,
    };
    Ok(Dataset { manifest, arrays })
}

/// How many samples of each digit there are (the manifest's `counts_per_digit`).
pub(crate) fn counts_per_digit(samples: &[Sample]) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    for s in samples {
        *counts.entry(s.digit.to_string()).or_insert(0) += 1;
    }
    counts
}

/// Every array's element type and shape (the manifest's `arrays`).
pub(crate) fn describe(arrays: &BTreeMap<Array, Tensor>) -> BTreeMap<String, ArrayInfo> {
    arrays.iter().map(|(k, t)| (k.name(), ArrayInfo { dtype: Elem::label(t.dtype).into(), shape: t.shape.clone() })).collect()
}

/// The arrays of the schema from generated samples (`split_of`: 0 train, 1 validation, 2
/// test; images `image_size`² px, `m` resampled points, `t` time samples), with the
/// variable-size test images of `sizes` where they were drawn.
pub(crate) fn assemble<'a>(
    samples: &'a [Sample],
    split_of: &'a [u8],
    splits: &'a Splits,
    image_size: usize,
    sizes: &'a [usize],
    m: usize,
    t: usize,
) -> BTreeMap<Array, Tensor> {
    let n = samples.len();
    // Each array is its own job, the jobs in parallel (the arrays of a large pen dataset are
    // hundreds of MB, and a single thread writing them all was a seventh of making it).
    type Make<'a> = Box<dyn Fn() -> Tensor + Send + Sync + 'a>;
    let mut jobs: Vec<(Array, Make<'a>)> = Vec::new();
    let mut put = |a: Array, make: Make<'a>| jobs.push((a, make));
    put(Array::Digit, Box::new(move || tensor(samples.iter().map(|s| s.digit), vec![n])));
    put(Array::Split, Box::new(move || tensor(split_of.iter().copied(), vec![n])));
    put(Array::Images, Box::new(move || tensor(samples.iter().flat_map(|s| s.image.iter().copied()), vec![n, image_size, image_size])));
    put(Array::Offsets, Box::new(move || tensor(samples.iter().flat_map(|s| s.offset), vec![n, 2])));
    put(Array::BackgroundId, Box::new(move || tensor(samples.iter().map(|s| s.background), vec![n])));
    let offsets_of = |lens: Vec<usize>| {
        let mut acc = vec![0i64];
        for l in lens {
            acc.push(acc.last().unwrap() + l as i64);
        }
        acc
    };
    let path_offsets = offsets_of(samples.iter().map(|s| s.path_points.len() / 2).collect());
    let total = *path_offsets.last().unwrap() as usize;
    put(Array::PathPoints, Box::new(move || tensor(samples.iter().flat_map(|s| s.path_points.iter().copied()), vec![total, 2])));
    put(Array::PathOffsets, Box::new(move || tensor(path_offsets.iter().copied(), vec![n + 1])));
    let corners: Vec<i64> = samples.iter().flat_map(|s| s.corners.iter().map(|&c| c as i64)).collect();
    let corner_offsets = offsets_of(samples.iter().map(|s| s.corners.len()).collect());
    put(Array::CornerOffsets, Box::new(move || tensor(corner_offsets.iter().copied(), vec![n + 1])));
    put(Array::CornerIndices, Box::new(move || tensor(corners.iter().copied(), vec![corners.len()])));
    put(Array::PathsResampled, Box::new(move || tensor(samples.iter().flat_map(|s| s.resampled.iter().copied()), vec![n, m, 2])));
    put(Array::Trajectories, Box::new(move || tensor(samples.iter().flat_map(|s| s.trajectory.iter().copied()), vec![n, t, 2])));
    put(Array::TrajectoriesTs, Box::new(move || tensor(samples.iter().flat_map(|s| s.trajectory_ts.iter().copied()), vec![n, t, 2])));
    put(Array::TsA, Box::new(move || tensor(samples.iter().map(|s| s.ts_a), vec![n])));
    let p_al = samples[0].aldmp_fit.len();
    let p_t = samples[0].dmp_fit.len();
    put(Array::AldmpFit, Box::new(move || tensor(samples.iter().flat_map(|s| s.aldmp_fit.iter().copied()), vec![n, p_al])));
    put(Array::AldmpOptimal, Box::new(move || tensor(samples.iter().flat_map(|s| s.aldmp_optimal.iter().copied()), vec![n, p_al])));
    let segments = offsets_of(samples.iter().map(|s| s.segment_aldmp_optimal.len()).collect());
    let g = *segments.last().unwrap() as usize;
    put(Array::SegmentAldmpOptimal, Box::new(move || tensor(samples.iter().flat_map(|s| s.segment_aldmp_optimal.iter().flatten().copied()), vec![g, p_al])));
    put(Array::SegmentOffsets, Box::new(move || tensor(segments.iter().copied(), vec![n + 1])));
    put(Array::DmpFit, Box::new(move || tensor(samples.iter().flat_map(|s| s.dmp_fit.iter().copied()), vec![n, p_t])));
    put(Array::DmpFitTs, Box::new(move || tensor(samples.iter().flat_map(|s| s.dmp_fit_ts.iter().copied()), vec![n, p_t])));
    if !sizes.is_empty() {
        let test = &splits.test;
        put(Array::SizedIndex, Box::new(move || tensor(test.iter().map(|&i| i as i64), vec![test.len()])));
        for (k, &size) in sizes.iter().enumerate() {
            put(
                Array::SizedImages(size),
                Box::new(move || tensor(test.iter().flat_map(|&i| samples[i].sized[k].1.iter().copied()), vec![test.len(), size, size])),
            );
            put(Array::SizedOffsets(size), Box::new(move || tensor(test.iter().flat_map(|&i| samples[i].sized[k].2), vec![test.len(), 2])));
        }
    }
    jobs.into_par_iter()
        .map(|(a, make)| {
            let t = make();
            debug_assert_eq!(t.dtype, a.elem().dtype(), "{a:?}");
            (a, t)
        })
        .collect()
}
