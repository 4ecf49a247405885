//! An elastic distortion of a square image: an augmentation of the digit reader's training
//! crops (`nets::VerifierTraining::warp`, `cargo xtask reader --warp`), so that each epoch
//! sees each digit in a new shape.
//!
//! The renders of a pen dataset already vary a digit by an affine map and a faint field
//! (`pen::augment`, under a pixel), which keeps the proportions of the writer's own shape: a
//! loop as small as one writer's, a tail as long. A digit reader meets writers it never saw,
//! so its crops are also bent (as Simard, Steinkraus and Platt distort MNIST's digits), by a
//! displacement that is smooth across the image: drawn at the corners of a coarse lattice and
//! bilinear between them (a Gaussian-smoothed field per pixel, their recipe, costs a
//! convolution of the whole field for the same kind of smoothness).

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// A random smooth displacement field over a square image, and the image read through it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Warp {
    /// The largest displacement of a lattice corner in each direction, pixels (drawn uniformly
    /// in ± this).
    pub amplitude_px: f64,
    /// Cells of the lattice along each side: its corners are `side / cells` pixels apart.
    pub cells: usize,
}

impl Default for Warp {
    /// Corners about 10 px apart on a 40 px crop, each moved up to 4 px: of the warps tried on
    /// the digit reader, the one that read the tuning writers' crops best for its cost
    /// (docs/nets.md "Every digit"; the shipped reader is trained without one).
    fn default() -> Warp {
        Warp { amplitude_px: 4.0, cells: 4 }
    }
}

impl Warp {
    /// Checks the settings: a finite amplitude of at least zero, 1 to 64 cells.
    pub fn check(&self) -> Result<(), String> {
        if !(self.amplitude_px.is_finite() && self.amplitude_px >= 0.0) {
            return Err(format!("a warp's amplitude must be a finite number of pixels ≥ 0, got {}", self.amplitude_px));
        }
        if !(1..=64).contains(&self.cells) {
            return Err(format!("a warp's lattice must have 1 to 64 cells a side, got {}", self.cells));
        }
        Ok(())
    }

    /// A displacement field drawn from `rng`: per lattice corner, row after row of
    /// `cells + 1` corners, its `[dx, dy]`.
    pub fn draw(&self, rng: &mut impl Rng) -> Vec<[f64; 2]> {
        let a = self.amplitude_px;
        let corners = (self.cells + 1) * (self.cells + 1);
        (0..corners).map(|_| [a * (2.0 * rng.random::<f64>() - 1.0), a * (2.0 * rng.random::<f64>() - 1.0)]).collect()
    }

    /// `image` (`side × side`, row after row) read through a fresh field from `rng`.
    pub fn apply(&self, image: &[f32], side: usize, rng: &mut impl Rng) -> Vec<f32> {
        self.apply_field(image, side, &self.draw(rng))
    }

    /// `image` read through `field` ([`Warp::draw`]'s layout): output pixel `(x, y)` is the
    /// input's bilinear value at `(x, y)` plus the field's bilinear displacement there, with the
    /// input's edge values beyond its border. The lattice spans pixel centres 0 to `side − 1`.
    ///
    /// Panics unless `image` has `side²` values and `field` has `(cells + 1)²` corners.
    pub fn apply_field(&self, image: &[f32], side: usize, field: &[[f64; 2]]) -> Vec<f32> {
        let corners = self.cells + 1;
        assert_eq!(image.len(), side * side, "a warped image of {} values, not {side}²", image.len());
        assert_eq!(field.len(), corners * corners, "a field of {} corners, not {corners}²", field.len());
        let span = (side.max(2) - 1) as f64 / self.cells as f64;
        let mut out = Vec::with_capacity(image.len());
        for y in 0..side {
            let (cy, ty) = cell(y as f64 / span, self.cells);
            for x in 0..side {
                let (cx, tx) = cell(x as f64 / span, self.cells);
                let at = |i: usize, j: usize| field[(cy + j) * corners + cx + i];
                let mix = |k: usize| {
                    let top = at(0, 0)[k] * (1.0 - tx) + at(1, 0)[k] * tx;
                    let bottom = at(0, 1)[k] * (1.0 - tx) + at(1, 1)[k] * tx;
                    top * (1.0 - ty) + bottom * ty
                };
                out.push(bilinear(image, side, x as f64 + mix(0), y as f64 + mix(1)));
            }
        }
        out
    }
}

/// The lattice cell of a place `u` in cells (0 to `cells`) and the place within it, 0–1.
fn cell(u: f64, cells: usize) -> (usize, f64) {
    let c = (u.floor() as usize).min(cells - 1);
    (c, u - c as f64)
}

/// `image`'s bilinear value at `(x, y)`, pixel centres at the integers, edges clamped.
fn bilinear(image: &[f32], side: usize, x: f64, y: f64) -> f32 {
    let last = (side - 1) as f64;
    let (x, y) = (x.clamp(0.0, last), y.clamp(0.0, last));
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(side - 1), (y0 + 1).min(side - 1));
    let (tx, ty) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let v = |xi: usize, yi: usize| image[yi * side + xi];
    let top = v(x0, y0) * (1.0 - tx) + v(x1, y0) * tx;
    let bottom = v(x0, y1) * (1.0 - tx) + v(x1, y1) * tx;
    top * (1.0 - ty) + bottom * ty
}
