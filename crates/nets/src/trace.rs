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
}

impl Traced {
    /// Input-image pixels per unit of the network's frame: the crop's side / its grid, or 1.
    pub fn scale(&self) -> f64 {
        self.crop.map_or(1.0, |c| c.side / synth::PATCH as f64)
    }
}

/// The smallest image side a crop-frame model is run on: a digit in fewer pixels has no
/// strokes left to trace.
pub const MIN_SIDE: usize = 16;

/// Traces the digit of `image` (light strokes on dark: invert dark ink first), its path
/// integrated at `points` samples.
pub fn trace(model: &Model, image: &Gray, points: usize) -> Result<Traced, Error> {
    let solver = Solver::new(model.dmp.clone())?;
    let frame = Frame::of(model.dataset_kind);
    let (input, found, crop) = match frame {
        Frame::Patch => (image.clone(), None, None),
        Frame::Crop => {
            if image.width.min(image.height) < MIN_SIDE {
                return Err(Error::InputTooSmall { arch: "a digit finder", width: image.width, height: image.height, min: MIN_SIDE });
            }
            let found = locate::find(image, &LocateOptions::default()).map_err(|e| Error::Input(e.to_string()))?;
            let crop = Crop::around(&found);
            let mut grid = crop.sample(image, synth::PATCH);
            grid.stretch(0.5, 0.99);
            // Quantized as the training images were stored (u8), so both see the same levels.
            grid.data.iter_mut().for_each(|v| *v = (*v * 255.0).round() / 255.0);
            (grid, Some(found), Some(crop))
        }
    };
    let tensor = Tensor::from_vec(input.data, (1, 1, input.height, input.width), &Device::Cpu)?;
    let params = model.predict(&tensor, 1)?;
    if params.iter().any(|v| !v.is_finite()) {
        return Err(Error::Input("the network's output is not finite (are its weights?)".into()));
    }
    let mut path = model.path(&solver, &params, points)?;
    if let Some(c) = crop {
        for i in 0..path.nrows() {
            let p = c.to_image([path[(i, 0)], path[(i, 1)]], synth::PATCH);
            (path[(i, 0)], path[(i, 1)]) = (p[0], p[1]);
        }
    }
    Ok(Traced { params, path, frame, found, crop })
}
