//! The integration tests of `xtask`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod cli;
mod kill_resume;
mod replay_browser;
mod reproduction;
mod system_library;
mod tidy;
mod tutorial;
