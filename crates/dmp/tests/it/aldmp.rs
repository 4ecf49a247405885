//! Fit-then-integrate on the built-in smooth curves, sampled at 0.2 px like the datasets.

use dmp::{AlDmp, path, shapes::Shape};
use nalgebra::DMatrix;

use crate::util::{dtw_px, solver};

/// `dtw_px` between a path and its fitted AL-DMP integrated at the path's own s-values.
fn fit_error(points: &nalgebra::DMatrix<f64>, optimal: bool) -> f64 {
    let solver = solver();
    let p = if optimal { AlDmp::fit_path_optimal(&solver, points) } else { AlDmp::fit(&solver, points) }.unwrap();
    let (_, s) = path::arc_length_parameters(points);
    dtw_px(&p.integrate(&solver, &s).unwrap().y, points)
}

#[test]
fn both_fits_reproduce_smooth_curves() {
    // Bounds: the path-optimal bound on the zero is the (0.01 px); the others sit
    // 2–3× above what `cargo test -p im2path-dmp --test it -- --nocapture aldmp` printed
    // when written (eqs 16-20: 0.022 / 0.036 / 0.024 px; path-optimal: 0.0012 / 0.0138 /
    // 0.0009 px for zero / eight / six).
    for (shape, eq20_bound, optimal_bound) in [(Shape::Zero, 0.06, 0.01), (Shape::Eight, 0.09, 0.03), (Shape::Six, 0.06, 0.0025)] {
        let points = shape.sample(0.2);
        let (eq20, optimal) = (fit_error(&points, false), fit_error(&points, true));
        println!("{:6} {} points: eqs 16-20 {eq20:.5} px, path-optimal {optimal:.5} px, ratio {:.1}", shape.name(), points.nrows(), eq20 / optimal);
        assert!(eq20 < eq20_bound, "{}: eqs 16-20 fit error {eq20}", shape.name());
        assert!(optimal < optimal_bound, "{}: path-optimal fit error {optimal}", shape.name());
        assert!(optimal < eq20, "{}: the path-optimal fit must beat eqs 16-20", shape.name());
    }
}

#[test]
fn fit_recovers_start_goal_and_length() {
    let solver = solver();
    let points = Shape::Six.sample(0.2);
    let p = AlDmp::fit(&solver, &points).unwrap();
    let (length, _) = path::arc_length_parameters(&points);
    let last = points.nrows() - 1;
    assert_eq!(p.start, points.row(0).transpose());
    assert_eq!(p.goal, points.row(last).transpose());
    assert!((p.length() - length).abs() < 1e-9 * length, "eq 15: ‖y0'‖ = L");
}

#[test]
fn duplicates_do_not_change_the_fit() {
    let solver = solver();
    let points = Shape::Zero.sample(0.5);
    let doubled = points.select_rows((0..points.nrows()).flat_map(|i| [i, i]).collect::<Vec<_>>().iter());
    assert_eq!(AlDmp::fit(&solver, &points).unwrap(), AlDmp::fit(&solver, &doubled).unwrap());
    assert_eq!(AlDmp::fit_path_optimal(&solver, &points).unwrap(), AlDmp::fit_path_optimal(&solver, &doubled).unwrap());
}

#[test]
fn a_similar_primitive_traces_the_mapped_path() {
    // The map is algebra on the parameters; the truth is the integrator run on both.
    let solver = solver();
    let mut rng = crate::util::rng(7);
    let grid = path::uniform_grid(80);
    for (scale, offset) in [(2.5, [13.0, -4.0]), (0.4, [0.0, 250.0]), (1.0, [0.0, 0.0])] {
        let p = crate::util::random_aldmp(&mut rng, 2);
        let base = p.integrate(&solver, &grid).unwrap();
        let mapped = p.similar(scale, &offset).unwrap().integrate(&solver, &grid).unwrap();
        let expected = DMatrix::from_fn(grid.len(), 2, |i, l| offset[l] + scale * base.y[(i, l)]);
        let tol = 1e-9 * expected.abs().max();
        assert!((&mapped.y - &expected).abs().max() < tol, "positions at scale {scale}");
        assert!((&mapped.dy - &base.dy * scale).abs().max() < 1e-9 * base.dy.abs().max() * scale.max(1.0), "y' at scale {scale}");
        assert!((&mapped.ddy - &base.ddy * scale).abs().max() < 1e-9 * base.ddy.abs().max() * scale.max(1.0), "y'' at scale {scale}");
    }
    assert!(crate::util::random_aldmp(&mut rng, 2).similar(2.0, &[1.0]).is_err(), "an offset of the wrong dimension");
}

#[test]
fn a_grid_fit_is_the_fit_on_points_spaced_at_its_grid() {
    // Points of a circle arc at equal angles have equal chords, so their own normalized arc
    // length is the uniform grid, and both fits of `GridFit` must be `AlDmp`'s on them (to the
    // rounding the fit amplifies: parameters of thousands from points of tens of px).
    let solver = solver();
    let fits = dmp::GridFit::uniform(&solver, 120).unwrap();
    let points = DMatrix::from_fn(120, 2, |i, c| {
        let a = 0.3 + 4.0 * i as f64 / 119.0;
        if c == 0 { 20.0 + 9.0 * a.cos() } else { 18.0 + 9.0 * a.sin() }
    });
    let close = |a: &AlDmp, b: &AlDmp| {
        let (a, b) = (a.to_vec(), b.to_vec());
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0.0, f64::max);
        println!("worst relative difference {worst:e}");
        worst <= 1e-5
    };
    assert!(close(&fits.path_optimal(&points).unwrap(), &AlDmp::fit_path_optimal(&solver, &points).unwrap()));
    assert!(close(&fits.paper(&points).unwrap(), &AlDmp::fit(&solver, &points).unwrap()));
}

#[test]
fn a_grid_fit_follows_smooth_curves_and_its_path_is_the_integrated_one() {
    // The grid fit against the curve resampled at the grid (the bound as
    // `both_fits_reproduce_smooth_curves`'s path-optimal one), and Φ p against RK4.
    let solver = solver();
    let fits = dmp::GridFit::uniform(&solver, 200).unwrap();
    for (shape, bound) in [(Shape::Zero, 0.01), (Shape::Eight, 0.03), (Shape::Six, 0.01)] {
        let points = shape.sample(0.2);
        let fitted = fits.path_optimal(&points).unwrap();
        let (y, length) = fits.resample(&points).unwrap();
        let back = fits.path(&fitted).unwrap();
        let mean = (0..y.nrows()).map(|i| (y.row(i) - back.row(i)).norm()).sum::<f64>() / y.nrows() as f64;
        assert!(mean < bound, "{}: the fit strays {mean} px from the curve", shape.name());
        assert!((length - path::arc_length_parameters(&points).0).abs() < 1e-9);
        let direct = fitted.integrate(&solver, fits.grid()).unwrap().y;
        assert!((direct - &back).abs().max() < 1e-6, "Φ p is the integrated path");
    }
    assert!(dmp::GridFit::uniform(&solver, 1).is_err());
    let off_grid = Shape::Zero.sample(0.2);
    assert!(fits.path_optimal_resampled(&off_grid).is_err() && fits.paper_resampled(&off_grid, 1.0).is_err(), "a path not on the grid");
}
