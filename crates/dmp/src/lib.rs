//! Dynamic movement primitives over normalized arc length (AL-DMP) and over time.
//!
//! This crate owns the math of sections II–III of the paper: the constants
//! ([`Config`]), fitting a primitive to points (eqs 16–20, and a path-optimal fit beyond
//! the paper), integrating it ([`AlDmp::integrate`], [`TimeDmp::integrate`]), the forward
//! sensitivities (eqs 27–38) gathered in the matrix Φ ([`Solver::sensitivities`]), and the
//! parameter and path losses with the gradient of eq 26 ([`loss`]).
//!
//! It does not own images, datasets, networks, file formats or time schedules for robots:
//! it is pure math on `nalgebra` matrices (f64), with no I/O and no candle.
//!
//! The fact everything leans on: for fixed constants and grid the sampled path is linear
//! in the parameters, `Y = Φ p` (docs/dmp.md, "The key fact").
//!
//! ```
//! use dmp::{AlDmp, Config, Kind, Solver, path};
//!
//! let solver = Solver::new(Config::default())?;
//! // A quarter circle of radius 10, sampled densely.
//! let rows: Vec<[f64; 2]> = (0..=200)
//!     .map(|i| {
//!         let a = std::f64::consts::FRAC_PI_2 * i as f64 / 200.0;
//!         [10.0 * a.cos(), 10.0 * a.sin()]
//!     })
//!     .collect();
//! let points = path::points_from_rows(&rows);
//! let fitted = AlDmp::fit_path_optimal(&solver, &points)?;
//! assert!((fitted.length() - 5.0 * std::f64::consts::PI).abs() < 0.05);
//!
//! let grid = path::uniform_grid(50);
//! let rollout = fitted.integrate(&solver, &grid)?;
//! let phi = solver.sensitivities(Kind::ArcLength, &grid, 2)?;
//! let linear = phi.apply(&fitted.to_vec())?;
//! assert!((rollout.y - linear).abs().max() < 1e-9);
//! # Ok::<(), dmp::Error>(())
//! ```
#![deny(missing_docs)]

mod aldmp;
mod config;
mod error;
mod integrate;
mod layout;
mod lstsq;
mod sensitivity;
mod time_dmp;

pub mod loss;
pub mod path;
pub mod shapes;

pub use aldmp::{AlDmp, GridFit, Rollout};
pub use config::Config;
pub use error::Error;
pub use integrate::Solver;
pub use layout::{Kind, Layout};
pub use sensitivity::{PhiCache, SensitivityMatrix};
pub use time_dmp::TimeDmp;
