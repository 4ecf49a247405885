//! `Crop`: its maps invert each other, and resampling preserves what it should.

use locate::{Crop, DIGIT_FILL, Found, Gray};
use proptest::prelude::*;

/// `Crop::sample_over` as its definition reads: each cell the mean of a regular sub-grid of
/// `Gray::bilinear` samples at `Crop::to_image`, one point at a time.
fn sample_by_definition(crop: &Crop, img: &Gray, n: usize, outside: f32) -> Gray {
    let sub = ((crop.side / n as f64).ceil() as usize + 1).clamp(2, 16);
    let mut out = Gray::new(n, n, 0.0);
    for gy in 0..n {
        for gx in 0..n {
            let mut acc = 0.0;
            for sy in 0..sub {
                for sx in 0..sub {
                    let u = [gx as f64 + (sx as f64 + 0.5) / sub as f64, gy as f64 + (sy as f64 + 0.5) / sub as f64];
                    acc += img.bilinear(crop.to_image(u, n), outside);
                }
            }
            out.set(gx, gy, (acc / (sub * sub) as f64) as f32);
        }
    }
    out
}

proptest! {
    #[test]
    fn sampling_is_bilinear_point_by_point_to_the_last_bit(ox in -40.0..60.0f64, oy in -40.0..60.0f64, side in 2.0..160.0f64, n in 4usize..48, w in 1usize..70, h in 1usize..70, seed in 0u32..1000) {
        let mut img = Gray::new(w, h, 0.0);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(40_503)) % 1000) as f32 / 999.0;
        }
        let crop = Crop { origin: [ox, oy], side };
        let (fast, slow) = (crop.sample_over(&img, n, 0.25), sample_by_definition(&crop, &img, n, 0.25));
        prop_assert!(fast.data.iter().zip(&slow.data).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn a_part_of_the_grid_is_that_block_of_the_whole_grid_to_the_last_bit(ox in -40.0..60.0f64, oy in -40.0..60.0f64, side in 2.0..160.0f64, n in 4usize..48, ax in 0usize..50, ay in 0usize..50, m in 1usize..50, seed in 0u32..1000) {
        let (w, h) = (37, 23);
        let mut img = Gray::new(w, h, 0.0);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(40_503)) % 1000) as f32 / 999.0;
        }
        let crop = Crop { origin: [ox, oy], side };
        let (whole, part) = (sample_by_definition(&crop, &img, n, 0.25), crop.sample_part(&img, n, [ax, ay], m, 0.25));
        // Cells past the grid's edge are cut off.
        prop_assert_eq!((part.width, part.height), (m.min(n.saturating_sub(ax)), m.min(n.saturating_sub(ay))));
        for y in 0..part.height {
            for x in 0..part.width {
                prop_assert_eq!(part.get(x, y).to_bits(), whole.get(ax + x, ay + y).to_bits());
            }
        }
    }

    #[test]
    fn to_grid_inverts_to_image(ox in -50.0..50.0f64, oy in -50.0..50.0f64, side in 1.0..500.0f64, px in -10.0..50.0f64, py in -10.0..50.0f64) {
        let crop = Crop { origin: [ox, oy], side };
        let back = crop.to_grid(crop.to_image([px, py], 40), 40);
        prop_assert!((back[0] - px).abs() < 1e-9 && (back[1] - py).abs() < 1e-9);
    }
}

#[test]
fn the_crop_is_centred_on_the_box_and_sized_by_its_longer_side() {
    let found = Found { bbox: [10.0, 20.0, 38.0, 34.0], ink_pixels: 0, pieces: 1 };
    let crop = Crop::around(&found);
    assert!((crop.side - 28.0 / DIGIT_FILL).abs() < 1e-12);
    let c = crop.to_image([20.0, 20.0], 40);
    assert!((c[0] - 24.0).abs() < 1e-12 && (c[1] - 27.0).abs() < 1e-12);
}

#[test]
fn an_identity_crop_returns_the_image_and_a_shift_moves_it() {
    // A 40 × 40 ramp, cropped with its own frame, comes back unchanged (bilinear at the
    // sub-samples of a linear function is exact, away from the clamped edge pixels).
    let mut img = Gray::new(40, 40, 0.0);
    for y in 0..40 {
        for x in 0..40 {
            img.set(x, y, (x as f32 + 2.0 * y as f32) / 120.0);
        }
    }
    let same = Crop { origin: [0.0, 0.0], side: 40.0 }.sample(&img, 40);
    for y in 1..39 {
        for x in 1..39 {
            assert!((same.get(x, y) - img.get(x, y)).abs() < 1e-5, "({x}, {y})");
        }
    }
    // Shifted by (3, 5) pixels: cell (x, y) reads pixel (x + 3, y + 5).
    let shifted = Crop { origin: [3.0, 5.0], side: 40.0 }.sample(&img, 40);
    for y in 1..30 {
        for x in 1..30 {
            assert!((shifted.get(x, y) - img.get(x + 3, y + 5)).abs() < 1e-5);
        }
    }
}

#[test]
fn shrinking_averages_area_and_outside_is_the_median() {
    // A 200 × 200 image of 0/1 stripes 1 px wide: shrunk 4× each cell covers two of each.
    let mut img = Gray::new(200, 200, 0.0);
    for y in 0..200 {
        for x in (0..200).step_by(2) {
            img.set(x, y, 1.0);
        }
    }
    let small = Crop { origin: [0.0, 0.0], side: 200.0 }.sample(&img, 50);
    for v in &small.data[51..99] {
        assert!((v - 0.5).abs() < 0.06, "{v}");
    }
    // A crop entirely to the left of the image: the median everywhere.
    let away = Crop { origin: [-500.0, 0.0], side: 100.0 }.sample(&img, 10);
    // Half the pixels are 1; the nearest-rank median (index round(0.5 · (n − 1))) is a 1.
    assert!(away.data.iter().all(|v| *v == 1.0), "{:?}", &away.data[..5]);
}

/// Known overlaps: the same square, disjoint ones, an equal square shifted by half its side
/// (area ½ shared of 1½ covered), a square of half the side inside another (¼), and the
/// order of the two does not matter.
#[test]
fn iou_of_known_squares() {
    let a = Crop { origin: [10.0, 20.0], side: 8.0 };
    let cases = [
        (Crop { origin: [10.0, 20.0], side: 8.0 }, 1.0),
        (Crop { origin: [18.0, 20.0], side: 8.0 }, 0.0),
        (Crop { origin: [30.0, 40.0], side: 3.0 }, 0.0),
        (Crop { origin: [14.0, 20.0], side: 8.0 }, 1.0 / 3.0),
        (Crop { origin: [12.0, 22.0], side: 4.0 }, 0.25),
    ];
    for (b, want) in cases {
        assert!((a.iou(&b) - want).abs() < 1e-12 && (b.iou(&a) - want).abs() < 1e-12, "{b:?}: {} vs {want}", a.iou(&b));
    }
}

/// `Gray::stretch` against a full sort: the two quantiles are the nearest ranks of the sorted
/// values, mapped to 0 and 1, on crops with ties, a constant crop, and the quantiles swapped.
#[test]
fn stretch_maps_the_nearest_rank_quantiles_of_a_full_sort_to_0_and_1() {
    let mut state = 12345u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    for (n, levels, lo_q, hi_q) in [(1600, 0, 0.5, 0.99), (1600, 7, 0.5, 0.99), (37, 0, 0.1, 0.9), (50, 0, 0.9, 0.2), (10, 1, 0.5, 0.99)] {
        let data: Vec<f32> = (0..n).map(|_| if levels > 0 { (next() * levels as f32).floor() / levels as f32 } else { next() }).collect();
        let mut sorted = data.clone();
        sorted.sort_by(f32::total_cmp);
        let at = |q: f64| sorted[((q * (n - 1) as f64).round() as usize).min(n - 1)];
        let (lo, hi) = (at(lo_q), at(hi_q));
        let mut g = locate::Gray { width: n, height: 1, data: data.clone() };
        g.stretch(lo_q, hi_q);
        for (v, s) in data.iter().zip(&g.data) {
            let want = if hi - lo > 1e-3 { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.0 };
            assert_eq!(*s, want, "n {n}, levels {levels}, quantiles {lo_q}/{hi_q}");
        }
    }
}
