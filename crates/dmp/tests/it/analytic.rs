//! Closed-form solutions the integrator must reproduce.

use dmp::{AlDmp, Config, Solver, path};
use nalgebra::{DMatrix, DVector};

use crate::util::solver;

#[test]
fn unforced_aldmp_is_the_critically_damped_response() {
    // With w = 0, eqs 12–13 are e'' + αz e' + αz βz e = 0 for e = y − g. Defaults give
    // αz βz = 576 = 24² and αz = 2·24: a double root at −24, so
    // e(s) = (e0 + (v0 + 24 e0) s) exp(−24 s).
    let solver = solver();
    let p = AlDmp {
        start: DVector::from_vec(vec![3.0, -7.0]),
        start_velocity: DVector::from_vec(vec![80.0, 15.0]),
        goal: DVector::from_vec(vec![10.0, 2.0]),
        weights: DMatrix::zeros(25, 2),
    };
    let grid = path::uniform_grid(101);
    let r = p.integrate(&solver, &grid).unwrap();
    for (i, &s) in grid.iter().enumerate() {
        for l in 0..2 {
            let e0 = p.start[l] - p.goal[l];
            let b = p.start_velocity[l] + 24.0 * e0;
            let decay = (-24.0 * s).exp();
            let y = p.goal[l] + (e0 + b * s) * decay;
            let dy = (b - 24.0 * (e0 + b * s)) * decay;
            let ddy = (-48.0 * b + 576.0 * (e0 + b * s)) * decay;
            assert!((r.y[(i, l)] - y).abs() < 1e-9, "y at s = {s}: {} vs {y}", r.y[(i, l)]);
            assert!((r.dy[(i, l)] - dy).abs() < 1e-7, "y' at s = {s}");
            assert!((r.ddy[(i, l)] - ddy).abs() < 1e-5, "y'' at s = {s}");
        }
    }
}

#[test]
fn integrated_phase_is_exponential() {
    // Eq 14 with x(0) = 1 has the solution x(s) = exp(−αx s).
    let solver = solver();
    for i in 0..=40 {
        let s = i as f64 / 40.0 * 0.999 + 0.0004;
        let x = solver.phase(s).unwrap();
        assert!((x - (-2.0 * s).exp()).abs() < 1e-13, "s = {s}");
    }
    assert_eq!(solver.phase(0.0).unwrap(), 1.0);
}

#[test]
fn default_constants_are_the_originals() {
    // docs/dmp.md, "Systems": N = 25, αz = 48, βz = 12, αx = 2, c = exp(−αx linspace(0,1,N)),
    // σk² = (diff(c)/2)², hk = 1/(2σk²).
    let cfg = Config::default();
    assert_eq!((cfg.n_basis, cfg.alpha_z, cfg.beta_z, cfg.alpha_x), (25, 48.0, 12.0, 2.0));
    assert_eq!(cfg.centers[0], 1.0);
    assert!((cfg.centers[24] - (-2.0f64).exp()).abs() < 1e-15);
    let sigma = (cfg.centers[1] - cfg.centers[0]) / 2.0;
    assert!((cfg.widths[0] - 1.0 / (2.0 * sigma * sigma)).abs() < 1e-9 * cfg.widths[0]);
    assert_eq!(cfg.widths[24], cfg.widths[23]);
    assert_eq!(cfg.time_samples(), 301);
    assert_eq!(*cfg.time_grid().last().unwrap(), 3.0);
}

#[test]
fn rollout_derivatives_are_consistent_with_positions() {
    // y' and y'' returned by the integrator against central differences of y itself.
    let solver = solver();
    let shape = dmp::shapes::Shape::Eight.sample(0.2);
    let p = AlDmp::fit_path_optimal(&solver, &shape).unwrap();
    let h = 1e-4;
    let grid: Vec<f64> = (1..50).map(|i| i as f64 / 50.0).flat_map(|s| [s - h, s, s + h]).collect();
    let r = p.integrate(&solver, &grid).unwrap();
    for c in 0..49 {
        let (a, b, d) = (3 * c, 3 * c + 1, 3 * c + 2);
        for l in 0..2 {
            let fd1 = (r.y[(d, l)] - r.y[(a, l)]) / (2.0 * h);
            let fd2 = (r.y[(d, l)] - 2.0 * r.y[(b, l)] + r.y[(a, l)]) / (h * h);
            assert!((fd1 - r.dy[(b, l)]).abs() < 1e-4 * (1.0 + r.dy[(b, l)].abs()));
            assert!((fd2 - r.ddy[(b, l)]).abs() < 1e-2 * (1.0 + r.ddy[(b, l)].abs()), "{fd2} vs {}", r.ddy[(b, l)]);
        }
    }
}

#[test]
fn integration_error_is_far_below_a_thousandth_of_a_pixel() {
    // Halving the RK4 step changes a fitted digit path by the scheme's truncation error
    // (RK4: the error of the coarse solution is ~16/15 of the difference).
    let coarse = solver();
    let fine = Solver::new(Config { integration_steps: 2 * Config::default().integration_steps, ..Config::default() }).unwrap();
    let grid = path::uniform_grid(400);
    for shape in dmp::shapes::Shape::ALL {
        let p = AlDmp::fit_path_optimal(&coarse, &shape.sample(0.2)).unwrap();
        let a = p.integrate(&coarse, &grid).unwrap().y;
        let b = p.integrate(&fine, &grid).unwrap().y;
        let diff = (a - b).abs().max();
        assert!(diff < 1e-6, "{}: coarse vs fine step differ by {diff} px", shape.name());
    }
}
