//! Fully connected layers, `y = x·wᵀ + b` with `w: (out, in)` as in PyTorch and candle-nn,
//! forward and backward as candle `CustomOp`s on the CPU.
//!
//! Why our own: candle-nn's `Linear` multiplies by the transposed view `wᵀ`, so autograd
//! hands back `∂w` transposed and adds it into the gradient store element by element
//! through strides, every step, for all 12M weights of CIMEDNet's 20480 × 600 layer. Here `∂w = ∂yᵀ·x` is produced in `w`'s own layout, and `∂x`
//! is skipped when the input is data (IMEDNet's images).

use candle_core::{CpuStorage, CustomOp3, Layout, Module, Result, Shape, Tensor};

use crate::cpu::slice;
use crate::matmul::{Mat, Output, Threads, matmul};

/// A fully connected layer.
#[derive(Clone, Debug)]
pub struct Linear {
    weight: Tensor,
    bias: Tensor,
}

impl Linear {
    /// Wraps existing parameters: `weight: (out, in)`, `bias: (out)`.
    pub fn new(weight: Tensor, bias: Tensor) -> Linear {
        Linear { weight, bias }
    }
}

impl Module for Linear {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if !x.device().is_cpu() {
            return x.matmul(&self.weight.t()?)?.broadcast_add(&self.bias);
        }
        x.contiguous()?.apply_op3(&self.weight, &self.bias, Dense)
    }
}

fn sizes(x: &Layout, w: &Layout) -> Result<(usize, usize, usize)> {
    match (x.dims(), w.dims()) {
        (&[b, fin], &[fout, fin2]) if fin == fin2 => Ok((b, fin, fout)),
        (xd, wd) => candle_core::bail!("linear: input {xd:?} does not fit weight {wd:?}"),
    }
}

struct Dense;

impl CustomOp3 for Dense {
    fn name(&self) -> &'static str {
        "im2path-linear"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let (b, fin, fout) = sizes(l1, l2)?;
        let (x, w, bias) = (slice("linear", s1, l1)?, slice("linear", s2, l2)?, slice("linear", s3, l3)?);
        if bias.len() != fout {
            candle_core::bail!("linear: bias has {} values for {fout} outputs", bias.len());
        }
        let mut y = vec![0f32; b * fout];
        forward((b, fin, fout), x, w, bias, &mut y)?;
        Ok((CpuStorage::F32(y), Shape::from((b, fout))))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, b: &Tensor, _res: &Tensor, gy: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let need_x = x.track_op();
        let flat = x.apply_op3_no_bwd(w, &gy.contiguous()?, &DenseGrad { need_x })?;
        crate::cpu::unpack_grads(&flat, x, w, b, need_x)
    }
}

/// `[∂w | ∂b | ∂x]` from `(x, w, ∂L/∂y)`, flat.
struct DenseGrad {
    need_x: bool,
}

impl CustomOp3 for DenseGrad {
    fn name(&self) -> &'static str {
        "im2path-linear-grad"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let (b, fin, fout) = sizes(l1, l2)?;
        let (x, w, gy) = (slice("linear", s1, l1)?, slice("linear", s2, l2)?, slice("linear", s3, l3)?);
        if gy.len() != b * fout {
            candle_core::bail!("linear backward: output gradient has {} values, expected {}", gy.len(), b * fout);
        }
        let (nw, nx) = (fout * fin, if self.need_x { b * fin } else { 0 });
        let mut flat = vec![0f32; nw + fout + nx];
        let (gw, rest) = flat.split_at_mut(nw);
        let (gb, gx) = rest.split_at_mut(fout);
        backward((b, fin, fout), x, w, gy, gw, gb, self.need_x.then_some(gx))?;
        let len = flat.len();
        Ok((CpuStorage::F32(flat), Shape::from(len)))
    }
}

/// `y = x·wᵀ + b` for `x: (B, in)`, `w: (out, in)`, `y: (B, out)`; `dims` is `(B, in, out)`.
pub(crate) fn forward(dims: (usize, usize, usize), x: &[f32], w: &[f32], bias: &[f32], y: &mut [f32]) -> Result<()> {
    let (b, fin, fout) = dims;
    for row in y.chunks_exact_mut(fout) {
        row.copy_from_slice(bias);
    }
    matmul(y, Mat::row_major(b, fout), x, Mat::row_major(b, fin), w, Mat::row_major(fout, fin).t(), Output::Add, Threads::All)
}

/// `∂w = ∂yᵀ·x`, `∂b` = the column sums of `∂y`, and `∂x = ∂y·w` when asked for, each
/// overwritten (as [`crate::conv::backward`] does).
pub(crate) fn backward(dims: (usize, usize, usize), x: &[f32], w: &[f32], gy: &[f32], gw: &mut [f32], gb: &mut [f32], gx: Option<&mut [f32]>) -> Result<()> {
    let (b, fin, fout) = dims;
    let gyv = Mat::row_major(b, fout);
    matmul(gw, Mat::row_major(fout, fin), gy, gyv.t(), x, Mat::row_major(b, fin), Output::Replace, Threads::All)?;
    gb.fill(0.0);
    for row in gy.chunks_exact(fout) {
        gb.iter_mut().zip(row).for_each(|(a, v)| *a += v);
    }
    if let Some(gx) = gx {
        matmul(gx, Mat::row_major(b, fin), gy, gyv, w, Mat::row_major(fout, fin), Output::Replace, Threads::All)?;
    }
    Ok(())
}
