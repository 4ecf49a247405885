//! DTW against a brute-force reference, known values and its own invariants.

mod util;

use metrics::{DtwOptions, Error, Points, dtw, summarize};
use proptest::prelude::*;
use util::*;

#[test]
fn known_values() {
    // 1-D: a = [0, 1, 2], b = [0, 2]: best path (0,0) (1,0)|(1,1) (2,1): costs 0 + 1 + 0 = 1.
    let r = run(&[0.0, 1.0, 2.0], &[0.0, 2.0], 1, DtwOptions { with_path: true, band: None });
    assert_eq!(r.cost, 1.0);
    assert_eq!(r.px(), 1.0 / 5.0);
    assert_eq!(r.steps, 3);
    assert_eq!(r.mean_aligned_px(), 1.0 / 3.0);
    // A shifted copy: every aligned pair is 1 apart on the diagonal.
    let a: Vec<f64> = (0..10).flat_map(|i| [i as f64, 0.0]).collect();
    let b: Vec<f64> = (0..10).flat_map(|i| [i as f64, 1.0]).collect();
    let r = run(&a, &b, 2, DtwOptions::default());
    assert_eq!((r.cost, r.steps), (10.0, 10));
}

#[test]
fn path_is_valid_and_sums_to_the_cost() {
    let a: Vec<f64> = (0..30).flat_map(|i| [(i as f64 * 0.3).sin() * 5.0, i as f64]).collect();
    let b: Vec<f64> = (0..21).flat_map(|i| [(i as f64 * 0.45).sin() * 5.0, i as f64 * 1.4]).collect();
    let r = run(&a, &b, 2, DtwOptions { with_path: true, band: None });
    let path = r.path.as_ref().unwrap();
    assert_eq!(path.first(), Some(&(0, 0)));
    assert_eq!(path.last(), Some(&(29, 20)));
    assert_eq!(path.len(), r.steps);
    let mut sum = 0.0;
    for w in path.windows(2) {
        let (di, dj) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        assert!(di <= 1 && dj <= 1 && di + dj >= 1, "step {w:?}");
    }
    for &(i, j) in path {
        sum += ((a[2 * i] - b[2 * j]).powi(2) + (a[2 * i + 1] - b[2 * j + 1]).powi(2)).sqrt();
    }
    assert!((sum - r.cost).abs() < 1e-9);
    // The rolling-row computation agrees with the full matrix.
    let rolling = run(&a, &b, 2, DtwOptions::default());
    assert!((rolling.cost - r.cost).abs() < 1e-12);
    assert_eq!(rolling.steps, r.steps);
}

#[test]
fn band_constrains_and_wide_band_is_exact() {
    let a: Vec<f64> = (0..40).map(|i| ((i as f64) * 0.2).sin()).collect();
    let b: Vec<f64> = (0..40).map(|i| ((i as f64) * 0.2 + 0.8).sin()).collect();
    let exact = run(&a, &b, 1, DtwOptions::default()).cost;
    let wide = run(&a, &b, 1, DtwOptions { band: Some(40), with_path: false }).cost;
    let narrow = run(&a, &b, 1, DtwOptions { band: Some(1), with_path: false }).cost;
    let diagonal: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum();
    assert_eq!(wide, exact);
    assert!(narrow >= exact && narrow <= diagonal + 1e-12);
    assert_eq!(run(&a, &b, 1, DtwOptions { band: Some(0), with_path: false }).cost, diagonal);
    let r = dtw(Points::new(&a[..3], 1).unwrap(), Points::new(&b[..2], 1).unwrap(), &DtwOptions { band: Some(0), with_path: false });
    assert_eq!(r.unwrap_err(), Error::BandTooNarrow { radius: 0 });
}

#[test]
fn bad_input_is_an_error() {
    fn p(d: &[f64]) -> Points<'_> {
        Points::new(d, 2).unwrap()
    }
    let ok = [0.0, 1.0];
    let o = DtwOptions::default();
    assert_eq!(dtw(p(&[]), p(&ok), &o).unwrap_err(), Error::Empty { which: "a" });
    assert!(matches!(dtw(p(&ok), p(&[0.0, f64::INFINITY]), &o), Err(Error::NonFinite { which: "b", index: 1, .. })));
    assert_eq!(Points::new(&[1.0, 2.0, 3.0], 2).unwrap_err(), Error::Ragged { len: 3, dim: 2 });
    let three = Points::new(&[0.0; 3], 3).unwrap();
    assert_eq!(dtw(p(&ok), three, &o).unwrap_err(), Error::DimensionMismatch { a: 2, b: 3 });
}

#[test]
fn summary_statistics() {
    // numpy: mean([1,2,3,4]) = 2.5, std (ddof 0) = sqrt(1.25), median 2.5.
    let s = summarize(&[4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!((s.count, s.mean, s.median, s.min, s.max), (4, 2.5, 2.5, 1.0, 4.0));
    assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
    assert_eq!(summarize(&[2.0, 9.0, 1.0]).unwrap().median, 2.0);
    assert!(summarize(&[]).is_err());
    assert!(summarize(&[1.0, f64::NAN]).is_err());
}

#[test]
fn parallel_evaluation_matches_serial() {
    let seqs: Vec<Vec<f64>> = (0..20).map(|k| (0..(10 + k)).flat_map(|i| [i as f64, (i * k) as f64 * 0.1]).collect()).collect();
    let pairs: Vec<_> = seqs.windows(2).map(|w| (Points::new(&w[0], 2).unwrap(), Points::new(&w[1], 2).unwrap())).collect();
    let parallel = metrics::evaluate_pairs(&pairs, &DtwOptions::default()).unwrap();
    for ((a, b), r) in pairs.iter().zip(&parallel) {
        assert_eq!(dtw(*a, *b, &DtwOptions::default()).unwrap(), *r);
    }
    let s = metrics::summarize_dtw(&parallel).unwrap();
    assert_eq!(s.dtw_px.count, 19);
}

fn points(max: usize) -> impl Strategy<Value = (Vec<f64>, usize)> {
    (1usize..3).prop_flat_map(move |dim| (proptest::collection::vec(-10.0f64..10.0, dim..=dim * max), Just(dim))).prop_map(|(mut v, dim)| {
        v.truncate(v.len() / dim * dim);
        (v, dim)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn equals_brute_force((a, dim) in points(6), seed in proptest::collection::vec(-10.0f64..10.0, 12)) {
        let b: Vec<f64> = seed[..(seed.len() / dim).min(5) * dim].to_vec();
        let fast = run(&a, &b, dim, DtwOptions::default()).cost;
        prop_assert!((fast - brute_force(&a, &b, dim)).abs() < 1e-9);
    }

    /// With a band, for sequences of different lengths (either one the longer), the kernel
    /// equals the brute force over the paths inside the band, or refuses a band too narrow
    /// for any path.
    #[test]
    fn banded_equals_brute_force_for_unequal_lengths(
        n in 1usize..7, m in 1usize..7, r in 0usize..4, seed in proptest::collection::vec(-10.0f64..10.0, 24),
    ) {
        let (a, b) = (&seed[..2 * n], &seed[12..12 + 2 * m]);
        let want = brute_force_banded(a, b, 2, Some(r));
        match dtw(Points::new(a, 2).unwrap(), Points::new(b, 2).unwrap(), &DtwOptions { band: Some(r), with_path: false }) {
            Ok(got) => prop_assert!((got.cost - want).abs() < 1e-9, "{} vs {want}", got.cost),
            Err(e) => prop_assert!(want.is_infinite(), "{e} but a path fits: {want}"),
        }
    }

    /// The unbanded cost kernel (by anti-diagonals) is bit for bit the row-by-row kernel
    /// (which a band wider than both sequences selects) and the full-matrix kernel, steps
    /// included, for lengths up to 80, dimensions 1 to 3, and integer points that make ties.
    #[test]
    fn diagonal_kernel_equals_the_row_kernel_bit_for_bit(
        n in 1usize..80, m in 1usize..80, dim in 1usize..4, ties in proptest::bool::ANY,
        seed in proptest::collection::vec(-10.0f64..10.0, 480),
    ) {
        let v: Vec<f64> = seed.iter().map(|x| if ties { x.round() } else { *x }).collect();
        let (a, b) = (&v[..n * dim], &v[240..240 + m * dim]);
        let fast = run(a, b, dim, DtwOptions::default());
        let rows = run(a, b, dim, DtwOptions { band: Some(200), with_path: false });
        let full = run(a, b, dim, DtwOptions { band: None, with_path: true });
        prop_assert_eq!(fast.cost.to_bits(), rows.cost.to_bits(), "{} vs {}", fast.cost, rows.cost);
        prop_assert_eq!(fast.cost.to_bits(), full.cost.to_bits());
        prop_assert_eq!(fast.steps, rows.steps);
        prop_assert_eq!(fast.steps, full.path.unwrap().len());
    }

    #[test]
    fn symmetric_and_zero_on_identical((a, dim) in points(30), (b, dim_b) in points(30)) {
        prop_assume!(dim == dim_b);
        let ab = run(&a, &b, dim, DtwOptions::default());
        let ba = run(&b, &a, dim, DtwOptions::default());
        prop_assert!((ab.cost - ba.cost).abs() < 1e-9);
        prop_assert_eq!(ab.px(), ba.px());
        prop_assert_eq!(run(&a, &a, dim, DtwOptions::default()).cost, 0.0);
    }
}

#[test]
fn mean_nearest_against_hand_computed_sets() {
    use metrics::{Points, mean_nearest};
    // from: (0,0), (3,4); to: (0,1), (10,10). Nearest of (0,0) is (0,1): 1; of (3,4) is
    // (0,1): √(9+9) = 4.2426…; mean (1 + √18)/2.
    let from = [0.0, 0.0, 3.0, 4.0];
    let to = [0.0, 1.0, 10.0, 10.0];
    let got = mean_nearest(Points::new(&from, 2).unwrap(), Points::new(&to, 2).unwrap()).unwrap();
    assert!((got - (1.0 + 18f64.sqrt()) / 2.0).abs() < 1e-12);
    // The other way: (0,1) → (0,0): 1; (10,10) → (3,4): √(49+36).
    let back = mean_nearest(Points::new(&to, 2).unwrap(), Points::new(&from, 2).unwrap()).unwrap();
    assert!((back - (1.0 + 85f64.sqrt()) / 2.0).abs() < 1e-12);
    assert!(mean_nearest(Points::new(&[], 2).unwrap(), Points::new(&to, 2).unwrap()).is_err());
}

/// DTW barycentre averaging: the average of copies of one sequence is that sequence (each of
/// its points aligns with itself), a guess off them moves onto them, and no sequences is an
/// error, not a NaN.
#[test]
fn the_barycentre_of_copies_is_the_copy() {
    let a = [0.0, 0.0, 1.0, 0.5, 2.0, 1.5, 3.0, 1.0];
    let pa = Points::new(&a, 2).unwrap();
    assert_eq!(metrics::barycentre(pa, &[pa, pa, pa], 3).unwrap(), a.to_vec());
    let off: Vec<f64> = a.iter().map(|v| v + 0.25).collect();
    let moved = metrics::barycentre(Points::new(&off, 2).unwrap(), &[pa, pa], 2).unwrap();
    let before = dtw(Points::new(&off, 2).unwrap(), pa, &DtwOptions::default()).unwrap().px();
    let after = dtw(Points::new(&moved, 2).unwrap(), pa, &DtwOptions::default()).unwrap().px();
    assert!(after < 1e-12 && before > 0.1, "{before} → {after}");
    assert_eq!(metrics::barycentre(pa, &[], 1), Err(Error::Empty { which: "b" }));
}
