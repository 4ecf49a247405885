//! The rasterizers and filters against their definitions: every cell tested against every
//! point, the blur as a two-dimensional sum, the noise table against the normal CDF.

use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use synth::render::{Canvas, binary, gaussian_blur, grayscale};

/// Every cell of the grid tested against every point: the definition `binary` must meet.
fn brute_force(points: &DMatrix<f64>, radius: f64, size: usize) -> Vec<bool> {
    let mut hits = vec![false; size * size];
    for i in 0..points.nrows() {
        for y in 0..size {
            for x in 0..size {
                let (dx, dy) = (x as f64 + 0.5 - points[(i, 0)], y as f64 + 0.5 - points[(i, 1)]);
                hits[y * size + x] |= dx * dx + dy * dy < radius * radius;
            }
        }
    }
    hits
}

#[test]
fn a_binary_stroke_is_the_cells_within_the_radius_of_a_point() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..300 {
        let size = rng.random_range(1..30);
        // Points off the grid too, radii down to a fraction of a cell, and centres and radii on
        // half and whole cells, where a cell lies exactly on the circle; a path that comes back
        // over its own rows.
        let n = rng.random_range(1..8);
        let on_grid = case % 3 == 0;
        let coord = |rng: &mut ChaCha8Rng| {
            let v = rng.random_range(-5.0..size as f64 + 5.0);
            if on_grid { (v * 2.0).round() / 2.0 } else { v }
        };
        let points = DMatrix::from_fn(n, 2, |_, _| coord(&mut rng));
        let radius = if on_grid { rng.random_range(1..12) as f64 / 2.0 } else { rng.random_range(0.05..8.0) };
        let drawn: Vec<bool> = binary(&points, size, radius).data.iter().map(|&v| v == 1.0).collect();
        assert_eq!(drawn, brute_force(&points, radius, size), "case {case}: size {size}, radius {radius}, points {points}");
    }
}

#[test]
fn grayscale_counts_the_sub_samples_within_the_radius() {
    let points = DMatrix::from_row_slice(3, 2, &[3.2, 4.1, 5.0, 5.5, 9.7, 2.25]);
    let (size, radius) = (12, 1.3);
    let fine = brute_force(&(&points * 4.0), radius * 4.0, size * 4);
    // A larger render first, on this thread's buffer: none of it may be left over.
    let other = grayscale(&DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 20.0, 15.0]), 30, 3.0);
    assert!(other.data.iter().filter(|&&v| v > 0.0).count() > 20);
    let c = grayscale(&points, size, radius);
    for y in 0..size {
        for x in 0..size {
            let k = (0..16).filter(|&j| fine[(4 * y + j / 4) * size * 4 + 4 * x + j % 4]).count();
            assert_eq!(c.data[y * size + x], k as f32 / 16.0, "pixel ({x}, {y})");
        }
    }
    assert!(c.data.iter().any(|&v| v > 0.0 && v < 1.0) && c.data.contains(&1.0));
}

#[test]
fn the_blur_is_the_clamped_two_dimensional_gaussian() {
    let (w, h, sigma) = (13usize, 7usize, 1.3f32);
    let c = Canvas { width: w, height: h, data: (0..w * h).map(|i| ((i * 37) % 11) as f32 / 10.0).collect() };
    let blurred = gaussian_blur(&c, sigma);
    let r = (3.0 * sigma).ceil() as isize;
    let g = |d: isize| (-(d * d) as f32 / (2.0 * sigma * sigma)).exp();
    let norm: f32 = (-r..=r).map(g).sum();
    for y in 0..h as isize {
        for x in 0..w as isize {
            let mut want = 0.0f64;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (sx, sy) = ((x + dx).clamp(0, w as isize - 1), (y + dy).clamp(0, h as isize - 1));
                    want += (g(dx) * g(dy)) as f64 * c.data[(sy * w as isize + sx) as usize] as f64;
                }
            }
            want /= (norm * norm) as f64;
            let got = blurred.data[(y * w as isize + x) as usize] as f64;
            assert!((got - want).abs() < 1e-5, "({x}, {y}): {got} against {want}");
        }
    }
}

/// The normal CDF by the erf series (an independent check of the table's shape).
fn normal_cdf(x: f64) -> f64 {
    let z = x / std::f64::consts::SQRT_2;
    let (mut term, mut sum) = (z, z);
    for n in 1..200 {
        term *= -z * z / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    0.5 + sum / std::f64::consts::PI.sqrt()
}

#[test]
fn the_noise_table_is_a_standard_normal() {
    let t = synth::handwriting::normal_table();
    let n = t.len() as f64;
    let mean = t.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = t.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
    assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-5, "mean {mean}, variance {var}");
    // Kolmogorov–Smirnov distance against Φ: 1.63 / √n = 0.0064 is the 1 % level for n = 65,536.
    let mut sorted: Vec<f64> = t.iter().map(|&v| v as f64).collect();
    sorted.sort_by(f64::total_cmp);
    let ks = sorted.iter().enumerate().map(|(i, &v)| ((i as f64 + 0.5) / n - normal_cdf(v)).abs()).fold(0.0, f64::max);
    assert!(ks < 0.0064, "KS distance {ks}");
}
