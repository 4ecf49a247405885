//! Small dense least squares with a light ridge, used by every fit.

use nalgebra::DMatrix;

use crate::Error;

/// Solves `min ‖A X − B‖² + ridge·‖D X‖²` where `D` scales each column of `A` to unit norm.
///
/// Columns are equilibrated first because they differ by orders of magnitude (a unit
/// start offset moves the path by 1 px, a unit weight by about 1/(αz βz)); the ridge, on
/// the equilibrated system, keeps under-determined fits (few points, N basis functions)
/// finite. Normal equations suffice: `A` has at most a few dozen columns.
pub(crate) fn ridge_solve(a: &DMatrix<f64>, b: &DMatrix<f64>, ridge: f64) -> Result<DMatrix<f64>, Error> {
    let cols = a.ncols();
    let scale: Vec<f64> = (0..cols)
        .map(|c| {
            let n = a.column(c).norm();
            if n > 0.0 { 1.0 / n } else { 1.0 }
        })
        .collect();
    let mut scaled = a.clone();
    for (c, s) in scale.iter().enumerate() {
        scaled.column_mut(c).scale_mut(*s);
    }
    let mut normal = scaled.transpose() * &scaled;
    for c in 0..cols {
        normal[(c, c)] += ridge;
    }
    let rhs = scaled.transpose() * b;
    let chol = normal.cholesky().ok_or(Error::Singular)?;
    let mut x = chol.solve(&rhs);
    for (c, s) in scale.iter().enumerate() {
        x.row_mut(c).scale_mut(*s);
    }
    if x.iter().all(|v| v.is_finite()) { Ok(x) } else { Err(Error::Singular) }
}
