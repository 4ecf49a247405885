//! tanh as one forward and one backward pass on the CPU.
//!
//! Why our own: candle's CPU tanh calls libm's scalar `tanhf` per element (11 ns each here:
//! 25–33 ms for one CIMEDNet conv output of 2.9M values, more than that layer's GEMM), and
//! its backward is three more full-size passes (`y²`, `1 − y²`, `· ∂y`). This tanh is
//! written branch-free so the compiler vectorizes it; its worst relative error is
//! 2.1e-7, about 3.5 f32 ulps (tested against f64 over [−20, 20]).

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use crate::cpu::{PAR_CHUNK, slice};

/// Elementwise tanh (differentiable). Other devices than the CPU use candle's.
pub fn tanh(x: &Tensor) -> Result<Tensor> {
    if !x.device().is_cpu() {
        return x.tanh();
    }
    x.contiguous()?.apply_op1(Tanh)
}

/// tanh in f32, without branches: `(e − 1)/(e + 1)` with `e = exp(2|x|)` from a degree-6
/// polynomial for `2^f` on `|f| ≤ ½`, and the Taylor series near 0, where that quotient
/// would cancel.
#[inline(always)]
fn tanh_f32(x: f32) -> f32 {
    let a = x.abs().min(9.0); // tanh(9) rounds to 1 in f32
    let t = 2.0 * std::f32::consts::LOG2_E * a;
    // Round to nearest by the 1.5·2²³ trick (vectorizes; `round` is a libm call on SSE2).
    const MAGIC: f32 = 12_582_912.0;
    let shifted = t + MAGIC;
    let n = shifted - MAGIC;
    let f = t - n;
    // 2^f = Σ (f ln 2)^k / k!, k ≤ 6: relative error < 2e-7 on |f| ≤ ½.
    let l = std::f32::consts::LN_2 * f;
    let p = 1.0 + l * (1.0 + l * (0.5 + l * (1.0 / 6.0 + l * (1.0 / 24.0 + l * (1.0 / 120.0 + l * (1.0 / 720.0))))));
    // 2^n from the bits of `shifted`, whose low mantissa bits are n (0…26): integer lane
    // operations only. `n as i32` was a saturating conversion that SSE2 does lane by lane, and
    // an overflow-checked add (the dev profile's default) branched and kept the loop scalar.
    let e = p * f32::from_bits(shifted.to_bits().wrapping_sub(MAGIC.to_bits()).wrapping_add(127) << 23);
    let big = (e - 1.0) / (e + 1.0);
    let a2 = a * a;
    // Through x¹¹: the first term left out is below 1e-9 relative at the switch, 0.3.
    let small = a * (1.0 + a2 * (-1.0 / 3.0 + a2 * (2.0 / 15.0 + a2 * (-17.0 / 315.0 + a2 * (62.0 / 2835.0 + a2 * (-1382.0 / 155_925.0))))));
    let r = if a < 0.3 { small } else { big };
    // `min` above maps NaN to 9; give it back, so a diverging run still shows NaN.
    if x.is_nan() { x } else { r.copysign(x) }
}

/// `y = tanh(x)`, elementwise, in parallel (what the op and [`crate::tape`] run).
pub(crate) fn tanh_into(x: &[f32], y: &mut [f32]) {
    y.par_chunks_mut(PAR_CHUNK).zip(x.par_chunks(PAR_CHUNK)).for_each(|(y, x)| tanh_chunk(x, y));
}

/// `y = tanh(x)` on one chunk, in the widest vectors the CPU has.
///
/// Why the wider copies: compiled for baseline x86-64 the loop runs 4 lanes of SSE, 1.8 ns a
/// value on this VM (VIMEDNet's first tanh at 60 px, batch 1: 14 µs of a 0.1 ms pass). The
/// same IEEE operations in wider lanes give the same bits (no fused multiply-adds are
/// formed), tested against the portable copy.
fn tanh_chunk(x: &[f32], y: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx512f") {
        return wide::tanh_avx512(x, y);
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        return wide::tanh_avx2(x, y);
    }
    tanh_portable(x, y)
}

/// [`tanh_chunk`] for whatever target the crate is compiled for; inlined into each wider copy.
#[inline(always)]
fn tanh_portable(x: &[f32], y: &mut [f32]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y = tanh_f32(x);
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod wide {
    use super::tanh_portable;

    #[target_feature(enable = "avx512f")]
    fn avx512_copy(x: &[f32], y: &mut [f32]) {
        tanh_portable(x, y)
    }

    #[target_feature(enable = "avx2")]
    fn avx2_copy(x: &[f32], y: &mut [f32]) {
        tanh_portable(x, y)
    }

    /// Only where the CPU reports AVX-512F.
    pub(super) fn tanh_avx512(x: &[f32], y: &mut [f32]) {
        // SAFETY: the callers check AVX-512F first.
        unsafe { avx512_copy(x, y) }
    }

    /// Only where the CPU reports AVX2.
    pub(super) fn tanh_avx2(x: &[f32], y: &mut [f32]) {
        // SAFETY: the callers check AVX2 first.
        unsafe { avx2_copy(x, y) }
    }
}

/// `∂x = ∂y · (1 − y²)` from tanh's output `y`.
pub(crate) fn tanh_grad_into(y: &[f32], gy: &[f32], gx: &mut [f32]) {
    gx.par_chunks_mut(PAR_CHUNK).zip(y.par_chunks(PAR_CHUNK).zip(gy.par_chunks(PAR_CHUNK))).for_each(|(gx, (y, gy))| {
        for ((gx, &y), &g) in gx.iter_mut().zip(y).zip(gy) {
            *gx = g * (1.0 - y * y);
        }
    });
}

struct Tanh;

impl CustomOp1 for Tanh {
    fn name(&self) -> &'static str {
        "im2path-tanh"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = slice("tanh", s, l)?;
        let mut y = vec![0f32; x.len()];
        tanh_into(x, &mut y);
        Ok((CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(&self, _x: &Tensor, y: &Tensor, gy: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(y.apply_op2_no_bwd(&gy.contiguous()?, &TanhGrad)?))
    }
}

/// `∂x = ∂y · (1 − y²)` from `(y, ∂y)`.
struct TanhGrad;

impl CustomOp2 for TanhGrad {
    fn name(&self) -> &'static str {
        "im2path-tanh-grad"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (y, gy) = (slice("tanh", s1, l1)?, slice("tanh", s2, l2)?);
        if y.len() != gy.len() {
            candle_core::bail!("tanh backward: {} values and {} gradients", y.len(), gy.len());
        }
        let mut gx = vec![0f32; y.len()];
        tanh_grad_into(y, gy, &mut gx);
        Ok((CpuStorage::F32(gx), l1.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_is_within_a_few_ulps_of_f64_everywhere() {
        let mut worst = 0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4; // [−20, 20], dense near 0 and across the switch at 0.3
            let exact = (x as f64).tanh();
            let err = (tanh_f32(x) as f64 - exact).abs() / exact.abs().max(1e-30);
            worst = worst.max(if x == 0.0 { (tanh_f32(x) as f64).abs() } else { err });
        }
        for x in [1e-30f32, 1e-10, -3e-6, 0.2999, 0.3001, 8.99, 9.01, 50.0, -1e4] {
            let exact = (x as f64).tanh();
            worst = worst.max((tanh_f32(x) as f64 - exact).abs() / exact.abs());
        }
        println!("tanh: worst relative error {worst:.2e} (f32 ulp 6e-8)");
        assert!(worst < 3e-7, "relative error {worst}");
        assert_eq!(tanh_f32(f32::INFINITY), 1.0);
        assert_eq!(tanh_f32(f32::NEG_INFINITY), -1.0);
        assert!(tanh_f32(f32::NAN).is_nan(), "NaN must propagate so training can stop on it");
    }

    #[test]
    fn the_wide_tanh_copies_give_the_portable_bits() {
        // Every lane position and a tail, across the switch at 0.3, the clamp at 9, and NaN.
        let x: Vec<f32> = (0..4099).map(|i| (i as f32 - 2049.0) * 0.0071).chain([f32::NAN, -0.3, 0.3, 9.0, -1e4, 0.0, -0.0]).collect();
        let mut want = vec![0f32; x.len()];
        tanh_portable(&x, &mut want);
        let mut copies: Vec<(&str, fn(&[f32], &mut [f32]))> = vec![("dispatched", tanh_chunk)];
        #[cfg(target_arch = "x86_64")]
        for (name, has, f) in [
            ("avx2", std::is_x86_feature_detected!("avx2"), wide::tanh_avx2 as fn(&[f32], &mut [f32])),
            ("avx512", std::is_x86_feature_detected!("avx512f"), wide::tanh_avx512),
        ] {
            if has {
                copies.push((name, f));
            }
        }
        for (name, f) in copies {
            let mut got = vec![1f32; x.len()];
            f(&x, &mut got);
            let same = got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{name}: not the portable copy's bits");
        }
    }
}
