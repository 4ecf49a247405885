//! The speed benchmarks `cargo xtask bench` runs beside criterion: training steps, inference
//! and DTW (`speed.rs`), with their optional peers, PyTorch and dtaidistance (`peer.rs`).

pub mod peer;
pub mod speed;
