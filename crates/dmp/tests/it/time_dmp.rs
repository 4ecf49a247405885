//! The time DMP baseline: fit-then-integrate and Φ consistency.

use dmp::{Kind, TimeDmp, loss};
use nalgebra::DMatrix;

use crate::util::{max_abs_diff, random_time_dmp, rng, solver};

/// A 2-D minimum-jerk trajectory from (5, 30) to (32, 8) bent by a sine, on [0, τ].
fn minimum_jerk(times: &[f64], tau: f64) -> DMatrix<f64> {
    DMatrix::from_fn(times.len(), 2, |i, l| {
        let r = times[i] / tau;
        let s = 10.0 * r.powi(3) - 15.0 * r.powi(4) + 6.0 * r.powi(5);
        match l {
            0 => 5.0 + 27.0 * s,
            _ => 30.0 - 22.0 * s + 6.0 * (std::f64::consts::PI * s).sin(),
        }
    })
}

#[test]
fn fit_then_integrate_reproduces_minimum_jerk() {
    let solver = solver();
    let cfg = solver.config().clone();
    let times = cfg.time_grid();
    let trajectory = minimum_jerk(&times, cfg.tau);
    let p = TimeDmp::fit(&solver, &trajectory).unwrap();
    let r = p.integrate(&solver, &times).unwrap();
    let err = max_abs_diff(&r.y, &trajectory);
    // The velocity against the analytic derivative of the trajectory (chain rule through
    // s(r) = 10r³ − 15r⁴ + 6r⁵, r = t/τ).
    let mut verr = 0.0f64;
    for (i, &t) in times.iter().enumerate() {
        let (r_, tau) = (t / cfg.tau, cfg.tau);
        let s = 10.0 * r_.powi(3) - 15.0 * r_.powi(4) + 6.0 * r_.powi(5);
        let ds = (30.0 * r_.powi(2) - 60.0 * r_.powi(3) + 30.0 * r_.powi(4)) / tau;
        let v = [27.0 * ds, (-22.0 + 6.0 * std::f64::consts::PI * (std::f64::consts::PI * s).cos()) * ds];
        verr = verr.max((r.dy[(i, 0)] - v[0]).abs().max((r.dy[(i, 1)] - v[1]).abs()));
    }
    println!("time DMP fit of minimum jerk: max error {err:.5} px, velocity {verr:.5} px/s");
    // About 2–3× the errors printed when this test was written (0.0032 px, 0.092 px/s).
    assert!(err < 0.01, "max error {err}");
    assert!(verr < 0.25, "max velocity error {verr}");
}

#[test]
fn time_phi_matches_integration_and_gradient() {
    let solver = solver();
    let times = solver.config().time_grid();
    let mut rng = rng(9);
    let p = random_time_dmp(&mut rng, 2);
    let phi = solver.sensitivities(Kind::Time, &times, 2).unwrap();
    let direct = p.integrate(&solver, &times).unwrap().y;
    assert!(max_abs_diff(&direct, &phi.apply(&p.to_vec()).unwrap()) < 1e-9);

    let target = random_time_dmp(&mut rng, 2).integrate(&solver, &times).unwrap().y;
    let (_, grad) = loss::path_loss_and_gradient(&phi, &p.to_vec(), &target).unwrap();
    let base = p.to_vec();
    for a in [0, 1, 2, 3, 4, 20, 40, 53] {
        let h = 1e-4 * (1.0 + base[a].abs());
        let at = |delta: f64| {
            let mut v = base.clone();
            v[a] += delta;
            let y = TimeDmp::from_vec(&v, 2, 25).unwrap().integrate(&solver, &times).unwrap().y;
            loss::path_loss(&y, &target).unwrap()
        };
        let fd = (at(h) - at(-h)) / (2.0 * h);
        assert!((fd - grad[a]).abs() < 1e-5 * (1.0 + grad[a].abs()), "param {a}: fd {fd} vs {}", grad[a]);
    }
}

#[test]
fn time_derivatives_are_time_derivatives() {
    let solver = solver();
    let p = random_time_dmp(&mut rng(10), 2);
    let h = 1e-4;
    let t = [1.0 - h, 1.0, 1.0 + h];
    let r = p.integrate(&solver, &t).unwrap();
    for l in 0..2 {
        let fd = (r.y[(2, l)] - r.y[(0, l)]) / (2.0 * h);
        assert!((fd - r.dy[(1, l)]).abs() < 1e-4 * (1.0 + fd.abs()));
    }
}

#[test]
fn trajectory_optimal_fit_beats_the_finite_difference_fit() {
    let solver = solver();
    let cfg = solver.config().clone();
    let times = cfg.time_grid();
    let trajectory = minimum_jerk(&times, cfg.tau);
    let err = |p: TimeDmp| max_abs_diff(&p.integrate(&solver, &times).unwrap().y, &trajectory);
    let (fd, optimal) = (err(TimeDmp::fit(&solver, &trajectory).unwrap()), err(TimeDmp::fit_trajectory_optimal(&solver, &trajectory).unwrap()));
    println!("time DMP max error: finite-difference fit {fd:.5} px, trajectory-optimal {optimal:.5} px");
    assert!(optimal < fd);
}

#[test]
fn a_similar_time_dmp_traces_the_mapped_trajectory() {
    let solver = solver();
    let times = solver.config().time_grid();
    let p = random_time_dmp(&mut rng(11), 2);
    let (scale, offset) = (3.0, [-7.0, 120.0]);
    let base = p.integrate(&solver, &times).unwrap();
    let mapped = p.similar(scale, &offset).unwrap().integrate(&solver, &times).unwrap();
    let expected = DMatrix::from_fn(times.len(), 2, |i, l| offset[l] + scale * base.y[(i, l)]);
    assert!(max_abs_diff(&mapped.y, &expected) < 1e-9 * expected.abs().max());
    assert!(max_abs_diff(&mapped.ddy, &(&base.ddy * scale)) < 1e-9 * scale * base.ddy.abs().max());
}
