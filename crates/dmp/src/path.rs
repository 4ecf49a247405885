//! Point sequences: validation, duplicate removal, arc length (eqs 16–17), resampling.
//!
//! A path is an `n × d` matrix, one point per row.

use nalgebra::DMatrix;

use crate::Error;

/// Builds an `n × D` point matrix from fixed-size rows.
pub fn points_from_rows<const D: usize>(rows: &[[f64; D]]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), D, |i, l| rows[i][l])
}

/// The points of an `n × D` matrix as one flat slice, point after point (`x0, y0, x1, y1, …`):
/// the layout `metrics::Points` reads. The one adapter between the two crates.
pub fn flat_rows(points: &DMatrix<f64>) -> Vec<f64> {
    points.transpose().as_slice().to_vec()
}

/// Checks that every coordinate is finite and there is at least one point of dimension ≥ 1.
pub fn validate(points: &DMatrix<f64>) -> Result<(), Error> {
    if points.nrows() == 0 {
        return Err(Error::EmptyPath);
    }
    if points.ncols() == 0 {
        return Err(Error::ZeroDimension);
    }
    for point in 0..points.nrows() {
        for coord in 0..points.ncols() {
            let value = points[(point, coord)];
            if !value.is_finite() {
                return Err(Error::NonFinite { point, coord, value });
            }
        }
    }
    Ok(())
}

/// Validates, then drops every point equal to its predecessor (eq 18 divides by their
/// distance). Errors unless at least two distinct points remain.
pub fn dedup_consecutive(points: &DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
    validate(points)?;
    let mut keep = vec![0usize];
    for i in 1..points.nrows() {
        let last = *keep.last().expect("keep starts non-empty");
        if points.row(i) != points.row(last) {
            keep.push(i);
        }
    }
    if keep.len() < 2 {
        return Err(Error::TooFewPoints { distinct: keep.len() });
    }
    Ok(points.select_rows(keep.iter()))
}

/// Arc length L (eq 16) and normalized arc-length parameters `s_i` (eq 17) of a path with
/// distinct consecutive points; `s_0 = 0` and the last value is exactly 1.
pub fn arc_length_parameters(points: &DMatrix<f64>) -> (f64, Vec<f64>) {
    let mut cumulative = Vec::with_capacity(points.nrows());
    let mut total = 0.0;
    cumulative.push(0.0);
    for i in 1..points.nrows() {
        let d2: f64 = (0..points.ncols()).map(|l| (points[(i, l)] - points[(i - 1, l)]).powi(2)).sum();
        total += d2.sqrt();
        cumulative.push(total);
    }
    let last = cumulative.len() - 1;
    let s = cumulative.iter().enumerate().map(|(i, c)| if i == last { 1.0 } else { c / total }).collect();
    (total, s)
}

/// `m` equally spaced values on [0, 1], both ends included (`m ≥ 2`; `m = 1` gives `[0]`).
pub fn uniform_grid(m: usize) -> Vec<f64> {
    match m {
        0 => Vec::new(),
        1 => vec![0.0],
        _ => (0..m).map(|i| if i + 1 == m { 1.0 } else { i as f64 / (m - 1) as f64 }).collect(),
    }
}

/// The path resampled at `m ≥ 2` points of uniform normalized arc length, by linear
/// interpolation along the polyline; endpoints are kept exactly.
pub fn resample_uniform(points: &DMatrix<f64>, m: usize) -> Result<DMatrix<f64>, Error> {
    let clean = dedup_consecutive(points)?;
    let (_, s) = arc_length_parameters(&clean);
    Ok(interpolate_at(&clean, &s, &uniform_grid(m.max(2))))
}

/// Linear interpolation of a polyline with parameters `s` (non-decreasing) at `targets`.
pub fn interpolate_at(points: &DMatrix<f64>, s: &[f64], targets: &[f64]) -> DMatrix<f64> {
    let d = points.ncols();
    let mut out = DMatrix::zeros(targets.len(), d);
    let mut seg = 0;
    for (i, &t) in targets.iter().enumerate() {
        while seg + 2 < s.len() && s[seg + 1] < t {
            seg += 1;
        }
        let (a, b) = (s[seg], s[seg + 1]);
        let frac = if b > a { ((t - a) / (b - a)).clamp(0.0, 1.0) } else { 0.0 };
        for l in 0..d {
            out[(i, l)] = points[(seg, l)] + frac * (points[(seg + 1, l)] - points[(seg, l)]);
        }
    }
    out
}

/// The path resampled at equal arc-length steps of about `step`: the step is adjusted
/// so that a whole number of steps spans the path and both endpoints are kept.
pub fn resample_step(points: &DMatrix<f64>, step: f64) -> Result<DMatrix<f64>, Error> {
    let clean = dedup_consecutive(points)?;
    let (length, s) = arc_length_parameters(&clean);
    let segments = ((length / step).round() as usize).max(1);
    Ok(interpolate_at(&clean, &s, &uniform_grid(segments + 1)))
}
