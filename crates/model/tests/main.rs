//! The integration tests of `cesmpc-model`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod bounds;
mod plant;
mod serial_chain;
mod two_link;
