//! From layout control points to pixel paths: pchip per smooth segment, the layout-to-pixel
//! map, the per-sample affine jitter, and resampling at equal arc-length steps.

use nalgebra::DMatrix;
use rand::{Rng, RngExt};

use crate::digits::Layout;
use crate::pchip::Pchip;

/// Side of the digit patch in pixels.
pub const PATCH: usize = 40;

/// Nominal arc-length step of stored paths (px); the exact step is chosen per segment so
/// that both of its ends are samples.
pub const PATH_STEP: f64 = 0.2;

/// Dense samples per layout unit of chord length before resampling.
const DENSE_PER_UNIT: f64 = 200.0;

/// A digit's path in patch pixel coordinates (x right, y down, origin at the top-left pixel
/// corner), with the indices of its corner points.
#[derive(Clone, Debug, PartialEq)]
pub struct DigitPath {
    /// n × 2 points at equal arc-length steps of about 0.2 px within each segment.
    pub points: DMatrix<f64>,
    /// Indices into `points` where the pen turns sharply (empty for 0, 6, 8, 9).
    pub corners: Vec<usize>,
}

impl DigitPath {
    /// Index ranges (inclusive of both ends) of the smooth segments between corners.
    pub fn segments(&self) -> Vec<std::ops::RangeInclusive<usize>> {
        let mut bounds = vec![0];
        bounds.extend(&self.corners);
        bounds.push(self.points.nrows() - 1);
        bounds.windows(2).map(|w| w[0]..=w[1]).collect()
    }

    /// The points of segment `range` as their own matrix.
    pub fn segment_points(&self, range: std::ops::RangeInclusive<usize>) -> DMatrix<f64> {
        self.points.rows(*range.start(), range.end() - range.start() + 1).into_owned()
    }
}

/// The ranges of the random affine jitter, about the patch centre; each is the half-width of
/// a uniform draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Jitter {
    pub rotation_deg: f64,
    pub shift_px: f64,
    /// Scale 1 ± this, per axis (x, y): unequal scales change the aspect.
    pub scale: [f64; 2],
    /// Shear (slant) ± this.
    pub shear: f64,
}

impl Jitter {
    /// The original's ranges (docs/datasets.md): rotation ±8°, translation ±3 px, scale
    /// 1 ± 0.1 per axis, shear ±0.1.
    pub const PAPER: Jitter = Jitter { rotation_deg: 8.0, shift_px: 3.0, scale: [0.1, 0.1], shear: 0.1 };
    /// Wider, for real handwriting: rotation ±15°, width 0.65–1.35 and height 0.85–1.15
    /// (wide round 0s, narrow 8s), slant ±0.35 (about ±19°).
    pub const WIDE: Jitter = Jitter { rotation_deg: 15.0, shift_px: 3.0, scale: [0.35, 0.15], shear: 0.35 };
}

/// A random affine map of patch pixels about the patch centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Affine {
    m: [[f64; 2]; 2],
    t: [f64; 2],
}

impl Affine {
    /// Draws rotation, translation, scale and shear in that order (the order fixes the
    /// random stream, which the golden-hash test pins).
    pub fn random(rng: &mut impl Rng, j: &Jitter) -> Affine {
        let mut u = || 2.0 * rng.random::<f64>() - 1.0;
        let theta = u() * j.rotation_deg.to_radians();
        let (tx, ty) = (j.shift_px * u(), j.shift_px * u());
        let (sx, sy) = (1.0 + j.scale[0] * u(), 1.0 + j.scale[1] * u());
        let shear = j.shear * u();
        let (c, s) = (theta.cos(), theta.sin());
        // R · S · Sh with Sh = [[1, 0], [shear, 1]] (y picks up shear·x).
        let rs = [[c * sx, -s * sy], [s * sx, c * sy]];
        let m = [[rs[0][0] + rs[0][1] * shear, rs[0][1]], [rs[1][0] + rs[1][1] * shear, rs[1][1]]];
        Affine { m, t: [tx, ty] }
    }

    pub(crate) fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let c = PATCH as f64 / 2.0;
        let (x, y) = (p[0] - c, p[1] - c);
        [c + self.t[0] + self.m[0][0] * x + self.m[0][1] * y, c + self.t[1] + self.m[1][0] * x + self.m[1][1] * y]
    }
}

/// Layout units to patch pixels: `u/7·40 + 20`, y flipped so the layout's up is the image's up.
fn to_pixels(p: [f64; 2]) -> [f64; 2] {
    let k = PATCH as f64 / 7.0;
    let c = PATCH as f64 / 2.0;
    [c + k * p[0], c - k * p[1]]
}

/// Builds the pixel path of a layout under `affine`.
pub(crate) fn digit_path(layout: &Layout, affine: &Affine) -> DigitPath {
    let mut bounds = vec![0];
    bounds.extend(&layout.corners);
    bounds.push(layout.points.len() - 1);
    let mut rows: Vec<[f64; 2]> = Vec::new();
    let mut corners = Vec::new();
    for (k, w) in bounds.windows(2).enumerate() {
        let segment = smooth_segment(&layout.points[w[0]..=w[1]], affine);
        if k > 0 {
            // The corner is the previous segment's last point and this one's first.
            corners.push(rows.len() - 1);
            rows.extend_from_slice(&segment[1..]);
        } else {
            rows.extend_from_slice(&segment);
        }
    }
    DigitPath { points: dmp::path::points_from_rows(&rows), corners }
}

/// One smooth segment: pchip of x and y over cumulative chord length, densely sampled,
/// mapped to pixels, jittered, and resampled at equal steps of about [`PATH_STEP`].
fn smooth_segment(control: &[[f64; 2]], affine: &Affine) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(control.len());
    for &p in control {
        if pts.last() != Some(&p) {
            pts.push(p);
        }
    }
    let mut q = vec![0.0];
    for w in pts.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        q.push(q.last().unwrap() + d);
    }
    let xs: Vec<f64> = pts.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = pts.iter().map(|p| p[1]).collect();
    let (px, py) = (Pchip::new(&q, &xs), Pchip::new(&q, &ys));
    let total = *q.last().unwrap();
    let n = ((total * DENSE_PER_UNIT).ceil() as usize).max(2);
    let dense: Vec<[f64; 2]> = (0..=n)
        .map(|i| {
            let t = total * i as f64 / n as f64;
            affine.apply(to_pixels([px.eval(t), py.eval(t)]))
        })
        .collect();
    let resampled = dmp::path::resample_step(&dmp::path::points_from_rows(&dense), PATH_STEP).expect("digit segments have distinct, finite points");
    (0..resampled.nrows()).map(|i| [resampled[(i, 0)], resampled[(i, 1)]]).collect()
}
