//! The elastic warp against closed forms: a linear field on a linear image, a whole-pixel
//! shift, and the field's draws within their amplitude.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use synth::warp::Warp;

const SIDE: usize = 40;

/// A field of `warp`'s lattice whose displacement at the corner of pixel place `(x, y)` is `f(x, y)`.
fn field_of(warp: &Warp, f: impl Fn(f64, f64) -> [f64; 2]) -> Vec<[f64; 2]> {
    let span = (SIDE - 1) as f64 / warp.cells as f64;
    let k = warp.cells + 1;
    (0..k * k).map(|c| f((c % k) as f64 * span, (c / k) as f64 * span)).collect()
}

/// A plane `a x + b y + c` read through a field linear in the place: the bilinear field is
/// that linear map everywhere, and the bilinear read of a plane is the plane, so each pixel is
/// the plane at the displaced place.
#[test]
fn a_linear_field_on_a_plane_reads_the_plane_at_the_moved_place() {
    let plane = |x: f64, y: f64| 0.004 * x + 0.011 * y + 0.1;
    let image: Vec<f32> = (0..SIDE * SIDE).map(|i| plane((i % SIDE) as f64, (i / SIDE) as f64) as f32).collect();
    // A contraction towards the centre with a shear: every place stays inside the image.
    let moved = |x: f64, y: f64| [-0.1 * (x - 19.5) + 0.03 * (y - 19.5), -0.08 * (y - 19.5)];
    for cells in [1, 3, 4, 7] {
        let warp = Warp { amplitude_px: 3.0, cells };
        let out = warp.apply_field(&image, SIDE, &field_of(&warp, moved));
        for y in 0..SIDE {
            for x in 0..SIDE {
                let (xf, yf) = (x as f64, y as f64);
                let d = moved(xf, yf);
                let want = plane(xf + d[0], yf + d[1]);
                let got = out[y * SIDE + x] as f64;
                assert!((got - want).abs() < 1e-5, "cells {cells}, pixel ({x}, {y}): {got} against {want}");
            }
        }
    }
}

/// A field moving every corner by whole pixels `(dx, dy)` reads pixel `(x + dx, y + dy)`,
/// the nearest edge pixel beyond the border.
#[test]
fn a_whole_pixel_field_shifts_the_image_and_clamps_at_its_edges() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Warp { amplitude_px: 0.5, cells: 1 };
    // Any image: one a warp made of a random one.
    let image = noise.apply(&(0..SIDE * SIDE).map(|i| ((i * 7919) % 101) as f32 / 100.0).collect::<Vec<_>>(), SIDE, &mut rng);
    let warp = Warp { amplitude_px: 5.0, cells: 4 };
    for (dx, dy) in [(0i64, 0i64), (3, -2), (-5, 4)] {
        let out = warp.apply_field(&image, SIDE, &field_of(&warp, |_, _| [dx as f64, dy as f64]));
        for y in 0..SIDE as i64 {
            for x in 0..SIDE as i64 {
                let (sx, sy) = ((x + dx).clamp(0, SIDE as i64 - 1), (y + dy).clamp(0, SIDE as i64 - 1));
                assert_eq!(out[(y * SIDE as i64 + x) as usize], image[(sy * SIDE as i64 + sx) as usize], "shift ({dx}, {dy}) at ({x}, {y})");
            }
        }
    }
}

#[test]
fn a_drawn_field_stays_within_its_amplitude_and_bad_settings_are_refused() {
    let warp = Warp { amplitude_px: 2.5, cells: 4 };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let draws: Vec<f64> = (0..200).flat_map(|_| warp.draw(&mut rng)).flatten().collect();
    assert_eq!(draws.len(), 200 * 25 * 2);
    assert!(draws.iter().all(|d| d.abs() <= 2.5), "within ±2.5 px");
    // Uniform on ±2.5: a mean near 0, a mean magnitude near 1.25, both ends reached.
    let mean = draws.iter().sum::<f64>() / draws.len() as f64;
    let magnitude = draws.iter().map(|d| d.abs()).sum::<f64>() / draws.len() as f64;
    assert!(mean.abs() < 0.05 && (magnitude - 1.25).abs() < 0.05, "mean {mean}, mean magnitude {magnitude}");
    assert!(draws.iter().any(|&d| d > 2.4) && draws.iter().any(|&d| d < -2.4));
    assert!(warp.check().is_ok());
    assert!(Warp { cells: 0, ..warp }.check().is_err());
    assert!(Warp { amplitude_px: f64::NAN, ..warp }.check().is_err());
    assert!(Warp { amplitude_px: -1.0, ..warp }.check().is_err());
}
