//! The integration tests of `cesmpc-scenario`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod deployable;
mod error_chain;
mod fuzz;
mod mutate;
mod plan;
mod recipe;
mod scenarios;
mod start_anywhere;

/// An error as a user reads it: its message and its causes'.
trait Message {
    fn message(&self) -> String;
}

impl<E: std::error::Error + 'static> Message for E {
    fn message(&self) -> String {
        cesmpc_scenario::ErrorChain(self).to_string()
    }
}
