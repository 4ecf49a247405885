//! CPU kernels: 2-D convolution with bias (forward and backward as whole-batch candle
//! `CustomOp`s) and 2×2 max pooling.
//!
//! `x: (B, C, H, W)`, `w: (O, C, K, K)`, `b: (O)` → `y: (B, O, H + 2p − K + 1, W + 2p − K + 1)`,
//! stride 1. Why our own: candle 0.11's CPU `conv2d` trains CIMEDNet 7–9× slower than
//! PyTorch on this machine, and unfolding the whole batch into one im2col matrix (our first
//! kernel) moved ~140 MB per layer and step through memory and left the weight gradient, a
//! product reducing over ~143k columns, on one thread. Here each sample is unfolded into a
//! cache-sized scratch matrix and multiplied there (`matmul.rs`), samples in parallel. The
//! unfolding is "wide": the output is computed on a grid as wide as the padded input, so each
//! kernel tap unfolds as one contiguous run instead of one short copy per output row, and the
//! `K − 1` wrapped columns per row are dropped afterwards (and get zero gradient). With
//! fewer samples than threads (one photo), bands of output rows run in parallel instead; the
//! weight gradient is summed per fixed chunk of samples and the chunks added in order, so
//! the result does not depend on the number of threads.

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Module, Result, Shape, Tensor};
use rayon::prelude::*;

use crate::cpu::slice;
use crate::matmul::{Mat, Output, Threads, matmul};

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

/// The sizes of one convolution: batch, input channels and sides, output channels, kernel,
/// padding, output sides.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geometry {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    o: usize,
    k: usize,
    pad: usize,
    /// Output sides.
    pub(crate) ho: usize,
    pub(crate) wo: usize,
}

impl Geometry {
    /// From the dims of `x: (B, C, H, W)` and `w: (O, C, K, K)`.
    pub(crate) fn new(x: &[usize], w: &[usize], pad: usize) -> Result<Geometry> {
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

    /// Values of one sample's output plane.
    pub(crate) fn out_len(&self) -> usize {
        self.ho * self.wo
    }

    /// Values of one input sample, all channels.
    pub(crate) fn in_len(&self) -> usize {
        self.c * self.h * self.w
    }

    /// Side lengths of the zero-padded input.
    fn padded(&self) -> (usize, usize) {
        (self.h + 2 * self.pad, self.w + 2 * self.pad)
    }

    /// Columns of the wide output grid `Ho × Wp`: the output is computed at every column of
    /// the padded input's width, and the last `K − 1` of each row (windows that wrap into the
    /// next row) are dropped when it is narrowed to `Ho × Wo`.
    fn wide_len(&self) -> usize {
        self.ho * self.padded().1
    }

    /// One sample `x: (C, H, W)` zero-padded to `(C, Hp, Wp)` in `buf`; `x` itself when the
    /// padding is 0.
    fn pad_input<'a>(&self, x: &'a [f32], buf: &'a mut Vec<f32>) -> &'a [f32] {
        if self.pad == 0 {
            return x;
        }
        let (hp, wp) = self.padded();
        buf.clear();
        buf.resize(self.c * hp * wp, 0.0);
        for (plane, out) in x.chunks_exact(self.h * self.w).zip(buf.chunks_exact_mut(hp * wp)) {
            for (row, dst) in plane.chunks_exact(self.w).zip(out.chunks_exact_mut(wp).skip(self.pad)) {
                dst[self.pad..self.pad + self.w].copy_from_slice(row);
            }
        }
        buf
    }

    /// The wide im2col matrix `(C·K·K) × (Ho·Wp)` of one padded sample `xp: (C, Hp, Wp)`: row
    /// `(c, ki, kj)` is the padded plane `c` read from offset `ki·Wp + kj`, one contiguous run
    /// (the last `K − 1` entries, past the plane's end, are zero). A run per kernel tap instead
    /// of one copy per output row: at VIMEDNet's 40×40 layers those rows are 3 to 36 values
    /// long and their copies took half of a training step.
    ///
    /// Only output rows `r0..r0 + rows` (all of them: `0, Ho`): `(C·K·K) × (rows·Wp)`.
    fn im2col_wide(&self, xp: &[f32], (r0, rows): (usize, usize), cols: &mut [f32]) {
        let (k, (hp, wp)) = (self.k, self.padded());
        let (n, run) = (rows * wp, rows * wp - (k - 1));
        for (r, row) in cols[..self.ckk() * n].chunks_exact_mut(n).enumerate() {
            let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
            row[..run].copy_from_slice(&xp[c * hp * wp + (r0 + ki) * wp + kj..][..run]);
            row[run..].fill(0.0);
        }
    }

    /// The adjoint of [`Geometry::im2col_wide`]: adds `cols` onto the padded gradient
    /// `gxp: (C, Hp, Wp)`, overlapping windows summed.
    fn col2im_wide(&self, cols: &[f32], gxp: &mut [f32]) {
        let (k, (hp, wp)) = (self.k, self.padded());
        let (n, run) = (self.wide_len(), self.wide_len() - (k - 1));
        for (r, row) in cols.chunks_exact(n).enumerate() {
            let (c, ki, kj) = (r / (k * k), (r / k) % k, r % k);
            let dst = &mut gxp[c * hp * wp + ki * wp + kj..][..run];
            dst.iter_mut().zip(&row[..run]).for_each(|(d, v)| *d += v);
        }
    }

    /// One padded sample's output `yb` (`(O, Ho, Wo)`, or pooled, [`Store`]), its rows cut into
    /// bands that unfold, multiply and write their rows of every output channel in parallel
    /// (for one large image, where the samples give no parallelism). Bands are small enough
    /// that their unfolding stays in cache ([`band_rows`]), and each worker reuses its two
    /// buffers: the first version unfolded 8 bands of up to 14 MB each, zero-filled afresh, and
    /// gathered the results in a second pass.
    fn forward_by_bands(&self, xp: &[f32], w: &[f32], bias: &[f32], yb: &mut [f32], store: Store) -> Result<()> {
        let (ckk, wp) = (self.ckk(), self.padded().1);
        let rows = band_rows(ckk * wp * size_of::<f32>(), self.ho, store.unit());
        let (plane, row_len) = store.plane(self);
        // Each band's rows of every output channel: disjoint slices of `yb`.
        let mut jobs: Vec<(usize, Vec<&mut [f32]>)> = (0..self.ho).step_by(rows).map(|r0| (r0, Vec::with_capacity(self.o))).collect();
        for plane in yb.chunks_mut(plane.max(1)) {
            for (job, part) in jobs.iter_mut().zip(plane.chunks_mut((store.rows_of(rows) * row_len).max(1))) {
                job.1.push(part);
            }
        }
        jobs.into_par_iter().try_for_each(|(r0, parts)| {
            with_scratch(|[_, cols, out]| {
                cols.resize(ckk * rows * wp, 0.0);
                out.resize(self.o * rows * wp, 0.0);
                self.band(xp, (w, bias), (r0, rows.min(self.ho - r0)), (cols, out), parts, store)
            })
        })
    }

    /// Output rows `r0..r0 + nr` of one padded sample: unfolded into `cols`, multiplied into
    /// `out` (wide rows), and written with `bias` into `parts`, each output channel's rows of
    /// the band (or, pooled, the band's pooled rows; `r0` even) in channel order. Every forward
    /// pass is made of these.
    fn band<'a>(
        &self,
        xp: &[f32],
        (w, bias): (&[f32], &[f32]),
        (r0, nr): (usize, usize),
        (cols, out): (&mut [f32], &mut [f32]),
        parts: impl IntoIterator<Item = &'a mut [f32]>,
        store: Store,
    ) -> Result<()> {
        let (ckk, wp, wo) = (self.ckk(), self.padded().1, self.wo);
        let nw = nr * wp;
        self.im2col_wide(xp, (r0, nr), cols);
        matmul(
            &mut out[..self.o * nw],
            Mat::row_major(self.o, nw),
            w,
            Mat::row_major(self.o, ckk),
            cols,
            Mat::row_major(ckk, nw),
            Output::Replace,
            Threads::One,
        )?;
        for ((dst, src), &b) in parts.into_iter().zip(out.chunks_exact(nw)).zip(bias) {
            match store {
                Store::Full => {
                    for (d, s) in dst.chunks_exact_mut(wo).zip(src.chunks_exact(wp)) {
                        d.iter_mut().zip(&s[..wo]).for_each(|(d, v)| *d = v + b);
                    }
                }
                Store::Pooled => {
                    for (d, two) in dst.chunks_exact_mut((wo / 2).max(1)).zip(src.chunks_exact(2 * wp)) {
                        let (top, bottom) = (&two[..wo / 2 * 2], &two[wp..wp + wo / 2 * 2]);
                        for ((d, t), u) in d.iter_mut().zip(top.chunks_exact(2)).zip(bottom.chunks_exact(2)) {
                            *d = window_max(t, u).0 + b;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// One sample's `y = x ⋆ w + b` (or pooled, [`Store`]) in bands of `rows` output rows on
    /// the calling thread, the unfolding in `cols` and the wide output in `out` (grown as
    /// needed): what each thread runs when the batch gives every thread samples ([`forward`]).
    fn forward_banded(
        &self,
        xp: &[f32],
        w: &[f32],
        bias: &[f32],
        y: &mut [f32],
        rows: usize,
        (cols, out): (&mut Vec<f32>, &mut Vec<f32>),
        store: Store,
    ) -> Result<()> {
        let wp = self.padded().1;
        let rows = store.band_rows(rows);
        let (plane, row_len) = store.plane(self);
        cols.resize(self.ckk() * rows * wp, 0.0);
        out.resize(self.o * rows * wp, 0.0);
        for r0 in (0..self.ho).step_by(rows) {
            let nr = rows.min(self.ho - r0);
            let (first, len) = (store.rows_of(r0) * row_len, store.rows_of(nr) * row_len);
            let parts = y.chunks_exact_mut(plane.max(1)).map(|plane| &mut plane[first..first + len]);
            self.band(xp, (w, bias), (r0, nr), (cols, out), parts, store)?;
        }
        Ok(())
    }

    /// `(O, Ho, Wo)` → `(O, Ho, Wp)` with zeros in the wrapped columns: those columns then
    /// add nothing to the weight and input gradients.
    fn widen(&self, gy: &[f32], wide: &mut [f32]) {
        let wp = self.padded().1;
        for (plane, out) in gy.chunks_exact(self.out_len()).zip(wide.chunks_exact_mut(self.wide_len())) {
            for (src, dst) in plane.chunks_exact(self.wo).zip(out.chunks_exact_mut(wp)) {
                dst[..self.wo].copy_from_slice(src);
                dst[self.wo..].fill(0.0);
            }
        }
    }

    /// Adds the interior of the padded gradient `gxp: (C, Hp, Wp)` onto `gx: (C, H, W)`.
    fn unpad_add(&self, gxp: &[f32], gx: &mut [f32]) {
        let (hp, wp) = self.padded();
        for (plane, out) in gxp.chunks_exact(hp * wp).zip(gx.chunks_exact_mut(self.h * self.w)) {
            for (src, dst) in plane.chunks_exact(wp).skip(self.pad).zip(out.chunks_exact_mut(self.w)) {
                dst.iter_mut().zip(&src[self.pad..self.pad + self.w]).for_each(|(d, v)| *d += v);
            }
        }
    }
}

thread_local! {
    /// Each thread's padded input, unfolding and wide output for [`forward`], kept from call
    /// to call. Every value a pass reads from them it has written first, so they are only
    /// grown, never cleared. Why: made afresh per call, the zero-filled unfolding of
    /// VIMEDNet's second layer (336 kB at 60 px) was a fresh mapping each time, paged in and
    /// cleared on every pass.
    static SCRATCH: std::cell::RefCell<[Vec<f32>; 3]> = const { std::cell::RefCell::new([Vec::new(), Vec::new(), Vec::new()]) };
}

/// Runs `f` on this thread's [`SCRATCH`], or on fresh buffers where a job this thread took
/// up while waiting inside `f` already holds them.
fn with_scratch<R>(f: impl FnOnce(&mut [Vec<f32>; 3]) -> R) -> R {
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut kept) => f(&mut kept),
        Err(_) => f(&mut Default::default()),
    })
}

/// Bytes of one band's unfolding that [`Geometry::forward_by_bands`] aims at: well inside a
/// core's L2 cache, so the GEMM reads it from there.
const BAND_BYTES: usize = 512 * 1024;

/// The most bytes one sample's whole unfolding may take in [`forward`] before it is unfolded in
/// bands of about half as much ([`Geometry::forward_banded`]): a share of the last-level cache.
/// Bands of [`BAND_BYTES`] there cost CIMEDNet's training at 80 px (a 5.5 MB unfolding) about
/// an eighth of its speed, its GEMMs then too narrow; at this size it trains as before.
const SAMPLE_BYTES: usize = 8 * 1024 * 1024;

/// Output rows per band for an unfolding of `bytes_per_row` per output row, bands cut in
/// whole `unit`s of rows (2 where they are pooled): about [`BAND_BYTES`] each, as many bands
/// as a multiple of the threads, all about as tall. Cut only by the cache, VIMEDNet's second
/// layer at 80 px made bands of 13, 13 and 8 rows, and one of two threads did 21 of the 34.
/// Four bands per thread, so that uneven bands even out, was slower at batch 1 at every size
/// from 60 to 680 px (0.20–0.30 against 0.17–0.26 ms at 60 px, 14.4–14.5 against 13.6–13.9 ms
/// at 680 px; `bench --suite infer`, ours only, the two in turn twice): each band is one more
/// hand-off, and the bands of one layer are alike.
fn band_rows(bytes_per_row: usize, ho: usize, unit: usize) -> usize {
    let units = ho.div_ceil(unit).max(1);
    let cached = (BAND_BYTES / (bytes_per_row * unit).max(1)).max(1);
    let threads = rayon::current_num_threads().max(1);
    let bands = units.div_ceil(cached).div_ceil(threads) * threads;
    unit * units.div_ceil(bands.min(units))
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
        let mut y = vec![0f32; g.b * g.o * g.out_len()];
        forward(&g, x, w, bias, &mut y)?;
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
        let (nw, nx) = (g.o * g.ckk(), if self.need_x { g.b * g.in_len() } else { 0 });
        let mut flat = vec![0f32; nw + g.o + nx];
        let (gw, rest) = flat.split_at_mut(nw);
        let (gb, gx) = rest.split_at_mut(g.o);
        backward(&g, x, w, gy, gw, gb, self.need_x.then_some(gx))?;
        let len = flat.len();
        Ok((CpuStorage::F32(flat), Shape::from(len)))
    }
}

/// `y = x ⋆ w + b` on slices: `y` is `(B, O, Ho, Wo)`, every value written (what the op and
/// [`crate::tape`] run).
pub(crate) fn forward(g: &Geometry, x: &[f32], w: &[f32], bias: &[f32], y: &mut [f32]) -> Result<()> {
    forward_into(g, x, w, bias, y, Store::Full)
}

/// [`forward`] followed by a 2×2 max pool (`y: (B, O, Ho/2, Wo/2)`), pooled straight from
/// each band's product: inference's convolution and pool in one pass, without writing the
/// full output and reading it again. The same bits as the two layers in turn ([`Store`]).
pub(crate) fn forward_pooled(g: &Geometry, x: &[f32], w: &[f32], bias: &[f32], y: &mut [f32]) -> Result<()> {
    forward_into(g, x, w, bias, y, Store::Pooled)
}

fn forward_into(g: &Geometry, x: &[f32], w: &[f32], bias: &[f32], y: &mut [f32], store: Store) -> Result<()> {
    let g = *g;
    // A sample's unfolding whole where it fits SAMPLE_BYTES; else in bands of about half as
    // much. Unfolding a 680 px photo whole took 46 MB for VIMEDNet's first layer and 113 MB
    // for its second, per thread, so the GEMM read its operand from memory. The output is the
    // same bits either way: the product's sums run over the same `C·K²` terms in the same order.
    let row_bytes = g.ckk() * g.padded().1 * size_of::<f32>();
    let rows = if row_bytes * g.ho <= SAMPLE_BYTES { g.ho } else { (SAMPLE_BYTES / 2 / row_bytes.max(1)).clamp(1, g.ho) };
    // Per thread: the padded input, the unfolding and the wide output ([`with_scratch`]).
    let sample = |(i, yb): (usize, &mut [f32])| -> Result<()> {
        with_scratch(|[pad, cols, wide]| {
            let xp = g.pad_input(&x[i * g.in_len()..][..g.in_len()], pad);
            g.forward_banded(xp, w, bias, yb, rows, (cols, wide), store)
        })
    };
    let chunk = (g.o * store.plane(&g).0).max(1);
    if g.b >= rayon::current_num_threads() {
        y.par_chunks_mut(chunk).enumerate().try_for_each(sample)?;
    } else {
        // Few large images (inference): bands of output rows in parallel instead.
        let mut pad = Vec::new();
        for (i, yb) in y.chunks_mut(chunk).enumerate() {
            let xp = g.pad_input(&x[i * g.in_len()..][..g.in_len()], &mut pad);
            g.forward_by_bands(xp, w, bias, yb, store)?;
        }
    }
    Ok(())
}

/// What a convolution's bands write: its output rows, or those rows max-pooled 2×2 (floor,
/// as [`pool_forward`]) with the bias added after the pool. That is the same value as pooling
/// the biased output: rounding is monotonic, so the window's largest `v + b` is its largest
/// `v`, plus `b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Store {
    Full,
    Pooled,
}

impl Store {
    /// Values per output plane and per stored row.
    fn plane(self, g: &Geometry) -> (usize, usize) {
        match self {
            Store::Full => (g.out_len(), g.wo),
            Store::Pooled => ((g.ho / 2) * (g.wo / 2), g.wo / 2),
        }
    }

    /// Rows a band is cut in whole numbers of: pooled bands start at even rows.
    fn unit(self) -> usize {
        match self {
            Store::Full => 1,
            Store::Pooled => 2,
        }
    }

    /// Stored rows for `rows` output rows (from a first row that is a whole number of units).
    fn rows_of(self, rows: usize) -> usize {
        rows / self.unit()
    }

    /// A band height the store can cut at: `rows` rounded down to whole units, at least one.
    fn band_rows(self, rows: usize) -> usize {
        (rows / self.unit() * self.unit()).max(self.unit())
    }
}

/// The gradients of [`forward`] from `(x, w, ∂L/∂y)` on slices: `∂w` and `∂b` overwritten,
/// `∂x` overwritten when asked for (not for images). Samples are taken in fixed chunks
/// ([`GRAD_CHUNK`]) whose partial sums are added in chunk order, so the bits do not depend on
/// the number of threads.
pub(crate) fn backward(g: &Geometry, x: &[f32], w: &[f32], gy: &[f32], gw_out: &mut [f32], gb_out: &mut [f32], gx: Option<&mut [f32]>) -> Result<()> {
    let g = *g;
    let (ckk, n, o) = (g.ckk(), g.out_len(), g.o);
    if gy.len() != g.b * o * n {
        candle_core::bail!("conv2d backward: output gradient has {} values, expected {}", gy.len(), g.b * o * n);
    }
    let chunks = g.b.div_ceil(GRAD_CHUNK);
    // Each chunk's own part of ∂x (written in place), or nothing.
    let parts: Vec<Option<&mut [f32]>> = match gx {
        Some(gx) => gx.chunks_mut((GRAD_CHUNK * g.in_len()).max(1)).map(Some).collect(),
        None => (0..chunks).map(|_| None).collect(),
    };
    let nw = g.wide_len();
    let (hp, wp) = g.padded();
    // Per chunk: (∂w partial, ∂b partial); its samples' ∂x written on the way.
    let partials = parts
        .into_par_iter()
        .enumerate()
        .map_init(
            || (Vec::new(), vec![0f32; ckk * nw], vec![0f32; ckk * nw], vec![0f32; o * nw], vec![0f32; g.c * hp * wp]),
            |(pad, cols, gcols, gy_wide, gxp), (ci, mut gx)| -> Result<(Vec<f32>, Vec<f32>)> {
                let samples = ci * GRAD_CHUNK..((ci + 1) * GRAD_CHUNK).min(g.b);
                let mut gw = vec![0f32; o * ckk];
                let mut gb = vec![0f32; o];
                if let Some(gx) = gx.as_deref_mut() {
                    gx.fill(0.0);
                }
                for (j, i) in samples.enumerate() {
                    let gyi = &gy[i * o * n..][..o * n];
                    g.im2col_wide(g.pad_input(&x[i * g.in_len()..][..g.in_len()], pad), (0, g.ho), cols);
                    g.widen(gyi, gy_wide);
                    let rows = Mat::row_major(o, nw);
                    matmul(
                        &mut gw,
                        Mat::row_major(o, ckk),
                        gy_wide,
                        rows,
                        cols,
                        Mat::row_major(ckk, nw).t(),
                        if j > 0 { Output::Add } else { Output::Replace },
                        Threads::One,
                    )?;
                    for (acc, row) in gb.iter_mut().zip(gyi.chunks_exact(n)) {
                        *acc += row.iter().sum::<f32>();
                    }
                    if let Some(gx) = gx.as_deref_mut() {
                        matmul(gcols, Mat::row_major(ckk, nw), w, Mat::row_major(o, ckk).t(), gy_wide, rows, Output::Replace, Threads::One)?;
                        gxp.fill(0.0);
                        g.col2im_wide(gcols, gxp);
                        g.unpad_add(gxp, &mut gx[j * g.in_len()..][..g.in_len()]);
                    }
                }
                Ok((gw, gb))
            },
        )
        .collect::<Result<Vec<_>>>()?;
    // The partial sums added in chunk order.
    gw_out.fill(0.0);
    gb_out.fill(0.0);
    for (pw, pb) in &partials {
        gw_out.iter_mut().zip(pw).for_each(|(a, v)| *a += v);
        gb_out.iter_mut().zip(pb).for_each(|(a, v)| *a += v);
    }
    Ok(())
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

/// The maximum of each `(H, W)` plane: `(B, C, H, W)` → `(B, C)`, one pass forward, and
/// backward the gradient to each plane's first maximum (as the training step's
/// [`crate::Tape`] routes it). It replaces candle's two reductions (`max_keepdim` over each
/// axis), the last candle kernel of a VIMEDNet forward pass.
pub fn global_max_pool(x: &Tensor) -> Result<Tensor> {
    if !x.device().is_cpu() {
        return x.max_keepdim(3)?.max_keepdim(2)?.flatten_from(1);
    }
    x.contiguous()?.apply_op1(GlobalMaxPool)
}

/// Each plane of `x` (`len` values each): the index and value of its first maximum.
pub(crate) fn plane_maxima(x: &[f32], len: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
    x.chunks_exact(len.max(1)).map(|plane| plane.iter().enumerate().fold((0, f32::NEG_INFINITY), |(k, m), (j, &v)| if v > m { (j, v) } else { (k, m) }))
}

/// [`global_max_pool`]'s backward pass: `gx` zero but for each plane's maximum `cells[p]`
/// (of `len` values), which gets `gy[p]`. The op and [`crate::Tape`] both route through it.
pub(crate) fn global_pool_backward(len: usize, cells: impl IntoIterator<Item = usize>, gy: &[f32], gx: &mut [f32]) {
    gx.fill(0.0);
    for (p, (cell, &g)) in cells.into_iter().zip(gy).enumerate() {
        gx[p * len + cell] = g;
    }
}

struct GlobalMaxPool;

impl CustomOp1 for GlobalMaxPool {
    fn name(&self) -> &'static str {
        "im2path-global-max-pool"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let &[b, c, h, w] = l.dims() else { candle_core::bail!("global_max_pool expects (B, C, H, W), got {:?}", l.dims()) };
        let x = slice("global_max_pool", s, l)?;
        let y: Vec<f32> = plane_maxima(x, h * w).map(|(_, v)| v).collect();
        Ok((CpuStorage::F32(y), Shape::from((b, c))))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let (b, c, h, w) = x.dims4()?;
        let (xv, gv) = (x.flatten_all()?.to_vec1::<f32>()?, grad.flatten_all()?.to_vec1::<f32>()?);
        let mut gx = vec![0f32; xv.len()];
        global_pool_backward(h * w, plane_maxima(&xv, h * w).map(|(cell, _)| cell), &gv, &mut gx);
        Ok(Some(Tensor::from_vec(gx, (b, c, h, w), x.device())?))
    }
}

struct MaxPool2;

/// The maximum of one 2×2 window, its top row `t` and bottom row `b`, and which of its cells
/// holds it (0, 1 top, 2, 3 bottom); ties go to the first in row-major order, as in candle and
/// PyTorch. Selects, not branches, so the loops that call it vectorize.
#[inline(always)]
fn window_max(t: &[f32], b: &[f32]) -> (f32, usize) {
    let (m, k) = if t[1] > t[0] { (t[1], 1) } else { (t[0], 0) };
    let (m, k) = if b[0] > m { (b[0], 2) } else { (m, k) };
    if b[1] > m { (b[1], 3) } else { (m, k) }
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
        pool_forward((h, w), x, &mut y);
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
        let mut gx = vec![0f32; b * c * h * w];
        pool_backward((h, w), x, gy, &mut gx);
        Ok((CpuStorage::F32(gx), Shape::from((b, c, h, w))))
    }
}

/// 2×2 max pooling of planes `h × w` (as many as `x` holds) into `y`.
pub(crate) fn pool_forward((h, w): (usize, usize), x: &[f32], y: &mut [f32]) {
    let (ho, wo) = (h / 2, w / 2);
    // Row by row from slices, so the loop has no bounds checks and vectorizes (cell by
    // cell through an index function it was an eighth of a 680 px VIMEDNet forward pass).
    y.par_chunks_mut((ho * wo).max(1)).enumerate().for_each(|(p, yp)| {
        for (oy, yrow) in yp.chunks_exact_mut(wo.max(1)).enumerate() {
            let top = &x[p * h * w + 2 * oy * w..][..2 * wo];
            let bottom = &x[p * h * w + (2 * oy + 1) * w..][..2 * wo];
            for ((v, t), b) in yrow.iter_mut().zip(top.chunks_exact(2)).zip(bottom.chunks_exact(2)) {
                *v = window_max(t, b).0;
            }
        }
    });
}

/// The gradient of [`pool_forward`]: each output gradient routed to its window's maximum,
/// every value of `gx` written.
pub(crate) fn pool_backward((h, w): (usize, usize), x: &[f32], gy: &[f32], gx: &mut [f32]) {
    let (ho, wo) = (h / 2, w / 2);
    // Row by row from slices, as the forward pass: first which cell of each window holds its
    // maximum, then the two rows of cells written from that (the gradient at the maximum,
    // `+ 0.0` as the sum into zeros gave, zero elsewhere). Two simple loops instead of one
    // that wrote four cells per window: 1.95 → 1.1 ms for VIMEDNet's first pool at 40×40,
    // batch 140 (same bits; timed with a throwaway program on this VM).
    gx.par_chunks_mut((h * w).max(1)).enumerate().for_each_init(
        || vec![0u8; wo],
        |cells, (p, gxp)| {
            if h % 2 == 1 || w % 2 == 1 {
                // The odd last row or column belongs to no window.
                gxp.fill(0.0);
            }
            for oy in 0..ho {
                let top = &x[p * h * w + 2 * oy * w..][..2 * wo];
                let bottom = &x[p * h * w + (2 * oy + 1) * w..][..2 * wo];
                for ((k, t), b) in cells.iter_mut().zip(top.chunks_exact(2)).zip(bottom.chunks_exact(2)) {
                    *k = window_max(t, b).1 as u8;
                }
                let g_row = &gy[p * ho * wo + oy * wo..][..wo];
                let (g_top, g_bottom) = gxp[2 * oy * w..].split_at_mut(w);
                for (row, first) in [(&mut g_top[..2 * wo], 0u8), (&mut g_bottom[..2 * wo], 2)] {
                    for ((pair, &k), &g) in row.chunks_exact_mut(2).zip(cells.iter()).zip(g_row) {
                        pair[0] = if k == first { g + 0.0 } else { 0.0 };
                        pair[1] = if k == first + 1 { g + 0.0 } else { 0.0 };
                    }
                }
            }
        },
    );
}
