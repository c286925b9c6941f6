//! The integration tests of `cesmpc-contour`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod contour;
mod paths;
mod spline;
