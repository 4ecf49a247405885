//! Φ against independent computations: direct integration and finite differences.

use dmp::{AlDmp, Kind, PhiCache, loss, path};

use crate::util::{max_abs_diff, random_aldmp, rng, solver};

/// A grid that is neither uniform nor aligned with the integration lattice.
fn irregular_grid(m: usize) -> Vec<f64> {
    (0..m).map(|i| (i as f64 / (m - 1) as f64).powf(1.3)).collect()
}

#[test]
fn integrate_equals_phi_times_p() {
    let solver = solver();
    let mut rng = rng(1);
    for (dim, grid) in [(2, path::uniform_grid(200)), (3, irregular_grid(77)), (1, vec![0.0, 0.5, 0.5, 1.0])] {
        let phi = solver.sensitivities(Kind::ArcLength, &grid, dim).unwrap();
        let dense = phi.to_dense();
        assert_eq!(dense.shape(), (grid.len() * dim, phi.layout().len()));
        for _ in 0..5 {
            let p = random_aldmp(&mut rng, dim);
            let direct = p.integrate(&solver, &grid).unwrap().y;
            let via_phi = phi.apply(&p.to_vec()).unwrap();
            assert!(max_abs_diff(&direct, &via_phi) < 1e-9, "diff {}", max_abs_diff(&direct, &via_phi));
            // The dense matrix, rows point-major, gives the same numbers.
            let flat = &dense * nalgebra::DVector::from_vec(p.to_vec());
            for i in 0..grid.len() {
                for l in 0..dim {
                    assert!((flat[i * dim + l] - direct[(i, l)]).abs() < 1e-9);
                }
            }
        }
    }
}

#[test]
fn phi_columns_are_finite_differences_of_integrate() {
    let solver = solver();
    let grid = irregular_grid(60);
    let p = random_aldmp(&mut rng(2), 2);
    let phi = solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap().to_dense();
    let base = p.to_vec();
    let h = 1e-3;
    for a in 0..base.len() {
        let eval = |delta: f64| {
            let mut v = base.clone();
            v[a] += delta;
            AlDmp::from_vec(&v, 2, 25).unwrap().integrate(&solver, &grid).unwrap().y
        };
        let fd = (eval(h) - eval(-h)) / (2.0 * h);
        for i in 0..grid.len() {
            for l in 0..2 {
                let (fd_v, phi_v) = (fd[(i, l)], phi[(i * 2 + l, a)]);
                assert!((fd_v - phi_v).abs() < 1e-6 * (1.0 + phi_v.abs()), "param {a} point {i}: fd {fd_v} phi {phi_v}");
            }
        }
    }
}

#[test]
fn eq26_gradient_matches_finite_differences_of_eq25() {
    let solver = solver();
    let grid = path::uniform_grid(100);
    let mut rng = rng(3);
    let p = random_aldmp(&mut rng, 2);
    let target = random_aldmp(&mut rng, 2).integrate(&solver, &grid).unwrap().y;
    let phi = solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap();
    let (loss_phi, grad) = loss::path_loss_and_gradient(&phi, &p.to_vec(), &target).unwrap();
    // The loss evaluated through direct integration, independently of Φ.
    let loss_at = |v: &[f64]| {
        let y = AlDmp::from_vec(v, 2, 25).unwrap().integrate(&solver, &grid).unwrap().y;
        loss::path_loss(&y, &target).unwrap()
    };
    let base = p.to_vec();
    assert!((loss_at(&base) - loss_phi).abs() < 1e-9 * loss_phi.max(1.0));
    for a in 0..base.len() {
        let h = 1e-4 * (1.0 + base[a].abs());
        let (mut plus, mut minus) = (base.clone(), base.clone());
        plus[a] += h;
        minus[a] -= h;
        let fd = (loss_at(&plus) - loss_at(&minus)) / (2.0 * h);
        assert!((fd - grad[a]).abs() < 1e-5 * (1.0 + grad[a].abs()), "param {a}: fd {fd} eq26 {}", grad[a]);
    }
}

#[test]
fn phi_cache_computes_once_per_grid() {
    let solver = solver();
    let cache = PhiCache::new();
    let g1 = path::uniform_grid(50);
    let g2 = path::uniform_grid(51);
    let a = cache.get(&solver, Kind::ArcLength, &g1, 2).unwrap();
    let b = cache.get(&solver, Kind::ArcLength, &g1, 2).unwrap();
    let c = cache.get(&solver, Kind::ArcLength, &g2, 2).unwrap();
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    assert!(!std::sync::Arc::ptr_eq(&a, &c));
    assert_eq!(cache.len(), 2);
    assert_eq!(*a, solver.sensitivities(Kind::ArcLength, &g1, 2).unwrap());
}

#[test]
fn layout_sizes_match_the_paper() {
    // docs/nets.md: P = 56 for an AL-DMP and 54 for a time DMP, d = 2, N = 25.
    let solver = solver();
    let grid = path::uniform_grid(10);
    assert_eq!(solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap().layout().len(), 56);
    assert_eq!(solver.sensitivities(Kind::Time, &[0.0, 3.0], 2).unwrap().layout().len(), 54);
    let p = random_aldmp(&mut rng(4), 2);
    let v = p.to_vec();
    assert_eq!(AlDmp::from_vec(&v, 2, 25).unwrap(), p);
    let layout = p.layout();
    assert_eq!(v[layout.start_velocity().unwrap() + 1], p.start_velocity[1]);
    assert_eq!(v[layout.goal()], p.goal[0]);
    assert_eq!(v[layout.weight(7, 1)], p.weights[(7, 1)]);
}

#[test]
fn cached_phi_equals_integrating_the_sensitivity_systems() {
    let solver = solver();
    let grid = irregular_grid(90);
    for kind in [Kind::ArcLength, Kind::Time] {
        let g: Vec<f64> = if kind == Kind::Time { grid.iter().map(|s| 3.0 * s).collect() } else { grid.clone() };
        let cached = solver.sensitivities(kind, &g, 2).unwrap();
        let fresh = solver.sensitivities_by_integration(kind, &g, 2).unwrap();
        assert!(max_abs_diff(cached.per_dimension(), fresh.per_dimension()) < 1e-12);
    }
}
