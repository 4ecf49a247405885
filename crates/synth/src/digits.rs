//! The ten digits as control points in layout units, with their random variation.
//!
//! The shapes and perturbation ranges are those of the original s-MNIST generator
//! (abr-ijs/digit_generator, `digit0.m`–`digit9.m`): a digit is laid out in a box 2 units
//! wide and 4 high (y up), from lines (length, angle) and elliptic arcs (radii, start angle,
//! sweep), every quantity perturbed uniformly around its nominal value. Three places where
//! the original leaves a gap between consecutive control points for its pchip to bridge
//! (the stem of 6 and 9) are written here as the short straight strokes the original's
//! commented-out code describes, so that every smooth segment is tangent-continuous.

use std::f64::consts::PI;

use rand::{Rng, RngExt};

/// Layout box (units): the original's `layout.w` and `layout.h`.
const W: f64 = 2.0;
const H: f64 = 4.0;

/// Control points of one digit, with the indices of the points where the pen turns sharply.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layout {
    pub points: Vec<[f64; 2]>,
    pub corners: Vec<usize>,
}

/// Digits with sharp corners; the others (0, 6, 8, 9) are one smooth stroke.
pub fn has_corners(digit: u8) -> bool {
    matches!(digit, 1 | 2 | 3 | 4 | 5 | 7)
}

struct Pen<'r, R: Rng> {
    rng: &'r mut R,
    points: Vec<[f64; 2]>,
    corners: Vec<usize>,
}

impl<R: Rng> Pen<'_, R> {
    /// Uniform in `[−1, 1]`, the original's `rand_number()`.
    fn u(&mut self) -> f64 {
        2.0 * self.rng.random::<f64>() - 1.0
    }

    /// `nominal ± spread`.
    fn around(&mut self, nominal: f64, spread: f64) -> f64 {
        nominal + spread * self.u()
    }

    fn last(&self) -> [f64; 2] {
        *self.points.last().expect("a pen starts with a point")
    }

    /// A straight stroke of length `l` at angle `phi`, as two half steps.
    fn line(&mut self, l: f64, phi: f64) {
        for _ in 0..2 {
            let p = self.last();
            self.points.push([p[0] + 0.5 * l * phi.cos(), p[1] + 0.5 * l * phi.sin()]);
        }
    }

    /// An elliptic arc from the current point, which sits at angle `start` on the ellipse;
    /// the angle moves by `−sweep` in `n` steps (positive sweep: clockwise).
    fn arc(&mut self, rx: f64, ry: f64, start: f64, sweep: f64, n: usize) {
        let p = self.last();
        let c = [p[0] - rx * start.cos(), p[1] - ry * start.sin()];
        for i in 1..=n {
            let a = start - sweep * i as f64 / n as f64;
            self.points.push([c[0] + rx * a.cos(), c[1] + ry * a.sin()]);
        }
    }

    fn corner(&mut self) {
        self.corners.push(self.points.len() - 1);
    }
}

/// A random instance of `digit` (0–9), centred on its bounding box.
pub(crate) fn layout(digit: u8, rng: &mut impl Rng) -> Layout {
    let mut pen = Pen { rng, points: vec![[0.0, 0.0]], corners: Vec::new() };
    let deg = PI / 180.0;
    match digit {
        0 => {
            let rx = pen.around(W / 2.0, 0.2);
            let ry = pen.around(H / 2.0, 0.1);
            pen.points = (0..=16)
                .map(|i| {
                    let a = 2.0 * PI * i as f64 / 16.0;
                    [rx * a.cos(), ry * a.sin()]
                })
                .collect();
        }
        1 => {
            let stem = pen.around(H, 0.3);
            let branch = pen.around(H / 2.0, 0.1);
            let stem_angle = pen.around(-90.0 * deg, 5.0 * deg);
            let branch_angle = pen.around(58.0 * deg, 10.0 * deg);
            pen.line(branch, branch_angle);
            pen.corner();
            pen.line(stem, stem_angle);
        }
        2 => {
            let rx = pen.around(W / 2.0, 0.1);
            let ry = pen.around(W / 2.0, 0.1);
            let base = pen.around(W, 0.3);
            let reach = ((H - ry).powi(2) + rx * rx).sqrt();
            let diagonal = pen.around(H - ry, 0.1).min(reach);
            let diagonal_angle = -(1.5 * PI - ((H - ry) / rx).atan() - (diagonal / reach).asin());
            let start = pen.around(160.0 * deg, 10.0 * deg);
            let sweep = PI - (diagonal_angle + PI / 2.0) - (PI - start);
            let base_angle = pen.around(0.0, 5.0 * deg);
            pen.arc(rx, ry, start, sweep, 9);
            pen.line(diagonal, diagonal_angle);
            pen.corner();
            pen.line(base, base_angle);
        }
        3 => {
            let start1 = pen.around(160.0 * deg, 10.0 * deg);
            let sweep1 = pen.around(250.0 * deg, 20.0 * deg);
            let (r1x, r1y) = (pen.around(W / 2.0, 0.1), pen.around(W / 2.0, 0.1));
            let start2 = pen.around(90.0 * deg, 10.0 * deg);
            let sweep2 = pen.around(250.0 * deg, 0.1);
            let (r2x, r2y) = (pen.around(W / 2.0, 0.1), pen.around(W / 2.0, 0.1));
            pen.arc(r1x, r1y, start1, sweep1, 8);
            pen.corner();
            pen.arc(r2x, r2y, start2, sweep2, 8);
        }
        4 => {
            let bar = pen.around(W, 0.1);
            let bar_angle = pen.around(180.0 * deg, 5.0 * deg);
            let diagonal_angle = pen.around((H / W).atan(), 3.0 * deg);
            let diagonal = pen.around(2.0 / 3.0 * H / diagonal_angle.sin().abs(), 0.1);
            let stem_angle = pen.around(-90.0 * deg, 3.0 * deg);
            let stem = pen.around(H, 0.3);
            pen.line(bar, bar_angle);
            pen.corner();
            pen.line(diagonal, diagonal_angle);
            pen.corner();
            pen.line(stem, stem_angle);
        }
        5 => {
            let top = pen.around(W, 0.1);
            let (rx, ry) = (pen.around(W / 2.0, 0.1), pen.around(W / 2.0, 0.1));
            let down = pen.around(H - 2.0 * ry, 0.1);
            let right = pen.around(rx, 0.1);
            let top_angle = pen.around(-180.0 * deg, 10.0 * deg);
            let down_angle = pen.around(-90.0 * deg, 5.0 * deg);
            let right_angle = pen.around(0.0, 5.0 * deg);
            let sweep = pen.around(240.0 * deg, 12.0 * deg);
            pen.line(top, top_angle);
            pen.corner();
            pen.line(down, down_angle);
            pen.corner();
            pen.line(right, right_angle);
            pen.arc(rx, ry, 90.0 * deg, sweep, 9);
        }
        6 => {
            let (r1x, r1y) = (pen.around(W / 2.0, 0.1), pen.around(H / 2.0, 0.1));
            let (r2x, r2y) = (pen.around(W / 2.0, 0.1), pen.around(W / 2.0, 0.1));
            let start = pen.around(50.0 * deg, 10.0 * deg);
            let end = pen.around(180.0 * deg, 10.0 * deg);
            pen.arc(r1x, r1y, start, -(end - start), 8);
            // Straight down the left side, tangent to both arcs (the original bridges this gap
            // with pchip), then the loop, counter-clockwise from its leftmost point.
            pen.line(r2y, end + 90.0 * deg);
            pen.arc(r2x, r2y, end, -2.0 * PI, 16);
        }
        7 => {
            let top = pen.around(W, 0.1);
            let stem_angle = pen.around(-90.0 * deg - (W / H).atan(), 5.0 * deg);
            let top_angle = pen.around(0.0, 10.0 * deg);
            let stem = pen.around(H / stem_angle.sin().abs(), 0.2);
            pen.line(top, top_angle);
            pen.corner();
            pen.line(stem, stem_angle);
        }
        8 => {
            let (r1x, r1y) = (pen.around(W / 2.0, 0.1), pen.around(H / 4.0, 0.1));
            let (r2x, r2y) = (pen.around(W / 2.0, 0.1), pen.around(H / 4.0, 0.1));
            let (c1x, c2x) = (0.1 * pen.u(), 0.1 * pen.u());
            let top = (0..=16).map(|i| -PI / 2.0 + 2.0 * PI * i as f64 / 16.0).map(|a| [c1x + r1x * a.cos(), r1y + r1y * a.sin()]);
            let bottom = (1..=16).map(|i| PI / 2.0 - 2.0 * PI * i as f64 / 16.0).map(|a| [c2x + r2x * a.cos(), -r2y + r2y * a.sin()]);
            // The loops meet at the centre. The bottom loop's own first point, (c2x, 0), sits
            // beside the top loop's last one, (c1x, 0), and stepping between them could go
            // backwards; the pchip bridges from the top loop straight to the next point.
            pen.points = top.collect();
            pen.points.extend(bottom);
        }
        9 => {
            let (r1x, r1y) = (pen.around(W / 2.0, 0.1), pen.around(W / 2.0, 0.1));
            let (r2x, r2y) = (pen.around(W / 2.0, 0.1), pen.around(H / 2.0, 0.1));
            let sweep = pen.around(130.0 * deg, 10.0 * deg);
            pen.arc(r1x, r1y, 0.0, 2.0 * PI, 16);
            // Straight down from the loop into the tail, as in the 6.
            pen.line(r1y, -90.0 * deg);
            pen.arc(r2x, r2y, 0.0, sweep, 9);
        }
        _ => unreachable!("digits are validated before layout"),
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &pen.points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let mid = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let points = pen.points.iter().map(|p| [p[0] - mid[0], p[1] - mid[1]]).collect();
    Layout { points, corners: pen.corners }
}
