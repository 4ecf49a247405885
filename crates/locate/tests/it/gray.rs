//! `area_average` against brute force: each input pixel split into `nw × nh` equal sub-pixels,
//! on which every output pixel's area is a whole block of `w × h` of them. `Gray::bilinear`
//! against the plane it must reproduce: bilinear interpolation of an affine image is exact.

use locate::{Gray, area_average};
use proptest::prelude::*;

/// The area average the slow, exact way: upsample by repeating each pixel `nw` times across
/// and `nh` times down, then take the plain mean of each output pixel's `w × h` block.
fn brute_force(img: &Gray, nw: usize, nh: usize) -> Vec<f64> {
    let (w, h) = (img.width, img.height);
    let sub = |x: usize, y: usize| f64::from(img.get(x / nw, y / nh));
    let mut out = Vec::with_capacity(nw * nh);
    for oy in 0..nh {
        for ox in 0..nw {
            let sum: f64 = (oy * h..(oy + 1) * h).flat_map(|y| (ox * w..(ox + 1) * w).map(move |x| (x, y))).map(|(x, y)| sub(x, y)).sum();
            out.push(sum / (w * h) as f64);
        }
    }
    out
}

proptest! {
    #[test]
    fn bilinear_reads_an_affine_image_exactly_clamps_at_its_edge_and_is_outside_beyond(
        w in 2usize..40, h in 2usize..40, a in -1.0f64..1.0, b in -0.05f64..0.05, c in -0.05f64..0.05,
        (u, v) in (0.0f64..1.0, 0.0f64..1.0)
    ) {
        // Pixel centres at +0.5: the value at centre (x + 0.5, y + 0.5) is a + b·x + c·y.
        let plane = |x: f64, y: f64| a + b * (x - 0.5) + c * (y - 0.5);
        let img = Gray::from_vec(w, h, (0..w * h).map(|i| plane((i % w) as f64 + 0.5, (i / w) as f64 + 0.5) as f32).collect()).unwrap();
        let (x, y) = (u * w as f64, v * h as f64);
        // Between the outermost centres the plane; in the half pixel at the edge the edge
        // pixels extend (the plane at the nearest centre line).
        let (cx, cy) = (x.clamp(0.5, w as f64 - 0.5), y.clamp(0.5, h as f64 - 0.5));
        let got = img.bilinear([x, y], 9.0);
        prop_assert!((got - plane(cx, cy)).abs() < 1e-6, "{got} against {} at ({x}, {y}) in {w}×{h}", plane(cx, cy));
        prop_assert_eq!(img.bilinear([-1e-9, y], 9.0), 9.0);
        prop_assert_eq!(img.bilinear([x, h as f64 + 1e-9], 9.0), 9.0);
        prop_assert_eq!(img.bilinear([f64::NAN, y], 9.0), 9.0);
    }

    #[test]
    fn the_area_average_is_the_mean_over_each_output_pixels_area(
        (w, h, nw, nh, values) in (1usize..18, 1usize..18).prop_flat_map(|(w, h)| (Just(w), Just(h), 1..=w, 1..=h, proptest::collection::vec(0.0f32..1.0, w * h)))
    ) {
        let img = Gray::from_vec(w, h, values).unwrap();
        let fast = img.downscaled(nw, nh).unwrap();
        prop_assert_eq!((fast.width, fast.height), (nw, nh));
        for (a, b) in fast.data.iter().zip(brute_force(&img, nw, nh)) {
            prop_assert!((f64::from(*a) - b).abs() < 1e-5, "{} against {}", a, b);
        }
    }
}

#[test]
fn eight_bit_levels_average_as_their_values_and_bad_sizes_are_errors() {
    // 4 × 2 levels to 2 × 1: the means of the two 2 × 2 blocks.
    let levels: [u8; 8] = [0, 10, 20, 30, 40, 50, 60, 70];
    let out = area_average(&levels, (4, 2), (2, 1)).unwrap();
    assert_eq!(out.data, vec![25.0, 45.0]);
    assert!(area_average(&levels, (4, 2), (5, 1)).is_err(), "upscaling");
    assert!(area_average(&levels, (4, 2), (0, 1)).is_err(), "no pixels");
    assert!(area_average(&levels, (3, 2), (1, 1)).is_err(), "wrong length");
}
