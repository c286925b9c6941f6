//! The integration tests of `cesmpc-sweep`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod fuzz;
// The scenario fuzzer's mutations, shared.
#[path = "../../scenario/tests/mutate/mod.rs"]
mod mutate;
mod sweep;

/// An error as a user reads it: its message and its causes'.
trait Message {
    fn message(&self) -> String;
}

impl<E: std::error::Error + 'static> Message for E {
    fn message(&self) -> String {
        cesmpc_scenario::ErrorChain(self).to_string()
    }
}
