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
        if kind == synth::DatasetKind::Handwriting { Frame::Crop } else { Frame::Patch }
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
    /// Whether the image was read inverted (as dark ink on light paper).
    pub inverted: bool,
}

impl Traced {
    /// Whether the path agrees so poorly with the image that the digit was probably not
    /// found (crop-frame models only; [`LOW_AGREEMENT`]).
    pub fn doubtful(&self) -> bool {
        self.agreement.is_some_and(|a| a < LOW_AGREEMENT)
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
        let p = head.layout.len();
        let mut out = self.params.clone();
        for slot in 0..head.segments {
            let mapped = head.layout.similar(&self.params[slot * p..(slot + 1) * p], self.scale(), &c.origin)?;
            out[slot * p..(slot + 1) * p].copy_from_slice(&mapped);
        }
        Ok(out)
    }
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
    /// agree clearly better, by [`SWITCH_MARGIN`]); a patch-frame model takes that judgement.
    #[default]
    Auto,
    /// Light strokes on a darker background: read as it is.
    LightStrokes,
    /// Dark ink on lighter paper: inverted first.
    DarkInk,
}

/// How [`trace`] reads an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TraceOptions {
    /// Samples of the returned path.
    pub points: usize,
    /// Which way round the image is.
    pub polarity: Polarity,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions { points: 400, polarity: Polarity::Auto }
    }
}

/// The crop's grid as the network reads it (`Crop::grid`), quantized as the training images
/// were stored (u8), so both see the same levels.
fn cut(image: &Gray, crop: &Crop) -> Gray {
    let mut grid = crop.grid(image, synth::PATCH);
    grid.data.iter_mut().for_each(|v| *v = (*v * 255.0).round() / 255.0);
    grid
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
    let guess_dark = || locate::dark_ink(image, &LocateOptions::default());
    let mut traced = match Frame::of(model.dataset_kind) {
        Frame::Patch => {
            let inverted = match opts.polarity {
                Polarity::Auto => guess_dark(),
                p => p == Polarity::DarkInk,
            };
            let view = if inverted { inverted_copy(image) } else { image.clone() };
            let tensor = Tensor::from_vec(view.data, (1, 1, image.height, image.width), &Device::Cpu)?;
            let params = model.predict(&tensor, 1)?;
            let path = model.path(&solver, &params, opts.points)?;
            Traced { params, path, frame: Frame::Patch, found: None, crop: None, agreement: None, inverted }
        }
        Frame::Crop => {
            if image.width.min(image.height) < MIN_SIDE {
                return Err(Error::InputTooSmall { arch: "a digit finder", width: image.width, height: image.height, min: MIN_SIDE });
            }
            let ways = match opts.polarity {
                Polarity::Auto => {
                    let dark = guess_dark();
                    vec![dark, !dark]
                }
                p => vec![p == Polarity::DarkInk],
            };
            trace_crops(model, &solver, image, &ways, opts.points)?
        }
    };
    if traced.params.iter().any(|v| !v.is_finite()) {
        return Err(Error::Input("the network's output is not finite (are its weights?)".into()));
    }
    if let Some(c) = traced.crop {
        let path = &mut traced.path;
        for i in 0..path.nrows() {
            let p = c.to_image([path[(i, 0)], path[(i, 1)]], synth::PATCH);
            (path[(i, 0)], path[(i, 1)]) = (p[0], p[1]);
        }
    }
    Ok(traced)
}

fn inverted_copy(image: &Gray) -> Gray {
    let mut view = image.clone();
    view.invert();
    view
}

/// One place the digit may be: a locator candidate in one polarity of the image.
struct Candidate {
    found: Found,
    crop: Crop,
    inverted: bool,
    grid: Gray,
}

/// The locator's candidates in `image` read as light strokes (inverted first when `inverted`):
/// its best few, and a few more found against a smaller background box, where a small digit
/// in a large image (on a sheet inside a busy photo, say) stands out better.
fn candidates(image: &Gray, inverted: bool) -> Result<Vec<Candidate>, locate::Error> {
    let view = if inverted { inverted_copy(image) } else { image.clone() };
    let coarse = LocateOptions::default();
    let fine = LocateOptions { background_radius: Some((image.width.min(image.height) / 16).max(8)), ..LocateOptions::default() };
    let mut found: Vec<Found> = locate::find_all(&view, &coarse, CANDIDATES)?;
    for f in locate::find_all(&view, &fine, CANDIDATES / 2).unwrap_or_default() {
        if !found.iter().any(|c| c.bbox == f.bbox) {
            found.push(f);
        }
    }
    let candidate = |found: Found| {
        let crop = Crop::around(&found);
        let grid = cut(&view, &crop);
        Candidate { found, crop, inverted, grid }
    };
    Ok(found.into_iter().map(candidate).collect())
}

/// Traces every candidate of every polarity in `ways` (in one batch) and keeps the one whose
/// path agrees best with its own crop's ink; the first way's locator ranking stands unless a
/// later candidate agrees clearly better (by [`SWITCH_MARGIN`]). The path stays on the grid.
fn trace_crops(model: &Model, solver: &Solver, image: &Gray, ways: &[bool], points: usize) -> Result<Traced, Error> {
    // A way in which nothing stands out is skipped; when none is left, the first way's
    // reason is the answer (a blank image).
    let mut all: Vec<Candidate> = Vec::new();
    let mut first_error = None;
    for &inverted in ways {
        match candidates(image, inverted) {
            Ok(found) => all.extend(found),
            Err(e) => first_error = first_error.or(Some(e)),
        }
    }
    if let (true, Some(e)) = (all.is_empty(), first_error) {
        return Err(e.into());
    }
    let n = synth::PATCH;
    let stacked: Vec<f32> = all.iter().flat_map(|c| c.grid.data.iter().copied()).collect();
    let outputs = model.predict(&Tensor::from_vec(stacked, (all.len(), 1, n, n), &Device::Cpu)?, all.len())?;
    let p = outputs.len() / all.len();
    let mut best: Option<(f64, usize, DMatrix<f64>)> = None;
    for (i, c) in all.iter().enumerate() {
        let path = model.path(solver, &outputs[i * p..(i + 1) * p], points)?;
        let a = agreement(&c.grid, &path);
        if best.as_ref().is_none_or(|(b, _, _)| a > *b + SWITCH_MARGIN) {
            best = Some((a, i, path));
        }
    }
    let (a, i, path) = best.expect("at least one candidate");
    let c = &all[i];
    let params = outputs[i * p..(i + 1) * p].to_vec();
    Ok(Traced { params, path, frame: Frame::Crop, found: Some(c.found.clone()), crop: Some(c.crop), agreement: Some(a), inverted: c.inverted })
}
