//! 2-D convolution on the CPU as a candle `CustomOp2`: im2col + GEMM forward, GEMM +
//! col2im backward, rayon over the batch.
//!
//! `x: (B, C, H, W)`, `w: (O, C, K, K)` → `y: (B, O, H + 2p − K + 1, W + 2p − K + 1)`, stride 1.
//! Why our own: candle 0.11's CPU `conv2d` trains CIMEDNet 7–9× slower than PyTorch on this
//! machine (the issue measured ~1.3–1.6 s of a ~2 s step in the two convolutions). Every
//! product here is one `sgemm` per sample; weight gradients are summed over fixed chunks of
//! the batch in a fixed order, so results do not depend on thread scheduling.

use candle_core::{CpuStorage, CustomOp2, Layout, Module, Result, Shape, Tensor};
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

/// `x ⋆ w` with zero padding, through the custom op (differentiable in both arguments).
pub fn conv2d(x: &Tensor, w: &Tensor, padding: usize) -> Result<Tensor> {
    x.contiguous()?.apply_op2(&w.contiguous()?, ConvOp { padding })
}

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
        let (&[b, c, h, wd], &[o, c2, k, k2]) = (x, w) else {
            candle_core::bail!("conv2d expects (B, C, H, W) and (O, C, K, K), got {x:?} and {w:?}")
        };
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

    /// The im2col matrix of one sample: rows (c, ki, kj), columns output pixels.
    fn im2col(&self, x: &[f32], cols: &mut [f32]) {
        let (k, pad, ho, wo) = (self.k, self.pad as isize, self.ho, self.wo);
        for c in 0..self.c {
            let plane = &x[c * self.h * self.w..(c + 1) * self.h * self.w];
            for ki in 0..k {
                for kj in 0..k {
                    let row = &mut cols[((c * k + ki) * k + kj) * ho * wo..][..ho * wo];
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
        }
    }

    /// Adds the columns of one sample back onto its input gradient (the adjoint of im2col).
    fn col2im(&self, cols: &[f32], gx: &mut [f32]) {
        let (k, pad, ho, wo) = (self.k, self.pad as isize, self.ho, self.wo);
        for c in 0..self.c {
            let plane = &mut gx[c * self.h * self.w..(c + 1) * self.h * self.w];
            for ki in 0..k {
                for kj in 0..k {
                    let row = &cols[((c * k + ki) * k + kj) * ho * wo..][..ho * wo];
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

/// `c (m×n) = alpha·a (m×k) · b (k×n) + beta·c`, all row-major; `ta`/`tb` read `a`/`b`
/// transposed (then stored k×m / n×k).
#[allow(clippy::too_many_arguments)]
fn gemm(m: usize, k: usize, n: usize, a: &[f32], ta: bool, b: &[f32], tb: bool, beta: f32, c: &mut [f32]) {
    let (rsa, csa) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (rsb, csb) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // matrixmultiply only offers a raw-pointer API; this is the workspace's one unsafe block.
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    #[allow(unsafe_code)]
    // SAFETY: the asserts above bound every index the strides (rsa, csa, rsb, csb, n, 1)
    // can reach for m×k, k×n and m×n matrices, and `c` is borrowed mutably, unaliased.
    unsafe {
        matrixmultiply::sgemm(m, k, n, 1.0, a.as_ptr(), rsa, csa, b.as_ptr(), rsb, csb, beta, c.as_mut_ptr(), n as isize, 1);
    }
}

fn slice<'a>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { candle_core::bail!("conv2d supports f32 only") };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("conv2d needs contiguous inputs"),
    }
}

/// Fixed number of chunks the batch is cut into for weight-gradient sums.
const CHUNKS: usize = 16;

struct ConvOp {
    padding: usize,
}

impl CustomOp2 for ConvOp {
    fn name(&self) -> &'static str {
        "im2path-conv2d"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(l1.dims(), l2.dims(), self.padding)?;
        let (x, w) = (slice(s1, l1)?, slice(s2, l2)?);
        let mut y = vec![0f32; g.b * g.o * g.out_len()];
        y.par_chunks_mut(g.o * g.out_len()).enumerate().for_each(|(b, yb)| {
            let mut cols = vec![0f32; g.ckk() * g.out_len()];
            g.im2col(&x[b * g.c * g.h * g.w..(b + 1) * g.c * g.h * g.w], &mut cols);
            gemm(g.o, g.ckk(), g.out_len(), w, false, &cols, false, 0.0, yb);
        });
        Ok((CpuStorage::F32(y), Shape::from((g.b, g.o, g.ho, g.wo))))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let grad = grad.contiguous()?;
        let gx = grad.apply_op2_no_bwd(w, &GradInput { padding: self.padding, input: x.dims().to_vec() })?;
        let gw = x.apply_op2_no_bwd(&grad, &GradWeight { padding: self.padding, kernel: w.dims().to_vec() })?;
        Ok((Some(gx), Some(gw)))
    }
}

/// `∂L/∂x` from `∂L/∂y` and `w`.
struct GradInput {
    padding: usize,
    input: Vec<usize>,
}

impl CustomOp2 for GradInput {
    fn name(&self) -> &'static str {
        "im2path-conv2d-grad-input"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(&self.input, l2.dims(), self.padding)?;
        let (gy, w) = (slice(s1, l1)?, slice(s2, l2)?);
        let mut gx = vec![0f32; g.b * g.c * g.h * g.w];
        gx.par_chunks_mut(g.c * g.h * g.w).enumerate().for_each(|(b, gxb)| {
            let mut cols = vec![0f32; g.ckk() * g.out_len()];
            // cols = wᵀ (CKK × O) · gy_b (O × HoWo)
            gemm(g.ckk(), g.o, g.out_len(), w, true, &gy[b * g.o * g.out_len()..(b + 1) * g.o * g.out_len()], false, 0.0, &mut cols);
            g.col2im(&cols, gxb);
        });
        Ok((CpuStorage::F32(gx), Shape::from(self.input.clone())))
    }
}

/// `∂L/∂w` from `x` and `∂L/∂y`.
struct GradWeight {
    padding: usize,
    kernel: Vec<usize>,
}

impl CustomOp2 for GradWeight {
    fn name(&self) -> &'static str {
        "im2path-conv2d-grad-weight"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = Geometry::new(l1.dims(), &self.kernel, self.padding)?;
        let (x, gy) = (slice(s1, l1)?, slice(s2, l2)?);
        let per_chunk = g.b.div_ceil(CHUNKS).max(1);
        let partial: Vec<Vec<f32>> = (0..g.b.div_ceil(per_chunk))
            .into_par_iter()
            .map(|chunk| {
                let mut acc = vec![0f32; g.o * g.ckk()];
                let mut cols = vec![0f32; g.ckk() * g.out_len()];
                for b in chunk * per_chunk..((chunk + 1) * per_chunk).min(g.b) {
                    g.im2col(&x[b * g.c * g.h * g.w..(b + 1) * g.c * g.h * g.w], &mut cols);
                    // acc += gy_b (O × HoWo) · colsᵀ (HoWo × CKK)
                    let gyb = &gy[b * g.o * g.out_len()..(b + 1) * g.o * g.out_len()];
                    gemm(g.o, g.out_len(), g.ckk(), gyb, false, &cols, true, 1.0, &mut acc);
                }
                acc
            })
            .collect();
        let mut gw = vec![0f32; g.o * g.ckk()];
        for p in &partial {
            for (a, v) in gw.iter_mut().zip(p) {
                *a += v;
            }
        }
        Ok((CpuStorage::F32(gw), Shape::from(self.kernel.clone())))
    }
}
