//! The normalized arc-length DMP (eqs 12–14): parameters, fitting, integration.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::integrate::{Forcing, Scalar};
use crate::path::{arc_length_parameters, dedup_consecutive};
use crate::{Error, Kind, Layout, SensitivityMatrix, Solver, lstsq};

/// Ridge of the eqs 16–20 weight fit (relative to unit-norm columns): only there so
/// that paths with fewer points than basis functions still get finite weights.
const FIT_RIDGE: f64 = 1e-10;

/// Ridge of the path-optimal fit (relative to unit-norm columns of Φ). Small enough
/// that it costs nothing measurable on smooth paths (see `tests/aldmp.rs`), large enough
/// to keep weights bounded where the path does not constrain them.
const PATH_OPTIMAL_RIDGE: f64 = 1e-9;

/// Parameters of a normalized AL-DMP in d dimensions: `{w (N×d), g, y0, y0'}`.
///
/// `‖y0'‖` is the arc length L of the path (eq 15). [`AlDmp::to_vec`] gives the flat
/// layout of `layout.rs`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlDmp {
    /// Start point y0.
    pub start: DVector<f64>,
    /// Start velocity y0' with respect to normalized arc length.
    pub start_velocity: DVector<f64>,
    /// Goal g.
    pub goal: DVector<f64>,
    /// Forcing-term weights, N × d.
    pub weights: DMatrix<f64>,
}

/// A primitive sampled on a grid: positions and first and second derivatives, one row a
/// grid point. For an AL-DMP derivatives are with respect to normalized arc length; for a
/// time DMP with respect to time.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    /// Positions.
    pub y: DMatrix<f64>,
    /// First derivatives.
    pub dy: DMatrix<f64>,
    /// Second derivatives.
    pub ddy: DMatrix<f64>,
}

impl AlDmp {
    /// Dimension d.
    pub fn dim(&self) -> usize {
        self.start.len()
    }

    /// The flat layout for this dimension and basis size.
    pub fn layout(&self) -> Layout {
        Layout { kind: Kind::ArcLength, dim: self.dim(), n_basis: self.weights.nrows() }
    }

    /// The flat parameter vector (layout in `layout.rs`).
    pub fn to_vec(&self) -> Vec<f64> {
        let layout = self.layout();
        let mut v = vec![0.0; layout.len()];
        let d = self.dim();
        v[..d].copy_from_slice(self.start.as_slice());
        v[d..2 * d].copy_from_slice(self.start_velocity.as_slice());
        v[2 * d..3 * d].copy_from_slice(self.goal.as_slice());
        // nalgebra is column-major, which is the layout's weight order.
        v[3 * d..].copy_from_slice(self.weights.as_slice());
        v
    }

    /// Inverse of [`AlDmp::to_vec`] for `dim` dimensions and `n_basis` basis functions.
    pub fn from_vec(v: &[f64], dim: usize, n_basis: usize) -> Result<AlDmp, Error> {
        let layout = Layout { kind: Kind::ArcLength, dim, n_basis };
        if v.len() != layout.len() {
            return Err(Error::ParameterLength { expected: layout.len(), found: v.len() });
        }
        let d = dim;
        Ok(AlDmp {
            start: DVector::from_column_slice(&v[..d]),
            start_velocity: DVector::from_column_slice(&v[d..2 * d]),
            goal: DVector::from_column_slice(&v[2 * d..3 * d]),
            weights: DMatrix::from_column_slice(n_basis, d, &v[3 * d..]),
        })
    }

    /// Estimates the parameters from a point sequence by eqs 16–20 of the paper.
    ///
    /// Consecutive duplicates are removed first; `y0 = y_0`, `g = y_n`, `y0'` by eq 18,
    /// and the weights by least squares on eq 20 over all points (the last point reuses
    /// the last forward differences of eqs 18–19).
    pub fn fit(solver: &Solver, points: &DMatrix<f64>) -> Result<AlDmp, Error> {
        let y = dedup_consecutive(points)?;
        let (length, s) = arc_length_parameters(&y);
        let regressors = lstsq::Prepared::new(&forcing_regressors(solver, &s), FIT_RIDGE)?;
        fit_eq20(solver, &y, length, &s, &regressors)
    }

    /// The parameters that minimize the path loss (eq 25) on the path's own points.
    ///
    /// Beyond the paper: the path is linear in all parameters (`Y = Φ p`), so minimizing
    /// eq 25 is a linear least-squares problem on Φ at the points' normalized arc length
    /// (eq 17), solved per dimension with a light ridge. The result reproduces smooth paths
    /// far better than eqs 16–20, whose finite-difference derivatives lag by half a step.
    pub fn fit_path_optimal(solver: &Solver, points: &DMatrix<f64>) -> Result<AlDmp, Error> {
        let y = dedup_consecutive(points)?;
        let (_, s) = arc_length_parameters(&y);
        let phi = solver.sensitivities(Kind::ArcLength, &s, 1)?;
        let per_dim = lstsq::ridge_solve(phi.per_dimension(), &y, PATH_OPTIMAL_RIDGE)?;
        let layout = Layout { kind: Kind::ArcLength, dim: y.ncols(), n_basis: solver.config().n_basis };
        AlDmp::from_vec(&layout.flatten(&per_dim), layout.dim, layout.n_basis)
    }

    /// Integrates eqs 12–14 from `y(0) = y0, y'(0) = y0'` and samples at the normalized
    /// arc-length values `grid` (non-decreasing, in [0, 1]).
    pub fn integrate(&self, solver: &Solver, grid: &[f64]) -> Result<Rollout, Error> {
        check_shape(solver, self.weights.nrows(), self.dim(), &[&self.start_velocity, &self.goal])?;
        rollout(solver, grid, &self.start, Some(&self.start_velocity), &self.goal, &self.weights)
    }

    /// The path length L, i.e. `‖y0'‖` (eq 15).
    pub fn length(&self) -> f64 {
        self.start_velocity.norm()
    }

    /// The primitive of the path `offset + scale · y(s)` ([`Layout::similar`], exact).
    pub fn similar(&self, scale: f64, offset: &[f64]) -> Result<AlDmp, Error> {
        let layout = self.layout();
        AlDmp::from_vec(&layout.similar(&self.to_vec(), scale, offset)?, layout.dim, layout.n_basis)
    }
}

/// `φk(x(s_i))`, the regressors of the weight fits.
pub(crate) fn forcing_regressors(solver: &Solver, s: &[f64]) -> DMatrix<f64> {
    let cfg = solver.config();
    let mut a = DMatrix::zeros(s.len(), cfg.n_basis);
    let mut row = vec![0.0; cfg.n_basis];
    for (i, &si) in s.iter().enumerate() {
        cfg.forcing_basis(cfg.phase(si), &mut row);
        for (k, v) in row.iter().enumerate() {
            a[(i, k)] = *v;
        }
    }
    a
}

/// Eqs 16–20 on the points `y` (no consecutive duplicates) at normalized arc length `s`, of
/// a path `length` long, with the factored regressors of `s`.
fn fit_eq20(solver: &Solver, y: &DMatrix<f64>, length: f64, s: &[f64], regressors: &lstsq::Prepared) -> Result<AlDmp, Error> {
    let cfg = solver.config();
    let (n, d) = (y.nrows(), y.ncols());
    if n < 2 {
        return Err(Error::TooFewPoints { distinct: n });
    }
    // Eq 18 for i < n − 1, repeated at the end.
    let mut dy = DMatrix::zeros(n, d);
    for i in 0..n - 1 {
        let step = y.row(i + 1) - y.row(i);
        let norm = step.norm();
        dy.set_row(i, &(step * (length / norm)));
    }
    let last = dy.row(n - 2).into_owned();
    dy.set_row(n - 1, &last);
    // Eq 19, likewise.
    let mut ddy = DMatrix::zeros(n, d);
    for i in 0..n - 1 {
        ddy.set_row(i, &((dy.row(i + 1) - dy.row(i)) / (s[i + 1] - s[i])));
    }
    if n > 2 {
        let last = ddy.row(n - 2).into_owned();
        ddy.set_row(n - 1, &last);
    }
    let goal = y.row(n - 1).transpose();
    // Eq 20: y'' − αz(βz(g − y) − y') = Σ wk φk(x).
    let target = DMatrix::from_fn(n, d, |i, l| ddy[(i, l)] - cfg.alpha_z * (cfg.beta_z * (goal[l] - y[(i, l)]) - dy[(i, l)]));
    let weights = regressors.solve(&target)?;
    Ok(AlDmp { start: y.row(0).transpose(), start_velocity: dy.row(0).transpose(), goal, weights })
}

/// Both fits of [`AlDmp`] on one fixed grid of normalized arc length, factored once: a path
/// is resampled at the grid and fitted by one solve against the prepared factors, where
/// [`AlDmp::fit`] and [`AlDmp::fit_path_optimal`] integrate Φ and factor anew for each path's
/// own points. For datasets of many paths (`synth`'s pen crops fit every stroke of every
/// render): with the grid the path loss of training is taken on, the path-optimal fit is the
/// minimizer of that very loss.
#[derive(Clone, Debug)]
pub struct GridFit {
    solver: Solver,
    grid: Vec<f64>,
    phi: SensitivityMatrix,
    optimal: lstsq::Prepared,
    regressors: lstsq::Prepared,
}

impl GridFit {
    /// The fits on `points` points of normalized arc length, equally spaced on [0, 1] (at
    /// least 2).
    pub fn uniform(solver: &Solver, points: usize) -> Result<GridFit, Error> {
        if points < 2 {
            return Err(Error::InvalidGrid { index: 0, value: points as f64, reason: "a fit grid needs at least 2 points" });
        }
        let grid = crate::path::uniform_grid(points);
        let phi = solver.sensitivities(Kind::ArcLength, &grid, 1)?;
        let optimal = lstsq::Prepared::new(phi.per_dimension(), PATH_OPTIMAL_RIDGE)?;
        let regressors = lstsq::Prepared::new(&forcing_regressors(solver, &grid), FIT_RIDGE)?;
        Ok(GridFit { solver: solver.clone(), grid, phi, optimal, regressors })
    }

    /// The grid, normalized arc length.
    pub fn grid(&self) -> &[f64] {
        &self.grid
    }

    /// `points` (one row a point) resampled at the grid by its own normalized arc length,
    /// with its length.
    pub fn resample(&self, points: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), Error> {
        let clean = dedup_consecutive(points)?;
        let (length, s) = arc_length_parameters(&clean);
        Ok((crate::path::interpolate_at(&clean, &s, &self.grid), length))
    }

    /// [`AlDmp::fit_path_optimal`] with the path's points replaced by its resampling at the
    /// grid: the parameters that minimize the path loss on the grid.
    pub fn path_optimal(&self, points: &DMatrix<f64>) -> Result<AlDmp, Error> {
        self.path_optimal_resampled(&self.resample(points)?.0)
    }

    /// [`GridFit::path_optimal`] of a path already resampled at the grid ([`GridFit::resample`]).
    pub fn path_optimal_resampled(&self, y: &DMatrix<f64>) -> Result<AlDmp, Error> {
        self.check_on_grid(y)?;
        let per_dim = self.optimal.solve(y)?;
        let layout = Layout { kind: Kind::ArcLength, dim: y.ncols(), n_basis: self.solver.config().n_basis };
        AlDmp::from_vec(&layout.flatten(&per_dim), layout.dim, layout.n_basis)
    }

    /// [`AlDmp::fit`] (eqs 16–20) on the path resampled at the grid, the grid as its
    /// normalized arc length and the path's own length as L.
    pub fn paper(&self, points: &DMatrix<f64>) -> Result<AlDmp, Error> {
        let (y, length) = self.resample(points)?;
        self.paper_resampled(&y, length)
    }

    /// [`GridFit::paper`] of a path already resampled at the grid, `length` long.
    pub fn paper_resampled(&self, y: &DMatrix<f64>, length: f64) -> Result<AlDmp, Error> {
        self.check_on_grid(y)?;
        fit_eq20(&self.solver, y, length, &self.grid, &self.regressors)
    }

    /// Refuses a path that is not one point per grid point (not [`GridFit::resample`]'s).
    fn check_on_grid(&self, y: &DMatrix<f64>) -> Result<(), Error> {
        if y.nrows() != self.grid.len() {
            return Err(Error::DimensionMismatch { expected: self.grid.len(), found: y.nrows() });
        }
        Ok(())
    }

    /// A primitive's path on the grid (`Φ p`, one row a grid point).
    pub fn path(&self, primitive: &AlDmp) -> Result<DMatrix<f64>, Error> {
        check_shape(&self.solver, primitive.weights.nrows(), primitive.dim(), &[&primitive.start_velocity, &primitive.goal])?;
        let (layout, p) = (primitive.layout(), primitive.to_vec());
        let per_dim = DMatrix::from_fn(self.phi.per_dimension().ncols(), layout.dim, |c, l| p[layout.flat_index(c, l)]);
        Ok(self.phi.per_dimension() * per_dim)
    }
}

pub(crate) fn check_shape(solver: &Solver, n_basis: usize, dim: usize, vectors: &[&DVector<f64>]) -> Result<(), Error> {
    if dim == 0 {
        return Err(Error::ZeroDimension);
    }
    if n_basis != solver.config().n_basis {
        return Err(Error::DimensionMismatch { expected: solver.config().n_basis, found: n_basis });
    }
    for v in vectors {
        if v.len() != dim {
            return Err(Error::DimensionMismatch { expected: dim, found: v.len() });
        }
    }
    Ok(())
}

/// Integrates each dimension on a phase grid in [0, 1].
pub(crate) fn rollout(
    solver: &Solver,
    grid: &[f64],
    start: &DVector<f64>,
    start_velocity: Option<&DVector<f64>>,
    goal: &DVector<f64>,
    weights: &DMatrix<f64>,
) -> Result<Rollout, Error> {
    let plan = solver.plan(grid)?;
    let (m, d) = (grid.len(), start.len());
    let mut out = Rollout { y: DMatrix::zeros(m, d), dy: DMatrix::zeros(m, d), ddy: DMatrix::zeros(m, d) };
    for l in 0..d {
        let samples = solver.rollout(
            &plan,
            Scalar {
                forcing: Forcing::Weights(weights.column(l).as_slice()),
                goal: goal[l],
                start: start[l],
                start_velocity: start_velocity.map_or(0.0, |v| v[l]),
            },
        );
        for (i, sample) in samples.iter().enumerate() {
            out.y[(i, l)] = sample.y;
            out.dy[(i, l)] = sample.dy;
            out.ddy[(i, l)] = sample.ddy;
        }
    }
    Ok(out)
}
