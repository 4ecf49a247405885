//! Adam with the original implementation's settings and state we can checkpoint.
//!
//! candle-nn's `AdamW` keeps its moments private, so a run could not be resumed exactly.
//! This is PyTorch's `torch.optim.Adam` (what the original used: lr 5e-4, eps 1e-3,
//! weight decay 2.5e-5 added to the gradient, L2 style), with bias correction.

use candle_core::{Tensor, Var, backprop::GradStore};

use crate::Error;

/// Hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// β1.
    pub beta1: f64,
    /// β2.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
    /// L2 weight decay added to the gradient.
    pub weight_decay: f64,
}

impl Default for AdamConfig {
    /// The original's: lr 5e-4, eps 1e-3, weight decay 2.5e-5 (DESIGN.md section 4).
    fn default() -> Self {
        AdamConfig { lr: 5e-4, beta1: 0.9, beta2: 0.999, eps: 1e-3, weight_decay: 2.5e-5 }
    }
}

/// Adam over a fixed list of variables.
#[derive(Debug)]
pub struct Adam {
    config: AdamConfig,
    vars: Vec<Var>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: u64,
}

impl Adam {
    /// Zero moments for `vars`.
    pub fn new(vars: Vec<Var>, config: AdamConfig) -> Result<Adam, Error> {
        let m = vars.iter().map(|v| v.zeros_like()).collect::<Result<Vec<_>, _>>()?;
        let v = m.clone();
        Ok(Adam { config, vars, m, v, step: 0 })
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update from the gradients of a loss.
    ///
    /// Computed in one fused pass over plain slices (in f32, as the tensors are): a chain of
    /// candle ops would allocate about ten full-size temporaries per parameter, which costs
    /// more than the update itself for CIMEDNet's 12M parameters.
    pub fn step(&mut self, grads: &GradStore) -> Result<(), Error> {
        use rayon::prelude::*;
        self.step += 1;
        let c = self.config;
        let (bc1, bc2) = (1.0 - c.beta1.powi(self.step as i32), 1.0 - c.beta2.powi(self.step as i32));
        let (b1, b2, wd, eps) = (c.beta1 as f32, c.beta2 as f32, c.weight_decay as f32, c.eps as f32);
        let (step_size, inv_bc2) = ((c.lr / bc1) as f32, (1.0 / bc2) as f32);
        for (i, var) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let shape = var.as_tensor().shape().clone();
            let device = var.device().clone();
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut theta = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            let mut m = self.m[i].flatten_all()?.to_vec1::<f32>()?;
            let mut v = self.v[i].flatten_all()?.to_vec1::<f32>()?;
            theta.par_chunks_mut(4096).zip(m.par_chunks_mut(4096)).zip(v.par_chunks_mut(4096)).enumerate().for_each(
                |(chunk, ((t, m), v))| {
                    let g = &g[chunk * 4096..];
                    for j in 0..t.len() {
                        let gj = g[j] + wd * t[j];
                        m[j] = b1 * m[j] + (1.0 - b1) * gj;
                        v[j] = b2 * v[j] + (1.0 - b2) * gj * gj;
                        t[j] -= step_size * m[j] / ((v[j] * inv_bc2).sqrt() + eps);
                    }
                },
            );
            var.set(&Tensor::from_vec(theta, shape.clone(), &device)?)?;
            self.m[i] = Tensor::from_vec(m, shape.clone(), &device)?;
            self.v[i] = Tensor::from_vec(v, shape, &device)?;
        }
        Ok(())
    }

    /// The moments, for checkpoints: `(m, v)` in variable order.
    pub fn state(&self) -> (&[Tensor], &[Tensor]) {
        (&self.m, &self.v)
    }

    /// Restores moments and step count from a checkpoint.
    pub fn restore(&mut self, m: Vec<Tensor>, v: Vec<Tensor>, step: u64) -> Result<(), Error> {
        if m.len() != self.vars.len() || v.len() != self.vars.len() {
            return Err(Error::Checkpoint("optimizer state does not match the network".into()));
        }
        for (i, var) in self.vars.iter().enumerate() {
            if m[i].dims() != var.dims() || v[i].dims() != var.dims() {
                return Err(Error::Checkpoint(format!("optimizer state {i} has the wrong shape")));
            }
        }
        (self.m, self.v, self.step) = (m, v, step);
        Ok(())
    }
}
