//! `area_average` against brute force: each input pixel split into `nw × nh` equal sub-pixels,
//! on which every output pixel's area is a whole block of `w × h` of them.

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
