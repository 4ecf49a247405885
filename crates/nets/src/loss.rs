//! The training losses as batched candle ops (section III; docs/dmp.md, "The key fact").
//!
//! The path loss (eq 25) and its time-DMP twin, the trajectory loss, are `Φ·p` against
//! targets resampled on one fixed grid, with Φ computed once by `dmp`; autograd then gives
//! eq 26. The parameter loss (eq 24) acts on standardized parameters.

use candle_core::{DType, Device, Tensor};

use crate::matmul::{Mat, Output, Threads, matmul};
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
    /// The same values on the host, row-major, for [`PathLoss::gradient`].
    phi_t_host: Vec<f32>,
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
        let phi_t = Tensor::from_slice(&data, (cols, rows), device)?;
        Ok(PathLoss { phi_t, phi_t_host: data, points: phi.points(), dim: phi.layout().dim })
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

    /// [`PathLoss::loss`] and its gradient on host slices, for `rows` primitives `p_raw:
    /// (rows, P)` against `target: (rows, M·d)`, each row's squared error weighted by
    /// `weights[row]` (1 for every row: the plain loss) and the sum divided by `2·M·batch`:
    /// returns the loss and writes `∂L/∂p_raw` into `grad` (`(rows, P)`). With `batch` = `rows`
    /// and unit weights this is eq 25 averaged over the batch; a segmented head passes its
    /// slots as rows and their length shares as weights.
    pub fn gradient(&self, p_raw: &[f32], target: &[f32], weights: Option<&[f32]>, batch: usize, grad: &mut [f32]) -> Result<f64, Error> {
        let (p, md) = (self.phi_t.dim(0)?, self.phi_t.dim(1)?);
        let rows = p_raw.len() / p.max(1);
        if p_raw.len() != rows * p || target.len() != rows * md || grad.len() != rows * p || weights.is_some_and(|w| w.len() != rows) {
            return Err(Error::Data(format!(
                "path loss: {} parameters, {} targets and {} gradients for rows of {p} and {md}",
                p_raw.len(),
                target.len(),
                grad.len()
            )));
        }
        let mut residual = vec![0f32; rows * md];
        matmul(
            &mut residual,
            Mat::row_major(rows, md),
            p_raw,
            Mat::row_major(rows, p),
            &self.phi_t_host,
            Mat::row_major(p, md),
            Output::Replace,
            Threads::One,
        )?;
        let scale = 1.0 / (2.0 * self.points as f64 * batch as f64);
        let mut total = 0.0;
        for (row, (r, t)) in residual.chunks_exact_mut(md).zip(target.chunks_exact(md)).enumerate() {
            let w = weights.map_or(1.0, |w| w[row]);
            let mut sum = 0.0f64;
            for (r, t) in r.iter_mut().zip(t) {
                *r -= t;
                sum += (*r as f64) * (*r as f64);
                // ∂L/∂r = 2·w·r·scale, kept in place for the product below.
                *r *= (2.0 * w as f64 * scale) as f32;
            }
            total += w as f64 * sum;
        }
        matmul(grad, Mat::row_major(rows, p), &residual, Mat::row_major(rows, md), &self.phi_t_host, Mat::row_major(p, md).t(), Output::Replace, Threads::One)?;
        Ok(total * scale)
    }

    /// [`PathLoss::segmented_loss`] and its gradient on host slices for a batch of `b` raw
    /// outputs `raw: (b, K·P + K)`, slot paths `paths: (b, K·M·d)`, length shares `mask: (b,
    /// K)` and one-hot counts `count: (b, K)`: returns the loss, writes `∂L/∂raw` into `grad`.
    pub fn segmented_gradient(&self, head: Head, raw: &[f32], paths: &[f32], mask: &[f32], count: &[f32], grad: &mut [f32]) -> Result<f64, Error> {
        let (k, p) = (head.segments, head.layout.len());
        let width = k * p + k;
        let b = raw.len() / width.max(1);
        if raw.len() != b * width || grad.len() != raw.len() || mask.len() != b * k || count.len() != b * k {
            return Err(Error::Data(format!("segmented loss: {} outputs for rows of {width}", raw.len())));
        }
        let mut slots = vec![0f32; b * k * p];
        for (dst, src) in slots.chunks_exact_mut(k * p).zip(raw.chunks_exact(width)) {
            dst.copy_from_slice(&src[..k * p]);
        }
        let mut slot_grad = vec![0f32; b * k * p];
        let path = self.gradient(&slots, paths, Some(mask), b, &mut slot_grad)?;
        let mut cross_entropy = 0.0;
        for ((g, r), (sg, c)) in grad.chunks_exact_mut(width).zip(raw.chunks_exact(width)).zip(slot_grad.chunks_exact(k * p).zip(count.chunks_exact(k))) {
            g[..k * p].copy_from_slice(sg);
            let logits = &r[k * p..];
            let top = logits.iter().fold(f32::NEG_INFINITY, |a, &v| a.max(v));
            let sum: f64 = logits.iter().map(|&l| ((l - top) as f64).exp()).sum();
            let log_sum = sum.ln() + top as f64;
            let picked: f64 = logits.iter().zip(c).map(|(&l, &c)| l as f64 * c as f64).sum();
            cross_entropy += (log_sum - picked) / b as f64;
            for ((g, &l), &c) in g[k * p..].iter_mut().zip(logits).zip(c) {
                // ∂/∂l (log Σ e^l − Σ l·c) = softmax(l) − c, averaged over the batch.
                *g = ((((l - top) as f64).exp() / sum - c as f64) / b as f64) as f32;
            }
        }
        Ok(path + cross_entropy)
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

    /// [`Standardizer::raw`] on host rows: `out = p·std + mean` for `standardized: (B, P)`.
    pub fn raw_rows(&self, standardized: &[f32], out: &mut [f32]) {
        let p = self.mean.len();
        for (o, s) in out.chunks_exact_mut(p).zip(standardized.chunks_exact(p)) {
            for ((o, &s), (&m, &d)) in o.iter_mut().zip(s).zip(self.mean.iter().zip(&self.std)) {
                *o = s * d as f32 + m as f32;
            }
        }
    }

    /// The gradient through [`Standardizer::raw_rows`]: `∂L/∂p = ∂L/∂raw · std`, in place.
    pub fn chain_rows(&self, grad: &mut [f32]) {
        let p = self.std.len();
        for row in grad.chunks_exact_mut(p) {
            row.iter_mut().zip(&self.std).for_each(|(g, &d)| *g *= d as f32);
        }
    }

    fn tensors(&self, device: &Device) -> Result<(Tensor, Tensor), Error> {
        let f = |v: &[f64]| Tensor::from_vec(v.iter().map(|&x| x as f32).collect::<Vec<_>>(), (1, v.len()), device);
        Ok((f(&self.mean)?.to_dtype(DType::F32)?, f(&self.std)?))
    }
}
