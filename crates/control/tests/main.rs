//! The integration tests of `cesmpc-control`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod approach;
mod controller;
mod estimator;
mod guard;
mod kalman;
mod reference;
mod report;
mod window;
