//! Fuzzing the sweep reader with near-valid files: every shipped sweep,
//! mutated as the scenario fuzz test does (`crates/scenario/tests/mutate`).
//! No mutation may panic; every refusal names the file. Every point of an
//! accepted sweep is a validated scenario (the reader checks them all).
//!
//! `CESMPC_FUZZ_CASES=100000 cargo test --release -p cesmpc-sweep --test fuzz`
//! is the long run (docs/robustness.md); CI runs 48 cases.

use cesmpc_sweep::Sweep;
use proptest::prelude::*;

#[path = "../../scenario/tests/mutate/mod.rs"]
mod mutate;
use mutate::{apply, cases, mutation};

/// The shipped sweep files (path, text), read from the checkout.
fn shipped() -> Vec<(std::path::PathBuf, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/sweeps");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    files.sort();
    files
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// A mutated shipped sweep is read (every point validated) or refused
    /// with a message that names the file; it never panics.
    #[test]
    fn mutated_sweeps_are_read_or_refused_naming_the_file(file in any::<usize>(), m in mutation()) {
        let files = shipped();
        let (path, text) = &files[file % files.len()];
        let mutated = apply(text, &m);
        if let Err(e) = Sweep::from_toml(&mutated, path) {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let message = e.to_string();
            prop_assert!(message.contains(&name), "{m:?} on {name}: {message}");
        }
    }
}
