//! Adam with the original implementation's settings and state we can checkpoint.
//!
//! candle-nn's `AdamW` keeps its moments private, so a run could not be resumed exactly.
//! This is PyTorch's `torch.optim.Adam` (what the original used: lr 5e-4, eps 1e-3,
//! weight decay 2.5e-5 added to the gradient, L2 style), with bias correction.

use candle_core::{CpuStorage, InplaceOp3, Layout, Tensor, Var, backprop::GradStore};
use rayon::prelude::*;

use crate::Error;
use crate::cpu::PAR_CHUNK;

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
    /// The original's: lr 5e-4, eps 1e-3, weight decay 2.5e-5 (docs/nets.md).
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
        // Separate storage for each: the update writes the moments in place.
        let m = vars.iter().map(|v| v.zeros_like()).collect::<Result<Vec<_>, _>>()?;
        let v = vars.iter().map(|v| v.zeros_like()).collect::<Result<Vec<_>, _>>()?;
        Ok(Adam { config, vars, m, v, step: 0 })
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Sets the learning rate of the following steps (a schedule's job; the rest of the
    /// configuration stays).
    pub fn set_lr(&mut self, lr: f64) {
        self.config.lr = lr;
    }

    /// One update from the gradients of a loss.
    ///
    /// Updates the moments and the parameters in place, in three fused passes over their
    /// storage (m, then v, then θ): a chain of candle ops would allocate about ten
    /// full-size temporaries per parameter, which for CIMEDNet's 12M parameters cost more
    /// than the update itself.
    pub fn step(&mut self, grads: &GradStore) -> Result<(), Error> {
        let update = self.next_update();
        for (i, var) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = g.contiguous()?;
            let theta = var.as_tensor();
            if !theta.device().is_cpu() {
                let (m, v, next) = update.with_tensor_ops(&g, theta, &self.m[i], &self.v[i])?;
                (self.m[i], self.v[i]) = (m, v);
                var.set(&next)?;
                continue;
            }
            self.m[i].inplace_op3(&g, theta, &Moment { update, second: false })?;
            self.v[i].inplace_op3(&g, theta, &Moment { update, second: true })?;
            theta.inplace_op3(&self.m[i], &self.v[i], &Descend(update))?;
        }
        Ok(())
    }

    /// Counts one more step and returns its scalars (the bias corrections depend on the count).
    pub(crate) fn next_update(&mut self) -> Update {
        self.step += 1;
        let c = self.config;
        let (bc1, bc2) = (1.0 - c.beta1.powi(self.step as i32), 1.0 - c.beta2.powi(self.step as i32));
        Update {
            beta1: c.beta1 as f32,
            beta2: c.beta2 as f32,
            weight_decay: c.weight_decay as f32,
            eps: c.eps as f32,
            step_size: (c.lr / bc1) as f32,
            inv_bc2: (1.0 / bc2) as f32,
        }
    }

    /// The variables, in the order of [`Adam::state`].
    pub(crate) fn vars(&self) -> &[Var] {
        &self.vars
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
        // Copies, so that updating in place never writes into the caller's tensors.
        let copy = |t: Vec<Tensor>| t.iter().map(|t| t.copy()).collect::<Result<Vec<_>, _>>();
        (self.m, self.v, self.step) = (copy(m)?, copy(v)?, step);
        Ok(())
    }
}

/// The scalars of one Adam step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Update {
    beta1: f32,
    beta2: f32,
    weight_decay: f32,
    eps: f32,
    step_size: f32,
    inv_bc2: f32,
}

impl Update {
    /// The whole update of one parameter in one pass over plain slices (what
    /// [`crate::tape`] runs): the same operations in the same order as [`Moment`] twice and
    /// then [`Descend`], so the same bits, reading and writing each array once instead of
    /// three times.
    pub(crate) fn apply(&self, theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        let u = *self;
        let jobs = theta.par_chunks_mut(PAR_CHUNK).zip(m.par_chunks_mut(PAR_CHUNK)).zip(v.par_chunks_mut(PAR_CHUNK).zip(g.par_chunks(PAR_CHUNK)));
        jobs.for_each(|((t, m), (v, g))| {
            for (((t, m), v), g) in t.iter_mut().zip(m).zip(v).zip(g) {
                let gj = g + u.weight_decay * *t;
                *m = u.beta1 * *m + (1.0 - u.beta1) * gj;
                *v = u.beta2 * *v + (1.0 - u.beta2) * gj * gj;
                *t -= u.step_size * *m / ((*v * u.inv_bc2).sqrt() + u.eps);
            }
        });
    }

    /// The same update as (allocating) tensor ops, for candle's other backends: `(m, v, θ)`.
    fn with_tensor_ops(&self, g: &Tensor, theta: &Tensor, m: &Tensor, v: &Tensor) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let f = |x: f32| x as f64;
        let gj = (g + (theta * f(self.weight_decay))?)?;
        let m = ((m * f(self.beta1))? + (&gj * (1.0 - f(self.beta1)))?)?;
        let v = ((v * f(self.beta2))? + (gj.sqr()? * (1.0 - f(self.beta2)))?)?;
        let denom = ((&v * f(self.inv_bc2))?.sqrt()? + f(self.eps))?;
        let next = (theta - ((&m / denom)? * f(self.step_size))?)?;
        Ok((m, v, next))
    }
}

fn slices<'a>(
    dst: &'a mut CpuStorage,
    l: &Layout,
    a: &'a CpuStorage,
    la: &Layout,
    b: &'a CpuStorage,
    lb: &Layout,
) -> candle_core::Result<(&'a mut [f32], &'a [f32], &'a [f32])> {
    let (d, a, b) = (crate::cpu::slice_mut("Adam", dst, l)?, crate::cpu::slice("Adam", a, la)?, crate::cpu::slice("Adam", b, lb)?);
    if d.len() != a.len() || d.len() != b.len() {
        candle_core::bail!("Adam: tensors of different sizes")
    }
    Ok((d, a, b))
}

/// `m ← β1·m + (1 − β1)·ĝ` (or `v ← β2·v + (1 − β2)·ĝ²`) with `ĝ = g + λθ`, from `(g, θ)`.
struct Moment {
    update: Update,
    second: bool,
}

impl InplaceOp3 for Moment {
    fn name(&self) -> &'static str {
        "im2path-adam-moment"
    }

    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> candle_core::Result<()> {
        let (m, g, theta) = slices(s1, l1, s2, l2, s3, l3)?;
        let u = self.update;
        let (beta, second) = (if self.second { u.beta2 } else { u.beta1 }, self.second);
        m.par_chunks_mut(PAR_CHUNK).zip(g.par_chunks(PAR_CHUNK).zip(theta.par_chunks(PAR_CHUNK))).for_each(|(m, (g, t))| {
            for ((m, g), t) in m.iter_mut().zip(g).zip(t) {
                let gj = g + u.weight_decay * t;
                *m = beta * *m + if second { (1.0 - beta) * gj * gj } else { (1.0 - beta) * gj };
            }
        });
        Ok(())
    }
}

/// `θ ← θ − α/(1 − β1ᵗ) · m / (√(v/(1 − β2ᵗ)) + ε)`, from `(m, v)`.
struct Descend(Update);

impl InplaceOp3 for Descend {
    fn name(&self) -> &'static str {
        "im2path-adam-descend"
    }

    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> candle_core::Result<()> {
        let (theta, m, v) = slices(s1, l1, s2, l2, s3, l3)?;
        let u = self.0;
        theta.par_chunks_mut(PAR_CHUNK).zip(m.par_chunks(PAR_CHUNK).zip(v.par_chunks(PAR_CHUNK))).for_each(|(t, (m, v))| {
            for ((t, m), v) in t.iter_mut().zip(m).zip(v) {
                *t -= u.step_size * m / ((v * u.inv_bc2).sqrt() + u.eps);
            }
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn the_in_place_update_equals_the_tensor_op_update() {
        let u = Update { beta1: 0.9, beta2: 0.999, weight_decay: 2.5e-5, eps: 1e-3, step_size: 5e-4 / 0.1, inv_bc2: 1.0 / 0.001 };
        let make = |k: usize| {
            Tensor::from_vec((0..50_000).map(|i| (((i * 7919 + k * 104_729) % 2001) as f32 - 1000.0) / 500.0).collect::<Vec<_>>(), 50_000, &Device::Cpu)
                .unwrap()
        };
        let (g, theta, m, v) = (make(1), make(2), make(3), make(4).abs().unwrap());
        let (m2, v2, theta2) = u.with_tensor_ops(&g, &theta, &m, &v).unwrap();
        m.inplace_op3(&g, &theta, &Moment { update: u, second: false }).unwrap();
        v.inplace_op3(&g, &theta, &Moment { update: u, second: true }).unwrap();
        theta.inplace_op3(&m, &v, &Descend(u)).unwrap();
        // The fused one-pass update gives the same bits as the three in-place passes.
        let host = |t: &Tensor| t.to_vec1::<f32>().unwrap();
        let (mut t3, mut m3, mut v3) = (host(&make(2)), host(&make(3)), host(&make(4).abs().unwrap()));
        u.apply(&mut t3, &mut m3, &mut v3, &host(&g));
        assert_eq!((t3, m3, v3), (host(&theta), host(&m), host(&v)));
        for (a, b) in [(&m, &m2), (&v, &v2), (&theta, &theta2)] {
            let d = (a - b).unwrap().abs().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
            assert!(d < 1e-5, "paths differ by {d}");
        }
    }
}
