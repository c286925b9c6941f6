//! The integration tests of `cesmpc-scenario`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod deployable;
mod fuzz;
mod mutate;
mod plan;
mod recipe;
mod scenarios;
mod start_anywhere;
