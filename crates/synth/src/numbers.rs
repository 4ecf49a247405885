//! Photos of numbers with a known answer: a string of 2–6 recorded digits by one writer, laid
//! on a baseline with the jitter of real writing, dark ink on a lit sheet inside a larger photo
//! with clutter (a page of small text, long edges, texture), JPEG. What `cargo xtask eval
//! --numbers` measures a finder of every digit on; the strings are drawn per writer part
//! ([`strings`]) so that tuning and reporting see different writers.

use locate::Gray;
use nalgebra::DMatrix;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::pen::{PenDigit, Recording, WriterPart, WriterSplit, patch_strokes};
use crate::sample::rng_for;
use crate::{Error, background, render};

/// How [`number_photo`] lays a number out.
#[derive(Clone, Debug, PartialEq)]
pub struct NumberOptions {
    /// Photo width, px.
    pub width: usize,
    /// Photo height, px.
    pub height: usize,
    /// Range of the number's digit height, px (one draw per photo; each digit ±10 % of it).
    pub digit_height: [f64; 2],
    /// Seed of every choice (place, size, spacing, pen, lighting, clutter).
    pub seed: u64,
}

impl Default for NumberOptions {
    /// 480 × 320, digits 24–40 px tall.
    fn default() -> NumberOptions {
        NumberOptions { width: 480, height: 320, digit_height: [24.0, 40.0], seed: 1 }
    }
}

/// One digit of a drawn number: what the writer wrote, and where.
#[derive(Clone, Debug)]
pub struct PlacedDigit {
    /// The digit.
    pub label: u8,
    /// Its ink's box `[x0, y0, x1, y1]`, photo pixels.
    pub bbox: [f64; 4],
    /// The writer's strokes in writing order, photo pixels (x right, y down).
    pub strokes: Vec<DMatrix<f64>>,
    /// The height it was drawn at, px: its patch strokes' scale × [`crate::pen::PATCH_HEIGHT`],
    /// the measure `pen::render`'s renderings are drawn to (24 and 28 px).
    pub height_px: f64,
}

/// A drawn number and its answer, digits in reading order.
#[derive(Clone, Debug)]
pub struct NumberPhoto {
    /// The photo, values in [0, 1].
    pub image: Gray,
    /// Its digits, left to right.
    pub digits: Vec<PlacedDigit>,
}

/// The strings of [`number_photo`] for one writer part: `count` strings, each by one writer of
/// `part` (in turn), 2–6 digits, every digit one of that writer's recorded instances, drawn
/// from `seed`. Writers with no digit recorded are skipped.
pub fn strings<'a>(recordings: &'a [Recording], part: WriterPart, count: usize, seed: u64) -> Vec<Vec<&'a PenDigit>> {
    let ids: Vec<String> = recordings.iter().map(|r| r.writer.clone()).collect();
    let split = WriterSplit::of(&ids);
    let writers: Vec<Vec<&PenDigit>> = recordings
        .iter()
        .filter(|r| split.part(&r.writer) == Some(part))
        .map(|r| r.symbols.iter().filter(|s| s.label < 10).collect::<Vec<_>>())
        .filter(|d| !d.is_empty())
        .collect();
    if writers.is_empty() {
        return Vec::new();
    }
    let mut rng = rng_for(seed, 13, part as u64);
    (0..count)
        .map(|i| {
            let digits = &writers[i % writers.len()];
            let n = rng.random_range(2..=6);
            (0..n).map(|_| digits[rng.random_range(0..digits.len())]).collect()
        })
        .collect()
}

/// Draws `digits` as one number in a photo.
pub fn number_photo(digits: &[&PenDigit], opts: &NumberOptions) -> Result<NumberPhoto, Error> {
    let (w, h) = (opts.width, opts.height);
    let [lo, hi] = opts.digit_height;
    if digits.is_empty() || w.max(h) > crate::MAX_IMAGE_SIDE || !(lo > 4.0 && hi >= lo) {
        return Err(Error::Options(format!(
            "a number photo needs digits, sides up to {} px and digit heights over 4 px; got {} digits, {w}×{h}, {lo}–{hi} px",
            crate::MAX_IMAGE_SIDE,
            digits.len()
        )));
    }
    let mut rng = rng_for(opts.seed, 14, digits.len() as u64);
    let height = rng.random_range(lo..=hi);
    let placed = lay_out(digits, height, &mut rng);
    let (nx, ny) = (placed.iter().map(|d| d.bbox[2]).fold(0.0, f64::max), placed.iter().map(|d| d.bbox[3]).fold(0.0, f64::max));
    if nx + 2.0 * height > w as f64 || ny + 2.0 * height > h as f64 {
        return Err(Error::Options(format!(
            "a {}-digit number {height:.0} px tall needs about {:.0}×{:.0} px; the photo is {w}×{h}",
            digits.len(),
            nx + 2.0 * height,
            ny + 2.0 * height
        )));
    }
    // The number somewhere on the photo, a sheet around it with a margin of 0.6–2 digit heights.
    let shift = [height + rng.random::<f64>() * (w as f64 - nx - 2.0 * height), height + rng.random::<f64>() * (h as f64 - ny - 2.0 * height)];
    let placed: Vec<PlacedDigit> = placed.into_iter().map(|d| moved(d, shift)).collect();
    let margin = |rng: &mut ChaCha8Rng| rng.random_range(0.6..2.0) * height;
    let sheet = [
        (shift[0] - margin(&mut rng)).max(0.0),
        (shift[1] - margin(&mut rng)).max(0.0),
        (shift[0] + nx + margin(&mut rng)).min(w as f64),
        (shift[1] + ny + margin(&mut rng)).min(h as f64),
    ];
    let mut photo = surroundings(w, h, &mut rng);
    paper(&mut photo, w, sheet, &mut rng);
    if rng.random::<f64>() < 0.6 {
        text_page(&mut photo, w, h, sheet, &mut rng);
    }
    for _ in 0..rng.random_range(0..3) {
        edge(&mut photo, w, h, sheet, &mut rng);
    }
    let all: Vec<[f64; 2]> = placed.iter().flat_map(|d| d.strokes.iter()).flat_map(|s| (0..s.nrows()).map(move |i| [s[(i, 0)], s[(i, 1)]])).collect();
    let radius = rng.random_range(0.9..1.5) * (height / 28.0).sqrt();
    let ink = render::grayscale(&dmp::path::points_from_rows(&all), w.max(h), radius);
    for y in 0..h {
        for x in 0..w {
            photo[y * w + x] *= 1.0 - 0.85 * ink.data[y * w.max(h) + x];
        }
    }
    let data = crate::render::jpeg(&photo, w, h, 85)?;
    Ok(NumberPhoto { image: Gray { width: w, height: h, data }, digits: placed })
}

/// The digits at `height` px on a common baseline from x = 0, y = 0 at the top: each scaled
/// ±10 %, its baseline ±6 % of the height, 0.15–0.5 heights apart.
fn lay_out(digits: &[&PenDigit], height: f64, rng: &mut ChaCha8Rng) -> Vec<PlacedDigit> {
    let mut x = 0.0;
    let mut out = Vec::with_capacity(digits.len());
    for d in digits {
        let k = height * rng.random_range(0.9..1.1) / crate::pen::PATCH_HEIGHT;
        let strokes = patch_strokes(d);
        let b = bbox(&strokes);
        let base = height * (1.0 + rng.random_range(-0.06..0.06));
        let origin = [x - k * b[0], base - k * b[3]];
        let strokes: Vec<DMatrix<f64>> = strokes.iter().map(|s| s.map_with_location(|_, c, v| v * k + origin[c])).collect();
        let placed = PlacedDigit { label: d.label as u8, bbox: bbox(&strokes), strokes, height_px: k * crate::pen::PATCH_HEIGHT };
        x = placed.bbox[2] + height * rng.random_range(0.15..0.5);
        out.push(placed);
    }
    out
}

fn moved(d: PlacedDigit, by: [f64; 2]) -> PlacedDigit {
    let strokes: Vec<DMatrix<f64>> = d.strokes.iter().map(|s| s.map_with_location(|_, c, v| v + by[c])).collect();
    PlacedDigit { label: d.label, bbox: bbox(&strokes), strokes, height_px: d.height_px }
}

/// The box of every point of `strokes`.
fn bbox(strokes: &[DMatrix<f64>]) -> [f64; 4] {
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for s in strokes {
        for i in 0..s.nrows() {
            b = [b[0].min(s[(i, 0)]), b[1].min(s[(i, 1)]), b[2].max(s[(i, 0)]), b[3].max(s[(i, 1)])];
        }
    }
    b
}

/// A table or floor around the sheet: procedural texture, darker than paper.
fn surroundings(w: usize, h: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let texture = background::procedural(w.max(h), rng);
    let (gain, floor) = (rng.random_range(0.3..0.6), rng.random_range(0.05..0.25));
    (0..w * h).map(|i| floor + gain * texture.data[(i / w) * w.max(h) + i % w]).collect()
}

/// A lit sheet over `rect`: 0.8–0.95, with a gentle gradient.
fn paper(photo: &mut [f32], w: usize, rect: [f64; 4], rng: &mut ChaCha8Rng) {
    let (base, slope, angle) = (rng.random_range(0.8..0.95), rng.random_range(0.0..0.15), rng.random_range(0.0..std::f64::consts::TAU));
    let (x0, y0, x1, y1) = (rect[0] as usize, rect[1] as usize, rect[2] as usize, rect[3] as usize);
    let span = (x1 - x0).max(y1 - y0).max(1) as f64;
    for y in y0..y1 {
        for x in x0..x1 {
            let (u, v) = ((x - x0) as f64 / span - 0.5, (y - y0) as f64 / span - 0.5);
            photo[y * w + x] = (base - slope * (u * angle.cos() + v * angle.sin())) as f32;
        }
    }
}

/// A page of small printed-looking text beside the sheet (not over it): lines of glyphs
/// 5–10 px tall, each a few random pen moves.
fn text_page(photo: &mut [f32], w: usize, h: usize, sheet: [f64; 4], rng: &mut ChaCha8Rng) {
    // The widest free band left or right of the sheet.
    let (left, right) = (sheet[0], w as f64 - sheet[2]);
    let (x0, x1) = if left > right { (0.0, sheet[0] - 4.0) } else { (sheet[2] + 4.0, w as f64) };
    if x1 - x0 < 40.0 {
        return;
    }
    let rect = [x0, 0.0, x1, h as f64];
    paper(photo, w, rect, rng);
    let glyph = rng.random_range(5.0..10.0);
    let mut points = Vec::new();
    let mut y = glyph * 1.5;
    while y < h as f64 - glyph {
        let mut x = x0 + glyph;
        while x < x1 - glyph {
            if rng.random::<f64>() < 0.15 {
                x += glyph; // a space between words
                continue;
            }
            let moves: Vec<[f64; 2]> = (0..rng.random_range(3..6)).map(|_| [x + rng.random::<f64>() * 0.6 * glyph, y - rng.random::<f64>() * glyph]).collect();
            points.extend(crate::pen::dense(&moves).row_iter().map(|r| [r[0], r[1]]));
            x += 0.8 * glyph;
        }
        y += glyph * 1.8;
    }
    if points.is_empty() {
        return;
    }
    let ink = render::grayscale(&dmp::path::points_from_rows(&points), w.max(h), 0.6);
    for yy in 0..h {
        for xx in (x0 as usize)..(x1 as usize).min(w) {
            photo[yy * w + xx] *= 1.0 - 0.8 * ink.data[yy * w.max(h) + xx];
        }
    }
}

/// A long straight edge (a table's, a cable) across the photo outside the sheet.
fn edge(photo: &mut [f32], w: usize, h: usize, sheet: [f64; 4], rng: &mut ChaCha8Rng) {
    let (a, b) = ([rng.random::<f64>() * w as f64, 0.0], [rng.random::<f64>() * w as f64, h as f64]);
    let (half, value) = (rng.random_range(0.7..2.5), rng.random_range(0.0..1.0) as f32);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let inside = px >= sheet[0] && px < sheet[2] && py >= sheet[1] && py < sheet[3];
            let d = ((px - a[0]) * dy - (py - a[1]) * dx).abs() / len;
            if !inside && d < half {
                photo[y * w + x] = value;
            }
        }
    }
}
