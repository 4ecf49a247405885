//! Cluttered backgrounds: procedural by default, or crops of the user's photos.
//!
//! The paper used 300 LSUN "Classroom" photos resized to 80×80 and Gaussian-filtered; those
//! are not available here, so the default is procedural clutter with the ingredients of such
//! photos — a lighting gradient, sharp-edged regions and lines, soft blobs, fine texture —
//! then the same Gaussian filter. Values stay below 0.8 so the stroke (1.0) stays the
//! brightest thing in the image, as a white digit on a photo would be after filtering.

use std::path::{Path, PathBuf};

use rand::{Rng, RngExt};

use crate::Error;
use crate::render::Canvas;

/// Brightest background value.
const CEILING: f32 = 0.8;
/// σ of the Gaussian filter applied to every background, in pixels.
pub(crate) const BLUR_SIGMA: f32 = 1.0;

/// Where backgrounds come from.
#[derive(Clone, Debug)]
pub enum BackgroundSource {
    /// Procedural clutter, `count` distinct images per size (at least 300 in use).
    Procedural {
        /// Number of distinct backgrounds, split between train/validation and test.
        count: usize,
    },
    /// Random crops of these grayscale photos (loaded by [`load_photos`]).
    Photos(Vec<Photo>),
}

impl Default for BackgroundSource {
    fn default() -> Self {
        BackgroundSource::Procedural { count: 400 }
    }
}

/// A grayscale photo, values in [0, 1].
#[derive(Clone, Debug)]
pub struct Photo {
    /// Where it was read from.
    pub path: PathBuf,
    pub(crate) canvas: Canvas,
}

/// Reads every PNG/JPEG file of `dir` (sorted by name, for reproducibility).
pub fn load_photos(dir: &Path) -> Result<Vec<Photo>, Error> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")))
        .collect();
    paths.sort();
    if paths.len() < 2 {
        return Err(Error::Backgrounds(format!(
            "{} holds {} PNG/JPEG image(s); at least 2 are needed (disjoint train and test sets)",
            dir.display(),
            paths.len()
        )));
    }
    paths
        .into_iter()
        .map(|path| {
            // The format comes from the content (a JPEG named .png is read as JPEG); an alpha
            // channel is composited onto white.
            let io = |source| Error::Io { path: path.clone(), source };
            let file = std::fs::File::open(&path).map_err(io)?;
            let reader = image::ImageReader::new(std::io::BufReader::new(file)).with_guessed_format().map_err(io)?;
            let img = reader.decode().map_err(|source| Error::Image { path: path.clone(), source })?;
            let la = img.to_luma_alpha32f();
            let canvas =
                Canvas { width: la.width() as usize, height: la.height() as usize, data: la.pixels().map(|p| p.0[1] * p.0[0] + (1.0 - p.0[1])).collect() };
            if canvas.width < 8 || canvas.height < 8 {
                return Err(Error::Backgrounds(format!("{} is smaller than 8×8 pixels", path.display())));
            }
            Ok(Photo { path, canvas })
        })
        .collect()
}

/// One procedural background of `size`².
pub(crate) fn procedural(size: usize, rng: &mut impl Rng) -> Canvas {
    let mut c = Canvas::new(size, size);
    let s = size as f32;
    let mut u = || rng.random::<f32>();
    // Lighting gradient.
    let (gx, gy, g0, g1) = (u() - 0.5, u() - 0.5, 0.1 + 0.4 * u(), 0.3 * u());
    for y in 0..size {
        for x in 0..size {
            c.data[y * size + x] = g0 + g1 * (gx * x as f32 + gy * y as f32) / s;
        }
    }
    let mut u = || rng.random::<f32>();
    // Sharp-edged regions: rectangles and half-planes (furniture, windows, boards).
    for _ in 0..(3 + (u() * 5.0) as usize) {
        let level = u() * CEILING;
        if u() < 0.5 {
            let (x0, y0) = (u() * s, u() * s);
            let (w, h) = (s * (0.1 + 0.5 * u()), s * (0.1 + 0.5 * u()));
            for y in 0..size {
                for x in 0..size {
                    let (xf, yf) = (x as f32, y as f32);
                    if xf >= x0 && xf < x0 + w && yf >= y0 && yf < y0 + h {
                        c.data[y * size + x] = level;
                    }
                }
            }
        } else {
            let a = u() * std::f32::consts::TAU;
            let (nx, ny, off) = (a.cos(), a.sin(), (u() - 0.5) * s);
            for y in 0..size {
                for x in 0..size {
                    if nx * (x as f32 - s / 2.0) + ny * (y as f32 - s / 2.0) > off {
                        let v = &mut c.data[y * size + x];
                        *v = 0.5 * (*v + level);
                    }
                }
            }
        }
    }
    // Thin lines (edges of objects).
    for _ in 0..(2 + (u() * 4.0) as usize) {
        let (x0, y0, a, level) = (u() * s, u() * s, u() * std::f32::consts::PI, u() * CEILING);
        let (dx, dy) = (a.cos(), a.sin());
        for k in 0..(2 * size) {
            let t = k as f32 - s;
            let (x, y) = ((x0 + t * dx).round(), (y0 + t * dy).round());
            if x >= 0.0 && y >= 0.0 && (x as usize) < size && (y as usize) < size {
                c.data[y as usize * size + x as usize] = level;
            }
        }
    }
    // Soft blobs.
    for _ in 0..(2 + (u() * 4.0) as usize) {
        let (cx, cy, r, amp) = (u() * s, u() * s, s * (0.05 + 0.2 * u()), 0.4 * (u() - 0.5));
        for y in 0..size {
            for x in 0..size {
                let d2 = (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2);
                c.data[y * size + x] += amp * (-d2 / (2.0 * r * r)).exp();
            }
        }
    }
    // Fine texture: two gratings and pixel noise.
    let waves: Vec<(f32, f32, f32, f32)> = (0..2).map(|_| (u() * 0.8 + 0.2, u() * std::f32::consts::TAU, u() * 6.3, 0.05 * u())).collect();
    for y in 0..size {
        for x in 0..size {
            let mut t = 0.0;
            for &(f, a, phase, amp) in &waves {
                t += amp * (f * (a.cos() * x as f32 + a.sin() * y as f32) + phase).sin();
            }
            c.data[y * size + x] += t + 0.04 * (u() - 0.5);
        }
    }
    let mut c = gaussian_blur(&c, BLUR_SIGMA);
    for v in &mut c.data {
        *v = v.clamp(0.0, CEILING);
    }
    c
}

/// A random square crop of `photo`, resized to `size`², filtered and scaled below the ceiling.
pub(crate) fn photo_crop(photo: &Photo, size: usize, rng: &mut impl Rng) -> Canvas {
    let src = &photo.canvas;
    let side = (src.width.min(src.height) as f32 * (0.5 + 0.5 * rng.random::<f32>())).max(1.0);
    let x0 = rng.random::<f32>() * (src.width as f32 - side);
    let y0 = rng.random::<f32>() * (src.height as f32 - side);
    let mut c = Canvas::new(size, size);
    // Box-filtered resampling: average the source pixels each target pixel covers.
    let scale = side / size as f32;
    for y in 0..size {
        for x in 0..size {
            let (sx0, sy0) = (x0 + x as f32 * scale, y0 + y as f32 * scale);
            let (mut sum, mut n) = (0.0, 0.0);
            let steps = scale.ceil().max(1.0) as usize;
            for j in 0..steps {
                for i in 0..steps {
                    let sx = ((sx0 + (i as f32 + 0.5) * scale / steps as f32) as usize).min(src.width - 1);
                    let sy = ((sy0 + (j as f32 + 0.5) * scale / steps as f32) as usize).min(src.height - 1);
                    sum += src.data[sy * src.width + sx];
                    n += 1.0;
                }
            }
            c.data[y * size + x] = sum / n;
        }
    }
    let mut c = gaussian_blur(&c, BLUR_SIGMA);
    for v in &mut c.data {
        *v *= CEILING;
    }
    c
}

/// Separable Gaussian filter of `sigma` px, edges clamped.
pub fn gaussian_blur(c: &Canvas, sigma: f32) -> Canvas {
    let r = (3.0 * sigma).ceil() as usize;
    let kernel: Vec<f32> = (-(r as isize)..=r as isize).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let norm: f32 = kernel.iter().sum();
    let (w, h) = (c.width, c.height);
    if w == 0 || h == 0 {
        return c.clone();
    }
    // Edges are clamped: each row is copied once with `r` copies of its end values either
    // side, so the taps need no bounds; the vertical pass adds whole rows, tap by tap, in the
    // same order as the horizontal one (so each value sums its taps in kernel order).
    let mut across = vec![0.0f32; w * h];
    let mut padded = vec![0.0f32; w + 2 * r];
    for (row, out) in c.data.chunks_exact(w).zip(across.chunks_exact_mut(w)) {
        padded[..r].fill(row[0]);
        padded[r..r + w].copy_from_slice(row);
        padded[r + w..].fill(row[w - 1]);
        for (x, o) in out.iter_mut().enumerate() {
            *o = kernel.iter().zip(&padded[x..x + 2 * r + 1]).fold(0.0, |acc, (k, v)| acc + k * v) / norm;
        }
    }
    let mut data = vec![0.0f32; w * h];
    let mut acc = vec![0.0f32; w];
    for (y, out) in data.chunks_exact_mut(w).enumerate() {
        acc.fill(0.0);
        for (k, kv) in kernel.iter().enumerate() {
            let sy = (y + k).saturating_sub(r).min(h - 1);
            for (a, v) in acc.iter_mut().zip(&across[sy * w..(sy + 1) * w]) {
                *a += kv * v;
            }
        }
        for (o, a) in out.iter_mut().zip(&acc) {
            *o = a / norm;
        }
    }
    Canvas { width: w, height: h, data }
}
