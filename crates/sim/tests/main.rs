//! The integration tests of `cesmpc-sim`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod engine;
mod faults;
