//! Mean nearest-point distance from one point set to another: how a path and ink (or two
//! paths) agree when no point-to-point correspondence exists.

use crate::{Error, Points};

/// The mean, over the points of `from`, of the Euclidean distance to the nearest point of
/// `to`. With `from` a predicted path and `to` the ink pixel centres this is the path's
/// precision; swapped, the ink's coverage. Exact (every pair is compared: O(n·m)).
pub fn mean_nearest(from: Points<'_>, to: Points<'_>) -> Result<f64, Error> {
    if from.is_empty() {
        return Err(Error::Empty { which: "a" });
    }
    if to.is_empty() {
        return Err(Error::Empty { which: "b" });
    }
    if from.dim() != to.dim() {
        return Err(Error::DimensionMismatch { a: from.dim(), b: to.dim() });
    }
    let mut total = 0.0;
    for i in 0..from.len() {
        let p = from.point(i);
        let mut best = f64::INFINITY;
        for j in 0..to.len() {
            let d2: f64 = p.iter().zip(to.point(j)).map(|(a, b)| (a - b) * (a - b)).sum();
            best = best.min(d2);
        }
        total += best.sqrt();
    }
    Ok(total / from.len() as f64)
}
