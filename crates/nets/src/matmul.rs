//! Matrix products on slices for the CPU kernels, through faer's GEMM (safe, and on the
//! 2-core Xeon we measure on 2–4× faster than the `gemm` crate candle's own `matmul` calls:
//! 145 against 44 GFLOP/s on CIMEDNet's 140 × 20480 · 20480 × 600 layer; docs/nets.md).
//!
//! A [`Mat`] is a dense row-major matrix in a slice, or the transpose of one; [`matmul`]
//! checks shapes and lengths, so a mistake is an `Err`, never a panic.

use faer::{Accum, MatMut, MatRef, Par};

/// A `rows × cols` matrix: row-major in its slice, or (`transposed`) the transpose of the
/// row-major `cols × rows` matrix stored there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Mat {
    pub rows: usize,
    pub cols: usize,
    pub transposed: bool,
}

impl Mat {
    /// A dense row-major matrix.
    pub fn row_major(rows: usize, cols: usize) -> Mat {
        Mat { rows, cols, transposed: false }
    }

    /// The transpose (no data moves).
    pub fn t(self) -> Mat {
        Mat { rows: self.cols, cols: self.rows, transposed: !self.transposed }
    }

    fn len(&self) -> usize {
        self.rows * self.cols
    }

    fn view<'a>(&self, data: &'a [f32]) -> MatRef<'a, f32> {
        if self.transposed {
            MatRef::from_column_major_slice(&data[..self.len()], self.rows, self.cols)
        } else {
            MatRef::from_row_major_slice(&data[..self.len()], self.rows, self.cols)
        }
    }

    fn view_mut<'a>(&self, data: &'a mut [f32]) -> MatMut<'a, f32> {
        let len = self.len();
        if self.transposed {
            MatMut::from_column_major_slice_mut(&mut data[..len], self.rows, self.cols)
        } else {
            MatMut::from_row_major_slice_mut(&mut data[..len], self.rows, self.cols)
        }
    }
}

/// Threads a product may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Threads {
    /// The calling thread only (inside an outer parallel loop).
    One,
    /// rayon's pool.
    All,
}

/// What a product does with the destination's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Output {
    /// `dst = a·b`.
    Replace,
    /// `dst += a·b`.
    Add,
}

/// Multiply-adds from which a [`Threads::All`] product cleans every thread of the pool after
/// it, not only the calling one ([`crate::cpu::clean_upper`]): 2²² (some 40 µs of work here).
const CLEAN_POOL_MACS: usize = 1 << 22;

/// `dst = a·b` or `dst += a·b`, as `output` says.
// BLAS's shape: each slice beside its matrix description, read as one unit at call sites.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul(dst: &mut [f32], d: Mat, a: &[f32], av: Mat, b: &[f32], bv: Mat, output: Output, threads: Threads) -> candle_core::Result<()> {
    if d.rows != av.rows || av.cols != bv.rows || d.cols != bv.cols {
        candle_core::bail!("matmul: shapes {}×{} = {}×{} · {}×{} do not agree", d.rows, d.cols, av.rows, av.cols, bv.rows, bv.cols);
    }
    if d.len() > dst.len() || av.len() > a.len() || bv.len() > b.len() {
        candle_core::bail!("matmul: a matrix is larger than its slice");
    }
    let par = match threads {
        Threads::One => Par::Seq,
        Threads::All => Par::rayon(0),
    };
    let accum = match output {
        Output::Replace => Accum::Replace,
        Output::Add => Accum::Add,
    };
    faer::linalg::matmul::matmul(d.view_mut(dst), accum, av.view(a), bv.view(b), 1.0f32, par);
    // The pool is cleaned only after products worth its broadcast (about 20 µs on 2 cores):
    // a small one (a linear layer at batch 1) runs on the calling thread.
    let macs = d.rows * d.cols * av.cols;
    crate::cpu::clean_upper(if macs >= CLEAN_POOL_MACS { threads } else { Threads::One });
    Ok(())
}

/// The rate of the products the layers run (faer's f32 GEMM on rayon's pool, as `matmul`
/// with `Threads::All`) on two `n × n` matrices of ones, GFLOP/s (2n³ per product): the
/// best of `repeats` timed products after one untimed. `cargo xtask bench --suite train` sets
/// each network's training step against it, and against the peer's `torch.mm`.
pub fn gemm_rate(n: usize, repeats: usize) -> f64 {
    let (a, mut c) = (vec![1f32; n * n], vec![0f32; n * n]);
    let square = Mat::row_major(n, n);
    let mut best = f64::INFINITY;
    for i in 0..=repeats.max(1) {
        let start = std::time::Instant::now();
        matmul(&mut c, square, &a, square, &a, square, Output::Replace, Threads::All).expect("square matrices agree");
        if i > 0 {
            best = best.min(start.elapsed().as_secs_f64());
        }
    }
    2.0 * (n as f64).powi(3) / best / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_in_every_orientation_equal_the_textbook_sum() {
        let (m, k, n) = (37, 53, 29);
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 104729) % 97) as f32 / 48.0 - 1.0).collect();
        let mut reference = vec![0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                reference[i * n + j] = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
            }
        }
        let transpose = |x: &[f32], rows: usize, cols: usize| -> Vec<f32> { (0..rows * cols).map(|i| x[(i % rows) * cols + i / rows]).collect() };
        for (ta, tb, td) in (0..8).map(|bits| (bits & 1 != 0, bits & 2 != 0, bits & 4 != 0)) {
            // The same numbers stored transposed when asked, read through a transposed view.
            let (a_data, av) = if ta { (transpose(&a, m, k), Mat::row_major(k, m).t()) } else { (a.clone(), Mat::row_major(m, k)) };
            let (b_data, bv) = if tb { (transpose(&b, k, n), Mat::row_major(n, k).t()) } else { (b.clone(), Mat::row_major(k, n)) };
            let d = if td { Mat::row_major(n, m).t() } else { Mat::row_major(m, n) };
            let read = |dst: &[f32]| -> Vec<f32> { if td { transpose(dst, n, m) } else { dst.to_vec() } };
            for threads in [Threads::One, Threads::All] {
                let mut dst = vec![1f32; m * n];
                matmul(&mut dst, d, &a_data, av, &b_data, bv, Output::Add, threads).unwrap();
                let err = read(&dst).iter().zip(&reference).map(|(d, r)| (d - 1.0 - r).abs()).fold(0f32, f32::max);
                assert!(err < 1e-4, "accumulate, transposed {ta}/{tb}/{td}: {err}");
                matmul(&mut dst, d, &a_data, av, &b_data, bv, Output::Replace, threads).unwrap();
                let err = read(&dst).iter().zip(&reference).map(|(d, r)| (d - r).abs()).fold(0f32, f32::max);
                assert!(err < 1e-4, "overwrite, transposed {ta}/{tb}/{td}: {err}");
            }
        }
    }

    #[test]
    fn shapes_that_do_not_fit_are_errors() {
        let mut dst = vec![0f32; 6];
        let v = Mat::row_major(2, 3);
        assert!(matmul(&mut dst, v, &[0.0; 6], v, &[0.0; 5], Mat::row_major(3, 3), Output::Replace, Threads::One).is_err(), "b too short");
        assert!(
            matmul(&mut dst, v, &[0.0; 4], Mat::row_major(2, 2), &[0.0; 9], Mat::row_major(3, 3), Output::Replace, Threads::One).is_err(),
            "inner sizes differ"
        );
        assert!(matmul(&mut dst[..5], v, &[0.0; 4], Mat::row_major(2, 2), &[0.0; 6], v, Output::Replace, Threads::One).is_err(), "dst too short");
    }
}
