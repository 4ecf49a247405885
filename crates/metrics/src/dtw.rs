//! Exact DTW with Euclidean point cost and the symmetric step pattern
//! `D(i, j) = c(i, j) + min(D(i−1, j−1), D(i−1, j), D(i, j−1))`.
//!
//! This is the pattern of the Python `dtw` package the paper evaluated with, whose
//! returned distance was `D(n−1, m−1) / (n + m)` ([`Dtw::px`]).

use crate::Error;

/// A borrowed sequence of points, `dim` coordinates each, stored point after point.
#[derive(Clone, Copy, Debug)]
pub struct Points<'a> {
    data: &'a [f64],
    dim: usize,
}

impl<'a> Points<'a> {
    /// Wraps `data` as points of dimension `dim`; errors if the length is not a multiple.
    pub fn new(data: &'a [f64], dim: usize) -> Result<Points<'a>, Error> {
        if dim == 0 || data.len() % dim != 0 {
            return Err(Error::Ragged { len: data.len(), dim });
        }
        Ok(Points { data, dim })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Coordinates per point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Point `i`.
    pub fn point(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    fn check(&self, which: &'static str) -> Result<(), Error> {
        if self.is_empty() {
            return Err(Error::Empty { which });
        }
        match self.data.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(Error::NonFinite { which, index, value: self.data[index] }),
            None => Ok(()),
        }
    }
}

/// How to run DTW.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DtwOptions {
    /// Sakoe–Chiba band: cell (i, j) is allowed only if `j` is within `radius` of the
    /// diagonal point `i·(m−1)/(n−1)`. `None` is exact, unconstrained DTW.
    pub band: Option<usize>,
    /// Also return the optimal warping path (costs O(n·m) memory instead of O(min(n, m))).
    pub with_path: bool,
}

/// The result of one DTW alignment.
#[derive(Clone, Debug, PartialEq)]
pub struct Dtw {
    /// Accumulated cost `D(n−1, m−1)`: the sum of point distances along the optimal path.
    pub cost: f64,
    /// Length of sequence a.
    pub n: usize,
    /// Length of sequence b.
    pub m: usize,
    /// Number of aligned pairs on the optimal path (ties broken diagonal first).
    pub steps: usize,
    /// The optimal warping path as (index in a, index in b), from (0, 0) to (n−1, m−1),
    /// when requested.
    pub path: Option<Vec<(usize, usize)>>,
}

impl Dtw {
    /// `cost / (n + m)`: the paper's figure, reported as `dtw_px`.
    pub fn px(&self) -> f64 {
        self.cost / (self.n + self.m) as f64
    }

    /// Mean distance over the aligned pairs, reported as `dtw_mean_aligned_px`.
    pub fn mean_aligned_px(&self) -> f64 {
        self.cost / self.steps as f64
    }
}

/// Aligns `a` and `b`; errors on empty, non-finite or dimension-mismatched input.
pub fn dtw(a: Points<'_>, b: Points<'_>, options: &DtwOptions) -> Result<Dtw, Error> {
    a.check("a")?;
    b.check("b")?;
    if a.dim() != b.dim() {
        return Err(Error::DimensionMismatch { a: a.dim(), b: b.dim() });
    }
    // The inner loop runs over the shorter sequence so the rolling rows are short.
    let swapped = b.len() > a.len();
    let (long, short) = if swapped { (b, a) } else { (a, b) };
    let mut result = match (options.with_path, options.band) {
        (true, band) => full_matrix(long, short, band)?,
        (false, None) => {
            let (cost, steps) = crate::wavefront::cost(long, short);
            Dtw { cost, n: long.len(), m: short.len(), steps, path: None }
        }
        (false, band) => rolling(long, short, band)?,
    };
    if swapped {
        std::mem::swap(&mut result.n, &mut result.m);
        if let Some(path) = &mut result.path {
            for pair in path.iter_mut() {
                *pair = (pair.1, pair.0);
            }
        }
    }
    Ok(result)
}

fn distance(p: &[f64], q: &[f64]) -> f64 {
    p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt()
}

/// The allowed j-range of row i (inclusive), given the band.
fn band_range(i: usize, n: usize, m: usize, band: Option<usize>) -> (usize, usize) {
    match band {
        None => (0, m - 1),
        Some(r) => {
            let centre = if n > 1 { i as f64 * (m - 1) as f64 / (n - 1) as f64 } else { 0.0 };
            let lo = (centre - r as f64).ceil().max(0.0) as usize;
            let hi = ((centre + r as f64).floor() as usize).min(m - 1);
            if n == 1 { (0, m - 1) } else { (lo, hi) }
        }
    }
}

/// Picks the best predecessor among diagonal, up, left (in that order on ties).
fn best(diag: (f64, u32), up: (f64, u32), left: (f64, u32)) -> (f64, u32, u8) {
    let mut out = (diag.0, diag.1, 0u8);
    if up.0 < out.0 {
        out = (up.0, up.1, 1);
    }
    if left.0 < out.0 {
        out = (left.0, left.1, 2);
    }
    out
}

fn rolling(a: Points<'_>, b: Points<'_>, band: Option<usize>) -> Result<Dtw, Error> {
    let (n, m) = (a.len(), b.len());
    let inf = (f64::INFINITY, 0u32);
    let mut prev = vec![inf; m];
    let mut cur = vec![inf; m];
    for i in 0..n {
        let (lo, hi) = band_range(i, n, m, band);
        cur.iter_mut().for_each(|c| *c = inf);
        let pa = a.point(i);
        for j in lo..=hi {
            let c = distance(pa, b.point(j));
            let (acc, steps) = if i == 0 && j == 0 {
                (0.0, 0)
            } else {
                let diag = if i > 0 && j > 0 { prev[j - 1] } else { inf };
                let up = if i > 0 { prev[j] } else { inf };
                let left = if j > 0 { cur[j - 1] } else { inf };
                let (acc, steps, _) = best(diag, up, left);
                (acc, steps)
            };
            cur[j] = (acc + c, steps + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    let (cost, steps) = prev[m - 1];
    if !cost.is_finite() {
        return Err(Error::BandTooNarrow { radius: band.unwrap_or(0) });
    }
    Ok(Dtw { cost, n, m, steps: steps as usize, path: None })
}

fn full_matrix(a: Points<'_>, b: Points<'_>, band: Option<usize>) -> Result<Dtw, Error> {
    let (n, m) = (a.len(), b.len());
    let inf = (f64::INFINITY, 0u32);
    let mut acc = vec![inf; n * m];
    let mut from = vec![0u8; n * m];
    for i in 0..n {
        let (lo, hi) = band_range(i, n, m, band);
        let pa = a.point(i);
        for j in lo..=hi {
            let c = distance(pa, b.point(j));
            let (best_acc, steps, dir) = if i == 0 && j == 0 {
                (0.0, 0, 0)
            } else {
                let diag = if i > 0 && j > 0 { acc[(i - 1) * m + j - 1] } else { inf };
                let up = if i > 0 { acc[(i - 1) * m + j] } else { inf };
                let left = if j > 0 { acc[i * m + j - 1] } else { inf };
                best(diag, up, left)
            };
            acc[i * m + j] = (best_acc + c, steps + 1);
            from[i * m + j] = dir;
        }
    }
    let (cost, steps) = acc[n * m - 1];
    if !cost.is_finite() {
        return Err(Error::BandTooNarrow { radius: band.unwrap_or(0) });
    }
    let mut path = Vec::with_capacity(steps as usize);
    let (mut i, mut j) = (n - 1, m - 1);
    loop {
        path.push((i, j));
        if i == 0 && j == 0 {
            break;
        }
        match from[i * m + j] {
            0 => (i, j) = (i - 1, j - 1),
            1 => i -= 1,
            _ => j -= 1,
        }
    }
    path.reverse();
    Ok(Dtw { cost, n, m, steps: steps as usize, path: Some(path) })
}
