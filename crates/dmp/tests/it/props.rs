//! Property tests: no input makes fitting panic or return non-finite parameters.

use dmp::AlDmp;
use nalgebra::DMatrix;
use proptest::prelude::*;

use crate::util::solver;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn fitting_never_panics(coords in proptest::collection::vec(-1e3f64..1e3, 0..80), dim in 1usize..4) {
        let n = coords.len() / dim;
        let points = DMatrix::from_row_slice(n, dim, &coords[..n * dim]);
        let solver = solver();
        // A path of two or more points that moves at all must fit; anything else may be refused.
        let moves = (1..n).any(|i| (0..dim).any(|d| points[(i, d)] != points[(0, d)]));
        for result in [AlDmp::fit(&solver, &points), AlDmp::fit_path_optimal(&solver, &points)] {
            match result {
                Ok(p) => prop_assert!(p.to_vec().iter().all(|v| v.is_finite())),
                Err(e) => prop_assert!(!moves, "a moving path of {n} points was refused: {e}"),
            }
        }
    }

    #[test]
    fn repeated_points_fit_or_fail_cleanly(x in -10.0f64..10.0, reps in 1usize..5) {
        // Clusters of exact duplicates, including a path that is one point repeated.
        let rows: Vec<f64> = (0..reps).flat_map(|_| [x, 1.0]).chain([x + 1.0, 1.0]).collect();
        let points = DMatrix::from_row_slice(reps + 1, 2, &rows);
        let p = AlDmp::fit(&solver(), &points).unwrap();
        prop_assert!((p.length() - 1.0).abs() < 1e-12);
    }
}
