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

/// Candidates of the locator traced per image.
pub const CANDIDATES: usize = 4;
/// How much better (in [`Traced::agreement`]) a later candidate must agree to replace an
/// earlier one.
pub const SWITCH_MARGIN: f64 = 0.3;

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

/// Traces the digit of `image` (light strokes on dark: invert dark ink first), its path
/// integrated at `points` samples.
pub fn trace(model: &Model, image: &Gray, points: usize) -> Result<Traced, Error> {
    let solver = Solver::new(model.dmp.clone())?;
    let frame = Frame::of(model.dataset_kind);
    let (params, mut path, found, crop, agreement) = match frame {
        Frame::Patch => {
            let tensor = Tensor::from_vec(image.data.clone(), (1, 1, image.height, image.width), &Device::Cpu)?;
            let params = model.predict(&tensor, 1)?;
            let path = model.path(&solver, &params, points)?;
            (params, path, None, None, None)
        }
        Frame::Crop => {
            if image.width.min(image.height) < MIN_SIDE {
                return Err(Error::InputTooSmall { arch: "a digit finder", width: image.width, height: image.height, min: MIN_SIDE });
            }
            // Where clutter competes with the digit, the locator's first guess can be a
            // clutter edge: each of its best few candidates is traced, and the one whose path
            // agrees best with its own crop's ink wins.
            let mut candidates = locate::find_all(image, &LocateOptions::default(), CANDIDATES).map_err(|e| Error::Input(e.to_string()))?;
            // A small digit in a large image (on a sheet inside a busy photo, say) stands out
            // better against a smaller background box: a few candidates found that way too.
            let fine = LocateOptions { background_radius: Some((image.width.min(image.height) / 16).max(8)), ..LocateOptions::default() };
            if let Ok(more) = locate::find_all(image, &fine, CANDIDATES / 2) {
                candidates.extend(more.into_iter().filter(|f| !candidates.iter().any(|c| c.bbox == f.bbox)).collect::<Vec<_>>());
            }
            let crops: Vec<Crop> = candidates.iter().map(Crop::around).collect();
            let grids: Vec<Gray> = crops.iter().map(|c| cut(image, c)).collect();
            let n = synth::PATCH;
            let stacked: Vec<f32> = grids.iter().flat_map(|g| g.data.iter().copied()).collect();
            let tensor = Tensor::from_vec(stacked, (grids.len(), 1, n, n), &Device::Cpu)?;
            let all = model.predict(&tensor, grids.len())?;
            let p = all.len() / grids.len();
            let mut best: Option<(f64, usize, DMatrix<f64>)> = None;
            for (i, grid) in grids.iter().enumerate() {
                let path = model.path(&solver, &all[i * p..(i + 1) * p], points)?;
                let a = agreement(grid, &path);
                // The locator's own ranking stands unless a later candidate agrees clearly
                // better (by `SWITCH_MARGIN`).
                if best.as_ref().is_none_or(|(b, _, _)| a > *b + SWITCH_MARGIN) {
                    best = Some((a, i, path));
                }
            }
            let (a, i, path) = best.expect("find_all returns at least one candidate");
            (all[i * p..(i + 1) * p].to_vec(), path, Some(candidates[i].clone()), Some(crops[i]), Some(a))
        }
    };
    if params.iter().any(|v| !v.is_finite()) {
        return Err(Error::Input("the network's output is not finite (are its weights?)".into()));
    }
    if let Some(c) = crop {
        for i in 0..path.nrows() {
            let p = c.to_image([path[(i, 0)], path[(i, 1)]], synth::PATCH);
            (path[(i, 0)], path[(i, 1)]) = (p[0], p[1]);
        }
    }
    Ok(Traced { params, path, frame, found, crop, agreement })
}
