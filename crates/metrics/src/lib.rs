//! Path error metrics: exact dynamic time warping (DTW) and summary statistics.
//!
//! This crate owns the evaluation metric of docs/nets.md, "Evaluation": the DTW distance between
//! a predicted and a ground-truth path, with Euclidean point cost, reported as
//! [`Dtw::px`] (accumulated cost / (n + m), the figure of the paper's tables) and
//! [`Dtw::mean_aligned_px`] (mean distance over the aligned pairs), and the mean
//! nearest-point distance between point sets ([`mean_nearest`]: a path's precision against
//! ink, the ink's coverage by the path). It knows nothing of
//! DMPs, images or networks: points are plain `&[f64]` slices, `dim` coordinates each.
//!
//! ```
//! use metrics::{Points, dtw};
//!
//! let a = [0.0, 0.0, 1.0, 0.0, 2.0, 0.0];
//! let b = [0.0, 1.0, 1.0, 1.0, 2.0, 1.0];
//! let r = dtw(Points::new(&a, 2)?, Points::new(&b, 2)?, &Default::default())?;
//! assert_eq!(r.cost, 3.0);            // three aligned pairs, each 1 apart
//! assert_eq!(r.px(), 0.5);            // 3 / (3 + 3)
//! assert_eq!(r.mean_aligned_px(), 1.0);
//! # Ok::<(), metrics::Error>(())
//! ```
#![deny(missing_docs)]

mod barycentre;
mod dtw;
mod nearest;
mod stats;
mod wavefront;

pub use barycentre::barycentre;
pub use dtw::{Dtw, DtwOptions, Points, dtw};
pub use nearest::mean_nearest;
pub use stats::{DtwSummary, Summary, evaluate_pairs, summarize, summarize_dtw};

/// What can go wrong when measuring.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A sequence has no points.
    #[error("sequence {which} is empty")]
    Empty {
        /// "a" or "b" (or "values" for statistics).
        which: &'static str,
    },
    /// The flat coordinate slice is not a whole number of points.
    #[error("{len} coordinates do not make whole points of dimension {dim}")]
    Ragged {
        /// Slice length.
        len: usize,
        /// Point dimension.
        dim: usize,
    },
    /// The two sequences have points of different dimension.
    #[error("point dimensions differ: {a} vs {b}")]
    DimensionMismatch {
        /// Dimension of a.
        a: usize,
        /// Dimension of b.
        b: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("coordinate {index} of sequence {which} is not finite ({value})")]
    NonFinite {
        /// "a" or "b" (or "values").
        which: &'static str,
        /// Index into the flat slice.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A Sakoe–Chiba band so narrow that no warping path fits.
    #[error("no warping path fits in a band of radius {radius}")]
    BandTooNarrow {
        /// The radius given.
        radius: usize,
    },
}
