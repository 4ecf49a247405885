//! Unbanded DTW cost by anti-diagonals, the kernel behind [`crate::dtw`] when neither a band
//! nor the warping path is asked for (every evaluation).
//!
//! Why our own: the row-by-row recurrence has a loop-carried dependency through its left
//! neighbour, so each cell waits for the one before it (a min and an add of latency per
//! cell). The cells of one anti-diagonal `i + j = k` depend only on diagonals `k − 1` and
//! `k − 2`, so a diagonal is one dependency-free loop that the compiler vectorizes. For planar
//! paths (every path of this project) one loop per diagonal computes each cell's distance in
//! registers and takes the minimum over its three predecessors; for any other dimension the
//! distances are summed into a buffer a dimension at a time first (measured on an AVX2 CPU:
//! 0.30–0.44 ms against 0.54–0.71 ms for the general kernel on 500×500 planar pairs).
//!
//! Exactness: every cell adds the same distance to the same predecessor, chosen with the same
//! tie order (diagonal, then up, then left) as the row kernel, so the cost and step count
//! are bit for bit the row kernel's (tested against it on random and tied inputs).
//!
//! Layout: diagonals are indexed by `i`, stored at position `i + 1` of three rotating buffers
//! whose position 0 and never-written tail stay infinite, which is exactly the value of the
//! missing predecessors at the matrix edges; `b` is stored reversed so that the cells of a
//! diagonal read both sequences forwards.

use crate::dtw::Points;

/// `(cost, steps)` of the optimal alignment of `a` and `b` (both non-empty).
///
/// The loops below are compiled three times: for the baseline x86-64 target (SSE2, two f64
/// lanes), with AVX2 (four) and with AVX-512 (eight), the widest the CPU has chosen at run
/// time. The square root and the additions are
/// IEEE-exact in every width and no operation is fused, so both give the same bits (tested).
pub(crate) fn cost(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx512f") {
        return wide::avx512(a, b);
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        return wide::avx2(a, b);
    }
    cost_portable(a, b)
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod wide {
    use super::{Points, cost_portable};

    #[target_feature(enable = "avx512f")]
    fn avx512_copy(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
        cost_portable(a, b)
    }

    #[target_feature(enable = "avx2")]
    fn avx2_copy(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
        cost_portable(a, b)
    }

    /// Only where the CPU reports AVX-512F.
    pub(super) fn avx512(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
        // SAFETY: `cost` checks AVX-512F before calling.
        unsafe { avx512_copy(a, b) }
    }

    /// Only where the CPU reports AVX2.
    pub(super) fn avx2(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
        // SAFETY: `cost` checks AVX2 before calling.
        unsafe { avx2_copy(a, b) }
    }
}

/// [`cost`] for whatever target the crate is compiled for; inlined into each wider copy.
#[inline(always)]
pub(crate) fn cost_portable(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
    if a.dim() == 2 {
        return cost_2d(a, b);
    }
    cost_any_dim(a, b)
}

/// [`cost_portable`] for planar paths (every path of this project): each cell's distance is
/// computed in registers inside the diagonal's loop, where the general kernel makes a pass per
/// dimension over a distance buffer. The same operations in the same order (`(0 + dx²) + dy²`
/// is `dx² + dy²` exactly), so the same bits.
#[inline(always)]
fn cost_2d(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
    let (n, m) = (a.len(), b.len());
    let coord = |p: Points<'_>, t: usize, rev: bool| -> Vec<f64> {
        let len = p.len();
        (0..len).map(|r| p.point(if rev { len - 1 - r } else { r })[t]).collect()
    };
    let (ax, ay) = (coord(a, 0, false), coord(a, 1, false));
    let (bx, by) = (coord(b, 0, true), coord(b, 1, true));
    let mut w = Wavefront::new(n);
    let (dx, dy) = (ax[0] - bx[m - 1], ay[0] - by[m - 1]);
    w.first((dx * dx + dy * dy).sqrt());
    for k in 1..n + m - 1 {
        let (lo, len, r0) = diagonal(k, n, m);
        let (pax, pay, pbx, pby) = (&ax[lo..lo + len], &ay[lo..lo + len], &bx[r0..r0 + len], &by[r0..r0 + len]);
        w.next(lo, len, |c| {
            let (dx, dy) = (pax[c] - pbx[c], pay[c] - pby[c]);
            (dx * dx + dy * dy).sqrt()
        });
    }
    w.end(n)
}

/// [`cost_portable`] for points of any dimension.
#[inline(always)]
fn cost_any_dim(a: Points<'_>, b: Points<'_>) -> (f64, usize) {
    let (n, m, dim) = (a.len(), b.len(), a.dim());
    // Coordinates by dimension; b reversed (row r holds b's point m − 1 − r).
    let a_by_dim: Vec<Vec<f64>> = (0..dim).map(|t| (0..n).map(|i| a.point(i)[t]).collect()).collect();
    let b_rev_by_dim: Vec<Vec<f64>> = (0..dim).map(|t| (0..m).map(|r| b.point(m - 1 - r)[t]).collect()).collect();
    let mut w = Wavefront::new(n);
    let mut dist = vec![0.0f64; n.min(m)];
    for k in 0..n + m - 1 {
        let (lo, len, r0) = diagonal(k, n, m);
        // Point distances of the diagonal's cells (i, k − i), i = lo..lo + len, summed over the
        // dimensions in order as `dtw::distance` does, so the values are identical.
        let d = &mut dist[..len];
        d.iter_mut().for_each(|v| *v = 0.0);
        for t in 0..dim {
            let (pa, pb) = (&a_by_dim[t][lo..lo + len], &b_rev_by_dim[t][r0..r0 + len]);
            for c in 0..len {
                let diff = pa[c] - pb[c];
                d[c] += diff * diff;
            }
        }
        d.iter_mut().for_each(|v| *v = v.sqrt());
        if k == 0 {
            w.first(d[0]);
        } else {
            w.next(lo, len, |c| d[c]);
        }
    }
    w.end(n)
}

/// Diagonal `k`'s cells `(i, k − i)`: the first `i`, how many, and the row of reversed `b`
/// that cell `i = lo` reads.
#[inline(always)]
fn diagonal(k: usize, n: usize, m: usize) -> (usize, usize, usize) {
    let lo = k.saturating_sub(m - 1);
    (lo, k.min(n - 1) - lo + 1, m - 1 - (k - lo))
}

/// Diagonals k − 2, k − 1 and k of the accumulated costs and of the step counts (as f64, so
/// that one comparison mask selects both), rotated after each diagonal.
struct Wavefront {
    acc2: Vec<f64>,
    acc1: Vec<f64>,
    acc0: Vec<f64>,
    st2: Vec<f64>,
    st1: Vec<f64>,
    st0: Vec<f64>,
}

impl Wavefront {
    fn new(n: usize) -> Wavefront {
        let inf = || vec![f64::INFINITY; n + 1];
        let zero = || vec![0.0f64; n + 1];
        Wavefront { acc2: inf(), acc1: inf(), acc0: inf(), st2: zero(), st1: zero(), st0: zero() }
    }

    /// Diagonal 0, the one cell (0, 0) at distance `d`, held as diagonal k − 1 for k = 1.
    fn first(&mut self, d: f64) {
        self.acc1[1] = d;
        self.st1[1] = 1.0;
    }

    /// The diagonal of cells `lo..lo + len` at distances `dist(0..len)`, from the two before it.
    #[inline(always)]
    fn next(&mut self, lo: usize, len: usize, dist: impl Fn(usize) -> f64) {
        let (diag, up, left) = (&self.acc2[lo..lo + len], &self.acc1[lo..lo + len], &self.acc1[lo + 1..lo + 1 + len]);
        let (diag_s, up_s, left_s) = (&self.st2[lo..lo + len], &self.st1[lo..lo + len], &self.st1[lo + 1..lo + 1 + len]);
        let (out, out_s) = (&mut self.acc0[lo + 1..lo + 1 + len], &mut self.st0[lo + 1..lo + 1 + len]);
        for c in 0..len {
            let d = dist(c);
            // Every value loaded, then selected: a select between two loads becomes a select
            // between two addresses, and LLVM then leaves the loop scalar (seen on AVX2).
            let (dv, uv, lv) = (diag[c], up[c], left[c]);
            let (ds, us, ls) = (diag_s[c], up_s[c], left_s[c]);
            let take_up = uv < dv;
            let (b1, s1) = (if take_up { uv } else { dv }, if take_up { us } else { ds });
            let take_left = lv < b1;
            let (b2, s2) = (if take_left { lv } else { b1 }, if take_left { ls } else { s1 });
            out[c] = b2 + d;
            out_s[c] = s2 + 1.0;
        }
        // k − 1 becomes k − 2, k becomes k − 1; the old k − 2 buffer is reused for k + 1.
        std::mem::swap(&mut self.acc2, &mut self.acc1);
        std::mem::swap(&mut self.acc1, &mut self.acc0);
        std::mem::swap(&mut self.st2, &mut self.st1);
        std::mem::swap(&mut self.st1, &mut self.st0);
    }

    /// `(cost, steps)` at cell (n − 1, m − 1), once the last diagonal is done.
    fn end(&self, n: usize) -> (f64, usize) {
        (self.acc1[n], self.st1[n] as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The run-time chosen copy and the baseline copy give the same bits.
    #[test]
    fn every_compiled_width_gives_the_same_bits() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 40.0
        };
        for (n, m, dim) in [(1, 1, 2), (7, 300, 2), (517, 483, 2), (64, 65, 3), (200, 9, 1)] {
            let a: Vec<f64> = (0..n * dim).map(|_| next()).collect();
            let b: Vec<f64> = (0..m * dim).map(|_| next()).collect();
            let (pa, pb) = (Points::new(&a, dim).unwrap(), Points::new(&b, dim).unwrap());
            let base = cost_portable(pa, pb);
            let mut copies = vec![("dispatched", cost(pa, pb))];
            #[cfg(target_arch = "x86_64")]
            for (name, has, f) in [
                ("avx2", std::is_x86_feature_detected!("avx2"), wide::avx2 as fn(Points<'_>, Points<'_>) -> (f64, usize)),
                ("avx512", std::is_x86_feature_detected!("avx512f"), wide::avx512),
            ] {
                if has {
                    copies.push((name, f(pa, pb)));
                }
            }
            for (name, got) in copies {
                assert_eq!((got.0.to_bits(), got.1), (base.0.to_bits(), base.1), "{name}, {n}×{m}, dim {dim}");
            }
        }
    }
}
