//! Near-valid mutations of TOML files for the fuzz tests of the scenario and
//! sweep readers (shared by both crates' tests).
#![allow(dead_code, reason = "each test binary uses a subset")]

use std::path::PathBuf;

use proptest::prelude::*;

/// The TOML files of `folder` (relative to the checkout), as (path, text),
/// sorted by name.
pub fn shipped(folder: &str) -> Vec<(PathBuf, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(folder);
    let mut files: Vec<(PathBuf, String)> = std::fs::read_dir(&dir)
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

/// One mutation of a file, with the random choices it needs.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Delete a line.
    DeleteLine(usize),
    /// Duplicate a line.
    DuplicateLine(usize),
    /// Cut a line short.
    TruncateLine(usize, usize),
    /// Rename a key.
    RenameKey(usize),
    /// Replace a value.
    ReplaceValue(usize, usize),
    /// Cut the text.
    Cut(usize),
    /// Insert odd characters.
    Insert(usize, usize),
}

pub fn mutation() -> impl Strategy<Value = Mutation> {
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

pub fn apply(text: &str, m: &Mutation) -> String {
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

/// Cases per fuzz test: `CESMPC_FUZZ_CASES`, default 48.
pub fn cases() -> u32 {
    std::env::var("CESMPC_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}
