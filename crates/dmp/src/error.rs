//! The crate's one error type.

/// Everything that can go wrong in `dmp`; every public fallible function returns it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The point sequence or trajectory has no points.
    #[error("the path is empty")]
    EmptyPath,
    /// After removing consecutive duplicates fewer than two distinct points remain.
    #[error("the path has {distinct} distinct point(s); at least 2 are needed")]
    TooFewPoints {
        /// Distinct points left after removing consecutive duplicates.
        distinct: usize,
    },
    /// Points have zero coordinates per point.
    #[error("points must have at least one coordinate")]
    ZeroDimension,
    /// A coordinate is NaN or infinite.
    #[error("coordinate {coord} of point {point} is not finite ({value})")]
    NonFinite {
        /// Index of the point.
        point: usize,
        /// Index of the coordinate within the point.
        coord: usize,
        /// The offending value.
        value: f64,
    },
    /// An evaluation grid value is outside its range, not finite, or decreasing.
    #[error("grid value {index} ({value}) is invalid: {reason}")]
    InvalidGrid {
        /// Index into the grid.
        index: usize,
        /// The offending value.
        value: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A flat parameter vector has the wrong length for the configuration.
    #[error("parameter vector has {found} entries, expected {expected}")]
    ParameterLength {
        /// Length the layout requires.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// Two inputs disagree in dimension (points, residuals, parameters).
    #[error("dimension mismatch: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was expected.
        expected: usize,
        /// What was given.
        found: usize,
    },
    /// A time-sampled trajectory does not have one sample per `dt` on `[0, τ]`.
    #[error("trajectory has {found} samples, the configuration needs {expected} (τ/dt + 1)")]
    TrajectoryLength {
        /// `Config::time_samples()`.
        expected: usize,
        /// Samples given.
        found: usize,
    },
    /// The constants themselves are unusable.
    #[error("invalid DMP configuration: {0}")]
    InvalidConfig(String),
    /// Constants differ from those something was made with.
    #[error("DMP constants differ from those of {what}")]
    ConfigMismatch {
        /// What the constants were compared with (a dataset, a checkpoint).
        what: String,
    },
    /// A least-squares system could not be solved (should not happen with the ridge).
    #[error("least-squares system is singular")]
    Singular,
}
