//! The integration tests of `cesmpc-lmi`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod certificate;
mod fixture;
mod paper;
mod stability;
mod synthesis;
mod vmax;
mod within_limits;
