//! Rasterizing paths: the binary disc stamp of s-MNIST, the antialiased grayscale stroke,
//! and compositing a digit patch onto a background; the Gaussian blur of the photos' ink
//! (`gaussian_blur`).

use nalgebra::DMatrix;

use crate::Composite;
pub use crate::background::gaussian_blur;

/// A single-channel image, row-major, `width × height` values in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Values, row after row.
    pub data: Vec<f32>,
}

impl Canvas {
    /// A black canvas.
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas { width, height, data: vec![0.0; width * height] }
    }
}

/// s-MNIST's image: a pixel is 1 when its centre lies closer than `radius` to a path point.
pub fn binary(points: &DMatrix<f64>, size: usize, radius: f64) -> Canvas {
    let mut c = Canvas::new(size, size);
    stamp(points, radius, size, |y, xs| c.data[y * size..][xs].fill(1.0));
    c
}

/// Antialiased stroke of `radius`: each pixel's value is the fraction of its 4×4
/// sub-samples closer than `radius` to a path point.
pub fn grayscale(points: &DMatrix<f64>, size: usize, radius: f64) -> Canvas {
    const SUB: usize = 4;
    // The sub-sample grid is one buffer per thread, all zeros between calls (only the rows a
    // call touched are cleared again): a fresh zeroed grid per render came from new pages,
    // whose faults and clearing were a sixth of making a pen dataset.
    thread_local! {
        static HITS: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let fine = size * SUB;
    HITS.with_borrow_mut(|buffer| {
        if buffer.len() < fine * fine {
            buffer.resize(fine * fine, 0);
        }
        let hits = &mut buffer[..fine * fine];
        // The coarse rows and columns the runs touched.
        let (mut rows, mut cols) = ((usize::MAX, 0), (usize::MAX, 0));
        stamp(&(points * SUB as f64), radius * SUB as f64, fine, |y, xs| {
            rows = (rows.0.min(y / SUB), rows.1.max(y / SUB + 1));
            cols = (cols.0.min(xs.start / SUB), cols.1.max((xs.end - 1) / SUB + 1));
            hits[y * fine..][xs].fill(1);
        });
        let mut c = Canvas::new(size, size);
        let mut count = vec![0u8; size];
        for y in rows.0..rows.1 {
            let count = &mut count[cols.0..cols.1];
            count.fill(0);
            for sub in 0..SUB {
                let row = &mut hits[(y * SUB + sub) * fine..][cols.0 * SUB..cols.1 * SUB];
                for (n, cell) in count.iter_mut().zip(row.chunks_exact(SUB)) {
                    *n += cell.iter().sum::<u8>();
                }
                row.fill(0);
            }
            // k sub-samples of 16 make k/16, exactly (a power of two).
            for (v, &n) in c.data[y * size..][cols.0..cols.1].iter_mut().zip(count.iter()) {
                *v = n as f32 / (SUB * SUB) as f32;
            }
        }
        c
    })
}

/// Calls `hit(y, xs)` with the cells `xs` of each row `y` of a `size`² grid whose centres
/// lie within `radius` of a point, as runs of cells (a cell may be in more than one run).
///
/// A row's cells within a disc are one run: its ends come from the square root and are then
/// settled by the exact test `dx² + dy² < r²`, so the cells are those of testing each cell of
/// the disc's box in turn, without the test per cell (the renders of a dataset spend most of
/// their time here). The points of a path lie much closer together than the radius, so each
/// row's run from one point mostly overlaps the previous point's: runs are merged per row as
/// they come and handed on when the next one on that row no longer touches them.
fn stamp(points: &DMatrix<f64>, radius: f64, size: usize, mut hit: impl FnMut(usize, std::ops::Range<usize>)) {
    if size == 0 {
        return;
    }
    let r2 = radius * radius;
    // Each row's run not yet handed on (first > last: none).
    let mut pending = vec![(1usize, 0usize); size];
    let mut add = |y: usize, a: usize, b: usize| {
        let p = &mut pending[y];
        if p.0 > p.1 {
            *p = (a, b);
        } else if a <= p.1 + 1 && p.0 <= b + 1 {
            *p = (p.0.min(a), p.1.max(b));
        } else {
            hit(y, p.0..p.1 + 1);
            *p = (a, b);
        }
    };
    for i in 0..points.nrows() {
        let (px, py) = (points[(i, 0)], points[(i, 1)]);
        let inside = |x: usize, dy2: f64| {
            let dx = x as f64 + 0.5 - px;
            dx * dx + dy2 < r2
        };
        let x0 = (px - radius - 0.5).floor().max(0.0) as usize;
        let y0 = (py - radius - 0.5).floor().max(0.0) as usize;
        let x1 = ((px + radius - 0.5).ceil().max(0.0) as usize).min(size - 1);
        let y1 = ((py + radius - 0.5).ceil().max(0.0) as usize).min(size - 1);
        for y in y0..=y1 {
            let dy = y as f64 + 0.5 - py;
            let dy2 = dy * dy;
            if dy2 >= r2 {
                continue;
            }
            let half = (r2 - dy2).sqrt();
            // Guesses at the run's ends (right to within a cell: truncated, not rounded),
            // clamped to the box, then moved to the exact boundary; a row whose chord passes
            // between cell centres has no run.
            let clamp = |v: f64| (v.max(x0 as f64).min(x1 as f64)) as usize;
            let (guess_a, guess_b) = (clamp(px - half - 0.5), clamp(px + half - 0.5));
            let mut a = guess_a;
            while a > x0 && inside(a - 1, dy2) {
                a -= 1;
            }
            while a <= guess_b + 1 && a <= x1 && !inside(a, dy2) {
                a += 1;
            }
            if a > x1 || !inside(a, dy2) {
                continue;
            }
            let mut b = guess_b.max(a);
            while b < x1 && inside(b + 1, dy2) {
                b += 1;
            }
            while b > a && !inside(b, dy2) {
                b -= 1;
            }
            add(y, a, b);
        }
    }
    for (y, &(a, b)) in pending.iter().enumerate() {
        if a <= b {
            hit(y, a..b + 1);
        }
    }
}

/// Puts a digit patch onto a background at `offset`: the whole patch opaquely
/// ([`Composite::Patch`]) or only its strokes, `out = α + (1 − α)·background`
/// ([`Composite::Strokes`]).
pub(crate) fn composite(background: &Canvas, patch: &Canvas, offset: [usize; 2], how: Composite) -> Canvas {
    let mut out = background.clone();
    for y in 0..patch.height {
        for x in 0..patch.width {
            let a = patch.data[y * patch.width + x];
            let o = &mut out.data[(y + offset[1]) * out.width + x + offset[0]];
            *o = match how {
                Composite::Patch => a,
                Composite::Strokes => a + (1.0 - a) * *o,
            };
        }
    }
    out
}

/// Quantizes to u8: `round(v · max)`.
pub(crate) fn to_u8(c: &Canvas, max: u8) -> Vec<u8> {
    c.data.iter().map(|v| (v.clamp(0.0, 1.0) * max as f32).round() as u8).collect()
}

/// A gray `width × height` image through a JPEG encoder and decoder at `quality`.
pub(crate) fn jpeg(values: &[f32], width: usize, height: usize, quality: u8) -> Result<Vec<f32>, crate::Error> {
    let bytes: Vec<u8> = values.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    let mut out = Vec::new();
    let internal = |e: image::ImageError| crate::Error::Internal(format!("JPEG round trip: {e}"));
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
        .encode(&bytes, width as u32, height as u32, image::ExtendedColorType::L8)
        .map_err(internal)?;
    let decoded = image::load_from_memory_with_format(&out, image::ImageFormat::Jpeg).map_err(internal)?.to_luma8();
    Ok(decoded.into_raw().into_iter().map(|v| v as f32 / 255.0).collect())
}
