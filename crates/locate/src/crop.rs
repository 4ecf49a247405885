//! The square crop around a found digit, and resampling it onto a network's grid.

use crate::{Found, Gray};

/// The fraction of the crop's side that the digit's longer side takes (MNIST's 20 px digit
/// in its 28 px image is 0.71).
pub const DIGIT_FILL: f64 = 0.7;

/// A square window of the input image, in input-image pixels.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Crop {
    /// Top-left corner.
    pub origin: [f64; 2],
    /// Side.
    pub side: f64,
}

impl Crop {
    /// The crop centred on the digit's box, its side the box's longer side / [`DIGIT_FILL`].
    pub fn around(found: &Found) -> Crop {
        let side = (found.size() / DIGIT_FILL).max(1.0);
        let c = found.centre();
        Crop { origin: [c[0] - side / 2.0, c[1] - side / 2.0], side }
    }

    /// Intersection over union of the two squares (1 for the same square, 0 for disjoint ones).
    pub fn iou(&self, other: &Crop) -> f64 {
        let w = (self.origin[0] + self.side).min(other.origin[0] + other.side) - self.origin[0].max(other.origin[0]);
        let h = (self.origin[1] + self.side).min(other.origin[1] + other.side) - self.origin[1].max(other.origin[1]);
        let inter = w.max(0.0) * h.max(0.0);
        inter / (self.side * self.side + other.side * other.side - inter)
    }

    /// What a network reads: the crop resampled onto `n × n` ([`Crop::sample`]) with its
    /// contrast stretched, the median (its background) to 0 and the 99th percentile (its ink)
    /// to 1 ([`Gray::stretch`]). `synth`'s training crops and `nets::trace` both call this.
    pub fn grid(&self, img: &Gray, n: usize) -> Gray {
        self.grid_over(img, n, self.outside(img))
    }

    /// The value parts outside `img` take: its median, computed only for a crop that
    /// reaches beyond the image (every sample of a crop within it lies inside, so none reads
    /// it, and a selection over the whole image is saved).
    fn outside(&self, img: &Gray) -> f32 {
        let within =
            self.origin[0] >= 0.0 && self.origin[1] >= 0.0 && self.origin[0] + self.side <= img.width as f64 && self.origin[1] + self.side <= img.height as f64;
        if within { 0.0 } else { img.median() }
    }

    /// [`Crop::grid`] with the value of parts outside the image given (`img.median()`, computed
    /// once by a caller cutting many crops of one image).
    pub fn grid_over(&self, img: &Gray, n: usize, outside: f32) -> Gray {
        let mut grid = self.sample_over(img, n, outside);
        grid.stretch(0.5, 0.99);
        grid
    }

    /// A point of the `n × n` grid (same pixel convention) in input-image pixels.
    pub fn to_image(&self, p: [f64; 2], n: usize) -> [f64; 2] {
        let k = self.side / n as f64;
        [self.origin[0] + k * p[0], self.origin[1] + k * p[1]]
    }

    /// An input-image point on the `n × n` grid: the inverse of [`Crop::to_image`].
    pub fn to_grid(&self, p: [f64; 2], n: usize) -> [f64; 2] {
        let k = n as f64 / self.side;
        [k * (p[0] - self.origin[0]), k * (p[1] - self.origin[1])]
    }

    /// The crop resampled onto an `n × n` grid: each cell is the mean of a regular sub-grid
    /// of bilinear samples over its area (enough of them to cover every input pixel when
    /// shrinking). Parts outside the image take the image's median (its background).
    pub fn sample(&self, img: &Gray, n: usize) -> Gray {
        self.sample_over(img, n, self.outside(img))
    }

    /// [`Crop::sample`] with the value of parts outside the image given.
    ///
    /// Each sample is [`Gray::bilinear`] at [`Crop::to_image`] of its grid point, to the last
    /// bit; since a sample's x and y are independent, the floors, clamps and weights of both
    /// axes are computed once per column and row of samples (`Axis`) instead of per sample: the
    /// crops of the window search are most of `predict`'s time.
    pub fn sample_over(&self, img: &Gray, n: usize, outside: f32) -> Gray {
        self.sample_part(img, n, [0, 0], n, outside)
    }

    /// The `m × m` cells of [`Crop::sample_over`]'s `n × n` grid from cell `at` (x, y) on,
    /// to the last bit (cells past the grid's edge are cut off): the window search reads one
    /// region of a whole image's resampling, and cuts only that.
    pub fn sample_part(&self, img: &Gray, n: usize, at: [usize; 2], m: usize, outside: f32) -> Gray {
        let (mx, my) = (m.min(n.saturating_sub(at[0])), m.min(n.saturating_sub(at[1])));
        let cell = self.side / n as f64;
        let sub = (cell.ceil() as usize + 1).clamp(2, 16);
        let xs = Axis::new(self, 0, n, sub, img.width, at[0]..at[0] + mx);
        let ys = Axis::new(self, 1, n, sub, img.height, at[1]..at[1] + my);
        let mut out = Gray::new(mx, my, 0.0);
        for gy in 0..my {
            for gx in 0..mx {
                let mut acc = 0.0;
                for y in &ys.taps[gy * sub..(gy + 1) * sub] {
                    for x in &xs.taps[gx * sub..(gx + 1) * sub] {
                        acc += match (x, y) {
                            (Some(x), Some(y)) => {
                                let at = |xi: usize, yi: usize| img.data[yi * img.width + xi] as f64;
                                let top = at(x.lo, y.lo) * (1.0 - x.a) + at(x.hi, y.lo) * x.a;
                                let bottom = at(x.lo, y.hi) * (1.0 - x.a) + at(x.hi, y.hi) * x.a;
                                top * (1.0 - y.a) + bottom * y.a
                            }
                            _ => outside as f64,
                        };
                    }
                }
                out.set(gx, gy, (acc / (sub * sub) as f64) as f32);
            }
        }
        out
    }
}

/// One sample's coordinate on one axis, as [`Gray::bilinear`] takes it apart: the two pixels
/// it lies between (clamped to the image) and the weight of the second.
#[derive(Clone, Copy)]
struct Tap {
    lo: usize,
    hi: usize,
    a: f64,
}

/// The taps of every sample of one axis of [`Crop::sample_part`], cell after cell (`None`
/// outside the image).
struct Axis {
    taps: Vec<Option<Tap>>,
}

impl Axis {
    /// The taps of the grid's cells `cells` (of `n`) along `axis`.
    fn new(crop: &Crop, axis: usize, n: usize, sub: usize, len: usize, cells: std::ops::Range<usize>) -> Axis {
        let k = crop.side / n as f64;
        let taps = (cells.start * sub..cells.end * sub)
            .map(|i| {
                let u = (i / sub) as f64 + ((i % sub) as f64 + 0.5) / sub as f64;
                let p = crop.origin[axis] + k * u;
                // The same tests and arithmetic as `Gray::bilinear`, one axis at a time.
                if !(p >= 0.0 && p <= len as f64) {
                    return None;
                }
                let f = p - 0.5;
                let lo = f.floor();
                let clamp = |v: f64| v.clamp(0.0, len as f64 - 1.0) as usize;
                Some(Tap { lo: clamp(lo), hi: clamp(lo + 1.0), a: f - lo })
            })
            .collect();
        Axis { taps }
    }
}
