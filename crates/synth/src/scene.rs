//! Test scenes with a known answer: one digit at a known place and size in a larger image.
//!
//! Beyond the paper, for checking a model that finds the digit itself (`nets::trace`): the
//! digit's path is drawn at `digit_scale` × the 40 px patch, at a random place of a
//! `image_size`² image, as light strokes over procedural clutter or as dark ink on a lit
//! sheet, and its path is returned in that image's pixels (x right, y down, origin at the
//! top-left corner of the top-left pixel).

use locate::Gray;
use nalgebra::DMatrix;
use rand::RngExt;

use crate::geometry::{Affine, Jitter, PATCH, digit_path};
use crate::sample::rng_for;
use crate::{Error, background, digits, render};

/// How the digit is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ink {
    /// Light strokes over procedural clutter (the paper's with-background setting, whole
    /// image cluttered, no patch).
    LightOnClutter,
    /// Dark ink on a sheet lit unevenly (0.95 to 0.7), as in a photo of paper.
    DarkOnSheet,
}

/// What [`scene`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneOptions {
    /// The digit (0–9).
    pub digit: u8,
    /// Side of the square image, px.
    pub image_size: usize,
    /// The digit's patch side over 40 px (the digit itself is about 0.7 of it).
    pub digit_scale: f64,
    /// How it is shown.
    pub ink: Ink,
    /// Seed of every random choice.
    pub seed: u64,
}

/// A drawn scene and its answer.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The image, values in [0, 1].
    pub image: Gray,
    /// The digit's path in image pixels (about 0.2 px steps × the scale).
    pub path: DMatrix<f64>,
    /// The top-left corner of the digit's (scaled) patch in the image.
    pub patch_origin: [f64; 2],
}

/// The digit's strokes alone, exactly as [`scene`] draws them for the same options (the same
/// shape, place, size and stroke width): `image` holds each pixel's stroke coverage (0–1), to
/// composite onto a background of one's own (a photo, say).
pub fn strokes(opts: &SceneOptions) -> Result<Scene, Error> {
    let (image, path, patch_origin, _) = draw(opts)?;
    Ok(Scene { image, path, patch_origin })
}

/// The strokes of [`scene`], its digit's path and patch origin, and the generator in the state
/// the background is drawn from.
fn draw(opts: &SceneOptions) -> Result<(Gray, DMatrix<f64>, [f64; 2], rand_chacha::ChaCha8Rng), Error> {
    let side = PATCH as f64 * opts.digit_scale;
    if opts.digit > 9 || !(opts.digit_scale > 0.0) || side > opts.image_size as f64 || opts.image_size > crate::MAX_IMAGE_SIDE {
        return Err(Error::Options(format!(
            "a scene needs a digit 0–9, a positive scale and a {side:.0} px patch inside an image of at most {} px; got digit {}, {}×{} px",
            crate::MAX_IMAGE_SIDE,
            opts.digit,
            opts.image_size,
            opts.image_size
        )));
    }
    let mut rng = rng_for(opts.seed, 7, opts.digit as u64);
    let layout = digits::layout(opts.digit, &mut rng);
    let affine = Affine::random(&mut rng, &Jitter::PAPER);
    let points = digit_path(&layout, &affine).points;
    let room = opts.image_size as f64 - side;
    let origin = [room * rng.random::<f64>(), room * rng.random::<f64>()];
    let path = points.map_with_location(|_, c, v| v * opts.digit_scale + origin[c]);
    let radius = (0.8 + 0.6 * rng.random::<f64>()) * opts.digit_scale.sqrt();
    let strokes = render::grayscale(&path, opts.image_size, radius);
    Ok((Gray { width: strokes.width, height: strokes.height, data: strokes.data }, path, origin, rng))
}

/// Draws one scene.
pub fn scene(opts: &SceneOptions) -> Result<Scene, Error> {
    let (strokes, path, origin, mut rng) = draw(opts)?;
    let n = opts.image_size;
    let data: Vec<f32> = match opts.ink {
        Ink::LightOnClutter => {
            let bg = background::procedural(n, &mut rng);
            bg.data.iter().zip(&strokes.data).map(|(b, a)| a + (1.0 - a) * b).collect()
        }
        Ink::DarkOnSheet => (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32, (i / n) as f32);
                let lit = 0.95 - 0.25 * (x + y) / (2 * n) as f32;
                lit * (1.0 - 0.85 * strokes.data[i])
            })
            .collect(),
    };
    Ok(Scene { image: Gray { width: n, height: n, data }, path, patch_origin: origin })
}
