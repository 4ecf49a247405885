//! The one image type: a single channel of `f32`, row-major.

use crate::Error;

/// A gray image, row-major, `width × height` values (usually in [0, 1]).
#[derive(Clone, Debug, PartialEq)]
pub struct Gray {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width · height` values, row by row.
    pub data: Vec<f32>,
}

impl Gray {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: f32) -> Gray {
        Gray { width, height, data: vec![value; width * height] }
    }

    /// Wraps `data`, checking its length.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Result<Gray, Error> {
        if width == 0 || height == 0 {
            return Err(Error::BadImage(format!("{width}×{height} has no pixels")));
        }
        if data.len() != width * height {
            return Err(Error::BadImage(format!("{width}×{height} needs {} values, got {}", width * height, data.len())));
        }
        Ok(Gray { width, height, data })
    }

    /// The value at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Sets the value at column `x`, row `y`.
    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = v;
    }

    /// Whether this is dark ink on a light sheet: its median is above one half (strokes
    /// cover a small part of a digit image, so the median is the sheet's).
    pub fn is_dark_on_light(&self) -> bool {
        quantile(&self.data, 0.5) > 0.5
    }

    /// `1 − v` for every pixel.
    pub fn invert(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 1.0 - *v);
    }

    /// Maps the `lo_q` quantile to 0 and the `hi_q` quantile to 1, clamped to [0, 1]: the
    /// crop's background to black and its ink to white, whatever the lighting and contrast.
    /// An image without contrast (the two quantiles within 1e-3) becomes all zero.
    pub fn stretch(&mut self, lo_q: f64, hi_q: f64) {
        let (lo, hi) = (quantile(&self.data, lo_q), quantile(&self.data, hi_q));
        let span = hi - lo;
        for v in &mut self.data {
            *v = if span > 1e-3 { ((*v - lo) / span).clamp(0.0, 1.0) } else { 0.0 };
        }
    }
}

/// The `q` quantile of `values` (nearest rank; NaN sorts last).
pub(crate) fn quantile(values: &[f32], q: f64) -> f32 {
    let mut v = values.to_vec();
    let k = ((q.clamp(0.0, 1.0) * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
    v.select_nth_unstable_by(k, f32::total_cmp);
    v[k]
}
