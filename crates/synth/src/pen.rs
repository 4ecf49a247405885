//! Real handwriting with the writer's own pen trajectory: tablet recordings (the DigiLeTs raw
//! format, below) read into strokes in
//! writing order, a split by writer, the strokes in patch pixels, split at sharp corners,
//! and a dataset of rendered crops whose targets are the writer's strokes.
//!
//! A recording file holds one writer: every instance is two lines, the points `x y pressure
//! pen_down t` (x, y in [0, 1] with y up; `pen_down` 1 where a stroke starts; pressure 0 is
//! the pen in the air) and a one-hot label of length 62 (indices 0–9 the digits). Reading
//! never stops at a bad instance: it is reported as a [`Problem`] naming the file and the
//! instance, and the rest of the file is read.
//!
//! The targets follow the writer: one AL-DMP per smooth piece of each stroke (a stroke is
//! split where it turns sharply, [`corners`]), in writing order. A piece that starts a new
//! stroke starts away from where the previous one ended; a piece that continues a stroke
//! after a corner starts exactly there. That gap is the pen state a segmented head encodes
//! (`nets::Head::strokes`).

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::Error;
use crate::geometry::{PATCH, PATH_STEP};
use crate::pchip::Pchip;

pub mod blend;
pub use blend::BlendOptions;

/// Symbols in a recording's one-hot label (digits, then a–z, then A–Z).
pub const LABELS: usize = 62;
/// Instances of each symbol per writer in a complete recording.
pub const INSTANCES_PER_SYMBOL: usize = 5;

/// One recorded symbol: its strokes in writing order.
#[derive(Clone, Debug, PartialEq)]
pub struct PenDigit {
    /// The writer's id (the first field of the file name, e.g. "002").
    pub writer: String,
    /// The instance's place in its file (0-based).
    pub instance: usize,
    /// The label index (0–9 are the digits).
    pub label: usize,
    /// Strokes in writing order, each the pen-down points in the unit square, y down.
    pub strokes: Vec<Vec<[f64; 2]>>,
}

/// An instance that could not be read, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// The recording file.
    pub file: PathBuf,
    /// The instance's place in the file (0-based).
    pub instance: usize,
    /// What is wrong.
    pub message: String,
    /// Whether the instance was skipped or only some of its strokes.
    pub kind: ProblemKind,
}

/// What a [`Problem`] cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProblemKind {
    /// The instance was skipped.
    Skipped,
    /// This many one-point strokes (a tap of the pen) were dropped; the instance was kept.
    StrokesDropped(usize),
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: instance {}: {}", self.file.display(), self.instance, self.message)
    }
}

/// One writer's file, read.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// The writer's id.
    pub writer: String,
    /// The instances read (digits and letters).
    pub symbols: Vec<PenDigit>,
    /// The instances skipped, with why; a stroke with one point is dropped and reported, its
    /// instance kept.
    pub problems: Vec<Problem>,
}

/// Reads one recording file.
pub fn read_recording(path: &Path) -> Result<Recording, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let writer = name.split('-').next().unwrap_or("").to_string();
    if writer.is_empty() || !writer.chars().all(|c| c.is_ascii_digit()) {
        return Err(Error::Format { path: path.to_path_buf(), message: "not a recording: its name does not start with a writer id (e.g. 002-…)".into() });
    }
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.is_empty() {
        return Err(Error::Format { path: path.to_path_buf(), message: "the recording is empty".into() });
    }
    let mut rec = Recording { writer: writer.clone(), symbols: Vec::new(), problems: Vec::new() };
    for (instance, pair) in lines.chunks(2).enumerate() {
        let problem = |message: String| Problem { file: path.to_path_buf(), instance, message, kind: ProblemKind::Skipped };
        let [points, label] = pair else {
            rec.problems.push(problem("truncated: its label line is missing".into()));
            continue;
        };
        match parse_instance(points, label) {
            Ok((label, strokes, dropped)) => {
                if dropped > 0 {
                    let message = format!("{dropped} stroke(s) with a single point dropped");
                    rec.problems.push(Problem { kind: ProblemKind::StrokesDropped(dropped), ..problem(message) });
                }
                if strokes.is_empty() {
                    rec.problems.push(problem("no stroke with two or more points".into()));
                    continue;
                }
                rec.symbols.push(PenDigit { writer: writer.clone(), instance, label, strokes });
            }
            Err(message) => rec.problems.push(problem(message)),
        }
    }
    Ok(rec)
}

/// Parses one instance: its label, its strokes and how many one-point strokes were dropped.
fn parse_instance(points: &str, label: &str) -> Result<(usize, Vec<Vec<[f64; 2]>>, usize), String> {
    let hot: Vec<f64> = label.split_whitespace().map(|v| v.parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("label: {e}"))?;
    if hot.len() != LABELS {
        return Err(format!("the label has {} values, expected a one-hot of {LABELS}", hot.len()));
    }
    let ones: Vec<usize> = (0..LABELS).filter(|&k| hot[k] == 1.0).collect();
    let [label] = ones[..] else { return Err(format!("the label is not one-hot ({} ones)", ones.len())) };
    let values: Vec<f64> = points.split_whitespace().map(|v| v.parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("points: {e}"))?;
    if values.is_empty() || values.len() % 5 != 0 {
        return Err(format!("{} numbers in the points line, not a multiple of 5 (x y pressure pen_down t)", values.len()));
    }
    let (mut strokes, mut dropped): (Vec<Vec<[f64; 2]>>, usize) = (Vec::new(), 0);
    let mut current: Option<Vec<[f64; 2]>> = None;
    for v in values.chunks(5) {
        let [x, y, pressure, down, _t] = [v[0], v[1], v[2], v[3], v[4]];
        if !(x.is_finite() && y.is_finite() && pressure.is_finite()) || !(-0.5..=1.5).contains(&x) || !(-0.5..=1.5).contains(&y) {
            return Err(format!("a point ({x}, {y}) outside the recording square"));
        }
        if down == 1.0 {
            strokes.extend(current.take());
            current = Some(Vec::new());
        }
        if pressure > 0.0
            && let Some(s) = current.as_mut()
            && s.last() != Some(&[x, 1.0 - y])
        {
            s.push([x, 1.0 - y]);
        }
    }
    strokes.extend(current);
    let before = strokes.len();
    strokes.retain(|s| s.len() >= 2);
    dropped += before - strokes.len();
    Ok((label, strokes, dropped))
}

/// Reads every recording in `dir` (files whose name starts with a writer id), in id order.
pub fn read_folder(dir: &Path) -> Result<Vec<Recording>, Error> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.len() > 4 && n.as_bytes()[..3].iter().all(u8::is_ascii_digit)))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::Format { path: dir.to_path_buf(), message: "no recording files (named like 002-f-22-right_…) in this folder".into() });
    }
    files.iter().map(|f| read_recording(f)).collect()
}

/// Which writers train, which choose (validation: every decision, early stopping included)
/// and which are reported (test).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WriterSplit {
    /// Writers whose digits train the network.
    pub train: Vec<String>,
    /// Writers of the tuning part: validation loss, model choice, thresholds.
    pub validation: Vec<String>,
    /// Writers of the report part: nothing is decided on them.
    pub test: Vec<String>,
}

/// Which part a writer is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WriterPart {
    /// Trains the network.
    Train,
    /// The tuning part.
    Validation,
    /// The report part.
    Test,
}

impl WriterSplit {
    /// The fixed split of `writers`: ordered by a hash of the id (so the split does not depend
    /// on the files' order or names beyond the id), the first 20 % to test and the next 15 %
    /// to validation (rounded, at least one each), the rest train.
    pub fn of(writers: &[String]) -> WriterSplit {
        let mut ids: Vec<String> = writers.to_vec();
        ids.sort();
        ids.dedup();
        ids.sort_by_key(|id| crate::sample::mix(0x7065_6e00 ^ id.parse::<u64>().unwrap_or(u64::MAX)));
        let n = ids.len();
        let test = ((n as f64 * 0.2).round() as usize).max(1).min(n);
        let validation = ((n as f64 * 0.15).round() as usize).max(1).min(n - test);
        let mut take = |k: usize| {
            let mut part: Vec<String> = ids.drain(..k).collect();
            part.sort();
            part
        };
        let (test, validation) = (take(test), take(validation));
        let rest = n - test.len() - validation.len();
        WriterSplit { train: take(rest), validation, test }
    }

    /// The part `writer` is in (None for a writer the split does not hold).
    pub fn part(&self, writer: &str) -> Option<WriterPart> {
        let has = |v: &Vec<String>| v.iter().any(|w| w == writer);
        if has(&self.train) {
            Some(WriterPart::Train)
        } else if has(&self.validation) {
            Some(WriterPart::Validation)
        } else if has(&self.test) {
            Some(WriterPart::Test)
        } else {
            None
        }
    }
}

/// Height of a recorded digit in the 40 px patch, px (s-MNIST's digits are 4 of its 7 units,
/// 23 px).
pub const PATCH_HEIGHT: f64 = 24.0;

/// The strokes of `digit` in patch pixels: scaled to [`PATCH_HEIGHT`] tall (or 34 px wide
/// where it is wider than tall) and centred, then smoothed and resampled every
/// [`PATH_STEP`] px (pchip over chord length, as the generator draws its segments).
pub fn patch_strokes(digit: &PenDigit) -> Vec<DMatrix<f64>> {
    let all = digit.strokes.iter().flatten();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in all {
        for c in 0..2 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let (w, h) = ((hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9));
    let k = (PATCH_HEIGHT / h).min(34.0 / w);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let c = PATCH as f64 / 2.0;
    let map = |p: &[f64; 2]| [c + k * (p[0] - centre[0]), c + k * (p[1] - centre[1])];
    let strokes: Vec<DMatrix<f64>> = digit.strokes.iter().map(|s| dense(&s.iter().map(map).collect::<Vec<_>>())).collect();
    // A stroke under a pixel long is a tap of the pen, not a stroke a robot should write (and
    // no AL-DMP fits a path of almost no length).
    let longest = strokes.iter().map(|s| dmp::path::arc_length_parameters(s).0).fold(0.0, f64::max);
    strokes.into_iter().filter(|s| dmp::path::arc_length_parameters(s).0 >= MIN_STROKE_PX.min(longest)).collect()
}

/// Strokes shorter than this in the patch (px) are dropped by [`patch_strokes`].
pub const MIN_STROKE_PX: f64 = 1.0;

/// A polyline smoothed and resampled every [`PATH_STEP`] px: points closer than 0.3 px to
/// the last kept one are dropped first (the tablet's quantization at slow pen speeds), then
/// pchip over chord length, sampled densely, then [`dmp::path::resample_step`]. A stroke
/// shorter than a step becomes its two end points.
pub fn dense(points: &[[f64; 2]]) -> DMatrix<f64> {
    let mut kept: Vec<[f64; 2]> = vec![points[0]];
    for p in &points[1..] {
        if dist(*p, *kept.last().unwrap()) >= 0.3 {
            kept.push(*p);
        }
    }
    let last = *points.last().unwrap();
    if kept.len() == 1 || dist(last, *kept.last().unwrap()) > 1e-9 {
        if kept.len() > 1 {
            kept.pop();
        }
        kept.push(last);
    }
    if kept.len() < 2 || dist(kept[0], last) < 1e-9 && kept.len() == 2 {
        let end = if dist(kept[0], last) < 1e-9 { [last[0] + 1e-3, last[1]] } else { last };
        return dmp::path::points_from_rows(&[kept[0], end]);
    }
    let mut q = vec![0.0];
    for w in kept.windows(2) {
        q.push(q.last().unwrap() + dist(w[0], w[1]));
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = kept.iter().map(|p| (p[0], p[1])).unzip();
    let (px, py) = (Pchip::new(&q, &xs), Pchip::new(&q, &ys));
    let total = *q.last().unwrap();
    let n = ((total / 0.02).ceil() as usize).max(2);
    let rows: Vec<[f64; 2]> = (0..=n).map(|i| total * i as f64 / n as f64).map(|t| [px.eval(t), py.eval(t)]).collect();
    match dmp::path::resample_step(&dmp::path::points_from_rows(&rows), PATH_STEP) {
        Ok(m) => m,
        Err(_) => dmp::path::points_from_rows(&[kept[0], last]),
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Where a stroke is split into pieces that one AL-DMP each can follow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CornerOptions {
    /// A piece whose path-optimal AL-DMP strays more than this from it (mean distance at
    /// equal normalized arc length, px) is split at its sharpest turn.
    pub tolerance_px: f64,
    /// The turn is measured between the chords `reach_px` before and after a point.
    pub reach_px: f64,
    /// Smallest turn a piece may be split at, degrees.
    pub min_turn_deg: f64,
    /// No split closer than this to a piece's end, px.
    pub min_gap_px: f64,
}

impl Default for CornerOptions {
    /// 0.2 px: a fraction of the 0.5 px DTW goal, and about what the AL-DMP fit of a smooth
    /// s-MNIST digit keeps to; 2 px chords; 45°; 2.5 px.
    fn default() -> CornerOptions {
        CornerOptions { tolerance_px: 0.2, reach_px: 2.0, min_turn_deg: 45.0, min_gap_px: 2.5 }
    }
}

/// The turn at every point of `points` (equal steps), degrees: the angle between the chords
/// to the points `reach_px` before and after (0 within `reach_px` of the ends).
fn turns(points: &DMatrix<f64>, reach_px: f64) -> Vec<f64> {
    let n = points.nrows();
    let length = dmp::path::arc_length_parameters(points).0;
    let at = |i: usize| [points[(i, 0)], points[(i, 1)]];
    let w = ((reach_px * (n - 1) as f64 / length.max(1e-12)).round() as usize).max(1);
    (0..n)
        .map(|i| {
            if i < w || i + w >= n {
                return 0.0;
            }
            let (a, p, b) = (at(i - w), at(i), at(i + w));
            let (u, v) = ([p[0] - a[0], p[1] - a[1]], [b[0] - p[0], b[1] - p[1]]);
            let cos = (u[0] * v[0] + u[1] * v[1]) / (dist(a, p) * dist(p, b)).max(1e-12);
            cos.clamp(-1.0, 1.0).acos().to_degrees()
        })
        .collect()
}

/// Mean distance between `points` and their path-optimal AL-DMP at the same normalized arc
/// length, px: both at the grid of `fits` (the points resampled there, and the fit's path).
fn fit_error(fits: &dmp::GridFit, points: &DMatrix<f64>) -> Result<f64, Error> {
    let (y, _) = fits.resample(points)?;
    let path = fits.path(&fits.path_optimal_resampled(&y)?)?;
    Ok((0..y.nrows()).map(|i| (y.row(i) - path.row(i)).norm()).sum::<f64>() / y.nrows() as f64)
}

/// Indices where `points` (one stroke, equal steps) is split: none where one AL-DMP follows
/// it within `tolerance_px`; otherwise at its sharpest turn (at least `min_turn_deg`, not
/// within `min_gap_px` of an end), and each side again, as long as they need it.
pub fn corners(fits: &dmp::GridFit, points: &DMatrix<f64>, opts: &CornerOptions) -> Result<Vec<usize>, Error> {
    let n = points.nrows();
    if n < 3 || fit_error(fits, points)? <= opts.tolerance_px {
        return Ok(Vec::new());
    }
    let (length, s) = dmp::path::arc_length_parameters(points);
    let t = turns(points, opts.reach_px);
    let allowed = |i: usize| s[i] * length >= opts.min_gap_px && (1.0 - s[i]) * length >= opts.min_gap_px && t[i] >= opts.min_turn_deg;
    let Some(best) = (0..n).filter(|&i| allowed(i)).max_by(|&a, &b| t[a].total_cmp(&t[b])) else { return Ok(Vec::new()) };
    let mut out = corners(fits, &points.rows(0, best + 1).into_owned(), opts)?;
    out.push(best);
    out.extend(corners(fits, &points.rows(best, n - best).into_owned(), opts)?.into_iter().map(|i| i + best));
    Ok(out)
}

/// The smooth pieces of a digit in writing order, each with whether it starts a new stroke
/// (the pen was lifted before it) or continues the previous piece after a corner.
#[derive(Clone, Debug, PartialEq)]
pub struct Pieces {
    /// Each piece's points (patch pixels, equal steps).
    pub points: Vec<DMatrix<f64>>,
    /// Whether piece k starts a stroke (always true for the first).
    pub pen_down_before: Vec<bool>,
}

impl Pieces {
    /// `strokes` split at `corners` (per stroke, indices into it, increasing).
    pub fn split(strokes: &[DMatrix<f64>], corners: &[Vec<usize>]) -> Pieces {
        let mut out = Pieces { points: Vec::new(), pen_down_before: Vec::new() };
        for (s, c) in strokes.iter().zip(corners) {
            let mut bounds = vec![0];
            bounds.extend(c);
            bounds.push(s.nrows() - 1);
            for (k, w) in bounds.windows(2).enumerate() {
                out.points.push(s.rows(w[0], w[1] - w[0] + 1).into_owned());
                out.pen_down_before.push(k == 0);
            }
        }
        out
    }

    /// All points in writing order, one after another (pieces that continue a stroke share
    /// their first point with the previous one's last, which appears once).
    pub fn joined(&self) -> DMatrix<f64> {
        let mut rows: Vec<[f64; 2]> = Vec::new();
        for (p, &new) in self.points.iter().zip(&self.pen_down_before) {
            let from = if new || rows.is_empty() { 0 } else { 1 };
            rows.extend((from..p.nrows()).map(|i| [p[(i, 0)], p[(i, 1)]]));
        }
        dmp::path::points_from_rows(&rows)
    }

    /// `joined` (a matrix with the rows of [`Pieces::joined`], e.g. its points moved into
    /// another frame) split back into the pieces, with the row each piece starts at.
    pub fn unjoin(&self, joined: &DMatrix<f64>) -> (Vec<DMatrix<f64>>, Vec<usize>) {
        let (mut at, mut parts, mut starts) = (0usize, Vec::new(), Vec::new());
        for (k, (p, &new)) in self.points.iter().zip(&self.pen_down_before).enumerate() {
            let from = if new || k == 0 { at } else { at - 1 };
            parts.push(joined.rows(from, p.nrows()).into_owned());
            starts.push(from);
            at = from + p.nrows();
        }
        (parts, starts)
    }
}

/// Augments real strokes: a random affine map about the patch centre (rotation ±10°, scale
/// ±15 % in x and ±10 % in y, slant ±0.25, shift ±2 px), then a smooth displacement field.
pub(crate) fn augment(strokes: &[DMatrix<f64>], rng: &mut ChaCha8Rng) -> Vec<DMatrix<f64>> {
    let jitter = crate::geometry::Jitter { rotation_deg: 10.0, shift_px: 2.0, scale: [0.15, 0.1], shear: 0.25 };
    let affine = crate::geometry::Affine::random(rng, &jitter);
    // A smooth displacement field (up to 0.6 px, a period of 20–60 px) on top, so that no two
    // renders of one instance share its exact shape; a field of the place, so that strokes
    // that meet still meet.
    let amp = 0.6 * rng.random::<f64>();
    let freq = [rng.random_range(0.1..0.3), rng.random_range(0.1..0.3)];
    let phase = [rng.random_range(0.0..std::f64::consts::TAU), rng.random_range(0.0..std::f64::consts::TAU)];
    strokes
        .iter()
        .map(|s| {
            let mut out = s.clone();
            for i in 0..s.nrows() {
                let q = affine.apply([s[(i, 0)], s[(i, 1)]]);
                (out[(i, 0)], out[(i, 1)]) = (q[0] + amp * (freq[0] * q[1] + phase[0]).sin(), q[1] + amp * (freq[1] * q[0] + phase[1]).sin());
            }
            out
        })
        .collect()
}

/// What a pen dataset ([`generate`]) draws.
#[derive(Clone, Debug, PartialEq)]
pub struct PenGenOptions {
    /// Renders of each training writer's instance (each its own augmentation, ink and crop).
    pub renders_train: usize,
    /// Renders of each validation and test writer's instance.
    pub renders_eval: usize,
    /// Digits to include (0–9).
    pub digits: Vec<u8>,
    /// Seed of every random choice.
    pub seed: u64,
    /// Points M of `paths_resampled`.
    pub resample_points: usize,
    /// DMP constants of the fitted targets.
    pub dmp: dmp::Config,
    /// Where strokes are split.
    pub corners: CornerOptions,
    /// Training renders drawn from blends of two writers' alike instances ([`blend`]).
    pub blend: BlendOptions,
    /// Share of renders (every part's) whose scene goes through a JPEG round trip before it
    /// is cut, at a quality drawn from [`JPEG_QUALITY`] (0: none, the images of before).
    pub jpeg: f64,
}

/// The JPEG qualities of [`PenGenOptions::jpeg`]'s renders: a phone's or a camera's.
pub const JPEG_QUALITY: std::ops::RangeInclusive<u8> = 60..=95;

impl Default for PenGenOptions {
    /// 24 renders of each training instance, 4 of the others; all ten digits; seed 1.
    fn default() -> PenGenOptions {
        PenGenOptions {
            renders_train: 24,
            renders_eval: 4,
            digits: (0..10).collect(),
            seed: 1,
            resample_points: 200,
            dmp: dmp::Config::default(),
            corners: CornerOptions::default(),
            blend: BlendOptions::default(),
            jpeg: 0.0,
        }
    }
}

/// What a pen dataset's manifest says of its source.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PenInfo {
    /// Where the recordings come from.
    pub source: String,
    /// The writers of each part.
    pub writers: WriterSplit,
    /// Renders per training instance and per validation/test instance.
    pub renders: [usize; 2],
    /// Instances read per part (train, validation, test).
    pub instances: [usize; 3],
    /// The blends among the training renders (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blend: Option<BlendOptions>,
    /// The share of renders through a JPEG round trip ([`PenGenOptions::jpeg`]; absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jpeg: Option<f64>,
}

/// The source every pen dataset and model card names.
pub const SOURCE: &str = "DigiLeTs (CognitiveModeling/DigiLeTs, data/raw/complete; Fabi, Otte, Butz et al., \"Extending the Omniglot Challenge: Imitating Handwriting Styles on a New Sequential Dataset\")";

/// The digits of `recordings` that `opts` keeps, with the part of each (by [`WriterSplit::of`]).
pub fn digits_by_part<'a>(recordings: &'a [Recording], digits: &[u8]) -> (WriterSplit, Vec<(&'a PenDigit, WriterPart)>) {
    let split = WriterSplit::of(&recordings.iter().map(|r| r.writer.clone()).collect::<Vec<_>>());
    let mut out = Vec::new();
    for r in recordings {
        let part = split.part(&r.writer).unwrap_or(WriterPart::Train);
        out.extend(r.symbols.iter().filter(|d| d.label < 10 && digits.contains(&(d.label as u8))).map(|d| (d, part)));
    }
    (split, out)
}

/// A dataset of rendered crops of real digits, split by writer: each instance augmented
/// (`augment`: affine, wobble), drawn and cut as the `handwriting` kind draws its digits
/// (`handwriting::cut`: size, pen width, blur, ink, lighting, noise, the locator's crop),
/// with the writer's pieces ([`Pieces`]) as the segment targets and their joined points as
/// the path. Deterministic for a seed and the same recordings.
pub fn generate(recordings: &[Recording], opts: &PenGenOptions, progress: &(dyn Fn(u64) + Sync)) -> Result<crate::Dataset, Error> {
    use rayon::prelude::*;
    if opts.renders_train == 0 || opts.renders_eval == 0 || opts.renders_train > 1000 || opts.renders_eval > 1000 {
        return Err(Error::Options(format!("renders must be 1 to 1000 per instance, got {} and {}", opts.renders_train, opts.renders_eval)));
    }
    opts.blend.check()?;
    if !(opts.jpeg.is_finite() && (0.0..=1.0).contains(&opts.jpeg)) {
        return Err(Error::Options(format!("the share of JPEG renders must lie in [0, 1], got {}", opts.jpeg)));
    }
    let solver = dmp::Solver::new(opts.dmp.clone())?;
    let fits = dmp::GridFit::uniform(&solver, opts.resample_points)?;
    let (writers, digits) = digits_by_part(recordings, &opts.digits);
    // Render j of instance k is job i (instance order, then render order): the random stream
    // of job i draws its augmentation, ink and crop.
    let mut jobs: Vec<usize> = Vec::new();
    for (k, &(_, part)) in digits.iter().enumerate() {
        let renders = if part == WriterPart::Train { opts.renders_train } else { opts.renders_eval };
        jobs.extend(std::iter::repeat_n(k, renders));
    }
    if jobs.is_empty() {
        return Err(Error::Options("the recordings hold none of the digits asked for".into()));
    }
    // Each instance is split once, where the writer's own strokes need it; its renders keep
    // those splits through the augmentation (which moves points, not their order).
    let canonical: Vec<(Vec<DMatrix<f64>>, Vec<Vec<usize>>)> = digits
        .par_iter()
        .map(|(d, _)| {
            let strokes = patch_strokes(d);
            let c = strokes.iter().map(|s| corners(&fits, s, &opts.corners)).collect::<Result<Vec<_>, _>>()?;
            Ok((strokes, c))
        })
        .collect::<Result<_, Error>>()?;
    let partners = if opts.blend.fraction > 0.0 {
        let strokes: Vec<&[DMatrix<f64>]> = canonical.iter().map(|(s, _)| s.as_slice()).collect();
        let labels: Vec<usize> = digits.iter().map(|(d, _)| d.label).collect();
        let eligible: Vec<bool> = digits.iter().map(|(_, p)| *p == WriterPart::Train).collect();
        blend::partners(&strokes, &labels, &eligible, opts.blend.max_mean_px)
    } else {
        vec![Vec::new(); canonical.len()]
    };
    let done = std::sync::atomic::AtomicU64::new(0);
    let samples: Vec<crate::sample::Sample> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, &k)| {
            let mut rng = crate::sample::rng_for(opts.seed, 11, i as u64);
            let (strokes, corners) = &canonical[k];
            // A blend draws from its own stream, so the other draws of job i stay as they are
            // without blends.
            let mut pick = crate::sample::rng_for(opts.seed, 12, i as u64);
            let blended = match partners[k].as_slice() {
                [] => None,
                p if pick.random::<f64>() < opts.blend.fraction => {
                    let j = p[pick.random_range(0..p.len())];
                    Some(blend::blend(strokes, &canonical[j].0, opts.blend.max_weight * pick.random::<f64>()))
                }
                _ => None,
            };
            let pieces = Pieces::split(&augment(blended.as_deref().unwrap_or(strokes), &mut rng), corners);
            // The JPEG draws from its own stream too (the images of before without it).
            let mut photo = crate::sample::rng_for(opts.seed, 16, i as u64);
            let jpeg = (opts.jpeg > 0.0 && photo.random::<f64>() < opts.jpeg).then(|| photo.random_range(JPEG_QUALITY));
            let (image, grid) = crate::handwriting::cut(&pieces.joined(), jpeg, &mut rng)?;
            let (parts, starts) = pieces.unjoin(&grid);
            let path = crate::DigitPath { points: grid, corners: starts[1..].to_vec() };
            let digit = digits[k].0.label as u8;
            let drawn = crate::sample::Drawn { digit, path, image, offset: [0, 0], background: -1, sized: Vec::new(), pieces: Some(parts) };
            let s = crate::sample::targets(&solver, opts.resample_points, crate::sample::FitOn::Grid(&fits), drawn, &mut rng);
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            s
        })
        .collect::<Result<_, _>>()?;
    let split_of: Vec<u8> = jobs.iter().map(|&k| digits[k].1 as u8).collect();
    let of = |k: u8| (0..jobs.len()).filter(|&i| split_of[i] == k).collect::<Vec<usize>>();
    let splits = crate::dataset::Splits { train: of(0), validation: of(1), test: of(2) };
    let arrays = crate::generate::assemble(&samples, &split_of, &splits, PATCH, &[], opts.resample_points, opts.dmp.time_samples());
    let count = |p: WriterPart| digits.iter().filter(|(_, q)| *q == p).count();
    let pen = PenInfo {
        source: SOURCE.into(),
        writers,
        renders: [opts.renders_train, opts.renders_eval],
        instances: [count(WriterPart::Train), count(WriterPart::Validation), count(WriterPart::Test)],
        blend: (opts.blend.fraction > 0.0).then(|| opts.blend.clone()),
        jpeg: (opts.jpeg > 0.0).then_some(opts.jpeg),
    };
    let kind = crate::DatasetKind::Pen;
    let manifest = crate::Manifest {
        format: "im2path-dataset".into(),
        format_version: crate::FORMAT_VERSION,
        generator_version: crate::GENERATOR_VERSION.into(),
        kind,
        seed: opts.seed,
        digit_stream: 11,
        digits: opts.digits.clone(),
        per_digit: opts.renders_train,
        samples: samples.len(),
        counts_per_digit: crate::generate::counts_per_digit(&samples),
        image_size: PATCH,
        pixel_max: kind.pixel_max(),
        patch_size: PATCH,
        path_step_px: PATH_STEP,
        resample_points: opts.resample_points,
        temporally_scaled: false,
        dmp_config: opts.dmp.clone(),
        splits,
        backgrounds: crate::dataset::BackgroundInfo { source: crate::BackgroundKind::None, train_ids: Vec::new(), test_ids: Vec::new(), photos: Vec::new() },
        sizes: Vec::new(),
        composite: crate::Composite::Patch,
        arrays: crate::generate::describe(&arrays),
        pen: Some(pen),
    };
    Ok(crate::Dataset { manifest, arrays })
}

/// How a recorded digit is shown for measuring (`eval --pen`): the writer's own strokes, not
/// augmented, drawn with an antialiased pen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rendering {
    /// About 24 px tall, white ink on black, in a 40 px image.
    Plain40,
    /// About 28 px tall, dark ink on an unevenly lit sheet at a random place of a 200 px
    /// photo, JPEG (quality 85).
    Sheet200,
}

impl Rendering {
    /// Both, in report order.
    pub const ALL: [Rendering; 2] = [Rendering::Plain40, Rendering::Sheet200];

    /// Its name in results files.
    pub fn name(self) -> &'static str {
        match self {
            Rendering::Plain40 => "plain-40",
            Rendering::Sheet200 => "sheet-200",
        }
    }

    /// The image's side and the digit's height, px (the patch strokes' [`PATCH_HEIGHT`]
    /// scaled to it).
    pub const fn size(self) -> (usize, f64) {
        match self {
            Rendering::Plain40 => (40, 24.0),
            Rendering::Sheet200 => (200, 28.0),
        }
    }
}

/// A recorded digit drawn for measuring, and the writer's strokes in its pixels.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The image, values in [0, 1].
    pub image: locate::Gray,
    /// The writer's strokes in writing order, image pixels (x right, y down, origin at the
    /// top-left corner), every [`PATH_STEP`] × the scale px.
    pub strokes: Vec<DMatrix<f64>>,
}

/// Draws `digit` as `rendering` shows it; `seed` picks the place, pen width and lighting.
pub fn render(digit: &PenDigit, rendering: Rendering, seed: u64) -> Result<Rendered, Error> {
    let mut rng = crate::sample::rng_for(seed, 12, (digit.writer.parse::<u64>().unwrap_or(0) << 16) ^ digit.instance as u64);
    let strokes = patch_strokes(digit);
    let (side, height) = rendering.size();
    let k = height / PATCH_HEIGHT;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for s in &strokes {
        for i in 0..s.nrows() {
            for c in 0..2 {
                lo[c] = lo[c].min(s[(i, c)] * k);
                hi[c] = hi[c].max(s[(i, c)] * k);
            }
        }
    }
    // Centred within ±2 px in the small image, anywhere 8 px from the edges of the photo.
    let place = |c: usize, rng: &mut ChaCha8Rng| -> f64 {
        let (a, b) = (lo[c], hi[c]);
        match rendering {
            Rendering::Plain40 => (side as f64 - (a + b)) / 2.0 + rng.random_range(-2.0..2.0),
            Rendering::Sheet200 => 8.0 - a + rng.random::<f64>() * (side as f64 - 16.0 - (b - a)).max(0.0),
        }
    };
    let shift = [place(0, &mut rng), place(1, &mut rng)];
    let strokes: Vec<DMatrix<f64>> = strokes.iter().map(|s| s.map_with_location(|_, c, v| v * k + shift[c])).collect();
    let radius = rng.random_range(0.9..1.5) * k.sqrt();
    let all = dmp::path::points_from_rows(&strokes.iter().flat_map(|s| (0..s.nrows()).map(move |i| [s[(i, 0)], s[(i, 1)]])).collect::<Vec<_>>());
    let ink = crate::render::grayscale(&all, side, radius);
    let data: Vec<f32> = match rendering {
        Rendering::Plain40 => ink.data,
        Rendering::Sheet200 => {
            let (slope, angle) = (rng.random_range(0.1..0.3), rng.random_range(0.0..std::f64::consts::TAU));
            let lit: Vec<f32> = (0..side * side)
                .map(|i| {
                    let (x, y) = ((i % side) as f64 / side as f64 - 0.5, (i / side) as f64 / side as f64 - 0.5);
                    let light = 0.85 + slope * (x * angle.cos() + y * angle.sin());
                    (light * (1.0 - 0.85 * ink.data[i] as f64)) as f32
                })
                .collect();
            crate::render::jpeg(&lit, side, side, 85)?
        }
    };
    Ok(Rendered { image: locate::Gray { width: side, height: side, data }, strokes })
}
