//! The one image type: a single channel of `f32`, row-major.

use crate::Error;

/// A gray image, row-major, `width × height` values (usually in [0, 1]).
#[derive(Clone, Debug, PartialEq)]
pub struct Gray {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width · height` values, row by row.
    pub data: Vec<f32>,
}

impl Gray {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: f32) -> Gray {
        Gray { width, height, data: vec![value; width * height] }
    }

    /// Wraps `data`, checking its length.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Result<Gray, Error> {
        if width == 0 || height == 0 {
            return Err(Error::BadImage(format!("{width}×{height} has no pixels")));
        }
        if data.len() != width * height {
            return Err(Error::BadImage(format!("{width}×{height} needs {} values, got {}", width * height, data.len())));
        }
        Ok(Gray { width, height, data })
    }

    /// The value at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// The image at a point (pixel centres at +0.5; the edge pixels extend to the image's edge),
    /// `outside` beyond the edge.
    pub fn bilinear(&self, p: [f64; 2], outside: f32) -> f64 {
        if !(p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= self.width as f64 && p[1] <= self.height as f64) {
            return outside as f64;
        }
        let (fx, fy) = (p[0] - 0.5, p[1] - 0.5);
        // fx, fy ≥ −0.5 here, so the floor is the truncation or −1: the same values as
        // `f64::floor`, which is a libm call on the baseline x86-64 (snapping samples this
        // hundreds of thousands of times a photo).
        let floor = |v: f64| if v >= 0.0 { (v as i64) as f64 } else { -1.0 };
        let (x0, y0) = (floor(fx), floor(fy));
        let (ax, ay) = (fx - x0, fy - y0);
        // The four pixels around the point: read directly inside, clamped at the edge.
        let (a, b, c, d) = if x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 < self.width as f64 && y0 + 1.0 < self.height as f64 {
            let i = y0 as usize * self.width + x0 as usize;
            (self.data[i], self.data[i + 1], self.data[i + self.width], self.data[i + self.width + 1])
        } else {
            let at = |x: f64, y: f64| self.get(x.clamp(0.0, self.width as f64 - 1.0) as usize, y.clamp(0.0, self.height as f64 - 1.0) as usize);
            (at(x0, y0), at(x0 + 1.0, y0), at(x0, y0 + 1.0), at(x0 + 1.0, y0 + 1.0))
        };
        let top = a as f64 * (1.0 - ax) + b as f64 * ax;
        let bottom = c as f64 * (1.0 - ax) + d as f64 * ax;
        top * (1.0 - ay) + bottom * ay
    }

    /// Sets the value at column `x`, row `y`.
    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = v;
    }

    /// Whether this is dark ink on a light sheet: its median is above one half (strokes
    /// cover a small part of a digit image, so the median is the sheet's).
    pub fn is_dark_on_light(&self) -> bool {
        quantile(&self.data, 0.5) > 0.5
    }

    /// The median value (nearest rank): a photo's background.
    pub fn median(&self) -> f32 {
        quantile(&self.data, 0.5)
    }

    /// `1 − v` for every pixel.
    pub fn invert(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 1.0 - *v);
    }

    /// The image downscaled to `width × height` (each no larger than its own) by the area
    /// average: each output pixel is the mean of the input area it covers, edge pixels weighted
    /// by the fraction of them inside ([`area_average`] over its values).
    pub fn downscaled(&self, width: usize, height: usize) -> Result<Gray, Error> {
        area_average(&self.data, (self.width, self.height), (width, height))
    }

    /// Maps the `lo_q` quantile to 0 and the `hi_q` quantile to 1, clamped to [0, 1]: the
    /// crop's background to black and its ink to white, whatever the lighting and contrast.
    /// An image without contrast (the two quantiles within 1e-3) becomes all zero.
    pub fn stretch(&mut self, lo_q: f64, hi_q: f64) {
        let [lo, hi] = quantiles(&self.data, [lo_q, hi_q]);
        let span = hi - lo;
        for v in &mut self.data {
            *v = if span > 1e-3 { ((*v - lo) / span).clamp(0.0, 1.0) } else { 0.0 };
        }
    }
}

/// `src` (`size.0 × size.1` values, row-major: `u8` levels or `f32`, each as `f32`) downscaled
/// to `to` by the area average, in two separable passes (columns, then rows). Written here,
/// not taken from the `image` crate: its triangle filter spent half a second of a 12 MP
/// photo's `predict` bringing it to 4 megapixels, where this pass, one weighted sum per input
/// pixel and axis, takes a few tens of milliseconds, and it reads 8-bit luma directly, so a
/// phone photo is never held as `f32` at full size.
pub fn area_average<T: Copy + Into<f32>>(src: &[T], size: (usize, usize), to: (usize, usize)) -> Result<Gray, Error> {
    let ((w, h), (nw, nh)) = (size, to);
    if src.len() != w * h || nw == 0 || nh == 0 || nw > w || nh > h {
        return Err(Error::BadImage(format!("cannot area-average {w}×{h} ({} values) to {nw}×{nh}", src.len())));
    }
    let (across, down) = (spans(w, nw), spans(h, nh));
    // Down the columns first, whole rows at a time (contiguous, so it vectorizes): nh × w.
    let mut cols = vec![0f32; nh * w];
    for (out, span) in cols.chunks_exact_mut(w).zip(&down) {
        for (&k, row) in span.weights.iter().zip(src.chunks_exact(w).skip(span.first)) {
            out.iter_mut().zip(row).for_each(|(o, &v)| *o += k * v.into());
        }
    }
    // Then across the nh rows left.
    let mut data = vec![0f32; nh * nw];
    for (row, out) in cols.chunks_exact(w).zip(data.chunks_exact_mut(nw)) {
        for (o, span) in out.iter_mut().zip(&across) {
            *o = span.weights.iter().zip(&row[span.first..]).map(|(&k, &v)| k * v).sum();
        }
    }
    Gray::from_vec(nw, nh, data)
}

/// The input pixels one output pixel covers along an axis: from `first`, one weight each
/// (summing to 1).
struct Span {
    first: usize,
    weights: Vec<f32>,
}

/// The spans of the `to` output pixels over `from` input pixels (`to ≤ from`): output `o`
/// covers input `[o·f, (o+1)·f)`, `f = from / to`.
fn spans(from: usize, to: usize) -> Vec<Span> {
    let f = from as f64 / to as f64;
    (0..to)
        .map(|o| {
            let (a, b) = (o as f64 * f, ((o + 1) as f64 * f).min(from as f64));
            let (first, last) = (a.floor() as usize, (b.ceil() as usize).min(from));
            let weights = (first..last).map(|i| ((b.min(i as f64 + 1.0) - a.max(i as f64)).max(0.0) / f) as f32).collect();
            Span { first, weights }
        })
        .collect()
}

/// The `q` quantile of `values` (nearest rank; NaN sorts last).
pub(crate) fn quantile(values: &[f32], q: f64) -> f32 {
    quantiles(values, [q])[0]
}

/// The `qs` quantiles of `values` ([`quantile`] each) from one copy, each selection in the
/// part the last one left above it.
///
/// Why not `select_nth_unstable_by(f32::total_cmp)` per quantile: the window search stretches
/// every window's crop to two of its quantiles, and those selections were an eighth of
/// `predict` on a photo without a digit (`perf`, `data/photos/moon.png`). Here the values are
/// selected as integers in `f32::total_cmp`'s order ([`total_key`]), so each comparison is one
/// instruction, and the second quantile is looked for only among the values above the first.
/// The k-th smallest value does not depend on how it is found, so the results are the same.
pub(crate) fn quantiles<const N: usize>(values: &[f32], qs: [f64; N]) -> [f32; N] {
    if values.is_empty() {
        return [f32::NAN; N];
    }
    let mut keys: Vec<i32> = values.iter().map(|&v| total_key(v)).collect();
    let last = keys.len() - 1;
    let ranks = qs.map(|q| ((q.clamp(0.0, 1.0) * last as f64).round() as usize).min(last));
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by_key(|&i| ranks[i]);
    let mut out = [0f32; N];
    let mut from = 0;
    for i in order {
        let k = ranks[i];
        keys[from..].select_nth_unstable(k - from);
        out[i] = from_key(keys[k]);
        from = k;
    }
    out
}

/// An `i32` whose order is `f32::total_cmp`'s: the sign bit kept, the other bits of a negative
/// value flipped (what `total_cmp` itself does to both sides of each comparison).
fn total_key(v: f32) -> i32 {
    let b = v.to_bits() as i32;
    b ^ ((((b >> 31) as u32) >> 1) as i32)
}

/// The value of a [`total_key`] (the map is its own inverse).
fn from_key(k: i32) -> f32 {
    f32::from_bits((k ^ ((((k >> 31) as u32) >> 1) as i32)) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every quantile, alone and in sets in any order, is the nearest-rank value of a full sort
    /// by `f32::total_cmp`, bit for bit: negative values and zeros of both signs, infinities,
    /// NaN, ties, one value.
    #[test]
    fn quantiles_are_the_nearest_ranks_of_a_full_sort() {
        let mut state = 99u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let special = [0.0, -0.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -1.5, 1.5];
        for n in [1usize, 2, 7, 100, 1601] {
            let values: Vec<f32> = (0..n)
                .map(|_| match next() % 4 {
                    0 => special[next() as usize % special.len()],
                    1 => (next() % 5) as f32 * 0.25,
                    _ => (next() as f32 / u32::MAX as f32 - 0.5) * 8.0,
                })
                .collect();
            let mut sorted = values.clone();
            sorted.sort_by(f32::total_cmp);
            let at = |q: f64| sorted[((q * (n - 1) as f64).round() as usize).min(n - 1)].to_bits();
            for qs in [[0.0, 1.0, 0.5], [0.99, 0.5, 0.5], [0.3, 0.02, 0.98]] {
                let got = quantiles(&values, qs);
                for (q, g) in qs.iter().zip(got) {
                    assert_eq!(g.to_bits(), at(*q), "n {n}, q {q} of {qs:?}");
                }
                assert_eq!(quantile(&values, qs[0]).to_bits(), at(qs[0]));
            }
        }
        assert!(quantile(&[], 0.5).is_nan());
    }
}
