//! Helpers shared by the integration tests.

use metrics::{DtwOptions, Points, dtw};

pub fn run(a: &[f64], b: &[f64], dim: usize, options: DtwOptions) -> metrics::Dtw {
    dtw(Points::new(a, dim).unwrap(), Points::new(b, dim).unwrap(), &options).unwrap()
}

/// Minimum over every monotone warping path, enumerated by plain recursion (exponential;
/// only for tiny inputs): the definition of DTW, with no dynamic programming.
pub fn brute_force(a: &[f64], b: &[f64], dim: usize) -> f64 {
    let (n, m) = (a.len() / dim, b.len() / dim);
    let d = |i: usize, j: usize| (0..dim).map(|k| (a[i * dim + k] - b[j * dim + k]).powi(2)).sum::<f64>().sqrt();
    fn walk(i: usize, j: usize, n: usize, m: usize, d: &dyn Fn(usize, usize) -> f64) -> f64 {
        let here = d(i, j);
        if i == n - 1 && j == m - 1 {
            return here;
        }
        let mut best = f64::INFINITY;
        if i + 1 < n && j + 1 < m {
            best = best.min(walk(i + 1, j + 1, n, m, d));
        }
        if i + 1 < n {
            best = best.min(walk(i + 1, j, n, m, d));
        }
        if j + 1 < m {
            best = best.min(walk(i, j + 1, n, m, d));
        }
        here + best
    }
    walk(0, 0, n, m, &d)
}
