//! Integration tests of the `dmp` crate: one binary, one module per concern.

mod aldmp;
mod analytic;
mod errors;
mod independent;
mod props;
mod sensitivity;
mod time_dmp;
mod util;
