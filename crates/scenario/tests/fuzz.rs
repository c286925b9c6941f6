//! Fuzzing the scenario reader and validator with near-valid files: every
//! shipped scenario, mutated (a line deleted, duplicated or truncated, a key
//! renamed, a value retyped or made extreme or non-finite, the text cut at a
//! random place, odd Unicode inserted). No mutation may panic or hang; every
//! refusal names the file and, for a key, its line and column.
//!
//! The case count is `CESMPC_FUZZ_CASES` (default 48, the CI run). The
//! documented long run (docs/robustness.md):
//!
//! ```sh
//! CESMPC_FUZZ_CASES=100000 cargo test --release -p cesmpc-scenario --test fuzz
//! ```
//!
//! Accepted mutations are built too (inverse kinematics, terminal-set SDP,
//! controllers), which is what makes a case cost up to 0.1 s.

use crate::Message;
use cesmpc_scenario::{Scenario, ScenarioError, SyntaxError};
use proptest::prelude::*;

use crate::mutate;
use mutate::{apply, cases, mutation, shipped};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// A mutated shipped scenario parses, validates and builds, or is
    /// refused with a message that names the file and locates the key; it
    /// never panics.
    #[test]
    fn mutated_scenarios_are_built_or_refused_naming_the_file(file in any::<usize>(), m in mutation()) {
        let files = shipped("scenarios");
        let (path, text) = &files[file % files.len()];
        let name = path.file_name().unwrap().to_string_lossy();
        let mutated = apply(text, &m);
        let source = format!("fuzz-{name}");
        match Scenario::from_toml(&mutated, &source).and_then(|s| s.build().map(|_| ())) {
            Ok(()) => {}
            Err(e) => {
                prop_assert!(e.message().contains(&source), "{m:?} on {name}: {e}");
                // The place: line and column of the key (or of its table).
                let located = match &e {
                    ScenarioError::Parse { location, cause, .. } => {
                        location.is_some() || matches!(cause, SyntaxError::Toml(e) if e.span().is_some())
                    }
                    ScenarioError::Invalid { location, .. } => location.is_some(),
                    ScenarioError::Build { context, location, .. } => context.is_empty() || location.is_some(),
                    _ => true,
                };
                prop_assert!(located, "{m:?} on {name}: not located: {e}");
            }
        }
    }
}
