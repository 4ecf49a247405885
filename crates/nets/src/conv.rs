//! CPU kernels: 2-D convolution as an im2col `CustomOp1` (col2im backward) feeding one big
//! candle matmul per layer, and 2×2 max pooling.
//!
//! `x: (B, C, H, W)`, `w: (O, C, K, K)` → `y: (B, O, H + 2p − K + 1, W + 2p − K + 1)`, stride 1.
//! Why our own: candle 0.11's CPU `conv2d` trains CIMEDNet 7–9× slower than PyTorch on this
//! machine (the issue measured ~1.3–1.6 s of a ~2 s step in the two convolutions). Here the
//! whole batch is unfolded into one `(C·K·K) × (B·Ho·Wo)` matrix, so the products are a single
//! large, multi-threaded GEMM (candle's), and autograd handles the weight gradient; only the
//! unfolding and its adjoint are custom.

use candle_core::{CpuStorage, CustomOp1, Layout, Module, Result, Shape, Tensor};
use rayon::prelude::*;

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
        let y = conv2d(x, &self.weight, self.padding)?;
        let o = self.bias.dim(0)?;
        y.broadcast_add(&self.bias.reshape((1, o, 1, 1))?)
    }
}

/// `x ⋆ w` with zero padding (differentiable in both arguments). On other devices than the
/// CPU it is candle's own `conv2d`.
pub fn conv2d(x: &Tensor, w: &Tensor, padding: usize) -> Result<Tensor> {
    if !x.device().is_cpu() {
        return x.conv2d(w, padding, 1, 1, 1);
    }
    let b = x.dim(0)?;
    let (o, c, k, _) = w.dims4()?;
    let g = Geometry::new(x.dims(), w.dims(), padding)?;
    let cols = x.contiguous()?.apply_op1(Im2Col { padding, k })?; // (C·K·K, B·Ho·Wo)
    let y = w.reshape((o, c * k * k))?.matmul(&cols)?; // (O, B·Ho·Wo)
    y.reshape((o, b, g.ho, g.wo))?.permute((1, 0, 2, 3))?.contiguous()
}

#[derive(Clone, Copy, Debug)]
struct Geometry {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    k: usize,
    pad: usize,
    ho: usize,
    wo: usize,
}

impl Geometry {
    fn new(x: &[usize], w: &[usize], pad: usize) -> Result<Geometry> {
        let (&[b, c, h, wd], &[_, c2, k, k2]) = (x, w) else {
            candle_core::bail!("conv2d expects (B, C, H, W) and (O, C, K, K), got {x:?} and {w:?}")
        };
        if c != c2 || k != k2 {
            candle_core::bail!("conv2d: input {x:?} and kernel {w:?} do not match");
        }
        if h + 2 * pad < k || wd + 2 * pad < k {
            candle_core::bail!("conv2d: input {h}×{wd} (padding {pad}) is smaller than the {k}×{k} kernel");
        }
        Ok(Geometry { b, c, h, w: wd, k, pad, ho: h + 2 * pad - k + 1, wo: wd + 2 * pad - k + 1 })
    }

    fn ckk(&self) -> usize {
        self.c * self.k * self.k
    }

    fn out_len(&self) -> usize {
        self.ho * self.wo
    }

    /// The output columns `ox` whose input column `ox + kj − pad` lies inside the image.
    fn valid_columns(&self, kj: usize) -> (usize, usize) {
        let shift = kj as isize - self.pad as isize;
        let lo = (-shift).max(0) as usize;
        let hi = ((self.w as isize - shift).min(self.wo as isize)).max(lo as isize) as usize;
        (lo, hi)
    }

    /// One row `(c, ki, kj)` of the im2col matrix, for every sample: `row` holds
    /// `B·Ho·Wo` values, sample `b` at `b·Ho·Wo`. Each output row is one slice copy.
    fn im2col_row(&self, x: &[f32], r: usize, row: &mut [f32]) {
        let (k, pad, ho, wo) = (self.k, self.pad as isize, self.ho, self.wo);
        let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
        let (lo, hi) = self.valid_columns(kj);
        let shift = kj as isize - pad;
        for b in 0..self.b {
            let plane = &x[(b * self.c + c) * self.h * self.w..][..self.h * self.w];
            let row = &mut row[b * ho * wo..(b + 1) * ho * wo];
            for oy in 0..ho {
                let iy = oy as isize + ki as isize - pad;
                let dst = &mut row[oy * wo..(oy + 1) * wo];
                if iy < 0 || iy >= self.h as isize || lo >= hi {
                    dst.fill(0.0);
                    continue;
                }
                let src = &plane[iy as usize * self.w..(iy as usize + 1) * self.w];
                dst[..lo].fill(0.0);
                dst[hi..].fill(0.0);
                let s0 = (lo as isize + shift) as usize;
                dst[lo..hi].copy_from_slice(&src[s0..s0 + (hi - lo)]);
            }
        }
    }

    /// Adds the im2col matrix back onto the input gradient of sample `b` (the adjoint of
    /// im2col): `cols` is the whole `(C·K·K) × (B·Ho·Wo)` matrix, `gx` that sample's `(C, H, W)`.
    fn col2im_sample(&self, cols: &[f32], b: usize, gx: &mut [f32]) {
        let (k, pad, ho, wo) = (self.k, self.pad as isize, self.ho, self.wo);
        let n = self.b * ho * wo;
        for c in 0..self.c {
            let plane = &mut gx[c * self.h * self.w..(c + 1) * self.h * self.w];
            for ki in 0..k {
                for kj in 0..k {
                    let row = &cols[((c * k + ki) * k + kj) * n + b * ho * wo..][..ho * wo];
                    let (lo, hi) = self.valid_columns(kj);
                    let s0 = lo as isize + kj as isize - pad;
                    for oy in 0..ho {
                        let iy = oy as isize + ki as isize - pad;
                        if iy < 0 || iy >= self.h as isize || lo >= hi {
                            continue;
                        }
                        let dst = &mut plane[iy as usize * self.w + s0 as usize..][..hi - lo];
                        for (d, v) in dst.iter_mut().zip(&row[oy * wo + lo..oy * wo + hi]) {
                            *d += v;
                        }
                    }
                }
            }
        }
    }
}

fn slice<'a>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { candle_core::bail!("conv2d supports f32 only") };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("conv2d needs contiguous inputs"),
    }
}

/// `(B, C, H, W)` → `(C·K·K, B·Ho·Wo)`.
struct Im2Col {
    padding: usize,
    k: usize,
}

impl CustomOp1 for Im2Col {
    fn name(&self) -> &'static str {
        "im2path-im2col"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let dims = l.dims();
        let g = Geometry::new(dims, &[1, *dims.get(1).unwrap_or(&1), self.k, self.k], self.padding)?;
        let x = slice(s, l)?;
        let n = g.b * g.out_len();
        let mut cols = vec![0f32; g.ckk() * n];
        cols.par_chunks_mut(n).enumerate().for_each(|(r, row)| g.im2col_row(x, r, row));
        Ok((CpuStorage::F32(cols), Shape::from((g.ckk(), n))))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let grad = grad.contiguous()?;
        Ok(Some(grad.apply_op1_no_bwd(&Col2Im { padding: self.padding, k: self.k, input: x.dims().to_vec() })?))
    }
}

/// The adjoint of [`Im2Col`]: `(C·K·K, B·Ho·Wo)` → `(B, C, H, W)`, overlapping windows summed.
struct Col2Im {
    padding: usize,
    k: usize,
    input: Vec<usize>,
}

impl CustomOp1 for Col2Im {
    fn name(&self) -> &'static str {
        "im2path-col2im"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(&self.input, &[1, self.input[1], self.k, self.k], self.padding)?;
        let cols = slice(s, l)?;
        let mut gx = vec![0f32; g.b * g.c * g.h * g.w];
        gx.par_chunks_mut(g.c * g.h * g.w).enumerate().for_each(|(b, gxb)| g.col2im_sample(cols, b, gxb));
        Ok((CpuStorage::F32(gx), Shape::from(self.input.clone())))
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
        let x = slice(s, l)?;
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
        let (x, gy) = (slice(s1, l1)?, slice(s2, l2)?);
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
