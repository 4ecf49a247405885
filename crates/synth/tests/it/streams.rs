//! Whether two dataset kinds at one seed draw the same digits at the same index. The truth is
//! counted, not assumed: after the best affine map of one path onto another, is sample i of one
//! kind closest to sample i of the other? Independent draws make that about 1 in the number of
//! same-digit samples; shared draws make it nearly always.

use dmp::path;
use nalgebra::{DMatrix, DVector};
use synth::{Dataset, DatasetKind, GenOptions};

const PER_DIGIT: usize = 30;
const DIGITS: [u8; 4] = [0, 6, 8, 9];

fn dataset(kind: DatasetKind) -> Dataset {
    synth::generate(&GenOptions { per_digit: PER_DIGIT, digits: DIGITS.to_vec(), seed: 1, ..GenOptions::new(kind) }, &|_| {}).unwrap()
}

/// Each sample's path, resampled to 48 points evenly along its arc length.
fn shapes(d: &Dataset) -> Vec<DMatrix<f64>> {
    (0..d.len()).map(|i| path::resample_uniform(&d.path(i).unwrap(), 48).unwrap()).collect()
}

/// The mean distance left after the least-squares affine map of `a` onto `b`, relative to
/// `b`'s spread: 0 when `b` is an affine image of `a`.
fn affine_residual(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let n = a.nrows();
    let design = DMatrix::from_fn(n, 3, |r, c| if c == 2 { 1.0 } else { a[(r, c)] });
    let svd = design.clone().svd(true, true);
    let mut residual = 0.0;
    for c in 0..2 {
        let target = DVector::from_fn(n, |r, _| b[(r, c)]);
        let coef = svd.solve(&target, 1e-12).unwrap();
        residual += (&design * coef - &target).norm_squared();
    }
    let mean = b.row_mean();
    let spread: f64 = (0..n).map(|r| (b.row(r) - &mean).norm_squared()).sum();
    (residual / spread).sqrt()
}

/// How many samples of `a` are closest, among `b`'s samples of the same digit, to the one at
/// their own index.
fn same_index_matches(a: &Dataset, b: &Dataset) -> usize {
    let (sa, sb) = (shapes(a), shapes(b));
    let digits = |d: &Dataset| d.u8(synth::Array::Digit).unwrap();
    let (da, db) = (digits(a), digits(b));
    (0..sa.len())
        .filter(|&i| {
            let nearest =
                (0..sb.len()).filter(|&j| db[j] == da[i]).min_by(|&j, &k| affine_residual(&sa[i], &sb[j]).total_cmp(&affine_residual(&sa[i], &sb[k])));
            nearest == Some(i)
        })
        .count()
}

#[test]
fn handwriting_draws_digits_independent_of_the_paper_kinds_at_the_same_seed() {
    let handwriting = dataset(DatasetKind::Handwriting);
    let n = handwriting.len();
    // Chance: 1 in PER_DIGIT, so about 4 of 120; at most 12 allowed.
    for kind in [DatasetKind::SmnistTsBg, DatasetKind::Smnist] {
        let matches = same_index_matches(&handwriting, &dataset(kind));
        assert!(matches <= n / 10, "{kind:?}: {matches} of {n} handwriting samples closest to the same index");
    }
}

#[test]
fn the_paper_kinds_share_their_draws_by_design_and_the_count_sees_it() {
    // The positive control for the count above: s-MNIST and s-MNIST-TS-BG at one seed are the
    // same drawn digits (a paired design), and the count finds nearly all of them.
    let (a, b) = (dataset(DatasetKind::Smnist), dataset(DatasetKind::SmnistTsBg));
    let matches = same_index_matches(&a, &b);
    assert!(matches >= a.len() * 9 / 10, "{matches} of {}", a.len());
    assert_eq!(a.manifest.splits.test, b.manifest.splits.test);
}

#[test]
fn trained_on_draw_names_exactly_the_test_digits_whose_drawn_shape_the_training_split_holds() {
    // A larger s-MNIST set as the "training" data of a model, s-MNIST-TS-BG as the test set:
    // same stream and seed, so a test digit is seen exactly when its index is in the larger set's
    // training split; checked against the paths themselves (the same draw is an affine image).
    let train = synth::generate(&GenOptions { per_digit: 50, digits: DIGITS.to_vec(), seed: 1, ..GenOptions::new(DatasetKind::Smnist) }, &|_| {}).unwrap();
    let test = dataset(DatasetKind::SmnistTsBg);
    let mut card = train.manifest.clone();
    card.splits = synth::Splits { train: vec![], validation: vec![], test: vec![] };
    assert_eq!(synth::split(train.len(), 1), train.manifest.splits, "the split made again from size and seed");
    let (seen, unseen): (Vec<usize>, Vec<usize>) = test.manifest.splits.test.iter().partition(|&&i| synth::trained_on_draw(&card, &test.manifest, i));
    assert!(!seen.is_empty() && !unseen.is_empty(), "{} seen, {} unseen", seen.len(), unseen.len());
    let same_shape = |i: usize| {
        affine_residual(&path::resample_uniform(&train.path(i).unwrap(), 48).unwrap(), &path::resample_uniform(&test.path(i).unwrap(), 48).unwrap()) < 1e-6
    };
    for &i in &seen {
        assert!(same_shape(i) && train.manifest.splits.train.contains(&i), "sample {i}");
    }
    for &i in &unseen {
        assert!(!train.manifest.splits.train.contains(&i), "sample {i}");
    }
    // Handwriting draws from its own stream: nothing of the paper's sets is seen.
    let hw = dataset(DatasetKind::Handwriting);
    assert!((0..test.len()).all(|i| !synth::trained_on_draw(&hw.manifest, &test.manifest, i)));
}
