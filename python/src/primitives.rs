//! `im2path.Config`, `im2path.AlDmp`, `im2path.TimeDmp` and `im2path.sensitivity_matrix`:
//! the `dmp` crate. A primitive carries the constants it was made with, so that Python code
//! integrates it without passing a solver around.

use dmp::{Kind, Solver};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{self, Matrix, OrRaise, Vector, invalid};

/// The constants shared by AL-DMPs and time DMPs (`dmp::Config`): N basis functions placed
/// for the phase decay αx, the gains αz and βz (βz = αz/4 unless given), the time DMP's
/// duration τ and step dt, and the RK4 steps over the unit phase interval.
#[pyclass(name = "Config", module = "im2path", frozen)]
#[derive(Debug, Clone)]
pub struct Config {
    pub(crate) inner: dmp::Config,
}

#[pymethods]
impl Config {
    #[new]
    #[pyo3(signature = (*, n_basis = 25, alpha_z = 48.0, beta_z = None, alpha_x = 2.0, tau = 3.0, dt = 0.01, integration_steps = 8192))]
    fn new(n_basis: usize, alpha_z: f64, beta_z: Option<f64>, alpha_x: f64, tau: f64, dt: f64, integration_steps: usize) -> PyResult<Config> {
        let mut inner = dmp::Config::with_phase(n_basis, alpha_x);
        inner.alpha_z = alpha_z;
        inner.beta_z = beta_z.unwrap_or(alpha_z / 4.0);
        inner.tau = tau;
        inner.dt = dt;
        inner.integration_steps = integration_steps;
        inner.validate().or_raise()?;
        Ok(Config { inner })
    }

    #[getter]
    fn n_basis(&self) -> usize {
        self.inner.n_basis
    }
    #[getter]
    fn alpha_z(&self) -> f64 {
        self.inner.alpha_z
    }
    #[getter]
    fn beta_z(&self) -> f64 {
        self.inner.beta_z
    }
    #[getter]
    fn alpha_x(&self) -> f64 {
        self.inner.alpha_x
    }
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }
    #[getter]
    fn integration_steps(&self) -> usize {
        self.inner.integration_steps
    }
    /// Basis centres c_k in phase x.
    #[getter]
    fn centers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.centers.clone())
    }
    /// Basis widths h_k of Ψk(x) = exp(−h_k (x − c_k)²).
    #[getter]
    fn widths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.widths.clone())
    }
    /// The sample times i·dt of a time DMP on [0, τ].
    fn time_grid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.time_grid())
    }
    fn __eq__(&self, other: PyRef<'_, Config>) -> bool {
        self.inner == other.inner
    }
    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Config(n_basis={}, alpha_z={}, beta_z={}, alpha_x={}, tau={}, dt={}, integration_steps={})",
            c.n_basis, c.alpha_z, c.beta_z, c.alpha_x, c.tau, c.dt, c.integration_steps
        )
    }
}

/// The constants given, or the defaults.
fn config_or_default(config: Option<PyRef<'_, Config>>) -> dmp::Config {
    config.map_or_else(dmp::Config::default, |c| c.inner.clone())
}

/// `f` on a solver for `config`, without the GIL; errors raised as `im2path.Error`.
fn with_solver<T: Send>(py: Python<'_>, config: &dmp::Config, f: impl FnOnce(&Solver) -> Result<T, dmp::Error> + Send) -> PyResult<T> {
    py.detach(|| Solver::new(config.clone()).and_then(|solver| f(&solver))).or_raise()
}

/// The `(n, d)` positions and derivatives of a rollout.
type Rollout<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

fn rollout(py: Python<'_>, r: dmp::Rollout) -> Rollout<'_> {
    (convert::matrix(py, r.y), convert::matrix(py, r.dy), convert::matrix(py, r.ddy))
}

/// A normalized arc-length DMP `{y0, y0', g, w}` (eqs 12–15): the path as a function of
/// normalized arc length s ∈ [0, 1], ‖y0'‖ being its length.
#[pyclass(name = "AlDmp", module = "im2path", frozen)]
#[derive(Debug, Clone)]
pub struct AlDmp {
    pub(crate) inner: dmp::AlDmp,
    pub(crate) config: dmp::Config,
}

#[pymethods]
impl AlDmp {
    /// Fits points `(n, d)` by eqs 16–20, or (`optimal=True`) by least squares on the path
    /// itself (the path loss, eq 25, minimized on the points' own arc length).
    #[staticmethod]
    #[pyo3(signature = (points, *, optimal = false, config = None))]
    fn fit(py: Python<'_>, points: Matrix<'_>, optimal: bool, config: Option<PyRef<'_, Config>>) -> PyResult<AlDmp> {
        let config = config_or_default(config);
        let points = convert::points(&points, "points")?;
        let inner = with_solver(py, &config, |solver| if optimal { dmp::AlDmp::fit_path_optimal(solver, &points) } else { dmp::AlDmp::fit(solver, &points) })?;
        Ok(AlDmp { inner, config })
    }

    /// The primitive of the flat parameter vector `v` (layout `[y0 | y0' | g | w column-major]`,
    /// 3d + N·d values).
    #[staticmethod]
    #[pyo3(signature = (v, *, dim = 2, config = None))]
    fn from_vec(v: Vector<'_>, dim: usize, config: Option<PyRef<'_, Config>>) -> PyResult<AlDmp> {
        let config = config_or_default(config);
        let v = convert::values(&v, "v")?;
        let inner = dmp::AlDmp::from_vec(&v, dim, config.n_basis).or_raise()?;
        Ok(AlDmp { inner, config })
    }

    /// Integrates and samples at normalized arc length `s` (non-decreasing, in [0, 1]):
    /// `(y, dy/ds, d²y/ds²)`, each `(len(s), d)`.
    fn integrate<'py>(&self, py: Python<'py>, s: Vector<'_>) -> PyResult<Rollout<'py>> {
        let s = convert::values(&s, "s")?;
        let r = with_solver(py, &self.config, |solver| self.inner.integrate(solver, &s))?;
        Ok(rollout(py, r))
    }

    /// The flat parameter vector (see `from_vec`).
    fn to_vec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.to_vec())
    }

    /// The primitive of the path `offset + scale · y(s)` (exact).
    fn similar(&self, scale: f64, offset: Vector<'_>) -> PyResult<AlDmp> {
        let offset = convert::values(&offset, "offset")?;
        Ok(AlDmp { inner: self.inner.similar(scale, &offset).or_raise()?, config: self.config.clone() })
    }

    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.start.as_slice().to_vec())
    }
    /// y0' = dy/ds at s = 0; its norm is the path length.
    #[getter]
    fn start_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.start_velocity.as_slice().to_vec())
    }
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.goal.as_slice().to_vec())
    }
    /// Forcing-term weights, `(N, d)`.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix(py, self.inner.weights.clone())
    }
    /// The path length L = ‖y0'‖ (eq 15).
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    #[getter]
    fn config(&self) -> Config {
        Config { inner: self.config.clone() }
    }
    fn __repr__(&self) -> String {
        format!("AlDmp(dim={}, n_basis={}, length={:.3})", self.inner.dim(), self.config.n_basis, self.inner.length())
    }
}

/// A time DMP `{y0, g, w}` (the paper's ref. [3]): a trajectory on [0, τ] starting at rest.
#[pyclass(name = "TimeDmp", module = "im2path", frozen)]
#[derive(Debug, Clone)]
pub struct TimeDmp {
    pub(crate) inner: dmp::TimeDmp,
    pub(crate) config: dmp::Config,
}

#[pymethods]
impl TimeDmp {
    /// Fits a trajectory sampled at t_i = i·dt on [0, τ] (`config.time_grid()`, 301 rows by
    /// default), by finite differences and least squares, or (`optimal=True`) by least
    /// squares on the trajectory itself.
    #[staticmethod]
    #[pyo3(signature = (trajectory, *, optimal = false, config = None))]
    fn fit(py: Python<'_>, trajectory: Matrix<'_>, optimal: bool, config: Option<PyRef<'_, Config>>) -> PyResult<TimeDmp> {
        let config = config_or_default(config);
        let trajectory = convert::points(&trajectory, "trajectory")?;
        let inner =
            with_solver(
                py,
                &config,
                |solver| if optimal { dmp::TimeDmp::fit_trajectory_optimal(solver, &trajectory) } else { dmp::TimeDmp::fit(solver, &trajectory) },
            )?;
        Ok(TimeDmp { inner, config })
    }

    /// The primitive of the flat parameter vector `v` (`[y0 | g | w column-major]`, 2d + N·d).
    #[staticmethod]
    #[pyo3(signature = (v, *, dim = 2, config = None))]
    fn from_vec(v: Vector<'_>, dim: usize, config: Option<PyRef<'_, Config>>) -> PyResult<TimeDmp> {
        let config = config_or_default(config);
        let v = convert::values(&v, "v")?;
        let inner = dmp::TimeDmp::from_vec(&v, dim, config.n_basis).or_raise()?;
        Ok(TimeDmp { inner, config })
    }

    /// Integrates from rest at y0 and samples at times `t` (seconds, non-decreasing, in
    /// [0, τ]): `(y, dy/dt, d²y/dt²)`.
    fn integrate<'py>(&self, py: Python<'py>, t: Vector<'_>) -> PyResult<Rollout<'py>> {
        let t = convert::values(&t, "t")?;
        let r = with_solver(py, &self.config, |solver| self.inner.integrate(solver, &t))?;
        Ok(rollout(py, r))
    }

    fn to_vec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.to_vec())
    }
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.start.as_slice().to_vec())
    }
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector(py, self.inner.goal.as_slice().to_vec())
    }
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix(py, self.inner.weights.clone())
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    #[getter]
    fn config(&self) -> Config {
        Config { inner: self.config.clone() }
    }
    fn __repr__(&self) -> String {
        format!("TimeDmp(dim={}, n_basis={}, tau={})", self.inner.dim(), self.config.n_basis, self.config.tau)
    }
}

/// Φ, the sensitivity matrix (eqs 27–38): the sampled path is `Φ @ p`, flattened point-major
/// (`path.reshape(-1)`), for any parameter vector `p` of the layout. `grid` is normalized arc
/// length for `kind="aldmp"`, seconds for `kind="time"`. Shape `(len(grid)·dim, P)`.
#[pyfunction]
#[pyo3(signature = (grid, *, dim = 2, kind = "aldmp", config = None))]
pub fn sensitivity_matrix<'py>(
    py: Python<'py>,
    grid: Vector<'_>,
    dim: usize,
    kind: &str,
    config: Option<PyRef<'_, Config>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let kind = match kind {
        "aldmp" => Kind::ArcLength,
        "time" => Kind::Time,
        other => return Err(invalid(format!("kind must be \"aldmp\" or \"time\", got {other:?}"))),
    };
    let config = config_or_default(config);
    let grid = convert::values(&grid, "grid")?;
    let phi = with_solver(py, &config, |solver| solver.sensitivities(kind, &grid, dim).map(|phi| phi.to_dense()))?;
    Ok(convert::matrix(py, phi))
}
