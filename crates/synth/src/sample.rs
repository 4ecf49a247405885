//! One sample: a random digit path with every image and target the datasets store.

use dmp::{AlDmp, Solver, TimeDmp, path};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot::{Quintic, Schedule, Warped};

use crate::background::{BackgroundSource, photo_crop};
use crate::geometry::{DigitPath, Jitter, PATCH};
use crate::render::{self, Canvas};
use crate::{Composite, DatasetKind, Error};

/// Everything generated for one sample.
///
/// The point arrays are kept as the f32 rows the dataset stores (x, y, x, y, …), converted
/// once the targets are fitted: a large dataset holds every sample until its arrays are built,
/// and the f64 matrices were twice the memory, and the fresh pages' zeroing a fifth of making
/// a pen dataset.
#[derive(Clone, Debug)]
pub(crate) struct Sample {
    pub digit: u8,
    /// The path's points (patch or crop pixels), f32 rows.
    pub path_points: Vec<f32>,
    /// Indices of the path's corners.
    pub corners: Vec<usize>,
    pub image: Vec<u8>,
    pub offset: [i32; 2],
    pub background: i32,
    /// (size, image, offset) for the variable-size test sets.
    pub sized: Vec<(usize, Vec<u8>, [i32; 2])>,
    pub resampled: Vec<f32>,
    pub trajectory: Vec<f32>,
    pub trajectory_ts: Vec<f32>,
    pub ts_a: f64,
    pub aldmp_fit: Vec<f64>,
    pub aldmp_optimal: Vec<f64>,
    pub segment_aldmp_optimal: Vec<Vec<f64>>,
    pub dmp_fit: Vec<f64>,
    pub dmp_fit_ts: Vec<f64>,
}

/// What a sample needs from the dataset being generated.
pub(crate) struct Context<'a> {
    pub kind: DatasetKind,
    pub composite: Composite,
    pub seed: u64,
    pub solver: &'a Solver,
    pub resample_points: usize,
    pub image_size: usize,
    pub sizes: &'a [usize],
    pub source: &'a BackgroundSource,
    /// Procedural backgrounds per size (index = background id), empty for photos.
    pub pool: &'a [(usize, Vec<Canvas>)],
    /// Background ids (or photo indices) this sample's split may use.
    pub train_ids: &'a [usize],
    pub test_ids: &'a [usize],
}

/// SplitMix64: decorrelates (seed, index) pairs into RNG seeds.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub(crate) fn rng_for(seed: u64, stream: u64, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(seed ^ mix(stream ^ mix(index))))
}

/// The random stream sample `index` of a dataset of `kind` draws its digit from.
///
/// The paper's five kinds share one stream on purpose: at one seed and size, sample *i* of
/// each is the same drawn digit shown five ways (with time scaling, clutter, grey ink), and
/// they share the split, so a comparison between them is paired and a model trained on one
/// kind's training split never meets its training digits in another kind's test split of the
/// same size. `Handwriting` trains models that are then tested on the paper's kinds (the shipped
/// pipeline on Table II's test images), so it draws from a stream of its own: its digits are
/// independent of every paper dataset's at any seed (tested: `crates/synth/tests/it/streams.rs`).
pub(crate) fn digit_stream(kind: DatasetKind) -> u64 {
    match kind {
        DatasetKind::Handwriting => 15,
        _ => 1,
    }
}

/// Generates sample `index` (its own RNG stream, so the result does not depend on threads).
pub(crate) fn generate(ctx: &Context<'_>, index: usize, digit: u8, is_test: bool) -> Result<Sample, Error> {
    let mut rng = rng_for(ctx.seed, digit_stream(ctx.kind), index as u64);
    let jitter = if ctx.kind == DatasetKind::Handwriting { Jitter::WIDE } else { Jitter::PAPER };
    let mut digit_path = crate::latent::draw(digit, &jitter, &mut rng);

    // Images.
    if ctx.kind == DatasetKind::Handwriting {
        let (image, grid_points) = crate::handwriting::cut(&digit_path.points, None, &mut rng)?;
        digit_path.points = grid_points;
        let drawn = Drawn { digit, path: digit_path, image, offset: [0, 0], background: -1, sized: Vec::new(), pieces: None };
        return targets(ctx.solver, ctx.resample_points, FitOn::Points, drawn, &mut rng);
    }
    let points = &digit_path.points;
    let patch =
        if ctx.kind.grayscale() { render::grayscale(points, PATCH, 0.5 + rng.random::<f64>()) } else { render::binary(points, PATCH, crate::SMNIST_RADIUS) };
    let (mut image, mut offset, mut background) = (render::to_u8(&patch, ctx.kind.pixel_max()), [0, 0], -1);
    let mut sized = Vec::new();
    if ctx.kind.background() {
        let ids = if is_test { ctx.test_ids } else { ctx.train_ids };
        let id = ids[rng.random_range(0..ids.len())];
        background = id as i32;
        let place = |size: usize, rng: &mut ChaCha8Rng| -> (Vec<u8>, [i32; 2]) {
            let bg = match ctx.source {
                BackgroundSource::Procedural { .. } => {
                    let pool = &ctx.pool.iter().find(|(s, _)| *s == size).expect("pool holds every size").1;
                    pool[id].clone()
                }
                BackgroundSource::Photos(photos) => photo_crop(&photos[id], size, rng),
            };
            let o = [rng.random_range(0..=size - PATCH), rng.random_range(0..=size - PATCH)];
            (render::to_u8(&render::composite(&bg, &patch, o, ctx.composite), 255), [o[0] as i32, o[1] as i32])
        };
        (image, offset) = place(ctx.image_size, &mut rng);
        if is_test {
            for &size in ctx.sizes {
                let (img, o) = place(size, &mut rng);
                sized.push((size, img, o));
            }
        }
    }

    targets(ctx.solver, ctx.resample_points, FitOn::Points, Drawn { digit, path: digit_path, image, offset, background, sized, pieces: None }, &mut rng)
}

/// A sample's images and path, before its targets.
pub(crate) struct Drawn {
    pub digit: u8,
    pub path: DigitPath,
    pub image: Vec<u8>,
    pub offset: [i32; 2],
    pub background: i32,
    pub sized: Vec<(usize, Vec<u8>, [i32; 2])>,
    /// The smooth pieces the segment targets fit, where they are not `path` split at its
    /// corners (real strokes with pen lifts between them, `pen.rs`).
    pub pieces: Option<Vec<DMatrix<f64>>>,
}

/// Where a sample's AL-DMP targets are fitted.
#[derive(Clone, Copy, Debug)]
pub(crate) enum FitOn<'a> {
    /// The path's own points: eqs 16–20 and the path-optimal fit at each point's normalized
    /// arc length, as the paper's datasets have them.
    Points,
    /// The path and each piece resampled at the grid of a [`dmp::GridFit`] prepared once
    /// for the dataset (pen crops, whose every render has its own points): the uniform grid
    /// of the resampled paths, on which training takes the path loss.
    Grid(&'a dmp::GridFit),
}

impl FitOn<'_> {
    /// A whole path's two fits: eqs 16–20 and the path-optimal one (on the grid, from one
    /// resampling).
    fn both(self, solver: &Solver, points: &DMatrix<f64>) -> Result<(AlDmp, AlDmp), dmp::Error> {
        match self {
            FitOn::Points => Ok((AlDmp::fit(solver, points)?, self.path_optimal(solver, points)?)),
            FitOn::Grid(g) => {
                let (y, length) = g.resample(points)?;
                Ok((g.paper_resampled(&y, length)?, g.path_optimal_resampled(&y)?))
            }
        }
    }

    fn path_optimal(self, solver: &Solver, points: &DMatrix<f64>) -> Result<AlDmp, dmp::Error> {
        match self {
            FitOn::Points => AlDmp::fit_path_optimal(solver, points),
            FitOn::Grid(g) => g.path_optimal(points),
        }
    }
}

/// Every target of a sample whose images are made: fits, schedules and resampled paths.
pub(crate) fn targets(solver: &Solver, resample_points: usize, fit_on: FitOn<'_>, drawn: Drawn, rng: &mut ChaCha8Rng) -> Result<Sample, Error> {
    let Drawn { digit, path: digit_path, image, offset, background, sized, pieces } = drawn;
    let points = &digit_path.points;
    let clean = path::dedup_consecutive(points)?;
    let (_, s) = path::arc_length_parameters(&clean);
    let resampled = path::interpolate_at(&clean, &s, &path::uniform_grid(resample_points));
    let cfg = solver.config();
    let times = cfg.time_grid();
    let quintic = Quintic::new(cfg.tau).map_err(|e| Error::Internal(e.to_string()))?;
    let ts_a = 2.0 * rng.random::<f64>() - 1.0;
    let warped = Warped::new(quintic, ts_a).map_err(|e| Error::Internal(e.to_string()))?;
    let along = |schedule: &dyn Schedule| {
        let sv: Vec<f64> = times.iter().map(|&t| schedule.eval(t).0.clamp(0.0, 1.0)).collect();
        path::interpolate_at(&clean, &s, &sv)
    };
    let (trajectory, trajectory_ts) = (along(&quintic), along(&warped));
    let (aldmp_fit, aldmp_optimal) = fit_on.both(solver, &clean)?;
    let (aldmp_fit, aldmp_optimal) = (aldmp_fit.to_vec(), aldmp_optimal.to_vec());
    let segment_aldmp_optimal = if let Some(pieces) = &pieces {
        pieces.iter().map(|p| fit_on.path_optimal(solver, p).map(|a| a.to_vec())).collect::<Result<_, _>>()?
    } else if digit_path.corners.is_empty() {
        vec![aldmp_optimal.clone()]
    } else {
        digit_path
            .segments()
            .into_iter()
            .map(|r| AlDmp::fit_path_optimal(solver, &digit_path.segment_points(r)).map(|p| p.to_vec()))
            .collect::<Result<_, _>>()?
    };
    let dmp_fit = TimeDmp::fit(solver, &trajectory)?.to_vec();
    let dmp_fit_ts = TimeDmp::fit(solver, &trajectory_ts)?.to_vec();
    let rows = |m: &DMatrix<f64>| -> Vec<f32> { (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)] as f32)).collect() };
    Ok(Sample {
        digit,
        path_points: rows(&digit_path.points),
        corners: digit_path.corners,
        image,
        offset,
        background,
        sized,
        resampled: rows(&resampled),
        trajectory: rows(&trajectory),
        trajectory_ts: rows(&trajectory_ts),
        ts_a,
        aldmp_fit,
        aldmp_optimal,
        segment_aldmp_optimal,
        dmp_fit,
        dmp_fit_ts,
    })
}
