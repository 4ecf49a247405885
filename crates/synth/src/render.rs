//! Rasterizing paths: the binary disc stamp of s-MNIST, the antialiased grayscale stroke,
//! and compositing a digit patch onto a background.

use nalgebra::DMatrix;

use crate::Composite;

/// A single-channel image, row-major, `width × height` values in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Canvas {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Canvas {
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas { width, height, data: vec![0.0; width * height] }
    }
}

/// s-MNIST's image: a pixel is 1 when its centre lies closer than `radius` to a path point.
pub(crate) fn binary(points: &DMatrix<f64>, size: usize, radius: f64) -> Canvas {
    let mut c = Canvas::new(size, size);
    stamp(points, radius, size, |x, y| c.data[y * size + x] = 1.0);
    c
}

/// Antialiased stroke of `radius`: each pixel's value is the fraction of its 4×4
/// sub-samples closer than `radius` to a path point.
pub(crate) fn grayscale(points: &DMatrix<f64>, size: usize, radius: f64) -> Canvas {
    const SUB: usize = 4;
    let fine = size * SUB;
    let mut hits = vec![false; fine * fine];
    let scaled = points * SUB as f64;
    stamp(&scaled, radius * SUB as f64, fine, |x, y| hits[y * fine + x] = true);
    let mut c = Canvas::new(size, size);
    for y in 0..fine {
        for x in 0..fine {
            if hits[y * fine + x] {
                c.data[(y / SUB) * size + x / SUB] += 1.0 / (SUB * SUB) as f32;
            }
        }
    }
    c
}

/// Calls `hit` for every grid cell of a `size`² grid whose centre is within `radius` of a point.
fn stamp(points: &DMatrix<f64>, radius: f64, size: usize, mut hit: impl FnMut(usize, usize)) {
    let r2 = radius * radius;
    for i in 0..points.nrows() {
        let (px, py) = (points[(i, 0)], points[(i, 1)]);
        let x0 = (px - radius - 0.5).floor().max(0.0) as usize;
        let y0 = (py - radius - 0.5).floor().max(0.0) as usize;
        let x1 = ((px + radius - 0.5).ceil().max(0.0) as usize).min(size.saturating_sub(1));
        let y1 = ((py + radius - 0.5).ceil().max(0.0) as usize).min(size.saturating_sub(1));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - px, y as f64 + 0.5 - py);
                let d2 = dx * dx + dy * dy;
                if d2 < r2 {
                    hit(x, y);
                }
            }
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
