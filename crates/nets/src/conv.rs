//! CPU kernels: 2-D convolution with bias (forward and backward as whole-batch candle
//! `CustomOp`s) and 2×2 max pooling.
//!
//! `x: (B, C, H, W)`, `w: (O, C, K, K)`, `b: (O)` → `y: (B, O, H + 2p − K + 1, W + 2p − K + 1)`,
//! stride 1. Why our own: candle 0.11's CPU `conv2d` trains CIMEDNet 7–9× slower than
//! PyTorch on this machine, and unfolding the whole batch into one im2col matrix (our first
//! kernel) moved ~140 MB per layer and step through memory and left the weight gradient, a
//! product reducing over ~143k columns, on one thread. Here each sample is unfolded into a
//! cache-sized scratch matrix and multiplied there (`matmul.rs`), samples in parallel; the
//! weight gradient is summed per fixed chunk of samples and the chunks added in order, so
//! the result does not depend on the number of threads.

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Module, Result, Shape, Tensor};
use rayon::prelude::*;

use crate::cpu::slice;
use crate::matmul::{Mat, Threads, matmul};

/// A convolution layer (weight `(O, C, K, K)`, bias `(O)`), zero padding `padding`, stride 1.
#[derive(Clone, Debug)]
pub struct Conv2d {
    weight: Tensor,
    bias: Tensor,
    padding: usize,
}

impl Conv2d {
    /// Wraps existing parameters.
    pub fn new(weight: Tensor, bias: Tensor, padding: usize) -> Conv2d {
        Conv2d { weight, bias, padding }
    }
}

impl Module for Conv2d {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        conv2d(x, &self.weight, &self.bias, self.padding)
    }
}

/// `x ⋆ w + b` with zero padding (differentiable in all three). On other devices than the
/// CPU it is candle's own `conv2d`.
pub fn conv2d(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize) -> Result<Tensor> {
    if !x.device().is_cpu() {
        let o = b.dim(0)?;
        return x.conv2d(w, padding, 1, 1, 1)?.broadcast_add(&b.reshape((1, o, 1, 1))?);
    }
    x.contiguous()?.apply_op3(&w.contiguous()?, &b.contiguous()?, Conv { padding })
}

/// Samples per partial weight gradient: fixed, so the summation order (and every bit of
/// the result) is the same on any number of threads.
const GRAD_CHUNK: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Geometry {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    o: usize,
    k: usize,
    pad: usize,
    ho: usize,
    wo: usize,
}

impl Geometry {
    fn new(x: &[usize], w: &[usize], pad: usize) -> Result<Geometry> {
        let (&[b, c, h, wd], &[o, c2, k, k2]) = (x, w) else { candle_core::bail!("conv2d expects (B, C, H, W) and (O, C, K, K), got {x:?} and {w:?}") };
        if c != c2 || k != k2 {
            candle_core::bail!("conv2d: input {x:?} and kernel {w:?} do not match");
        }
        if h + 2 * pad < k || wd + 2 * pad < k {
            candle_core::bail!("conv2d: input {h}×{wd} (padding {pad}) is smaller than the {k}×{k} kernel");
        }
        Ok(Geometry { b, c, h, w: wd, o, k, pad, ho: h + 2 * pad - k + 1, wo: wd + 2 * pad - k + 1 })
    }

    fn ckk(&self) -> usize {
        self.c * self.k * self.k
    }

    fn out_len(&self) -> usize {
        self.ho * self.wo
    }

    fn in_len(&self) -> usize {
        self.c * self.h * self.w
    }

    /// The output columns `ox` whose input column `ox + kj − pad` lies inside the image.
    fn valid_columns(&self, kj: usize) -> (usize, usize) {
        let shift = kj as isize - self.pad as isize;
        let lo = (-shift).max(0) as usize;
        let hi = ((self.w as isize - shift).min(self.wo as isize)).max(lo as isize) as usize;
        (lo, hi)
    }

    /// The input row of output row `oy` under kernel row `ki`, if inside the image.
    fn input_row(&self, oy: usize, ki: usize) -> Option<usize> {
        let iy = oy as isize + ki as isize - self.pad as isize;
        (iy >= 0 && iy < self.h as isize).then_some(iy as usize)
    }

    /// The im2col matrix `(C·K·K) × (Ho·Wo)` of one sample `x: (C, H, W)`; row `(c, ki, kj)`
    /// holds the input under kernel tap `(ki, kj)` of channel `c` for every output cell.
    fn im2col(&self, x: &[f32], cols: &mut [f32]) {
        let (k, ho, wo) = (self.k, self.ho, self.wo);
        for (r, row) in cols.chunks_exact_mut(ho * wo).enumerate() {
            let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
            let plane = &x[c * self.h * self.w..][..self.h * self.w];
            let (lo, hi) = self.valid_columns(kj);
            let s0 = (lo + kj).wrapping_sub(self.pad);
            for oy in 0..ho {
                let dst = &mut row[oy * wo..(oy + 1) * wo];
                match self.input_row(oy, ki) {
                    Some(iy) if lo < hi => {
                        dst[..lo].fill(0.0);
                        dst[hi..].fill(0.0);
                        dst[lo..hi].copy_from_slice(&plane[iy * self.w + s0..][..hi - lo]);
                    }
                    _ => dst.fill(0.0),
                }
            }
        }
    }

    /// The adjoint of [`Geometry::im2col`]: adds `cols` back onto one sample's input
    /// gradient `gx: (C, H, W)`, overlapping windows summed.
    fn col2im(&self, cols: &[f32], gx: &mut [f32]) {
        let (k, ho, wo) = (self.k, self.ho, self.wo);
        for (r, row) in cols.chunks_exact(ho * wo).enumerate() {
            let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
            let plane = &mut gx[c * self.h * self.w..][..self.h * self.w];
            let (lo, hi) = self.valid_columns(kj);
            if lo >= hi {
                continue;
            }
            let s0 = (lo + kj).wrapping_sub(self.pad);
            for oy in 0..ho {
                let Some(iy) = self.input_row(oy, ki) else { continue };
                let dst = &mut plane[iy * self.w + s0..][..hi - lo];
                for (d, v) in dst.iter_mut().zip(&row[oy * wo + lo..oy * wo + hi]) {
                    *d += v;
                }
            }
        }
    }
}

/// `y = x ⋆ w + b`.
struct Conv {
    padding: usize,
}

impl CustomOp3 for Conv {
    fn name(&self) -> &'static str {
        "im2path-conv2d"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(l1.dims(), l2.dims(), self.padding)?;
        let (x, w, bias) = (slice("conv2d", s1, l1)?, slice("conv2d", s2, l2)?, slice("conv2d", s3, l3)?);
        if bias.len() != g.o {
            candle_core::bail!("conv2d: bias has {} values for {} output channels", bias.len(), g.o);
        }
        let (ckk, n) = (g.ckk(), g.out_len());
        let mut y = vec![0f32; g.b * g.o * n];
        let sample = |cols: &mut Vec<f32>, (i, yb): (usize, &mut [f32]), threads: Threads| -> Result<()> {
            g.im2col(&x[i * g.in_len()..][..g.in_len()], cols);
            matmul(yb, Mat::row_major(g.o, n), w, Mat::row_major(g.o, ckk), cols, Mat::row_major(ckk, n), false, threads)?;
            for (row, &bo) in yb.chunks_exact_mut(n).zip(bias) {
                row.iter_mut().for_each(|v| *v += bo);
            }
            Ok(())
        };
        let chunk = (g.o * n).max(1);
        if g.b >= rayon::current_num_threads() {
            y.par_chunks_mut(chunk).enumerate().try_for_each_init(|| vec![0f32; ckk * n], |cols, job| sample(cols, job, Threads::One))?;
        } else {
            // Few large images (inference): parallel inside the product instead.
            let mut cols = vec![0f32; ckk * n];
            y.chunks_mut(chunk).enumerate().try_for_each(|job| sample(&mut cols, job, Threads::All))?;
        }
        Ok((CpuStorage::F32(y), Shape::from((g.b, g.o, g.ho, g.wo))))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, b: &Tensor, _res: &Tensor, gy: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let need_x = x.track_op();
        let flat = x.apply_op3_no_bwd(w, &gy.contiguous()?, &ConvGrad { padding: self.padding, need_x })?;
        crate::cpu::unpack_grads(&flat, x, w, b, need_x)
    }
}

/// The gradients of [`Conv`] from `(x, w, ∂L/∂y)`, packed flat as `[∂w | ∂b | ∂x]` (`∂x`
/// only when the input needs it: not for images).
struct ConvGrad {
    padding: usize,
    need_x: bool,
}

impl CustomOp3 for ConvGrad {
    fn name(&self) -> &'static str {
        "im2path-conv2d-grad"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(l1.dims(), l2.dims(), self.padding)?;
        let (x, w, gy) = (slice("conv2d", s1, l1)?, slice("conv2d", s2, l2)?, slice("conv2d", s3, l3)?);
        let (ckk, n, o) = (g.ckk(), g.out_len(), g.o);
        if gy.len() != g.b * o * n {
            candle_core::bail!("conv2d backward: output gradient has {} values, expected {}", gy.len(), g.b * o * n);
        }
        let chunks: Vec<usize> = (0..g.b.div_ceil(GRAD_CHUNK)).collect();
        // Per chunk: (∂w partial, ∂b partial, ∂x of its samples).
        let partials = chunks
            .par_iter()
            .map_init(
                || (vec![0f32; ckk * n], vec![0f32; ckk * n]),
                |(cols, gcols), &ci| -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
                    let samples = ci * GRAD_CHUNK..((ci + 1) * GRAD_CHUNK).min(g.b);
                    let mut gw = vec![0f32; o * ckk];
                    let mut gb = vec![0f32; o];
                    let mut gx = vec![0f32; if self.need_x { samples.len() * g.in_len() } else { 0 }];
                    for (j, i) in samples.enumerate() {
                        let gyi = &gy[i * o * n..][..o * n];
                        g.im2col(&x[i * g.in_len()..][..g.in_len()], cols);
                        let rows = Mat::row_major(o, n);
                        matmul(&mut gw, Mat::row_major(o, ckk), gyi, rows, cols, Mat::row_major(ckk, n).t(), j > 0, Threads::One)?;
                        for (acc, row) in gb.iter_mut().zip(gyi.chunks_exact(n)) {
                            *acc += row.iter().sum::<f32>();
                        }
                        if self.need_x {
                            matmul(gcols, Mat::row_major(ckk, n), w, Mat::row_major(o, ckk).t(), gyi, rows, false, Threads::One)?;
                            g.col2im(gcols, &mut gx[j * g.in_len()..][..g.in_len()]);
                        }
                    }
                    Ok((gw, gb, gx))
                },
            )
            .collect::<Result<Vec<_>>>()?;
        // [∂w | ∂b | ∂x]: the partial sums added in chunk order, then ∂x copied once.
        let mut flat = vec![0f32; o * ckk + o];
        flat.reserve(if self.need_x { g.b * g.in_len() } else { 0 });
        let (gw, gb) = flat.split_at_mut(o * ckk);
        for (pw, pb, _) in &partials {
            gw.iter_mut().zip(pw).for_each(|(a, v)| *a += v);
            gb.iter_mut().zip(pb).for_each(|(a, v)| *a += v);
        }
        for (_, _, px) in &partials {
            flat.extend_from_slice(px);
        }
        let len = flat.len();
        Ok((CpuStorage::F32(flat), Shape::from(len)))
    }
}

/// 2×2 max pooling with stride 2 (odd trailing rows and columns dropped), as one pass
/// forward and one pass backward; candle's own backward takes about ten full-size passes
/// (upsample, compare, average, multiply, …), which showed in VIMEDNet's 80×80 steps.
pub fn max_pool2(x: &Tensor) -> Result<Tensor> {
    if !x.device().is_cpu() {
        return x.max_pool2d(2);
    }
    x.contiguous()?.apply_op1(MaxPool2)
}

struct MaxPool2;

/// The flat input index of the maximum of output cell `(plane, oy, ox)`; ties go to the
/// first in row-major order, as in candle and PyTorch.
fn argmax2(x: &[f32], w: usize, base: usize, oy: usize, ox: usize) -> usize {
    let i = base + 2 * oy * w + 2 * ox;
    let mut best = i;
    for j in [i + 1, i + w, i + w + 1] {
        if x[j] > x[best] {
            best = j;
        }
    }
    best
}

impl CustomOp1 for MaxPool2 {
    fn name(&self) -> &'static str {
        "im2path-max-pool2"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let &[b, c, h, w] = l.dims() else { candle_core::bail!("max_pool2 expects (B, C, H, W), got {:?}", l.dims()) };
        let x = slice("max_pool2", s, l)?;
        let (ho, wo) = (h / 2, w / 2);
        let mut y = vec![0f32; b * c * ho * wo];
        y.par_chunks_mut((ho * wo).max(1)).enumerate().for_each(|(p, yp)| {
            for oy in 0..ho {
                for ox in 0..wo {
                    yp[oy * wo + ox] = x[argmax2(x, w, p * h * w, oy, ox)];
                }
            }
        });
        Ok((CpuStorage::F32(y), Shape::from((b, c, ho, wo))))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(x.apply_op2_no_bwd(&grad.contiguous()?, &MaxPool2Grad)?))
    }
}

/// Routes each output gradient to its window's maximum.
struct MaxPool2Grad;

impl candle_core::CustomOp2 for MaxPool2Grad {
    fn name(&self) -> &'static str {
        "im2path-max-pool2-grad"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let &[b, c, h, w] = l1.dims() else { candle_core::bail!("max_pool2 grad expects (B, C, H, W)") };
        let (x, gy) = (slice("max_pool2", s1, l1)?, slice("max_pool2", s2, l2)?);
        let (ho, wo) = (h / 2, w / 2);
        let mut gx = vec![0f32; b * c * h * w];
        gx.par_chunks_mut(h * w).enumerate().for_each(|(p, gxp)| {
            for oy in 0..ho {
                for ox in 0..wo {
                    let at = argmax2(x, w, p * h * w, oy, ox) - p * h * w;
                    gxp[at] += gy[p * ho * wo + oy * wo + ox];
                }
            }
        });
        Ok((CpuStorage::F32(gx), Shape::from((b, c, h, w))))
    }
}
