//! The time DMP of the paper's ref. \[3\], its baseline: `τż = αz(βz(g − y) − z) + F(x)`,
//! `τẏ = z`, `τẋ = −αx x` on `t ∈ [0, τ]`, starting at rest.
//!
//! The forcing term is unscaled (as in eq 8), as the original implementation does (docs/dmp.md, "Systems"). With `u = t/τ` the
//! system is exactly the AL-DMP system with `y0' = 0`, so it shares the integrator and
//! the sensitivity matrix; `ẏ = z/τ` and `ÿ = (dz/du)/τ²`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::aldmp::{check_shape, forcing_regressors, rollout};
use crate::{Error, Kind, Layout, Rollout, Solver, lstsq, path};

const FIT_RIDGE: f64 = 1e-10;
/// As `aldmp::PATH_OPTIMAL_RIDGE`.
const OPTIMAL_RIDGE: f64 = 1e-9;

/// Parameters of a time DMP in d dimensions: `{w (N×d), g, y0}`; flat layout in `layout.rs`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeDmp {
    /// Start point y0 (the velocity there is zero).
    pub start: DVector<f64>,
    /// Goal g.
    pub goal: DVector<f64>,
    /// Forcing-term weights, N × d.
    pub weights: DMatrix<f64>,
}

impl TimeDmp {
    /// Dimension d.
    pub fn dim(&self) -> usize {
        self.start.len()
    }

    /// The flat layout for this dimension and basis size.
    pub fn layout(&self) -> Layout {
        Layout { kind: Kind::Time, dim: self.dim(), n_basis: self.weights.nrows() }
    }

    /// The flat parameter vector.
    pub fn to_vec(&self) -> Vec<f64> {
        let d = self.dim();
        let mut v = vec![0.0; self.layout().len()];
        v[..d].copy_from_slice(self.start.as_slice());
        v[d..2 * d].copy_from_slice(self.goal.as_slice());
        v[2 * d..].copy_from_slice(self.weights.as_slice());
        v
    }

    /// Inverse of [`TimeDmp::to_vec`].
    pub fn from_vec(v: &[f64], dim: usize, n_basis: usize) -> Result<TimeDmp, Error> {
        let layout = Layout { kind: Kind::Time, dim, n_basis };
        if v.len() != layout.len() {
            return Err(Error::ParameterLength { expected: layout.len(), found: v.len() });
        }
        Ok(TimeDmp {
            start: DVector::from_column_slice(&v[..dim]),
            goal: DVector::from_column_slice(&v[dim..2 * dim]),
            weights: DMatrix::from_column_slice(n_basis, dim, &v[2 * dim..]),
        })
    }

    /// Fits a trajectory sampled at `t_i = i·dt` on `[0, τ]` (`Config::time_samples()` rows).
    ///
    /// Velocities and accelerations by central differences (one-sided at the ends), then
    /// least squares on `τ²ÿ − αz(βz(g − y) − τẏ) = Σ wk φk(x(t))`, with `y0 = y(0)` and
    /// `g = y(τ)`.
    pub fn fit(solver: &Solver, trajectory: &DMatrix<f64>) -> Result<TimeDmp, Error> {
        let cfg = solver.config();
        check_trajectory(cfg, trajectory)?;
        let (n, d) = (trajectory.nrows(), trajectory.ncols());
        let vel = gradient(trajectory, cfg.dt);
        let acc = gradient(&vel, cfg.dt);
        let goal = trajectory.row(n - 1).transpose();
        let tau = cfg.tau;
        let target = DMatrix::from_fn(n, d, |i, l| tau * tau * acc[(i, l)] - cfg.alpha_z * (cfg.beta_z * (goal[l] - trajectory[(i, l)]) - tau * vel[(i, l)]));
        let fit = solver.time_fit(|| {
            let u: Vec<f64> = cfg.time_grid().iter().map(|t| t / tau).collect();
            lstsq::Prepared::new(&forcing_regressors(solver, &u), FIT_RIDGE)
        })?;
        let weights = fit.solve(&target)?;
        Ok(TimeDmp { start: trajectory.row(0).transpose(), goal, weights })
    }

    /// The parameters minimizing the trajectory loss on the trajectory's own samples
    /// (`t_i = i·dt` on `[0, τ]`): least squares on Φ, as [`crate::AlDmp::fit_path_optimal`]
    /// does for the AL-DMP. Beyond the paper; used to re-encode sampled AL-DMPs.
    pub fn fit_trajectory_optimal(solver: &Solver, trajectory: &DMatrix<f64>) -> Result<TimeDmp, Error> {
        let cfg = solver.config();
        check_trajectory(cfg, trajectory)?;
        let phi = solver.sensitivities(Kind::Time, &cfg.time_grid(), 1)?;
        let per_dim = lstsq::ridge_solve(phi.per_dimension(), trajectory, OPTIMAL_RIDGE)?;
        let layout = Layout { kind: Kind::Time, dim: trajectory.ncols(), n_basis: cfg.n_basis };
        TimeDmp::from_vec(&layout.flatten(&per_dim), layout.dim, layout.n_basis)
    }

    /// The primitive of the trajectory `offset + scale · y(t)` ([`Layout::similar`], exact).
    pub fn similar(&self, scale: f64, offset: &[f64]) -> Result<TimeDmp, Error> {
        let layout = self.layout();
        TimeDmp::from_vec(&layout.similar(&self.to_vec(), scale, offset)?, layout.dim, layout.n_basis)
    }

    /// Integrates from rest at y0 and samples at `times` (seconds, non-decreasing, in [0, τ]);
    /// derivatives are with respect to time.
    pub fn integrate(&self, solver: &Solver, times: &[f64]) -> Result<Rollout, Error> {
        check_shape(solver, self.weights.nrows(), self.dim(), &[&self.goal])?;
        let u = solver.phase_grid(Kind::Time, times)?;
        let mut r = rollout(solver, &u, &self.start, None, &self.goal, &self.weights)?;
        let tau = solver.config().tau;
        r.dy /= tau;
        r.ddy /= tau * tau;
        Ok(r)
    }
}

/// Finite coordinates and one sample per `dt` on `[0, τ]`.
fn check_trajectory(cfg: &crate::Config, trajectory: &DMatrix<f64>) -> Result<(), Error> {
    path::validate(trajectory)?;
    if trajectory.nrows() != cfg.time_samples() {
        return Err(Error::TrajectoryLength { expected: cfg.time_samples(), found: trajectory.nrows() });
    }
    Ok(())
}

/// Second-order central differences, first-order at the ends (numpy's `gradient`).
fn gradient(y: &DMatrix<f64>, dt: f64) -> DMatrix<f64> {
    let n = y.nrows();
    DMatrix::from_fn(n, y.ncols(), |i, l| match i {
        0 => (y[(1, l)] - y[(0, l)]) / dt,
        _ if i == n - 1 => (y[(n - 1, l)] - y[(n - 2, l)]) / dt,
        _ => (y[(i + 1, l)] - y[(i - 1, l)]) / (2.0 * dt),
    })
}
