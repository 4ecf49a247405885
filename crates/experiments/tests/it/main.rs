//! The experiments crate's tests, one module per library module, through its public API
//! (one test binary: the crate is not compiled a second time as a unit-test harness).

mod bench;
mod pipeline;
mod real;
mod reproduce;
mod reproduce_floor;
mod reproduce_tables;
mod scenes;
mod ship;
mod ten_digits;
mod verifier;
