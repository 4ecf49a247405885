//! 2-D convolution on the CPU: an im2col `CustomOp1` (col2im backward) feeding one big
//! candle matmul per layer.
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

    /// One row `(c, ki, kj)` of the im2col matrix, for every sample: `row` holds
    /// `B·Ho·Wo` values, sample `b` at `b·Ho·Wo`.
    fn im2col_row(&self, x: &[f32], r: usize, row: &mut [f32]) {
        let (k, pad, ho, wo) = (self.k, self.pad as isize, self.ho, self.wo);
        let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
        for b in 0..self.b {
            let plane = &x[(b * self.c + c) * self.h * self.w..][..self.h * self.w];
            let row = &mut row[b * ho * wo..(b + 1) * ho * wo];
            for oy in 0..ho {
                let iy = oy as isize + ki as isize - pad;
                let dst = &mut row[oy * wo..(oy + 1) * wo];
                if iy < 0 || iy >= self.h as isize {
                    dst.fill(0.0);
                    continue;
                }
                let src = &plane[iy as usize * self.w..(iy as usize + 1) * self.w];
                for (ox, d) in dst.iter_mut().enumerate() {
                    let ix = ox as isize + kj as isize - pad;
                    *d = if ix >= 0 && ix < self.w as isize { src[ix as usize] } else { 0.0 };
                }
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
                    for oy in 0..ho {
                        let iy = oy as isize + ki as isize - pad;
                        if iy < 0 || iy >= self.h as isize {
                            continue;
                        }
                        let dst = &mut plane[iy as usize * self.w..(iy as usize + 1) * self.w];
                        for (ox, v) in row[oy * wo..(oy + 1) * wo].iter().enumerate() {
                            let ix = ox as isize + kj as isize - pad;
                            if ix >= 0 && ix < self.w as isize {
                                dst[ix as usize] += v;
                            }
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
