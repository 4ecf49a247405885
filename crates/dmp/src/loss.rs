//! The losses of section III, in f64: the reference the network code is tested against.

use nalgebra::DMatrix;

use crate::{Error, SensitivityMatrix};

/// Parameter loss, eq 24: `½ ‖p − p*‖²` over the flat vectors (the same form serves the
/// time DMP's parameter loss).
pub fn parameter_loss(p: &[f64], target: &[f64]) -> Result<f64, Error> {
    if p.len() != target.len() {
        return Err(Error::ParameterLength { expected: target.len(), found: p.len() });
    }
    Ok(0.5 * p.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
}

/// Path loss, eq 25: `1/(2M) Σi ‖y_i − y*_i‖²` over M corresponding points (M × d each).
///
/// For a time DMP the same formula over time samples is the trajectory loss.
pub fn path_loss(path: &DMatrix<f64>, target: &DMatrix<f64>) -> Result<f64, Error> {
    if path.shape() != target.shape() {
        return Err(Error::DimensionMismatch { expected: target.nrows(), found: path.nrows() });
    }
    if target.nrows() == 0 {
        return Err(Error::EmptyPath);
    }
    Ok((path - target).norm_squared() / (2.0 * target.nrows() as f64))
}

/// Path loss (eq 25) with `y = Φ p`, and its gradient, eq 26:
/// `∂E/∂p_a = 1/M Σi (y_i − y*_i)ᵀ ∂y/∂p_a (s_i)`, the columns of Φ being the integrated
/// forward sensitivities (eqs 27–38).
pub fn path_loss_and_gradient(phi: &SensitivityMatrix, p: &[f64], target: &DMatrix<f64>) -> Result<(f64, Vec<f64>), Error> {
    let path = phi.apply(p)?;
    let loss = path_loss(&path, target)?;
    let m = target.nrows() as f64;
    let mut grad = phi.transpose_apply(&(path - target))?;
    for g in &mut grad {
        *g /= m;
    }
    Ok((loss, grad))
}
