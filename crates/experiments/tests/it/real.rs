//! Tests of `experiments::real`, through its public API.

use experiments::real::*;
use locate::skeleton;

/// A 5 px wide bar thins to its middle row, and away from its ends its coverage floor is
/// the mean distance of its rows from the middle one: (2 + 1 + 0 + 1 + 2) / 5 = 1.2 px.
#[test]
fn a_bar_thins_to_its_middle_row() {
    let ink: Vec<[f64; 2]> = (0..5).flat_map(|y| (0..40).map(move |x| [x as f64 + 10.5, y as f64 + 20.5])).collect();
    let skel = skeleton(&ink);
    let middle = skel.iter().filter(|p| p[1] == 22.5).count();
    assert!(middle >= 34 && middle == skel.len(), "{skel:?}");
    let inner: Vec<[f64; 2]> = ink.iter().copied().filter(|p| (20.0..40.0).contains(&p[0])).collect();
    let (_, floor) = precision_coverage(&skel, &inner).unwrap();
    assert!((floor - 1.2).abs() < 1e-9, "{floor}");
}
