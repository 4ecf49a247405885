//! New digits that move like people: blends of two training writers' instances of one digit
//! that were written alike (the same stroke count, start, direction and stroke order).
//!
//! A blend is a point-by-point mix of the two instances' strokes, each stroke of the partner
//! resampled by arc length to the anchor's point count. Because partners must already agree
//! stroke by stroke (their mean point distance is small, [`BlendOptions::max_mean_px`]), every
//! blend keeps a convention some writer used, while its shape lies between two writers'. The
//! 19 training writers' 950 digits alone are overfitted within 50 epochs (the default model's
//! card, `models/vimednet-pen/README.md`); the blends add shapes the network has not seen without
//! teaching it a start or a direction no writer used.

use nalgebra::DMatrix;

/// How much of a pen dataset's training renders are blends (`PenGenOptions::blend`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BlendOptions {
    /// Share of training renders drawn from a blend (0: none; each render is its instance
    /// alone). An instance with no partner is always drawn alone.
    pub fraction: f64,
    /// The partner's weight is drawn uniformly from 0 to this (≤ 1); below 0.5 the blend stays
    /// nearer the anchor instance.
    pub max_weight: f64,
    /// Two instances are partners when, stroke by stroke, resampled to equal point counts by
    /// arc length, their points lie this far apart on average or less (patch px, the digits
    /// 24 px tall, [`super::PATCH_HEIGHT`]).
    pub max_mean_px: f64,
}

impl Default for BlendOptions {
    /// No blends (the datasets of the shipped models); when on, up to half the partner and
    /// partners within 2.5 px.
    fn default() -> BlendOptions {
        BlendOptions { fraction: 0.0, max_weight: 0.5, max_mean_px: 2.5 }
    }
}

impl BlendOptions {
    /// An error for values outside their ranges.
    pub fn check(&self) -> Result<(), crate::Error> {
        let ok = |v: f64, hi: f64| v.is_finite() && (0.0..=hi).contains(&v);
        if !ok(self.fraction, 1.0) || !ok(self.max_weight, 1.0) || !(self.max_mean_px.is_finite() && self.max_mean_px > 0.0) {
            return Err(crate::Error::Options(format!(
                "blend fraction and weight must lie in [0, 1] and the partner distance be positive, got {}, {} and {}",
                self.fraction, self.max_weight, self.max_mean_px
            )));
        }
        Ok(())
    }
}

/// `stroke` resampled to `n ≥ 2` points of uniform arc length (a stroke of no length is
/// repeated).
fn resampled(stroke: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    dmp::path::resample_uniform(stroke, n).unwrap_or_else(|_| DMatrix::from_fn(n, 2, |_, c| stroke[(0, c)]))
}

/// The mean distance between `a`'s points and `b`'s, stroke by stroke, each of `b`'s strokes
/// resampled to its counterpart's point count; None where the stroke counts differ.
pub fn mean_distance(a: &[DMatrix<f64>], b: &[DMatrix<f64>]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for (sa, sb) in a.iter().zip(b) {
        let rb = resampled(sb, sa.nrows().max(2));
        for i in 0..sa.nrows() {
            sum += ((sa[(i, 0)] - rb[(i, 0)]).powi(2) + (sa[(i, 1)] - rb[(i, 1)]).powi(2)).sqrt();
        }
        count += sa.nrows();
    }
    Some(sum / count as f64)
}

/// `(1 − w) · a + w · b`, point by point, each of `b`'s strokes resampled to the point count
/// of `a`'s. The blend keeps `a`'s point counts, so indices into `a`'s strokes (its corners)
/// index the blend. `a` and `b` must have equal stroke counts.
pub fn blend(a: &[DMatrix<f64>], b: &[DMatrix<f64>], w: f64) -> Vec<DMatrix<f64>> {
    debug_assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(sa, sb)| sa * (1.0 - w) + resampled(sb, sa.nrows().max(2)) * w).collect()
}

/// For each instance, the others it may blend with: the same `label`, an `eligible` one
/// (the training writers'), and within `max_mean_px` of it ([`mean_distance`]). An instance
/// that is not eligible has none.
pub fn partners(strokes: &[&[DMatrix<f64>]], labels: &[usize], eligible: &[bool], max_mean_px: f64) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    (0..strokes.len())
        .into_par_iter()
        .map(|k| {
            if !eligible[k] {
                return Vec::new();
            }
            (0..strokes.len())
                .filter(|&j| j != k && eligible[j] && labels[j] == labels[k])
                .filter(|&j| mean_distance(strokes[k], strokes[j]).is_some_and(|d| d <= max_mean_px))
                .collect()
        })
        .collect()
}
