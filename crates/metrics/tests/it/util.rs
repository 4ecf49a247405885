//! Helpers shared by the integration tests.

use metrics::{DtwOptions, Points, dtw};

pub fn run(a: &[f64], b: &[f64], dim: usize, options: DtwOptions) -> metrics::Dtw {
    dtw(Points::new(a, dim).unwrap(), Points::new(b, dim).unwrap(), &options).unwrap()
}

/// Minimum over every monotone warping path, enumerated by plain recursion (exponential;
/// only for tiny inputs): the definition of DTW, with no dynamic programming.
pub fn brute_force(a: &[f64], b: &[f64], dim: usize) -> f64 {
    brute_force_banded(a, b, dim, None)
}

/// [`brute_force`] over the paths that stay in the band: written from the documented
/// definition (rows along the longer sequence, the band's radius `r` in the shorter one's
/// indices around the straight line from corner to corner: |j − i·(m−1)/(n−1)| ≤ r), not
/// from the kernel's code. Infinite where no path fits.
pub fn brute_force_banded(a: &[f64], b: &[f64], dim: usize, band: Option<usize>) -> f64 {
    let (a, b) = if b.len() > a.len() { (b, a) } else { (a, b) };
    let (n, m) = (a.len() / dim, b.len() / dim);
    let inside = |i: usize, j: usize| match band {
        None => true,
        Some(_) if n == 1 => true,
        Some(r) => (j as f64 - i as f64 * (m - 1) as f64 / (n - 1) as f64).abs() <= r as f64 + 1e-12,
    };
    let d = |i: usize, j: usize| if inside(i, j) { (0..dim).map(|k| (a[i * dim + k] - b[j * dim + k]).powi(2)).sum::<f64>().sqrt() } else { f64::INFINITY };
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
