//! Tests of `experiments::reproduce::floor`, through its public API.

use dmp::{Kind, Layout, Solver};
use experiments::dtw_px;
use experiments::reproduce::floor::*;
use nalgebra::DMatrix;
use synth::Dataset;

fn tiny_set() -> Dataset {
    synth::generate(&synth::GenOptions { per_digit: 2, digits: vec![0, 8], ..synth::GenOptions::new(synth::DatasetKind::Smnist) }, &|_| {}).unwrap()
}

/// What every walk must do, checked on its result: it kept 30 states, it moved, its
/// acceptance is neither all nor nothing, and the image pins the paths: one shifted by
/// half a pixel draws another image, and no kept path is that far from the start.
fn check_walk(result: &WalkResult, image: &[bool], what: &str) {
    assert_eq!(result.kept.len(), 30);
    let (spread, from_start, acceptance, _) = result.summary(result.kept.len()).unwrap();
    assert!(spread > 1e-3 && from_start > 1e-3, "{what}: the walk did not move ({spread}, {from_start})");
    assert!((0.05..0.9).contains(&acceptance), "{what}: acceptance {acceptance}");
    let shifted = result.start.map(|v| v + 0.5);
    let mut moved = result.start.clone();
    moved.column_mut(0).add_scalar_mut(0.5);
    assert_ne!(synth::smnist_image(&moved), image, "{what}: half a pixel must show");
    let worst = result.kept.iter().map(|(_, k)| dtw_px(k, &result.start).unwrap()).fold(0.0, f64::max);
    assert!(worst < dtw_px(&shifted, &result.start).unwrap(), "{what}: a kept path {worst} px from the start");
}

/// On a small s-MNIST set, through AL-DMP parameters: every path the walk keeps draws
/// exactly its sample's image (checked by integrating its parameters and drawing it
/// again), and the walk behaves (`check_walk`).
#[test]
fn the_walk_keeps_only_paths_that_draw_the_same_image() {
    let ds = tiny_set();
    let layout = Layout { kind: Kind::ArcLength, dim: 2, n_basis: ds.manifest.dmp_config.n_basis };
    let p = layout.len();
    let fits = ds.f64(synth::Array::AldmpOptimal).unwrap();
    let solver = Solver::new(ds.manifest.dmp_config.clone()).unwrap();
    let scale: Vec<f64> = (0..p).map(|j| (0..ds.len()).map(|i| fits[i * p + j].abs()).fold(0.0, f64::max).max(1e-9) / 4.0).collect();
    let opts = FloorOptions { samples: 1, burn_in: 100, steps: 300, thin: 10, seed: 3, prior: FloorPrior::Aldmp };
    for i in 0..ds.len() {
        let points = ds.path(i).unwrap().nrows();
        let space = AlDmpSpace { layout, solver: &solver, scale: &scale, points };
        let fit = &fits[i * p..(i + 1) * p];
        let head = nets::Head { layout, segments: 1 };
        let image = synth::smnist_image(&head.path(&solver, fit, points).unwrap());
        let result = Walk { space: &space }.run(fit, &opts, 11 + i as u64).unwrap();
        for (params, path) in &result.kept {
            let again = head.path(&solver, params, points).unwrap();
            assert_eq!(synth::smnist_image(&again), image, "sample {i}: a kept path draws another image");
            assert_eq!(&again, path);
        }
        check_walk(&result, &image, &format!("AL-DMP walk, sample {i}"));
    }
}

/// Through the generator's numbers: the walk starts at the sample's stored image, every
/// state it keeps lies in [0, 1) and draws that image again (checked with the generator
/// and the stamp directly), and the walk behaves (`check_walk`).
#[test]
fn the_generators_walk_keeps_only_digits_that_draw_the_same_image() {
    let ds = tiny_set();
    let (digits, images) = (ds.u8(synth::Array::Digit).unwrap(), ds.u8(synth::Array::Images).unwrap());
    let opts = FloorOptions { samples: 1, burn_in: 100, steps: 300, thin: 10, seed: 3, prior: FloorPrior::Generator };
    for i in 0..ds.len() {
        let stored: Vec<bool> = images[i * 1600..(i + 1) * 1600].iter().map(|&v| v > 0).collect();
        let latent = synth::smnist_latent(ds.manifest.seed, i, digits[i]).unwrap();
        let unit = vec![1.0; latent.len()];
        let space = GeneratorSpace { digit: digits[i], scale: &unit, points: ds.path(i).unwrap().nrows() };
        let result = Walk { space: &space }.run(&latent, &opts, 11 + i as u64).unwrap();
        for (u, _) in &result.kept {
            assert!(u.iter().all(|x| (0.0..1.0).contains(x)), "sample {i}: {u:?}");
            let drawn = synth::smnist_path(digits[i], u).unwrap().points;
            assert_eq!(synth::smnist_image(&drawn), stored, "sample {i}: a kept digit draws another image");
        }
        check_walk(&result, &stored, &format!("generator walk, sample {i}"));
    }
}

/// A dataset whose seed does not draw its images (as an older generator's would not) is
/// refused, not walked from images it does not hold.
#[test]
fn the_generators_walk_refuses_images_its_seed_does_not_draw() {
    let mut ds = synth::generate(&synth::GenOptions { per_digit: 10, digits: vec![8], ..synth::GenOptions::new(synth::DatasetKind::Smnist) }, &|_| {}).unwrap();
    let opts = FloorOptions { samples: 1, burn_in: 10, steps: 10, thin: 1, seed: 3, prior: FloorPrior::Generator };
    assert_eq!(measure(&ds, &opts).unwrap().len(), 1);
    ds.manifest.seed ^= 1;
    let err = measure(&ds, &opts).unwrap_err().to_string();
    assert!(err.contains("another image"), "{err}");
}

/// Three copies of a circle's arc, each starting 8 steps further along: their pointwise
/// mean averages points 8 steps apart and cuts inside the circle; the barycentre aligns
/// each with its match first, so its points lie back on the circle, and it scores better
/// against the copies.
#[test]
fn the_barycentre_averages_aligned_points_not_same_numbered_ones() {
    let (r, step) = (10.0, 0.02);
    let arc = |from: usize| {
        DMatrix::from_fn(120, 2, |i, c| {
            let a = (from + i) as f64 * step;
            if c == 0 { r * a.cos() } else { r * a.sin() }
        })
    };
    let copies = [arc(0), arc(8), arc(16)];
    let refs: Vec<&DMatrix<f64>> = copies.iter().collect();
    let mean = (&copies[0] + &copies[1] + &copies[2]) / 3.0;
    let refined = barycentre(&mean, &refs, 5).unwrap();
    // Off the circle, over the points away from the ends (where the copies differ in reach).
    let off = |g: &DMatrix<f64>| (20..100).map(|i| (g.row(i).norm() - r).abs()).fold(0.0, f64::max);
    let inside = r * (1.0 - (8.0 * step).cos()) * 2.0 / 3.0;
    assert!((off(&mean) - inside).abs() < 1e-9, "the mean cuts inside by {} (expected {inside})", off(&mean));
    assert!(off(&refined) < 0.05 * inside, "the barycentre is {} off the circle (the mean {inside})", off(&refined));
    let score = |g: &DMatrix<f64>| copies.iter().map(|c| dtw_px(c, g).unwrap()).sum::<f64>();
    assert!(score(&refined) < score(&mean), "{} vs {}", score(&refined), score(&mean));
}
