//! The integration tests of `cesmpc-mpc`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod budget;
mod common;
mod condense;
mod controller;
mod dual_mode;
mod estimator;
mod state_limits;
mod structured;
