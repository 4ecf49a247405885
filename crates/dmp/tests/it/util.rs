//! Shared helpers: seeded random parameters and DTW between point matrices.

use dmp::{AlDmp, Config, Solver, TimeDmp};
use nalgebra::DMatrix;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn solver() -> Solver {
    Solver::new(Config::default()).unwrap()
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Parameters of the magnitudes fitted digits have (positions tens of px, L up to ~150,
/// weights up to a few thousand).
pub fn random_aldmp(rng: &mut impl Rng, dim: usize) -> AlDmp {
    let n = Config::default().n_basis;
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let layout_len = 3 * dim + n * dim;
    let v: Vec<f64> = (0..layout_len)
        .map(|i| match i {
            i if i < dim => u(0.0, 40.0),
            i if i < 2 * dim => u(-100.0, 100.0),
            i if i < 3 * dim => u(0.0, 40.0),
            _ => u(-3000.0, 3000.0),
        })
        .collect();
    AlDmp::from_vec(&v, dim, n).unwrap()
}

pub fn random_time_dmp(rng: &mut impl Rng, dim: usize) -> TimeDmp {
    let n = Config::default().n_basis;
    let v: Vec<f64> = (0..2 * dim + n * dim).map(|i| if i < 2 * dim { 40.0 * rng.random::<f64>() } else { 6000.0 * (rng.random::<f64>() - 0.5) }).collect();
    TimeDmp::from_vec(&v, dim, n).unwrap()
}

/// `dtw_px` (cost / (n + m)) between two point matrices.
pub fn dtw_px(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let flat = dmp::path::flat_rows;
    let (fa, fb) = (flat(a), flat(b));
    metrics::dtw(metrics::Points::new(&fa, a.ncols()).unwrap(), metrics::Points::new(&fb, b.ncols()).unwrap(), &Default::default()).unwrap().px()
}

pub fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max()
}
