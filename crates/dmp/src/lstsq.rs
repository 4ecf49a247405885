//! Small dense least squares with a light ridge, used by every fit.

use nalgebra::{Cholesky, DMatrix, Dyn};

use crate::Error;

/// A factored `min ‖A X − B‖² + ridge·‖D X‖²`, where `D` scales each column of `A` to unit
/// norm; reusable for many right-hand sides `B` (the time-DMP fits share one `A`).
///
/// Columns are equilibrated first because they differ by orders of magnitude (a unit
/// start offset moves the path by 1 px, a unit weight by about 1/(αz βz)); the ridge, on
/// the equilibrated system, keeps under-determined fits (few points, N basis functions)
/// finite. Normal equations suffice: `A` has at most a few dozen columns.
#[derive(Clone, Debug)]
pub(crate) struct Prepared {
    scale: Vec<f64>,
    /// Columns of `A D`, each contiguous.
    columns: Vec<Vec<f64>>,
    chol: Cholesky<f64, Dyn>,
}

impl Prepared {
    pub fn new(a: &DMatrix<f64>, ridge: f64) -> Result<Prepared, Error> {
        let cols = a.ncols();
        let columns: Vec<Vec<f64>> = (0..cols).map(|c| a.column(c).iter().copied().collect()).collect();
        let scale: Vec<f64> = columns
            .iter()
            .map(|c| {
                let n = dot(c, c).sqrt();
                if n > 0.0 { 1.0 / n } else { 1.0 }
            })
            .collect();
        let columns: Vec<Vec<f64>> = columns.into_iter().zip(&scale).map(|(c, s)| c.into_iter().map(|v| v * s).collect()).collect();
        let mut normal = DMatrix::zeros(cols, cols);
        for i in 0..cols {
            for j in 0..=i {
                let v = dot(&columns[i], &columns[j]);
                normal[(i, j)] = v;
                normal[(j, i)] = v;
            }
            normal[(i, i)] += ridge;
        }
        let chol = normal.cholesky().ok_or(Error::Singular)?;
        Ok(Prepared { scale, columns, chol })
    }

    pub fn solve(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
        let b_cols: Vec<Vec<f64>> = (0..b.ncols()).map(|k| b.column(k).iter().copied().collect()).collect();
        let rhs = DMatrix::from_fn(self.columns.len(), b.ncols(), |i, k| dot(&self.columns[i], &b_cols[k]));
        let mut x = self.chol.solve(&rhs);
        for (c, s) in self.scale.iter().enumerate() {
            x.row_mut(c).scale_mut(*s);
        }
        if x.iter().all(|v| v.is_finite()) { Ok(x) } else { Err(Error::Singular) }
    }
}

/// One-shot [`Prepared`] solve.
pub(crate) fn ridge_solve(a: &DMatrix<f64>, b: &DMatrix<f64>, ridge: f64) -> Result<DMatrix<f64>, Error> {
    Prepared::new(a, ridge)?.solve(b)
}

/// Dot product with eight independent partial sums, which the compiler can vectorize
/// (a single running sum fixes the order of float additions and cannot be).
fn dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (xc, yc) = (x.chunks_exact(8), y.chunks_exact(8));
    let tail: f64 = xc.remainder().iter().zip(yc.remainder()).map(|(p, q)| p * q).sum();
    for (a, b) in xc.zip(yc) {
        for k in 0..8 {
            acc[k] += a[k] * b[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}
