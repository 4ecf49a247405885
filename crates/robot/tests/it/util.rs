//! Helpers shared by the integration tests.

use dmp::{AlDmp, Config, Solver, shapes::Shape};

pub fn setup(shape: Shape) -> (Solver, AlDmp) {
    let solver = Solver::new(Config::default()).unwrap();
    let p = AlDmp::fit_path_optimal(&solver, &shape.sample(0.2)).unwrap();
    (solver, p)
}

/// Central-difference derivatives of `f` at `t`.
pub fn fd(f: impl Fn(f64) -> f64, t: f64, h: f64) -> (f64, f64) {
    ((f(t + h) - f(t - h)) / (2.0 * h), (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h))
}
