//! The `handwriting` kind: a digit drawn the way photos show them, then cut out by `locate`.
//!
//! A photo's digit can be any size, at any place, with thick or thin, blurred, faint ink on
//! unevenly lit paper. `predict` finds it with `locate::find`, cuts the square
//! `locate::Crop::around` it, resamples that onto 40×40 and stretches its contrast. This
//! module draws such a digit — size 0.6–2.5× the patch (24–100 px), stroke 1.2–6 px wide at
//! the patch's size (growing with the square root of the size), Gaussian blur σ up to 1 px,
//! ink 0.3–0.9 brighter than a background of 0–0.3 with a lighting gradient of up to 0.2, sensor noise up to
//! σ 0.05 — and cuts it with the very same calls, so the network trains on exactly what it
//! will be given (with the crop jittered a little, see `cut`). The targets are the path in the crop's 40×40 grid coordinates.

use locate::{Crop, Gray, LocateOptions};
use nalgebra::DMatrix;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::background::gaussian_blur;
use crate::geometry::PATCH;
use crate::render::{self, Canvas};

/// Draws the digit of `points` (patch pixels) in a random scene and cuts it: the 40×40 u8
/// image and the points in its grid coordinates.
pub(crate) fn cut(points: &DMatrix<f64>, jpeg: Option<u8>, rng: &mut ChaCha8Rng) -> Result<(Vec<u8>, DMatrix<f64>), crate::Error> {
    let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let k = uniform(0.6f64.ln(), 2.5f64.ln()).exp();
    let radius = uniform(0.6, 3.0) * k.sqrt();
    let sigma = uniform(0.0, 1.0) * k.sqrt();
    let (contrast, base, slope, angle, noise) =
        (uniform(0.3, 0.9), uniform(0.0, 0.3), uniform(0.0, 0.2), uniform(0.0, std::f64::consts::TAU), uniform(0.0, 0.05));
    let pad = (8.0 * k).ceil() + 4.0;
    let side = ((PATCH as f64 * k) + 2.0 * pad).ceil() as usize;
    let scene_points = points.map(|v| v * k + pad);
    let mut strokes = render::grayscale(&scene_points, side, radius);
    if sigma > 0.05 {
        strokes = gaussian_blur(&strokes, sigma as f32);
    }
    let mut scene = Gray::new(side, side, 0.0);
    let (dx, dy) = (angle.cos() / side as f64, angle.sin() / side as f64);
    let table = normal_table();
    let mut bits = 0u64;
    for y in 0..side {
        for x in 0..side {
            if (y * side + x) % 4 == 0 {
                bits = rng.random::<u64>();
            }
            let light = base + slope * (dx * x as f64 + dy * y as f64);
            let n = noise * table[(bits & 0xFFFF) as usize] as f64;
            bits >>= 16;
            let v = light + contrast * strokes.data[y * side + x] as f64 + n;
            scene.set(x, y, v.clamp(0.0, 1.0) as f32);
        }
    }
    // A photo's digit went through a JPEG encoder at the photo's own resolution, before the
    // locator cut it: its ringing and blocks are at the scene's scale, not the crop's.
    if let Some(quality) = jpeg {
        scene.data = crate::render::jpeg(&scene.data, side, side, quality)?;
    }
    let found = match locate::find(&scene, &LocateOptions::default()) {
        Ok(found) => found,
        // Not expected (the ink is at least 0.3 above its surroundings), but a sample must
        // not fail: the true box then.
        Err(_) => true_box(&scene_points),
    };
    // The crop is jittered (±8 % of its side, ×0.9–1.1) so that the network reads the digit's
    // place and size from the image rather than from the locator's framing, and stays
    // accurate where the locator frames a photo's digit a little differently.
    let exact = Crop::around(&found);
    let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let side = exact.side * uniform(0.9f64.ln(), 1.1f64.ln()).exp();
    let centre =
        [exact.origin[0] + exact.side / 2.0 + uniform(-0.08, 0.08) * exact.side, exact.origin[1] + exact.side / 2.0 + uniform(-0.08, 0.08) * exact.side];
    let crop = Crop { origin: [centre[0] - side / 2.0, centre[1] - side / 2.0], side };
    let grid = crop.grid(&scene, PATCH);
    let image = render::to_u8(&Canvas { width: PATCH, height: PATCH, data: grid.data }, 255);
    let mut out = scene_points.clone();
    for i in 0..out.nrows() {
        let g = crop.to_grid([out[(i, 0)], out[(i, 1)]], PATCH);
        (out[(i, 0)], out[(i, 1)]) = (g[0], g[1]);
    }
    Ok((image, out))
}

/// The points' bounding box as a `locate::Found`.
fn true_box(points: &DMatrix<f64>) -> locate::Found {
    let (xs, ys) = (points.column(0), points.column(1));
    locate::Found { bbox: [xs.min(), ys.min(), xs.max(), ys.max()], ink_pixels: 0, pieces: 1 }
}

/// 65,536 standard normal values, made once per process: a scene's sensor noise picks one
/// per pixel with 16 random bits (four pixels to a `u64` draw) rather than drawing each by
/// Box–Muller, whose logarithm, square root and cosine per pixel were a third of a render's
/// time. They are Box–Muller draws from a fixed stream, shifted and scaled to mean 0 and
/// variance 1 exactly; an 8-bit image cannot tell them from fresh draws.
pub fn normal_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = crate::sample::rng_for(0, 17, 0);
        let draws: Vec<f64> = (0..1 << 16)
            .map(|_| {
                let (u1, u2) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
                (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            })
            .collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let sd = (draws.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / draws.len() as f64).sqrt();
        draws.iter().map(|v| ((v - mean) / sd) as f32).collect()
    })
}
