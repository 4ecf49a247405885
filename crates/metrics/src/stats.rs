//! Summary statistics over many path errors, and DTW over many pairs in parallel.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Dtw, DtwOptions, Error, Points, dtw};

/// Mean ± standard deviation, median, min and max of a set of values.
///
/// `std` is the population standard deviation (numpy's default, ddof = 0), as the
/// paper's tables are assumed to use.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of values.
    pub count: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// Summarizes `values`; errors if empty or if any value is not finite.
pub fn summarize(values: &[f64]) -> Result<Summary, Error> {
    if values.is_empty() {
        return Err(Error::Empty { which: "values" });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { which: "values", index, value: values[index] });
    }
    let count = values.len();
    let mean = values.iter().sum::<f64>() / count as f64;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / count as f64;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if count % 2 == 1 { sorted[count / 2] } else { 0.5 * (sorted[count / 2 - 1] + sorted[count / 2]) };
    Ok(Summary { count, mean, std: var.sqrt(), median, min: sorted[0], max: sorted[count - 1] })
}

/// Both DTW figures of docs/nets.md, "Evaluation", summarized over a set of pairs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DtwSummary {
    /// Accumulated cost / (n + m), the paper's headline number.
    pub dtw_px: Summary,
    /// Mean distance over aligned pairs.
    pub dtw_mean_aligned_px: Summary,
}

/// DTW for every (prediction, truth) pair, computed in parallel; results keep input order.
pub fn evaluate_pairs(pairs: &[(Points<'_>, Points<'_>)], options: &DtwOptions) -> Result<Vec<Dtw>, Error> {
    pairs.par_iter().map(|(a, b)| dtw(*a, *b, options)).collect()
}

/// Summarizes both DTW figures of a set of results.
pub fn summarize_dtw(results: &[Dtw]) -> Result<DtwSummary, Error> {
    let px: Vec<f64> = results.iter().map(Dtw::px).collect();
    let aligned: Vec<f64> = results.iter().map(Dtw::mean_aligned_px).collect();
    Ok(DtwSummary { dtw_px: summarize(&px)?, dtw_mean_aligned_px: summarize(&aligned)? })
}
