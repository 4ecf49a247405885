//! From one image to a path in that image's pixels: find the digit, cut its crop, run the
//! network, map the path back.
//!
//! Two kinds of model, told apart by what they were trained on ([`Frame::of`]):
//! - a model trained on `handwriting` crops ([`Frame::Crop`]) is run on the square that
//!   `locate` cuts around the digit, exactly as its training images were cut, so the digit
//!   may be any size at any place; its path comes back in input-image pixels;
//! - every other model (the paper's) reads the whole image and predicts in the 40×40 patch's
//!   coordinates ([`Frame::Patch`]); where the patch is in a larger image is not known.

use candle_core::{Device, Tensor};
use dmp::Solver;
use locate::{Crop, Found, Gray, LocateOptions};
use nalgebra::DMatrix;

use crate::refine::{SnapOptions, snap_params};
use crate::{Error, Model};

/// The frame a model's paths are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// The crop `locate` cuts, mapped back to input-image pixels.
    Crop,
    /// The 40×40 digit patch (the paper's frame).
    Patch,
}

impl Frame {
    /// The frame of a model trained on `kind`.
    pub fn of(kind: synth::DatasetKind) -> Frame {
        if kind.crop_frame() { Frame::Crop } else { Frame::Patch }
    }
}

/// What [`trace`] found.
#[derive(Clone, Debug)]
pub struct Traced {
    /// Raw parameters in the network's frame (the crop's grid, or the patch).
    pub params: Vec<f64>,
    /// The path at `points` samples, in input-image pixels ([`Frame::Crop`]) or patch pixels.
    pub path: DMatrix<f64>,
    /// The frame of `path`.
    pub frame: Frame,
    /// Where the digit was found ([`Frame::Crop`] only).
    pub found: Option<Found>,
    /// The square the network read ([`Frame::Crop`] only).
    pub crop: Option<Crop>,
    /// How well the path and its crop's ink agree, 0–1 ([`Frame::Crop`] only): the mean crop
    /// value along the path times the share of the crop's ink (≥ 0.5) within 1.5 grid pixels
    /// of it. Under [`LOW_AGREEMENT`] the digit was probably not found.
    pub agreement: Option<f64>,
    /// Which way round the image was read.
    pub ink: Ink,
    /// The verifier's logit for the kept crop (above 0: it is taken for a digit), when the
    /// model has a verifier ([`crate::Verifier`]; [`Frame::Crop`] only).
    pub digit_logit: Option<f64>,
    /// Whether `params` and `path` were snapped onto the ink ([`TraceOptions::snap`]; crop-frame
    /// AL-DMP models only); otherwise they are the network's own output.
    pub snapped: bool,
}

impl Traced {
    /// Whether the digit was probably not found (crop-frame models only): the verifier took
    /// no candidate for a digit, or, for a model without one, the path agrees poorly with the
    /// image ([`LOW_AGREEMENT`]).
    pub fn doubtful(&self) -> bool {
        match self.digit_logit {
            Some(z) => z < 0.0,
            None => self.agreement.is_some_and(|a| a < LOW_AGREEMENT),
        }
    }

    /// Input-image pixels per unit of the network's frame: the crop's side / its grid, or 1.
    pub fn scale(&self) -> f64 {
        self.crop.map_or(1.0, |c| c.side / synth::PATCH as f64)
    }

    /// The output in the frame of [`Traced::path`]: for a crop-frame model each primitive of
    /// `params` mapped from the crop's grid into input-image pixels ([`dmp::Layout::similar`],
    /// exact; a segmented head's count logits as they are), so that integrating them gives
    /// `path`; otherwise `params` as they are.
    pub fn path_params(&self, head: crate::Head) -> Result<Vec<f64>, Error> {
        let Some(c) = self.crop else { return Ok(self.params.clone()) };
        if self.params.len() != head.outputs() {
            return Err(Error::Input(format!("{} output values, the head has {}", self.params.len(), head.outputs())));
        }
        similar(head, &self.params, self.scale(), &c.origin)
    }
}

/// A head's output with each primitive mapped by `x ↦ offset + scale · x` ([`dmp::Layout::similar`],
/// exact; a segmented head's count logits as they are).
fn similar(head: crate::Head, params: &[f64], scale: f64, offset: &[f64]) -> Result<Vec<f64>, Error> {
    let p = head.layout.len();
    let mut out = params.to_vec();
    for slot in 0..head.segments {
        let mapped = head.layout.similar(&params[slot * p..(slot + 1) * p], scale, offset)?;
        out[slot * p..(slot + 1) * p].copy_from_slice(&mapped);
    }
    Ok(out)
}

/// Below this [`Traced::agreement`] the digit was probably missed: on the real-handwriting
/// check (`cargo xtask eval --real`), 152 of the 248 images under it had missed their digit,
/// 17 of the 752 above it.
pub const LOW_AGREEMENT: f64 = 0.2;

/// Candidates of the locator traced per image and polarity.
pub const CANDIDATES: usize = 4;
/// How much better (in [`Traced::agreement`]) a later candidate must agree to replace an
/// earlier one.
pub const SWITCH_MARGIN: f64 = 0.3;

/// Largest image [`trace`] reads, in pixels (2048 × 2048): a paper-frame VIMEDNet's
/// activations there take about 1.6 GB. `predict` downscales larger photos to it; the Python
/// package refuses them.
pub const MAX_PIXELS: usize = 2048 * 2048;

/// Which way round an image's gray values are: the networks read light strokes on dark.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Polarity {
    /// Decided per image: for a crop-frame model both ways are traced and the path that
    /// agrees better with its ink wins, [`locate::dark_ink`]'s judgement first (a switch must
    /// agree clearly better, by `SWITCH_MARGIN`); a patch-frame model takes that judgement.
    #[default]
    Auto,
    /// Light strokes on a darker background: read as it is.
    LightStrokes,
    /// Dark ink on lighter paper: inverted first.
    DarkInk,
}

/// Which way round an image's ink was read (what [`Polarity::Auto`] decided, or what was
/// asked); spelled as the two fixed [`Polarity`] choices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ink {
    /// Light strokes on a darker background: read as it is.
    LightStrokes,
    /// Dark ink on lighter paper: inverted before reading.
    DarkInk,
}

impl Ink {
    /// [`Ink::DarkInk`] where the image was inverted.
    pub fn of(inverted: bool) -> Ink {
        if inverted { Ink::DarkInk } else { Ink::LightStrokes }
    }

    /// Whether the image is inverted before reading.
    pub fn inverted(self) -> bool {
        self == Ink::DarkInk
    }
}

/// How [`trace`] reads an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceOptions {
    /// Samples of the returned path.
    pub points: usize,
    /// Which way round the image is.
    pub polarity: Polarity,
    /// Crop-frame AL-DMP models: snap the network's path onto the crop's ink and fit the
    /// primitives again ([`crate::snap_params`]; the default); `None` keeps the network's
    /// output as it is.
    pub snap: Option<SnapOptions>,
    /// Crop-frame models: whether a kept path that agrees poorly with its crop's ink is read
    /// again with the crop seen smaller, then closer ([`Reframe`]).
    pub reframe: Reframe,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions { points: 400, polarity: Polarity::Auto, snap: Some(SnapOptions::default()), reframe: Reframe::default() }
    }
}

/// Whether a crop-frame model's kept candidate is read again, seen smaller, where its path
/// agrees poorly with its crop's ink: its 40 px grid resampled over a square 1.2, 1.4 and 1.6
/// times its side (then 0.85 where it is still poor), the readings mapped back exactly, one
/// kept where it agrees with the ink clearly better (docs/nets.md, "Reading a poor trace
/// again, smaller").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reframe {
    /// As [`Reframe::for_kind`] decides for the model's training data: the default.
    #[default]
    ByModel,
    /// Where the path's [`Traced::agreement`] is under `REFRAME_BELOW` (0.35).
    WherePoor,
    /// Never: the candidate's reading as it is.
    Never,
}

impl Reframe {
    /// [`Reframe::ByModel`] for a model trained on `kind`: a model trained on real pen strokes
    /// ([`synth::DatasetKind::Pen`]) reads a poor trace again (on the tuning parts: real MNIST
    /// lost 28 → 20 of 1,500 images, the tuning writers' DTW 0.266 / 0.297 → 0.262 / 0.291 px);
    /// the generated kinds' models do not (on the tuning scenes of `eval --scenes` it cost
    /// `models/vimednet-aldmp` 0.03–0.04 px of DTW on light-on-clutter 40 px digits at 60 and
    /// 80 px). Other variants are returned as they are.
    pub fn for_kind(self, kind: synth::DatasetKind) -> Reframe {
        match (self, kind) {
            (Reframe::ByModel, synth::DatasetKind::Pen) => Reframe::WherePoor,
            (Reframe::ByModel, _) => Reframe::Never,
            (other, _) => other,
        }
    }
}

/// The crop's grid as the network reads it (`Crop::grid`), quantized as the training images
/// were stored (u8), so both see the same levels.
pub(crate) fn cut(image: &Gray, crop: &Crop) -> Gray {
    cut_over(image, crop, image.median())
}

/// [`cut`] with the image's median given (computed once for many crops of one image).
pub(crate) fn cut_over(image: &Gray, crop: &Crop, outside: f32) -> Gray {
    let mut grid = crop.grid_over(image, synth::PATCH, outside);
    quantize(&mut grid);
    grid
}

/// Rounds to the u8 levels training images are stored in.
fn quantize(grid: &mut Gray) {
    grid.data.iter_mut().for_each(|v| *v = (*v * 255.0).round() / 255.0);
}

/// See [`Traced::agreement`].
fn agreement(grid: &Gray, path: &DMatrix<f64>) -> f64 {
    let n = grid.width;
    let at = |x: f64, y: f64| if x < 0.0 || y < 0.0 || x >= n as f64 || y >= n as f64 { 0.0 } else { grid.get(x as usize, y as usize) as f64 };
    let on = (0..path.nrows()).map(|i| at(path[(i, 0)], path[(i, 1)])).sum::<f64>() / path.nrows().max(1) as f64;
    let ink: Vec<[f64; 2]> = (0..n * n).filter(|&i| grid.data[i] >= 0.5).map(|i| [(i % n) as f64 + 0.5, (i / n) as f64 + 0.5]).collect();
    let near = |q: &[f64; 2]| (0..path.nrows()).any(|i| (path[(i, 0)] - q[0]).powi(2) + (path[(i, 1)] - q[1]).powi(2) <= 2.25);
    let covered = if ink.is_empty() { 0.0 } else { ink.iter().filter(|q| near(q)).count() as f64 / ink.len() as f64 };
    on * covered
}

/// The smallest image side a crop-frame model is run on: a digit in fewer pixels has no
/// strokes left to trace.
pub const MIN_SIDE: usize = 16;

/// Traces the digit of `image`, its path integrated at `opts.points` samples.
pub fn trace(model: &Model, image: &Gray, opts: &TraceOptions) -> Result<Traced, Error> {
    if image.width * image.height > MAX_PIXELS {
        return Err(Error::Input(format!("{}×{} is over the {MAX_PIXELS}-pixel limit (2048×2048); downscale it", image.width, image.height)));
    }
    let solver = Solver::new(model.dmp.clone())?;
    let traced = match Frame::of(model.dataset_kind) {
        Frame::Patch => {
            let inverted = match opts.polarity {
                Polarity::Auto => locate::dark_ink(image, &LocateOptions::default()),
                p => p == Polarity::DarkInk,
            };
            let view = if inverted { inverted_copy(image) } else { image.clone() };
            let tensor = Tensor::from_vec(view.data, (1, 1, image.height, image.width), &Device::Cpu)?;
            let params = model.predict(&tensor, 1)?;
            let path = model.path(&solver, &params, opts.points)?;
            Traced { params, path, frame: Frame::Patch, found: None, crop: None, agreement: None, ink: Ink::of(inverted), digit_logit: None, snapped: false }
        }
        Frame::Crop => {
            if image.width.min(image.height) < MIN_SIDE {
                return Err(Error::InputTooSmall { arch: "a digit finder", width: image.width, height: image.height, min: MIN_SIDE });
            }
            let scored = best_candidate(model, &solver, image, opts)?;
            return finish(model, &solver, image, scored, opts);
        }
    };
    if traced.params.iter().any(|v| !v.is_finite()) {
        return Err(Error::Input("the network's output is not finite (are its weights?)".into()));
    }
    Ok(traced)
}

/// A crop-frame model's kept candidate as its result: snapped onto the ink where `opts` says,
/// the path mapped from the crop's grid into input-image pixels.
pub(crate) fn finish(model: &Model, solver: &Solver, image: &Gray, scored: Scored, opts: &TraceOptions) -> Result<Traced, Error> {
    let Scored { candidate: c, mut params, mut path, agreement, logit } = match opts.reframe.for_kind(model.dataset_kind) {
        Reframe::WherePoor => reframed(model, solver, scored, opts.points)?,
        _ => scored,
    };
    let head = model.train.net.output();
    let snap = opts.snap.filter(|_| head.layout.kind == dmp::Kind::ArcLength).map(|s| SnapOptions { ends: s.ends.for_kind(model.dataset_kind), ..s });
    if let Some(snap) = &snap {
        params = snap_params(head, solver, &ink_grid(image, &c), synth::PATCH, &params, opts.points, snap)?;
        path = model.path(solver, &params, opts.points)?;
    }
    if params.iter().any(|v| !v.is_finite()) {
        return Err(Error::Input("the network's output is not finite (are its weights?)".into()));
    }
    for i in 0..path.nrows() {
        let p = c.crop.to_image([path[(i, 0)], path[(i, 1)]], synth::PATCH);
        (path[(i, 0)], path[(i, 1)]) = (p[0], p[1]);
    }
    Ok(Traced {
        params,
        path,
        frame: Frame::Crop,
        found: Some(c.found),
        crop: Some(c.crop),
        agreement: Some(agreement),
        ink: Ink::of(c.inverted),
        digit_logit: logit,
        snapped: snap.is_some(),
    })
}

/// Below this [`Traced::agreement`] the kept candidate's crop is also read zoomed
/// ([`reframed`]).
const REFRAME_BELOW: f64 = 0.35;
/// The zooms [`reframed`] reads a crop at first: the crop's side times each.
const REFRAME_ZOOMS: [f64; 3] = [1.2, 1.4, 1.6];
/// The zoom [`reframed`] reads a crop at where none of [`REFRAME_ZOOMS`] brought its
/// agreement up to [`REFRAME_BELOW`]: the crop seen larger, its rim cut off.
const REFRAME_CLOSER: f64 = 0.85;
/// How much better a zoomed reading must agree with the crop's ink to stand.
const REFRAME_MARGIN: f64 = 0.05;

/// `scored`, or where its path agrees poorly with its crop's ink (under [`REFRAME_BELOW`]),
/// the network's reading of the same crop seen smaller ([`REFRAME_ZOOMS`]: the grid
/// resampled over [`zoom_window`], the ground beyond it 0), mapped back onto the crop's grid,
/// where that agrees with the crop's ink better by [`REFRAME_MARGIN`]; where the best so far
/// still agrees under [`REFRAME_BELOW`], also seen larger ([`REFRAME_CLOSER`]). A network
/// traces part of an unusually shaped digit (a 4 with a long open arm, a thick slanted 0) as
/// a knot; seen with more ground around it, or closer, the same ink is often traced whole.
/// Chosen on the tuning parts (docs/nets.md, "Reading a poor trace again, smaller").
fn reframed(model: &Model, solver: &Solver, scored: Scored, points: usize) -> Result<Scored, Error> {
    if scored.agreement >= REFRAME_BELOW {
        return Ok(scored);
    }
    let mut best = scored;
    for zooms in [&REFRAME_ZOOMS[..], &[REFRAME_CLOSER]] {
        if best.agreement >= REFRAME_BELOW {
            break;
        }
        for (params, path) in zoomed(model, solver, &best.candidate, zooms, points)? {
            let agreement = agreement(&best.candidate.grid, &path);
            if agreement > best.agreement + REFRAME_MARGIN {
                best = Scored { params, path, agreement, ..best };
            }
        }
    }
    Ok(best)
}

/// The network's output and path for candidate `c`'s grid seen at each of `zooms`
/// ([`zoom_window`]), mapped back onto `c`'s grid. The readings go through the networks in one
/// batch; the verifier is not asked (the crop it judged is the same), so the kept
/// candidate's logit stands.
fn zoomed(model: &Model, solver: &Solver, c: &Candidate, zooms: &[f64], points: usize) -> Result<Vec<(Vec<f64>, DMatrix<f64>)>, Error> {
    let variants: Vec<Candidate> = zooms
        .iter()
        .map(|&z| {
            let mut grid = zoom_window(z).sample_over(&c.grid, synth::PATCH, 0.0);
            quantize(&mut grid);
            Candidate { grid, ..c.clone() }
        })
        .collect();
    let batch = stacked(&variants)?;
    let head = model.train.net.output();
    read(model, solver, variants, &batch, points)?
        .into_iter()
        .zip(zooms)
        .map(|(t, &z)| {
            // The zoomed grid's point u lies at origin + z·u of the crop's grid (the window's
            // `to_image`), and the mapped parameters' path is the zoomed path mapped
            // ([`similar`] is exact).
            let window = zoom_window(z);
            let mut path = t.path;
            for mut row in path.row_iter_mut() {
                [row[0], row[1]] = window.to_image([row[0], row[1]], synth::PATCH);
            }
            Ok((similar(head, &t.params, z, &window.origin)?, path))
        })
        .collect()
}

/// The square of a crop's grid that [`reframed`] reads at zoom `z`: the grid's side times `z`,
/// about the grid's centre (beyond the grid where `z > 1`).
fn zoom_window(z: f64) -> Crop {
    let n = synth::PATCH as f64;
    Crop { origin: [n / 2.0 * (1.0 - z); 2], side: n * z }
}

/// The finest side [`ink_grid`] samples a crop at.
const INK_GRID_MAX: usize = 160;

/// The candidate's square of `image` as its ink, for [`snap_params`]: like the network's grid
/// (inverted when the candidate was, stretched the same way) but sampled at about one cell per
/// input pixel (40 to [`INK_GRID_MAX`] cells), so a large digit's strokes keep their detail.
fn ink_grid(image: &Gray, c: &Candidate) -> Gray {
    let side = (c.crop.side.round() as usize).clamp(synth::PATCH, INK_GRID_MAX);
    let mut grid = c.crop.sample(image, side);
    if c.inverted {
        grid.invert();
    }
    grid.stretch(0.5, 0.99);
    grid
}

pub(crate) fn inverted_copy(image: &Gray) -> Gray {
    let mut view = image.clone();
    view.invert();
    view
}

/// One place the digit may be: a locator candidate in one polarity of the image, and the crop
/// a crop-frame model reads there.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// What the locator found.
    pub found: Found,
    /// The square cut around it.
    pub crop: Crop,
    /// Whether it was found in the inverted image (dark ink read as light strokes).
    pub inverted: bool,
    /// The crop on the network's grid (`synth::PATCH`²), as the network reads it.
    pub grid: Gray,
}

/// Every place [`trace`] considers for the digit of `image`, in its order of preference: for
/// each way round that `polarity` allows ([`Polarity::Auto`]: both, [`locate::dark_ink`]'s
/// guess first) the locator's best few candidates, and a few more found against a smaller
/// background box, where a small digit in a large image (on a sheet inside a busy photo, say)
/// stands out better. A way in which nothing stands out is skipped; when none is left, the
/// first way's reason is the error (a blank image).
pub fn candidates(image: &Gray, polarity: Polarity) -> Result<Vec<Candidate>, Error> {
    candidates_in(image, &ways(image, polarity))
}

/// [`candidates`] for the ways round `ways` (whether to invert, in order).
fn candidates_in(image: &Gray, ways: &[bool]) -> Result<Vec<Candidate>, Error> {
    let mut all: Vec<Candidate> = Vec::new();
    let mut first_error = None;
    for &inverted in ways {
        match candidates_one_way(image, inverted) {
            Ok(found) => all.extend(found),
            Err(e) => first_error = first_error.or(Some(e)),
        }
    }
    match (all.is_empty(), first_error) {
        (true, Some(e)) => Err(e.into()),
        _ => Ok(all),
    }
}

/// The ways round `polarity` allows, in order: whether to invert.
pub(crate) fn ways(image: &Gray, polarity: Polarity) -> Vec<bool> {
    match polarity {
        Polarity::Auto => {
            let dark = locate::dark_ink(image, &LocateOptions::default());
            vec![dark, !dark]
        }
        p => vec![p == Polarity::DarkInk],
    }
}

fn candidates_one_way(image: &Gray, inverted: bool) -> Result<Vec<Candidate>, locate::Error> {
    let view = if inverted { inverted_copy(image) } else { image.clone() };
    let coarse = LocateOptions::default();
    let fine = LocateOptions { background_radius: Some((image.width.min(image.height) / 16).max(8)), ..LocateOptions::default() };
    let mut found: Vec<Found> = locate::find_all(&view, &coarse, CANDIDATES)?;
    for f in locate::find_all(&view, &fine, CANDIDATES / 2).unwrap_or_default() {
        if !found.iter().any(|c| c.bbox == f.bbox) {
            found.push(f);
        }
    }
    let outside = view.median();
    let candidate = |found: Found| {
        let crop = Crop::around(&found);
        let grid = cut_over(&view, &crop, outside);
        Candidate { found, crop, inverted, grid }
    };
    Ok(found.into_iter().map(candidate).collect())
}

/// A candidate traced: the network's output for its crop, the path on the crop's grid, how
/// well the two agree ([`Traced::agreement`]) and the verifier's logit (with a verifier).
#[derive(Clone, Debug)]
pub struct Scored {
    /// The place.
    pub candidate: Candidate,
    /// Raw parameters in the crop's grid.
    pub params: Vec<f64>,
    /// The path on the crop's grid.
    pub path: DMatrix<f64>,
    /// See [`Traced::agreement`].
    pub agreement: f64,
    /// The verifier's logit for the crop (above 0: a digit), when the model has a verifier.
    pub logit: Option<f64>,
}

/// The candidate [`trace`] keeps: the [`choose`]n one of [`score_candidates`] or, when that one
/// agrees under [`LOW_AGREEMENT`] with the ink (the digit was probably missed: in a small image
/// the locator's box often holds the digit's patch and the background beside it), the best of
/// the window search over the same place ([`window_candidates`] `near` it: only windows that
/// overlap it by [`SAME_PLACE`] are read), if that agrees better by [`SWITCH_MARGIN`]. (The
/// whole image was searched before and its best three windows then filtered by place: 270–390
/// ms of a 200 px photo of an 8, and the mean over the bench's 200 px photos went from 43–46 to
/// 25–28 ms; the tuning parts of `eval --real`, `eval --pen` and `eval --scenes`, and Table
/// II's pipeline, read the same or better so.)
fn best_candidate(model: &Model, solver: &Solver, image: &Gray, opts: &TraceOptions) -> Result<Scored, Error> {
    let ways = ways(image, opts.polarity);
    let (searched, mut scored) = score_candidates_in(model, solver, image, &ways, opts)?;
    let kept = scored.swap_remove(choose_scored(&scored));
    let Some(v) = model.verifier.as_ref().filter(|_| !searched && kept.agreement < LOW_AGREEMENT) else {
        return Ok(kept);
    };
    // A window elsewhere is not a better framing of what was found: a model of all ten digits
    // agrees low on some digits it traces well (4s), and a window on clutter may agree more.
    // Only the way round the kept one was read: the other way over the same place frames
    // the ground between its strokes.
    let mut windows = window_candidates(image, kept.candidate.inverted, v, Some(&kept.candidate.crop))?;
    // (Refined, a window may have moved off it.)
    windows.retain(|w| w.crop.iou(&kept.candidate.crop) >= SAME_PLACE);
    if windows.is_empty() {
        return Ok(kept);
    }
    let mut scored = score(model, solver, windows, opts.points)?;
    let window = scored.swap_remove(choose_scored(&scored));
    Ok(if window.agreement > kept.agreement + SWITCH_MARGIN { window } else { kept })
}

/// Least IoU of a window with the kept candidate's crop for [`best_candidate`] to take it
/// instead (a 35 px window inside a 55 px crop: 0.4).
const SAME_PLACE: f64 = 0.25;

/// [`choose`] over scored candidates.
fn choose_scored(scored: &[Scored]) -> usize {
    let logits: Option<Vec<f64>> = scored.iter().map(|s| s.logit).collect();
    let agreements: Vec<f64> = scored.iter().map(|s| s.agreement).collect();
    choose(&agreements, logits.as_deref())
}

/// Traces every candidate of `image` ([`candidates`]) in one batch, a crop-frame model's way.
pub fn score_candidates(model: &Model, solver: &Solver, image: &Gray, opts: &TraceOptions) -> Result<Vec<Scored>, Error> {
    Ok(score_candidates_in(model, solver, image, &ways(image, opts.polarity), opts)?.1)
}

/// [`score_candidates`] for the ways round `ways` ([`ways`]), and whether the window search
/// ran (the verifier accepted none of the locator's candidates).
fn score_candidates_in(model: &Model, solver: &Solver, image: &Gray, ways: &[bool], opts: &TraceOptions) -> Result<(bool, Vec<Scored>), Error> {
    let mut scored = score(model, solver, candidates_in(image, ways)?, opts.points)?;
    let mut searched = false;
    if let Some(v) = &model.verifier
        && !scored.iter().any(|s| s.logit.is_some_and(|z| z >= 0.0))
    {
        searched = true;
        let windows = windows_each_way(image, ways, v, None)?;
        if !windows.is_empty() {
            scored.extend(score(model, solver, windows, opts.points)?);
        }
    }
    Ok((searched, scored))
}

/// The network's output, its path, the agreement and the verifier's logit for each of `all`.
pub(crate) fn score(model: &Model, solver: &Solver, all: Vec<Candidate>, points: usize) -> Result<Vec<Scored>, Error> {
    let batch = stacked(&all)?;
    let logits = match &model.verifier {
        Some(v) => Some(v.logits(&batch)?),
        None => None,
    };
    let mut scored = read(model, solver, all, &batch, points)?;
    for (i, s) in scored.iter_mut().enumerate() {
        s.logit = logits.as_ref().map(|z| z[i]);
    }
    Ok(scored)
}

/// `all`'s crop grids as one `(n, 1, PATCH, PATCH)` batch.
fn stacked(all: &[Candidate]) -> Result<Tensor, Error> {
    let n = synth::PATCH;
    let data: Vec<f32> = all.iter().flat_map(|c| c.grid.data.iter().copied()).collect();
    Ok(Tensor::from_vec(data, (all.len(), 1, n, n), &Device::Cpu)?)
}

/// [`score`] without the verifier: each of `all` (stacked in `batch`) with the network's
/// output, its path and the agreement, its logit `None`.
fn read(model: &Model, solver: &Solver, all: Vec<Candidate>, batch: &Tensor, points: usize) -> Result<Vec<Scored>, Error> {
    // An ensemble checked against the ink keeps each network's own outputs beside their join.
    let margin = match model.combine {
        crate::Combine::BestOnInk { margin } if !model.members.is_empty() => Some(margin),
        _ => None,
    };
    let each = if margin.is_some() { Some(model.predict_each(batch, all.len())?) } else { None };
    let outputs = match &each {
        Some(e) => model.join_each(e)?,
        None => model.predict(batch, all.len())?,
    };
    let p = outputs.len() / all.len();
    let mut scored = Vec::with_capacity(all.len());
    for (i, candidate) in all.into_iter().enumerate() {
        let params = outputs[i * p..(i + 1) * p].to_vec();
        let own: Vec<&[f64]> = each.iter().flatten().map(|o| &o[i * p..(i + 1) * p]).collect();
        let (params, path, agreement) = on_ink(&candidate.grid, params, &own, margin.unwrap_or(0.0), |q| model.path(solver, q, points))?;
        scored.push(Scored { candidate, params, path, agreement, logit: None });
    }
    Ok(scored)
}

/// The output a candidate's crop `grid` is traced with, its path and [`agreement`]: `joined`
/// (an ensemble's mean), or the one of the networks' own outputs `own` whose path agrees with
/// the ink best, where that beats the mean's by more than `margin` ([`crate::Combine::BestOnInk`];
/// with no `own`, `joined`). `path_of` rolls an output out.
fn on_ink(
    grid: &Gray,
    joined: Vec<f64>,
    own: &[&[f64]],
    margin: f64,
    path_of: impl Fn(&[f64]) -> Result<DMatrix<f64>, Error>,
) -> Result<(Vec<f64>, DMatrix<f64>, f64), Error> {
    let path = path_of(&joined)?;
    let agrees = agreement(grid, &path);
    let mut best = (joined, path, agrees);
    for &o in own {
        let y = path_of(o)?;
        let a = agreement(grid, &y);
        if a > agrees + margin && a > best.2 {
            best = (o.to_vec(), y, a);
        }
    }
    Ok(best)
}

/// Smallest window of the search: a 24 px digit's crop.
const MIN_WINDOW: f64 = 24.0 / locate::DIGIT_FILL;
/// Each window size of the search is this much larger than the last.
const WINDOW_STEP: f64 = 1.25;
/// Windows are this far apart, in their own sides.
const WINDOW_STRIDE: f64 = 0.25;
/// Most windows of one size read by the search (a 512 px image has about 3,200 of the
/// smallest; larger images get them further apart).
const WINDOWS_PER_SIZE: usize = 4000;
/// Windows kept from the search per way round.
const WINDOWS_KEPT: usize = 3;
/// A window is kept only if it overlaps every better kept one less than this (IoU). Not
/// lower: the verifier often likes a window around one loop of an 8 more than the whole 8's,
/// which holds it (IoU about 0.5), and [`choose`] needs the whole one to pick it by agreement.
const WINDOW_OVERLAP: f64 = 0.6;

/// When the verifier takes none of the locator's candidates for a digit (one touching clutter
/// merges with it into one box, and no candidate frames the digit alone): every square window
/// of `image` (inverted first when `inverted`) from [`MIN_WINDOW`] up to the image's side,
/// [`WINDOW_STRIDE`] of its side apart (or further, [`WINDOWS_PER_SIZE`]), read by the verifier
/// on an image pyramid ([`window_grids`]), and the best few it accepts that do not overlap a
/// better one, cut again exactly as candidates are. With `near`, only the windows that overlap
/// it by at least [`SAME_PLACE`] (IoU) are read.
fn window_candidates(image: &Gray, inverted: bool, verifier: &crate::Verifier, near: Option<&Crop>) -> Result<Vec<Candidate>, Error> {
    let view = if inverted { inverted_copy(image) } else { image.clone() };
    let outside = view.median();
    let (mut crops, mut levels) = (Vec::new(), Vec::new());
    let mut side = MIN_WINDOW;
    while side <= image.width.min(image.height) as f64 {
        let (c, g) = window_grids(&view, side, near, outside);
        crops.extend(c);
        levels.push(g);
        side *= WINDOW_STEP;
    }
    let logits = batched_logits(verifier, &levels)?;
    let mut order: Vec<usize> = (0..crops.len()).filter(|&i| logits[i] >= 0.0).collect();
    order.sort_by(|&a, &b| logits[b].total_cmp(&logits[a]));
    let mut kept: Vec<Crop> = Vec::new();
    for i in order {
        if kept.len() == WINDOWS_KEPT {
            break;
        }
        if kept.iter().all(|k| k.iou(&crops[i]) < WINDOW_OVERLAP) {
            kept.push(crops[i]);
        }
    }
    Ok(kept
        .into_iter()
        .map(|crop| refine_window_over(&view, crop, verifier, outside))
        .collect::<Result<Vec<_>, Error>>()?
        .into_iter()
        .map(|crop| window_candidate(&view, crop, inverted, outside))
        .collect())
}

/// The verifier's logit of every grid (`PATCH²` values each) of `levels`, in order, in batches of
/// [`WINDOW_BATCH`] grids that run on across the levels. Each batch is copied once from the
/// levels: the grids were first joined into one vector, which grew by doubling to tens of MB
/// for a 512 px photo, and the kernel's clearing of its fresh pages and the copies were a
/// third of `predict` on a photo without a digit (`perf`, `data/photos/moon.png`). The
/// batches are the same as then, so the logits are the same bits.
fn batched_logits(verifier: &crate::Verifier, levels: &[Vec<f32>]) -> Result<Vec<f64>, Error> {
    let n = synth::PATCH;
    let per = n * n;
    let mut logits = Vec::with_capacity(levels.iter().map(|g| g.len() / per).sum());
    let mut batch = Vec::with_capacity(WINDOW_BATCH * per);
    let run = |batch: Vec<f32>, logits: &mut Vec<f64>| -> Result<(), Error> {
        let rows = batch.len() / per;
        logits.extend(verifier.logits(&Tensor::from_vec(batch, (rows, 1, n, n), &Device::Cpu)?)?);
        Ok(())
    };
    for grid in levels.iter().flat_map(|g| g.chunks_exact(per)) {
        batch.extend_from_slice(grid);
        if batch.len() == WINDOW_BATCH * per {
            run(std::mem::replace(&mut batch, Vec::with_capacity(WINDOW_BATCH * per)), &mut logits)?;
        }
    }
    if !batch.is_empty() {
        run(batch, &mut logits)?;
    }
    Ok(logits)
}

/// Window grids per verifier batch in [`window_candidates`].
const WINDOW_BATCH: usize = 512;

/// The windows of one `side` of the search over `view` (the image the right way round), each
/// with its grid as the verifier reads it (stretched and quantized like a candidate's): the
/// image resampled so that a window is the grid (one level of a pyramid), the windows a
/// quarter of the grid apart (or further, [`WINDOWS_PER_SIZE`]). With `near`, only windows
/// that overlap it by [`SAME_PLACE`], and the level only over the region they cover
/// ([`Crop::sample_part`], the same samples to the last bit): most of a photo is far from
/// the crop (a 200 px photo's levels are up to 330 px square).
pub(crate) fn window_grids(view: &Gray, side: f64, near: Option<&Crop>, outside: f32) -> (Vec<Crop>, Vec<f32>) {
    let n = synth::PATCH;
    // Two squares overlap by IoU at most (smaller / larger)²: outside √SAME_PLACE to its
    // inverse times the crop's side, no window of this size is near it.
    let r = SAME_PLACE.sqrt();
    if near.is_some_and(|k| !(r * k.side..=k.side / r).contains(&side)) {
        return (Vec::new(), Vec::new());
    }
    let longest = view.width.max(view.height) as f64;
    let f = n as f64 / side;
    let whole = Crop { origin: [0.0, 0.0], side: longest };
    let level_side = (longest * f).round() as usize;
    let (w, h) = (((view.width as f64 * f) as usize).min(level_side), ((view.height as f64 * f) as usize).min(level_side));
    // At most WINDOWS_PER_SIZE windows of a size: in a large photo they spread out.
    let spread = (((w.saturating_sub(n) * h.saturating_sub(n)) as f64 / WINDOWS_PER_SIZE as f64).sqrt()).ceil() as usize;
    let stride = ((n as f64 * WINDOW_STRIDE) as usize).max(spread).max(1);
    let crop_at = |x: usize, y: usize| Crop { origin: [x as f64 / f, y as f64 / f], side };
    let places: Vec<[usize; 2]> = (0..=h.saturating_sub(n))
        .step_by(stride)
        .flat_map(|y| (0..=w.saturating_sub(n)).step_by(stride).map(move |x| [x, y]))
        .filter(|&[x, y]| near.is_none_or(|k| crop_at(x, y).iou(k) >= SAME_PLACE))
        .collect();
    if places.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let lo = places.iter().fold([usize::MAX; 2], |a, p| [a[0].min(p[0]), a[1].min(p[1])]);
    let hi = places.iter().fold([0; 2], |a, p| [a[0].max(p[0]), a[1].max(p[1])]);
    let level = whole.sample_part(view, level_side, lo, (hi[0] - lo[0]).max(hi[1] - lo[1]) + n, outside);
    let mut grids = Vec::with_capacity(places.len() * n * n);
    for &[x, y] in &places {
        let mut grid = Gray::new(n, n, 0.0);
        let (x, y) = (x - lo[0], y - lo[1]);
        for gy in 0..n {
            grid.data[gy * n..(gy + 1) * n].copy_from_slice(&level.data[(y + gy) * level.width + x..(y + gy) * level.width + x + n]);
        }
        grid.stretch(0.5, 0.99);
        quantize(&mut grid);
        grids.extend_from_slice(&grid.data);
    }
    (places.iter().map(|&[x, y]| crop_at(x, y)).collect(), grids)
}

/// [`window_candidates`] for each of `ways` (whether to invert, in order), one after another.
fn windows_each_way(image: &Gray, ways: &[bool], verifier: &crate::Verifier, near: Option<&Crop>) -> Result<Vec<Candidate>, Error> {
    let mut all = Vec::new();
    for &inverted in ways {
        all.extend(window_candidates(image, inverted, verifier, near)?);
    }
    Ok(all)
}

/// The windows the single-digit search keeps (`window_candidates`, each way round `polarity`
/// allows) when the verifier accepts none of the locator's candidates, read with `verifier`:
/// for training a verifier on the crops it will see (the windows it wrongly accepts on a
/// photo's texture are where that search goes wrong).
pub fn search_windows(image: &Gray, polarity: Polarity, verifier: &crate::Verifier) -> Result<Vec<Candidate>, Error> {
    windows_each_way(image, &ways(image, polarity), verifier, None)
}

/// A window of `view` as a candidate: its box is the window's middle [`locate::DIGIT_FILL`],
/// where a framed digit lies, not an ink box (`pieces` 0).
fn window_candidate(view: &Gray, crop: Crop, inverted: bool, outside: f32) -> Candidate {
    let half = crop.side * locate::DIGIT_FILL / 2.0;
    let c = [crop.origin[0] + crop.side / 2.0, crop.origin[1] + crop.side / 2.0];
    let found = Found { bbox: [c[0] - half, c[1] - half, c[0] + half, c[1] + half], ink_pixels: 0, pieces: 0 };
    Candidate { grid: cut_over(view, &crop, outside), found, crop, inverted }
}

/// Rounds of [`refine_window`]; each halves the step of the last.
const REFINE_ROUNDS: usize = 3;

/// A window of the search moved to where the verifier takes it most for a digit (`view` is
/// the image the right way round, light ink on dark): the search's
/// grid is a quarter of a window apart and 1.25× apart in size, so a digit is often off-centre
/// in its best window, and a crop with part of its surroundings (a sheet's edge) traces badly.
/// Each round tries the window shifted by ±`step` of its side in x and y and scaled by
/// (1 ± `step`), 27 windows in one batch, and keeps the best; the step starts at 1/8 and halves.
pub fn refine_window(view: &Gray, crop: Crop, verifier: &crate::Verifier) -> Result<Crop, Error> {
    refine_window_over(view, crop, verifier, view.median())
}

/// [`refine_window`] with the value of parts outside `view` given (`view.median()`, computed
/// once by a caller refining many windows of one image: a sort of the whole image each time
/// was a tenth of a refine).
fn refine_window_over(view: &Gray, mut crop: Crop, verifier: &crate::Verifier, outside: f32) -> Result<Crop, Error> {
    let n = synth::PATCH;
    let mut step = 0.125;
    for _ in 0..REFINE_ROUNDS {
        let mut tried = Vec::with_capacity(27);
        for scale in [1.0, 1.0 - step, 1.0 + step] {
            for dy in [0.0, -step, step] {
                for dx in [0.0, -step, step] {
                    let side = crop.side * scale;
                    let c = [crop.origin[0] + crop.side * (0.5 + dx), crop.origin[1] + crop.side * (0.5 + dy)];
                    tried.push(Crop { origin: [c[0] - side / 2.0, c[1] - side / 2.0], side });
                }
            }
        }
        let grids: Vec<f32> = tried.iter().flat_map(|c| cut_over(view, c, outside).data).collect();
        let logits = verifier.logits(&Tensor::from_vec(grids, (tried.len(), 1, n, n), &Device::Cpu)?)?;
        // The unmoved window comes first, so a tie keeps it.
        let best = (0..tried.len()).fold(0, |b, i| if logits[i] > logits[b] { i } else { b });
        crop = tried[best];
        step /= 2.0;
    }
    Ok(crop)
}

/// Which candidate [`trace`] keeps, from each one's agreement and, with a verifier, its logit
/// (in the order of [`candidates`]). The candidates are considered in the locator's order or,
/// with a verifier, from the most digit-like down, only those it accepts (logit ≥ 0) when it
/// accepts any: the first is kept unless a later one agrees better by `SWITCH_MARGIN` (the
/// same digit is often framed by more than one candidate, and the agreement picks the framing
/// the network traces best).
pub fn choose(agreements: &[f64], logits: Option<&[f64]>) -> usize {
    let mut order: Vec<usize> = (0..agreements.len()).collect();
    if let Some(z) = logits {
        order.sort_by(|&a, &b| z[b].total_cmp(&z[a]));
        if z.iter().any(|&z| z >= 0.0) {
            order.retain(|&i| z[i] >= 0.0);
        }
    }
    let mut best: Option<(f64, usize)> = None;
    for i in order {
        if best.is_none_or(|(b, _)| agreements[i] > b + SWITCH_MARGIN) {
            best = Some((agreements[i], i));
        }
    }
    best.map_or(0, |(_, i)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`on_ink`]: on a grid holding one bar of ink, a network whose own path runs along the
    /// bar replaces the mean, whose path runs beside it, when its gain beats the margin; one
    /// that agrees worse never does, and a margin larger than the gain keeps the mean.
    #[test]
    fn an_ensembles_mean_gives_way_to_a_network_that_follows_the_ink_better() {
        let mut grid = Gray::new(40, 40, 0.0);
        (8..32).for_each(|x| (19..22).for_each(|y| grid.set(x, y, 1.0)));
        let line = |y: f64| vec![8.0, y, 32.0, y];
        let path_of = |q: &[f64]| Ok(DMatrix::from_fn(50, 2, |i, j| if j == 0 { q[0] + (q[2] - q[0]) * i as f64 / 49.0 } else { q[1] }));
        let (on, off, beside) = (line(20.5), line(30.0), line(21.5));
        let a = |q: &[f64]| agreement(&grid, &path_of(q).unwrap());
        assert!(a(&on) > a(&beside) + 0.3 && a(&off) < a(&beside), "the bar itself agrees best, far off worst");
        let (params, path, agrees) = on_ink(&grid, beside.clone(), &[&off, &on], 0.02, path_of).unwrap();
        assert_eq!(params, on);
        assert_eq!(path, path_of(&on).unwrap());
        assert_eq!(agrees, a(&on));
        assert_eq!(on_ink(&grid, beside.clone(), &[&off], 0.0, path_of).unwrap().0, beside, "a worse network never stands");
        assert_eq!(on_ink(&grid, beside.clone(), &[&on], a(&on) - a(&beside) + 0.01, path_of).unwrap().0, beside, "the margin");
        assert_eq!(on_ink(&grid, beside.clone(), &[], 0.0, path_of).unwrap().0, beside, "one network");
    }

    /// [`zoom_window`] against a brute-force centroid: a blob of ink at `p` on a crop's grid
    /// lies, on the grid [`reframed`] reads at zoom `z`, at the `q` with origin + z·q = p (the
    /// map [`reframed`] hands [`similar`]), for every zoom and a blob near the grid's edge too
    /// (where the zoom keeps it whole: [`REFRAME_CLOSER`] cuts the grid's rim off). A half-pixel
    /// slip or a zoom taken the wrong way round moves q by ≥ 0.3 cells.
    #[test]
    fn a_zoomed_grid_holds_the_crops_ink_where_the_zoom_maps_it() {
        let n = synth::PATCH;
        for p in [[13.3, 24.6], [4.2, 35.1], [8.1, 31.7], [20.0, 20.0]] {
            let mut grid = Gray::new(n, n, 0.0);
            for (i, v) in grid.data.iter_mut().enumerate() {
                let (x, y) = ((i % n) as f64 + 0.5 - p[0], (i / n) as f64 + 0.5 - p[1]);
                *v = (-(x * x + y * y) / (2.0 * 1.5 * 1.5)).exp() as f32;
            }
            for z in REFRAME_ZOOMS.into_iter().chain([REFRAME_CLOSER]) {
                let w = zoom_window(z);
                // The blob's 3σ within the window, or it is cut.
                if p.iter().any(|&c| c - 4.5 < w.origin[0] || c + 4.5 > w.origin[0] + w.side) {
                    assert!(z < 1.0, "every zoom out keeps the whole grid");
                    continue;
                }
                let zoomed = w.sample_over(&grid, n, 0.0);
                let (mut m, mut q) = (0.0, [0.0; 2]);
                for (i, &v) in zoomed.data.iter().enumerate() {
                    m += v as f64;
                    q[0] += v as f64 * ((i % n) as f64 + 0.5);
                    q[1] += v as f64 * ((i / n) as f64 + 0.5);
                }
                let back = [w.origin[0] + z * q[0] / m, w.origin[1] + z * q[1] / m];
                assert!((back[0] - p[0]).hypot(back[1] - p[1]) < 0.05, "zoom {z}: the blob at {p:?} maps back to {back:?}");
            }
        }
    }

    /// A textured 150 × 110 image (not square, so the pyramid's levels run past its short side).
    fn textured() -> Gray {
        let mut img = Gray::new(150, 110, 0.0);
        for (i, v) in img.data.iter_mut().enumerate() {
            let (x, y) = ((i % 150) as f32, (i / 150) as f32);
            *v = 0.5 + 0.3 * (x * 0.21).sin() * (y * 0.13).cos() + 0.1 * ((i as u32).wrapping_mul(2_654_435_761) % 100) as f32 / 100.0;
        }
        img
    }

    #[test]
    fn the_windows_near_a_crop_are_the_whole_searchs_windows_that_overlap_it_with_the_same_grids() {
        let img = textured();
        let (n, outside) = (synth::PATCH, img.median());
        let near = Crop { origin: [60.0, 30.0], side: 45.0 };
        let mut side = MIN_WINDOW;
        let mut read = 0;
        while side <= 110.0 {
            let (all, all_grids) = window_grids(&img, side, None, outside);
            let (some, some_grids) = window_grids(&img, side, Some(&near), outside);
            // Brute force: every window of the whole search that overlaps the crop enough.
            let expected: Vec<usize> = (0..all.len()).filter(|&i| all[i].iou(&near) >= SAME_PLACE).collect();
            assert_eq!(some.len(), expected.len(), "side {side}");
            for (j, &i) in expected.iter().enumerate() {
                assert_eq!(some[j], all[i]);
                assert!(some_grids[j * n * n..(j + 1) * n * n].iter().zip(&all_grids[i * n * n..(i + 1) * n * n]).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
            read += some.len();
            side *= WINDOW_STEP;
        }
        assert!(read > 10, "only {read} windows near the crop");
    }
}
