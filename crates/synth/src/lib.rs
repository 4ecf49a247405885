//! Synthetic handwritten-digit datasets (s-MNIST and its variants) — not built yet.
//!
//! Will own: digit paths for all ten digits from lines and elliptic arcs, rendering
//! (binary, grayscale, stroke width), temporal schedules including the TS warp,
//! backgrounds, and the dataset folder format. Will not own DMP math (that is `dmp`).
#![deny(missing_docs)]
