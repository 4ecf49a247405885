//! Φ, the sensitivity matrix: the sampled path is `Y = Φ p` (docs/dmp.md, "The key fact").

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use nalgebra::DMatrix;

use crate::integrate::Unit;
use crate::{Error, Kind, Layout, Solver};

/// `∂y(s_i)/∂p` for every grid point and parameter, stored once per dimension.
///
/// The path of each dimension depends only on that dimension's parameters, through the
/// same M × (3 + N) (or M × (2 + N)) matrix, so the full `(M·d) × P` matrix is that block
/// repeated; [`SensitivityMatrix::to_dense`] builds it in the flat layout of `layout.rs`.
#[derive(Clone, Debug, PartialEq)]
pub struct SensitivityMatrix {
    layout: Layout,
    per_dim: DMatrix<f64>,
}

impl SensitivityMatrix {
    /// The parameter layout the columns follow.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Number M of grid points.
    pub fn points(&self) -> usize {
        self.per_dim.nrows()
    }

    /// The per-dimension block: rows are grid points, columns `y0, [y0',] g, w1..wN`.
    pub fn per_dimension(&self) -> &DMatrix<f64> {
        &self.per_dim
    }

    /// The full `(M·d) × P` matrix, rows point-major, columns in the flat layout.
    pub fn to_dense(&self) -> DMatrix<f64> {
        let d = self.layout.dim;
        let mut phi = DMatrix::zeros(self.points() * d, self.layout.len());
        for l in 0..d {
            for c in 0..self.per_dim.ncols() {
                let col = self.layout.flat_index(c, l);
                for i in 0..self.points() {
                    phi[(i * d + l, col)] = self.per_dim[(i, c)];
                }
            }
        }
        phi
    }

    /// `Φ p` as an M × d matrix of points.
    pub fn apply(&self, p: &[f64]) -> Result<DMatrix<f64>, Error> {
        let layout = self.layout;
        if p.len() != layout.len() {
            return Err(Error::ParameterLength { expected: layout.len(), found: p.len() });
        }
        let per_dim_params = DMatrix::from_fn(self.per_dim.ncols(), layout.dim, |c, l| p[layout.flat_index(c, l)]);
        Ok(&self.per_dim * per_dim_params)
    }

    /// `Φᵀ r` for a residual given as M × d points, in the flat layout.
    pub fn transpose_apply(&self, residual: &DMatrix<f64>) -> Result<Vec<f64>, Error> {
        if residual.nrows() != self.points() {
            return Err(Error::DimensionMismatch { expected: self.points(), found: residual.nrows() });
        }
        if residual.ncols() != self.layout.dim {
            return Err(Error::DimensionMismatch { expected: self.layout.dim, found: residual.ncols() });
        }
        let per_dim_grad = self.per_dim.transpose() * residual;
        let mut out = vec![0.0; self.layout.len()];
        for l in 0..self.layout.dim {
            for c in 0..self.per_dim.ncols() {
                out[self.layout.flat_index(c, l)] = per_dim_grad[(c, l)];
            }
        }
        Ok(out)
    }
}

impl Solver {
    /// Integrates the forward-sensitivity systems (eqs 27–38) on `grid` and returns Φ.
    ///
    /// For [`Kind::ArcLength`] the grid is normalized arc length in [0, 1]; for
    /// [`Kind::Time`] it is time in seconds in [0, τ].
    pub fn sensitivities(&self, kind: Kind, grid: &[f64], dim: usize) -> Result<SensitivityMatrix, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let phase_grid = self.phase_grid(kind, grid)?;
        let plan = self.plan(&phase_grid)?;
        let all = self.unit_responses(&plan);
        let per_dim = match kind {
            Kind::ArcLength => all,
            // The time DMP starts at rest: y0' is not a parameter, so its column goes.
            Kind::Time => all.remove_column(1),
        };
        let layout = Layout { kind, dim, n_basis: self.config().n_basis };
        Ok(SensitivityMatrix { layout, per_dim })
    }

    /// Φ by integrating every sensitivity system from scratch along the grid, per call:
    /// the paper's way, without the cached lattice responses [`Solver::sensitivities`]
    /// uses. Same numbers (the tests check), hundreds of times slower; it exists as the
    /// independent reference and the baseline of `benches/path_loss.rs`.
    pub fn sensitivities_by_integration(&self, kind: Kind, grid: &[f64], dim: usize) -> Result<SensitivityMatrix, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let plan = self.plan(&self.phase_grid(kind, grid)?)?;
        let n = self.config().n_basis;
        let units: Vec<Unit> = Unit::all(n).filter(|u| kind == Kind::ArcLength || *u != Unit::StartVelocity).collect();
        let mut per_dim = DMatrix::zeros(grid.len(), units.len());
        for (c, unit) in units.iter().enumerate() {
            for (i, sample) in self.integrate(&plan, unit.scalar()).iter().enumerate() {
                per_dim[(i, c)] = sample.y;
            }
        }
        Ok(SensitivityMatrix { layout: Layout { kind, dim, n_basis: n }, per_dim })
    }

    /// Maps a grid in the kind's own unit to phase-time `u ∈ [0, 1]`.
    pub(crate) fn phase_grid(&self, kind: Kind, grid: &[f64]) -> Result<Vec<f64>, Error> {
        match kind {
            Kind::ArcLength => Ok(grid.to_vec()),
            Kind::Time => {
                let tau = self.config().tau;
                grid.iter()
                    .enumerate()
                    .map(|(index, &t)| {
                        if !t.is_finite() || t < 0.0 || t > tau * (1.0 + 1e-12) {
                            Err(Error::InvalidGrid { index, value: t, reason: "outside [0, τ]" })
                        } else {
                            Ok((t / tau).min(1.0))
                        }
                    })
                    .collect()
            }
        }
    }
}

/// Φ computed once per (constants, kind, dimension, grid) and shared.
///
/// Training evaluates the path loss on one fixed grid for every batch; this cache makes
/// that one integration of the sensitivity systems per run.
#[derive(Debug, Default)]
pub struct PhiCache {
    map: Mutex<HashMap<(Vec<u64>, Kind, usize, Vec<u64>), Arc<SensitivityMatrix>>>,
}

impl PhiCache {
    /// An empty cache.
    pub fn new() -> PhiCache {
        PhiCache::default()
    }

    /// Φ for these arguments, computed on first use.
    pub fn get(&self, solver: &Solver, kind: Kind, grid: &[f64], dim: usize) -> Result<Arc<SensitivityMatrix>, Error> {
        let key = (solver.config().cache_key(), kind, dim, grid.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        if let Some(phi) = self.lock().get(&key) {
            return Ok(phi.clone());
        }
        let phi = Arc::new(solver.sensitivities(kind, grid, dim)?);
        self.lock().insert(key, phi.clone());
        Ok(phi)
    }

    /// Number of distinct matrices held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// True when nothing has been computed yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(Vec<u64>, Kind, usize, Vec<u64>), Arc<SensitivityMatrix>>> {
        self.map.lock().unwrap_or_else(|e| e.into_inner())
    }
}
