//! Bad input gives typed errors, never a panic or NaN.

use dmp::{AlDmp, Config, Error, Kind, Solver, TimeDmp};
use nalgebra::DMatrix;

use crate::util::solver;

#[test]
fn degenerate_paths_are_errors() {
    let solver = solver();
    let cases: [(DMatrix<f64>, Error); 4] = [
        (DMatrix::zeros(0, 2), Error::EmptyPath),
        (DMatrix::from_row_slice(1, 2, &[1.0, 2.0]), Error::TooFewPoints { distinct: 1 }),
        (DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 1.0, 2.0, 1.0, 2.0]), Error::TooFewPoints { distinct: 1 }),
        (DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 1.0, 2.0]), Error::NonFinite { point: 0, coord: 1, value: f64::NAN }),
    ];
    for (points, expected) in cases {
        for result in [AlDmp::fit(&solver, &points), AlDmp::fit_path_optimal(&solver, &points)] {
            let err = result.unwrap_err();
            // NaN != NaN, so compare the rendered messages.
            assert_eq!(err.to_string(), expected.to_string());
        }
    }
}

#[test]
fn two_points_fit_a_straight_line() {
    let solver = solver();
    let points = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 3.0, 4.0]);
    let p = AlDmp::fit(&solver, &points).unwrap();
    assert!(p.to_vec().iter().all(|v| v.is_finite()));
    assert!((p.length() - 5.0).abs() < 1e-12);
}

#[test]
fn bad_grids_and_shapes_are_errors() {
    let solver = solver();
    let p = AlDmp::fit(&solver, &dmp::shapes::Shape::Zero.sample(1.0)).unwrap();
    assert!(matches!(p.integrate(&solver, &[0.0, 1.5]), Err(Error::InvalidGrid { index: 1, .. })));
    assert!(matches!(p.integrate(&solver, &[0.5, 0.2]), Err(Error::InvalidGrid { index: 1, .. })));
    assert!(matches!(p.integrate(&solver, &[f64::NAN]), Err(Error::InvalidGrid { index: 0, .. })));
    assert!(matches!(AlDmp::from_vec(&[0.0; 55], 2, 25), Err(Error::ParameterLength { expected: 56, found: 55 })));
    assert!(matches!(solver.sensitivities(Kind::Time, &[0.0, 3.5], 2), Err(Error::InvalidGrid { index: 1, .. })));
    let other = Solver::new(Config::with_basis(10)).unwrap();
    assert!(matches!(p.integrate(&other, &[0.0]), Err(Error::DimensionMismatch { expected: 10, found: 25 })));
    assert!(matches!(TimeDmp::fit(&solver, &DMatrix::zeros(300, 2)), Err(Error::TrajectoryLength { expected: 301, found: 300 })));
}

#[test]
fn bad_configs_are_errors() {
    let bad = [
        Config { n_basis: 0, ..Config::default() },
        Config { alpha_z: -1.0, ..Config::default() },
        Config { widths: vec![1.0; 3], ..Config::default() },
        Config { dt: 0.007, ..Config::default() },
        Config { integration_steps: 1, ..Config::default() },
    ];
    for cfg in bad {
        assert!(matches!(Solver::new(cfg), Err(Error::InvalidConfig(_))));
    }
    let a = Config::default();
    assert!(a.ensure_same(&Config::with_basis(20), "checkpoint x").unwrap_err().to_string().contains("checkpoint x"));
}

#[test]
fn config_and_parameters_round_trip_through_json() {
    let cfg = Config::default();
    let back: Config = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(back, cfg);
    let p = AlDmp::fit(&solver(), &dmp::shapes::Shape::Six.sample(0.5)).unwrap();
    let back: AlDmp = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
}
