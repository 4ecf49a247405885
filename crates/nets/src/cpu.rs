//! What our CPU kernels share: the parallel job size of the elementwise kernels, turning
//! candle's storage and layout into a plain `f32` slice (or saying why it cannot), and
//! unpacking a backward kernel's packed gradients, and leaving the vector registers clean
//! after faer's GEMM ([`clean_upper`]).

use candle_core::{CpuStorage, Layout, Result, Storage, Tensor};

/// Elements per parallel job of the elementwise kernels (tanh, Adam): large enough to
/// amortize scheduling, small enough to share among threads.
pub(crate) const PAR_CHUNK: usize = 1 << 14;

/// Clears the upper halves of the vector registers (`vzeroupper`) on this thread or, with
/// [`crate::matmul::Threads::All`], on every thread of the pool too: what a product leaves
/// behind before our own kernels run on those threads.
///
/// faer's f32 GEMM runs `private-gemm-x86`'s hand-written AVX-512 micro-kernels, which return
/// without `vzeroupper`. Our own kernels are compiled for baseline x86-64, so they are SSE
/// instructions, and on this CPU every SSE instruction that follows dirty upper state pays
/// for merging with it: Adam's update of CIMEDNet 80's 62 M weights took 0.11 s after a
/// training step's products and 0.02–0.03 s before the first one (the same loop in the bench
/// process, `cargo xtask bench --suite train`; slow after the products on fresh copies of the
/// arrays and on arrays of 0.5 alike, 0.035 s with a `vzeroupper` first). Cleared here
/// after each product, at one instruction per thread, plus one broadcast to the pool where
/// the product ran on it. Without AVX (no upper state to clean) this does nothing.
pub(crate) fn clean_upper(threads: crate::matmul::Threads) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx") {
        clean::here();
        if threads == crate::matmul::Threads::All {
            rayon::broadcast(|_| clean::here());
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = threads;
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod clean {
    #[target_feature(enable = "avx")]
    fn zero_upper() {
        std::arch::x86_64::_mm256_zeroupper();
    }

    /// Only where the CPU reports AVX.
    pub(super) fn here() {
        // SAFETY: `clean_upper` checks AVX before calling.
        unsafe { zero_upper() }
    }
}

/// The contiguous `f32` values of a tensor's storage; `op` names the kernel in the error.
pub(crate) fn slice<'a>(op: &str, s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { candle_core::bail!("{op} supports f32 only") };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("{op} needs contiguous tensors"),
    }
}

/// [`slice`], writable (for in-place kernels).
pub(crate) fn slice_mut<'a>(op: &str, s: &'a mut CpuStorage, l: &Layout) -> Result<&'a mut [f32]> {
    let CpuStorage::F32(v) = s else { candle_core::bail!("{op} supports f32 only") };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&mut v[a..b]),
        None => candle_core::bail!("{op} needs contiguous tensors"),
    }
}

/// Splits the flat `[∂w | ∂b | ∂x]` a layer's backward kernel returns (one tensor, as a
/// `CustomOp` must) into views shaped like `(x, w, b)`, in the order candle's `bwd` wants;
/// `∂x` is absent when the input needs no gradient.
pub(crate) fn unpack_grads(flat: &Tensor, x: &Tensor, w: &Tensor, b: &Tensor, with_x: bool) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
    let (nw, nb) = (w.elem_count(), b.elem_count());
    let gw = flat.narrow(0, 0, nw)?.reshape(w.shape())?;
    let gb = flat.narrow(0, nw, nb)?.reshape(b.shape())?;
    let gx = if with_x { Some(flat.narrow(0, nw + nb, x.elem_count())?.reshape(x.shape())?) } else { None };
    Ok((gx, Some(gw), Some(gb)))
}

/// `f` on a CPU tensor's contiguous `f32` values, without copying them (a dataset's images).
pub(crate) fn with_host<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let (storage, layout) = t.storage_and_layout();
    match &*storage {
        Storage::Cpu(cpu) => Ok(f(slice("training", cpu, layout)?)),
        _ => candle_core::bail!("training runs on the CPU only"),
    }
}
