//! The integration tests of `cesmpc-sweep`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod fuzz;
// The scenario fuzzer's mutations, shared.
#[path = "../../scenario/tests/mutate/mod.rs"]
mod mutate;
mod sweep;
