//! Fuzzing the sweep reader with near-valid files: every shipped sweep,
//! mutated as the scenario fuzz test does (`crates/scenario/tests/mutate`).
//! No mutation may panic; every refusal names the file. Every point of an
//! accepted sweep is a validated scenario (the reader checks them all).
//!
//! `CESMPC_FUZZ_CASES=100000 cargo test --release -p cesmpc-sweep --test fuzz`
//! is the long run (docs/robustness.md); CI runs 48 cases.

use cesmpc_sweep::Sweep;
use proptest::prelude::*;

use crate::mutate;
use mutate::{apply, cases, mutation, shipped};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// A mutated shipped sweep is read (every point validated) or refused
    /// with a message that names the file; it never panics.
    #[test]
    fn mutated_sweeps_are_read_or_refused_naming_the_file(file in any::<usize>(), m in mutation()) {
        let files = shipped("scenarios/sweeps");
        let (path, text) = &files[file % files.len()];
        let mutated = apply(text, &m);
        if let Err(e) = Sweep::from_toml(&mutated, path) {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let message = cesmpc_scenario::ErrorChain(&e).to_string();
            prop_assert!(message.contains(&name), "{m:?} on {name}: {message}");
            // The place, where there is one: an axis, a key of the sweep, or
            // the parser's line and column. Only a missing part has none.
            let missing = message.contains("give exactly one of `base`") || message.contains("at least one [[axis]]");
            prop_assert!(missing || message.contains(" line ") || message.contains("(line "), "{m:?} on {name}: not located: {message}");
        }
    }
}
