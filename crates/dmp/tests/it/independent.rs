//! Checks against truths that share no code with the crate: the forcing term from numbers
//! worked out by hand, and AL-DMPs integrated by a separate, naive method on the raw ODE.

use dmp::{AlDmp, Config};

use crate::util::{random_aldmp, rng, solver};

/// For N = 3 the original's constants are c = (1, e⁻¹, e⁻²), σ² = (diff(c)/2)² with the
/// last repeated, h = 1/(2σ²); at x = 0.5 the regressors Ψk/ΣΨ·x were worked out by hand
/// (Python's math module, double precision) to the values below.
#[test]
fn forcing_regressors_equal_hand_computed_values() {
    let cfg = Config::with_basis(3);
    let (c, h) = ([1.0, 0.36787944117144233, 0.1353352832366127], [5.005300602154238, 36.984446941329026, 36.984446941329026]);
    for k in 0..3 {
        assert!((cfg.centers[k] - c[k]).abs() < 1e-15 && (cfg.widths[k] - h[k]).abs() < 1e-12, "basis {k}");
    }
    let mut phi = [0.0; 3];
    cfg.forcing_basis(0.5, &mut phi);
    for (k, want) in [0.1749385491772053, 0.32059070606431883, 0.004470744758475865].into_iter().enumerate() {
        assert!((phi[k] - want).abs() < 1e-14, "φ{k}(0.5) = {} vs {want}", phi[k]);
    }
    // The forcing term F = Σ wk φk with weights (2, −1, 3).
    let f: f64 = phi.iter().zip([2.0, -1.0, 3.0]).map(|(p, w)| p * w).sum();
    assert!((f - (2.0 * 0.1749385491772053 - 0.32059070606431883 + 3.0 * 0.004470744758475865)).abs() < 1e-14);
}

/// Classical RK4 on the raw ODE of one dimension, state (y, z, x) with z = y':
/// `z' = αz(βz(g − y) − z) + F(x)`, `y' = z`, `x' = −αx x`, from s = 0 to 1 in `steps`
/// equal steps. Written from the equations alone: no lattice, no interpolation, the phase
/// integrated rather than taken in closed form.
fn naive_rk4(cfg: &Config, y0: f64, dy0: f64, g: f64, w: &[f64], steps: usize) -> Vec<(f64, f64)> {
    let forcing = |x: f64| {
        let psi: Vec<f64> = cfg.centers.iter().zip(&cfg.widths).map(|(c, h)| (-h * (x - c) * (x - c)).exp()).collect();
        let sum: f64 = psi.iter().sum();
        psi.iter().zip(w).map(|(p, wk)| p * wk).sum::<f64>() / sum * x
    };
    let rhs = |[y, z, x]: [f64; 3]| [z, cfg.alpha_z * (cfg.beta_z * (g - y) - z) + forcing(x), -cfg.alpha_x * x];
    let add = |a: [f64; 3], b: [f64; 3], k: f64| [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]];
    let h = 1.0 / steps as f64;
    let mut state = [y0, dy0, 1.0];
    let mut out = vec![(y0, dy0)];
    for _ in 0..steps {
        let k1 = rhs(state);
        let k2 = rhs(add(state, k1, h / 2.0));
        let k3 = rhs(add(state, k2, h / 2.0));
        let k4 = rhs(add(state, k3, h));
        for i in 0..3 {
            state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out.push((state[0], state[1]));
    }
    out
}

#[test]
fn integration_equals_a_naive_rk4_of_the_raw_ode() {
    let solver = solver();
    let cfg = solver.config().clone();
    let mut r = rng(41);
    let steps = 40_000;
    let grid: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
    for _ in 0..4 {
        let p: AlDmp = random_aldmp(&mut r, 2);
        let ours = p.integrate(&solver, &grid).unwrap();
        for d in 0..2 {
            let w: Vec<f64> = p.weights.column(d).iter().copied().collect();
            let reference = naive_rk4(&cfg, p.start[d], p.start_velocity[d], p.goal[d], &w, steps);
            for (k, _) in grid.iter().enumerate() {
                let (y, z) = reference[k * steps / 100];
                // Positions are tens of px, velocities up to a few hundred px per unit s.
                // Measured when written (these seeds): worst 2.2e-11 px and 7.1e-10 px.
                assert!((ours.y[(k, d)] - y).abs() < 1e-10, "y at s = {}: {} vs {y}", grid[k], ours.y[(k, d)]);
                assert!((ours.dy[(k, d)] - z).abs() < 3e-9, "y' at s = {}: {} vs {z}", grid[k], ours.dy[(k, d)]);
            }
        }
    }
}
