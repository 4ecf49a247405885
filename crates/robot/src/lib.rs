//! From a normalized AL-DMP to an executable robot trajectory — not built yet.
//!
//! Will own: time schedules (quintic, user, TS warp), sampling at a controller step
//! (eqs 39–41), writing-plane mapping, re-encoding as a time DMP, export.
#![deny(missing_docs)]
