//! From a normalized AL-DMP to a trajectory a robot controller can execute (section V).
//!
//! This crate owns time schedules ([`Quintic`], the TS warp [`Warped`], user schedules
//! [`Custom`]), sampling at a fixed controller step with velocities and accelerations by
//! eqs 39–41 ([`sample`]), the shortest duration under speed and acceleration limits
//! ([`shortest_duration`]), mapping onto a 3-D writing plane with pen-up moves between
//! segments ([`WritingPlane`]), re-encoding as a time DMP ([`reencode`]), CSV/JSON export
//! ([`export`]) and, with the default `plot` feature, figures ([`plot`]).
//!
//! It does not own DMP math (it calls `dmp`), images, networks or files on disk: export
//! functions write to any `io::Write`, and the caller decides where (atomically).
//!
//! ```
//! use dmp::{AlDmp, Config, Solver, shapes::Shape};
//! use robot::{Quintic, sample};
//!
//! let solver = Solver::new(Config::default())?;
//! let aldmp = AlDmp::fit_path_optimal(&solver, &Shape::Zero.sample(0.2))?;
//! let trajectory = sample(&solver, &aldmp, &Quintic::new(2.0)?, 0.01)?;
//! assert_eq!(trajectory.len(), 201);
//! assert_eq!(trajectory.duration(), 2.0);
//! assert!(trajectory.velocity.row(0).norm() < 1e-9); // the quintic starts at rest
//! # Ok::<(), robot::Error>(())
//! ```
#![deny(missing_docs)]

mod plane;
mod reencode;
mod schedule;
mod trajectory;

pub mod export;
#[cfg(feature = "plot")]
pub mod plot;

pub use plane::{Compose, WritingPlane, move_duration};
pub use reencode::reencode;
pub use schedule::{Custom, Quintic, Schedule, Warped, validate};
pub use trajectory::{Limits, MAX_TICKS, Trajectory, Unit, sample, sample_segments, shortest_duration, ticks, whole_steps};

/// What can go wrong between an AL-DMP and a robot.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A schedule, duration, step or limit is unusable.
    #[error("invalid schedule: {0}")]
    Schedule(String),
    /// A writing plane or composition is unusable.
    #[error("invalid writing plane: {0}")]
    Plane(String),
    /// The DMP layer rejected the input.
    #[error(transparent)]
    Dmp(#[from] dmp::Error),
    /// Drawing a figure failed.
    #[error("plotting failed: {0}")]
    Plot(String),
}
