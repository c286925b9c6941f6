//! Fuzzing the scenario reader and validator with near-valid files: every
//! shipped scenario, mutated (a line deleted, duplicated or truncated, a key
//! renamed, a value retyped or made extreme or non-finite, the text cut at a
//! random place, odd Unicode inserted). No mutation may panic or hang; every
//! refusal names the file.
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

use cesmpc_scenario::Scenario;
use proptest::prelude::*;

/// The shipped scenario files, read from the checkout.
fn shipped() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    files.sort();
    files
}

/// Replacement values: extreme, non-finite, wrongly typed.
const VALUES: [&str; 16] = [
    "nan",
    "inf",
    "-inf",
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "9007199254740993",
    "\"text\"",
    "[]",
    "[1.0, 2.0, 3.0]",
    "true",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "\"..\"",
];

/// Odd Unicode and control characters.
const INSERTS: [&str; 6] = ["\u{202e}", "é", "\u{feff}", "\u{0}", "\t\t", "🦀"];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    TruncateLine(usize, usize),
    RenameKey(usize),
    ReplaceValue(usize, usize),
    Cut(usize),
    Insert(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(l, k)| Mutation::TruncateLine(l, k)),
        any::<usize>().prop_map(Mutation::RenameKey),
        (any::<usize>(), 0..VALUES.len()).prop_map(|(l, v)| Mutation::ReplaceValue(l, v)),
        any::<usize>().prop_map(Mutation::Cut),
        (any::<usize>(), 0..INSERTS.len()).prop_map(|(p, i)| Mutation::Insert(p, i)),
    ]
}

/// Lines that hold a `key = value` (not comments).
fn value_lines(lines: &[&str]) -> Vec<usize> {
    (0..lines.len()).filter(|&i| !lines[i].trim_start().starts_with('#') && lines[i].contains(" = ")).collect()
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let keyed = value_lines(&lines);
    let pick = |n: usize, len: usize| n % len.max(1);
    let rebuild = |lines: Vec<String>| lines.join("\n") + "\n";
    let owned = || lines.iter().map(|l| (*l).to_owned()).collect::<Vec<_>>();
    match *m {
        Mutation::DeleteLine(l) => {
            let mut v = owned();
            v.remove(pick(l, v.len()));
            rebuild(v)
        }
        Mutation::DuplicateLine(l) => {
            let mut v = owned();
            let i = pick(l, v.len());
            v.insert(i, v[i].clone());
            rebuild(v)
        }
        Mutation::TruncateLine(l, k) => {
            let mut v = owned();
            let i = pick(l, v.len());
            let chars: Vec<char> = v[i].chars().collect();
            v[i] = chars[..pick(k, chars.len() + 1)].iter().collect();
            rebuild(v)
        }
        Mutation::RenameKey(l) => {
            let mut v = owned();
            let i = keyed[pick(l, keyed.len())];
            v[i] = v[i].replacen(" = ", "x = ", 1);
            rebuild(v)
        }
        Mutation::ReplaceValue(l, value) => {
            let mut v = owned();
            let i = keyed[pick(l, keyed.len())];
            let key = v[i].split(" = ").next().unwrap().to_owned();
            v[i] = format!("{key} = {}", VALUES[value]);
            rebuild(v)
        }
        Mutation::Cut(p) => {
            let cut = text.char_indices().map(|(i, _)| i).nth(pick(p, text.chars().count())).unwrap_or(0);
            text[..cut].to_owned()
        }
        Mutation::Insert(p, insert) => {
            let at = text.char_indices().map(|(i, _)| i).nth(pick(p, text.chars().count())).unwrap_or(0);
            format!("{}{}{}", &text[..at], INSERTS[insert], &text[at..])
        }
    }
}

fn cases() -> u32 {
    std::env::var("CESMPC_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// A mutated shipped scenario parses, validates and builds, or is
    /// refused with a message that names the file; it never panics.
    #[test]
    fn mutated_scenarios_are_built_or_refused_naming_the_file(file in any::<usize>(), m in mutation()) {
        let files = shipped();
        let (name, text) = &files[file % files.len()];
        let mutated = apply(text, &m);
        let source = format!("fuzz-{name}");
        match Scenario::from_toml(&mutated, &source).and_then(|s| s.build().map(|_| ())) {
            Ok(()) => {}
            Err(e) => prop_assert!(e.to_string().contains(&source), "{m:?} on {name}: {e}"),
        }
    }
}
