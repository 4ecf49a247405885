//! The training losses as batched candle ops (section III; docs/dmp.md, "The key fact").
//!
//! The path loss (eq 25) and its time-DMP twin, the trajectory loss, are `Φ·p` against
//! targets resampled on one fixed grid, with Φ computed once by `dmp`; autograd then gives
//! eq 26. The parameter loss (eq 24) acts on standardized parameters.

use candle_core::{DType, Device, Tensor};

use crate::{Error, Head};

/// Parameter loss, eq 24, averaged over the batch: `mean_b ½ Σ_a (p_ba − p*_ba)²`.
pub fn parameter_loss(p: &Tensor, target: &Tensor) -> Result<Tensor, Error> {
    let b = p.dim(0)? as f64;
    Ok(((p - target)?.sqr()?.sum_all()? * (0.5 / b))?)
}

/// Eq 25 (or the trajectory loss) for a whole batch as one matrix product.
#[derive(Clone, Debug)]
pub struct PathLoss {
    /// Φᵀ, `P × (M·d)`, f32.
    phi_t: Tensor,
    points: usize,
    dim: usize,
}

impl PathLoss {
    /// From Φ (f64, `dmp`), moved to `device` as f32.
    pub fn new(phi: &dmp::SensitivityMatrix, device: &Device) -> Result<PathLoss, Error> {
        let dense = phi.to_dense();
        let (rows, cols) = dense.shape();
        // nalgebra is column-major: its storage is Φᵀ row-major.
        let data: Vec<f32> = dense.as_slice().iter().map(|&v| v as f32).collect();
        let phi_t = Tensor::from_vec(data, (cols, rows), device)?;
        Ok(PathLoss { phi_t, points: phi.points(), dim: phi.layout().dim })
    }

    /// Grid points M.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The paths `(B, M·d)`, point-major, of raw (not standardized) parameters `(B, P)`.
    pub fn paths(&self, p_raw: &Tensor) -> Result<Tensor, Error> {
        Ok(p_raw.matmul(&self.phi_t)?)
    }

    /// `mean_b 1/(2M) Σ_i ‖y_bi − y*_bi‖²` for raw parameters `(B, P)` and targets `(B, M·d)`.
    pub fn loss(&self, p_raw: &Tensor, target: &Tensor) -> Result<Tensor, Error> {
        let b = p_raw.dim(0)? as f64;
        let r = (self.paths(p_raw)? - target)?;
        Ok((r.sqr()?.sum_all()? * (1.0 / (2.0 * self.points as f64 * b)))?)
    }

    /// Dimension d of the paths.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The loss of a segmented head ([`Head`]) for raw outputs `(B, K·P + K)`: the path loss of
    /// eq 25 of each slot weighted by `mask` (`(B, K)`: the slot's share of the path length, 0
    /// for slots the sample does not have) and averaged over the batch as for one primitive,
    /// plus the cross-entropy of the count logits against the one-hot `count` (`(B, K)`).
    /// (A continuity term on the gaps at the corners was tried and made the ten-digit test
    /// error worse: docs/nets.md, "Segmented heads".)
    pub fn segmented_loss(&self, head: Head, raw: &Tensor, paths: &Tensor, mask: &Tensor, count: &Tensor) -> Result<Tensor, Error> {
        let (b, k, p) = (raw.dim(0)?, head.segments, head.layout.len());
        let slots = raw.narrow(1, 0, k * p)?.reshape((b * k, p))?;
        let residual = (self.paths(&slots)? - paths.reshape((b * k, ()))?)?;
        let per_slot = residual.sqr()?.sum(1)?.reshape((b, k))?;
        let path = ((per_slot * mask)?.sum_all()? * (1.0 / (2.0 * self.points as f64 * b as f64)))?;
        let logits = raw.narrow(1, k * p, k)?;
        let top = logits.max_keepdim(1)?.detach();
        let log_sum = (logits.broadcast_sub(&top)?.exp()?.sum_keepdim(1)?.log()? + top)?;
        let picked = (&logits * count)?.sum_keepdim(1)?;
        let cross_entropy = ((log_sum - picked)?.sum_all()? * (1.0 / b as f64))?;
        Ok((path + cross_entropy)?)
    }
}

/// Per-parameter mean and standard deviation of the training targets; the networks output
/// standardized parameters (docs/nets.md, "Outputs, losses").
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Standardizer {
    /// Means, one per parameter.
    pub mean: Vec<f64>,
    /// Standard deviations (1 where a parameter does not vary).
    pub std: Vec<f64>,
}

impl Standardizer {
    /// Statistics of the rows `rows` of `targets` (`n × p`, flat).
    pub fn fit(targets: &[f64], p: usize, rows: &[usize]) -> Result<Standardizer, Error> {
        if rows.is_empty() {
            return Err(Error::Data("no training samples to standardize with".into()));
        }
        let n = rows.len() as f64;
        let mut mean = vec![0.0; p];
        for &r in rows {
            for a in 0..p {
                mean[a] += targets[r * p + a] / n;
            }
        }
        let mut var = vec![0.0; p];
        for &r in rows {
            for a in 0..p {
                var[a] += (targets[r * p + a] - mean[a]).powi(2) / n;
            }
        }
        let std = var.iter().map(|v| if v.sqrt() > 1e-9 { v.sqrt() } else { 1.0 }).collect();
        Ok(Standardizer { mean, std })
    }

    /// `(p − mean) / std` of rows `(B, P)`.
    pub fn standardize(&self, raw: &Tensor) -> Result<Tensor, Error> {
        let (m, s) = self.tensors(raw.device())?;
        Ok(raw.broadcast_sub(&m)?.broadcast_div(&s)?)
    }

    /// `p·std + mean` of rows `(B, P)`.
    pub fn raw(&self, standardized: &Tensor) -> Result<Tensor, Error> {
        let (m, s) = self.tensors(standardized.device())?;
        Ok(standardized.broadcast_mul(&s)?.broadcast_add(&m)?)
    }

    fn tensors(&self, device: &Device) -> Result<(Tensor, Tensor), Error> {
        let f = |v: &[f64]| Tensor::from_vec(v.iter().map(|&x| x as f32).collect::<Vec<_>>(), (1, v.len()), device);
        Ok((f(&self.mean)?.to_dtype(DType::F32)?, f(&self.std)?))
    }
}
