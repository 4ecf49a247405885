//! Image-to-motion networks (IMEDNet, CIMEDNet, VIMEDNet) — not built yet.
//!
//! Will own: the candle models, output standardization, the losses as tensors, the
//! training loop and checkpoints. Will not own DMP math (that is `dmp`) or metrics.
#![deny(missing_docs)]
