//! The flat parameter layout shared by fitting, Φ, losses and the networks' output heads.
//!
//! For `d` dimensions and `N` basis functions a parameter vector is
//!
//! ```text
//! AL-DMP (P = 3d + N·d; 56 for d = 2, N = 25):  [ y0 (d) | y0' (d) | g (d) | w (N×d, column-major) ]
//! time DMP (P = 2d + N·d; 54 for d = 2, N = 25): [ y0 (d) | g (d) | w (N×d, column-major) ]
//! ```
//!
//! "Column-major" means all N weights of dimension 0 come first, then those of dimension
//! 1, …: `w[k, l]` sits at `offset + l·N + k`. A sampled path of M points is flattened
//! point-major, `[y(s0)_0, y(s0)_1, …, y(s1)_0, …]`, so Φ has `M·d` rows.

use serde::{Deserialize, Serialize};

/// Which primitive a parameter vector or Φ belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Normalized arc-length DMP (eqs 12–14): `y0, y0', g, w`. Read also as `aldmp`, the
    /// results files' spelling before their cells were typed.
    #[serde(alias = "aldmp")]
    ArcLength,
    /// Time DMP (paper's ref. \[3\]): `y0, g, w`, zero initial velocity. Read also as `dmp`.
    #[serde(alias = "dmp")]
    Time,
}

/// Index arithmetic of the flat layout for one kind, dimension and basis size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The primitive.
    pub kind: Kind,
    /// Dimension d of the path.
    pub dim: usize,
    /// Number N of basis functions.
    pub n_basis: usize,
}

impl Layout {
    /// Per-dimension scalar parameters before the weights: 3 (y0, y0', g) or 2 (y0, g).
    pub fn vector_params(&self) -> usize {
        match self.kind {
            Kind::ArcLength => 3,
            Kind::Time => 2,
        }
    }

    /// Total parameter count P.
    pub fn len(&self) -> usize {
        (self.vector_params() + self.n_basis) * self.dim
    }

    /// Always false: a layout holds at least the start point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Offset of y0.
    pub fn start(&self) -> usize {
        0
    }

    /// Offset of y0' (AL-DMP only).
    pub fn start_velocity(&self) -> Option<usize> {
        (self.kind == Kind::ArcLength).then_some(self.dim)
    }

    /// Offset of g.
    pub fn goal(&self) -> usize {
        (self.vector_params() - 1) * self.dim
    }

    /// Flat index of weight `w[k, l]`.
    pub fn weight(&self, k: usize, l: usize) -> usize {
        self.vector_params() * self.dim + l * self.n_basis + k
    }

    /// The flat vector of a per-dimension parameter matrix (rows: the scalar parameters of
    /// one dimension in order `y0, [y0',] g, w1..wN`; columns: dimensions), as least-squares
    /// fits on Φ's per-dimension block produce it.
    pub fn flatten(&self, per_dim: &nalgebra::DMatrix<f64>) -> Vec<f64> {
        let mut flat = vec![0.0; self.len()];
        for l in 0..self.dim {
            for c in 0..per_dim.nrows() {
                flat[self.flat_index(c, l)] = per_dim[(c, l)];
            }
        }
        flat
    }

    /// The parameters of the path `offset + scale · y` for the parameters `p` of `y`: start
    /// and goal are mapped as points, `y0'` and the weights as vectors. Exact for both kinds,
    /// because the systems are linear in `y − g` and the forcing term is not scaled by
    /// `g − y0` (docs/dmp.md). It takes a path predicted in a network's 40×40 grid into the
    /// pixels of the image the grid was cut from.
    pub fn similar(&self, p: &[f64], scale: f64, offset: &[f64]) -> Result<Vec<f64>, crate::Error> {
        if p.len() != self.len() {
            return Err(crate::Error::ParameterLength { expected: self.len(), found: p.len() });
        }
        if offset.len() != self.dim {
            return Err(crate::Error::DimensionMismatch { expected: self.dim, found: offset.len() });
        }
        let mut out: Vec<f64> = p.iter().map(|v| v * scale).collect();
        for point in [self.start(), self.goal()] {
            for (l, o) in offset.iter().enumerate() {
                out[point + l] += o;
            }
        }
        Ok(out)
    }

    /// Flat index of per-dimension parameter `c` of dimension `l`, where `c` counts
    /// the scalar parameters of one dimension in order (y0, [y0',] g, w1..wN).
    pub fn flat_index(&self, c: usize, l: usize) -> usize {
        let v = self.vector_params();
        if c < v { c * self.dim + l } else { self.weight(c - v, l) }
    }
}
