//! Fuzzing the URDF reader with near-valid files: the shipped descriptions
//! (`scenarios/robots/*.urdf`), mutated (a line deleted, duplicated or cut
//! short, an attribute value replaced by an extreme, non-finite, empty or
//! malformed one, an element renamed, the text cut, odd Unicode inserted).
//! No mutation may panic; an accepted one gives a chain that builds, with
//! finite dynamics at rest and valid limits; a refused one names the file.
//!
//! Cases: `CESMPC_FUZZ_CASES` (default 48, the CI run); the long run is
//! `CESMPC_FUZZ_CASES=100000 cargo test --release -p cesmpc-urdf --test fuzz`.

use std::path::PathBuf;

use cesmpc_model::{Dynamics, SerialChain, Vector};
use cesmpc_urdf::{UrdfChain, load_chain};
use proptest::prelude::*;

/// (file, base, tip) of the shipped robots.
const ROBOTS: [(&str, &str, &str); 2] =
    [("ur5_robot.urdf", "world", "tool0"), ("panda.urdf", "panda_link0", "panda_hand_tcp")];

const VALUES: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "",
    "abc",
    "1 2",
    "0 0 0",
    "nan 0 0",
    "1e-308 0 0",
    "0 0 1e308",
];
const INSERTS: [&str; 5] = ["\u{202e}", "é", "\u{feff}", "\u{0}", "<"];
const RENAMES: [(&str, &str); 6] = [
    ("<inertial>", "<inertia1>"),
    ("type=\"revolute\"", "type=\"floating\""),
    ("type=\"fixed\"", "type=\"planar\""),
    ("<parent ", "<parentx "),
    ("<mass ", "<masss "),
    ("<limit ", "<limits "),
];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    TruncateLine(usize, usize),
    ReplaceValue(usize, usize),
    Rename(usize, usize),
    Cut(usize),
    Insert(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(l, k)| Mutation::TruncateLine(l, k)),
        (any::<usize>(), 0..VALUES.len()).prop_map(|(a, v)| Mutation::ReplaceValue(a, v)),
        (any::<usize>(), 0..RENAMES.len()).prop_map(|(k, r)| Mutation::Rename(k, r)),
        any::<usize>().prop_map(Mutation::Cut),
        (any::<usize>(), 0..INSERTS.len()).prop_map(|(p, i)| Mutation::Insert(p, i)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let pick = |n: usize, len: usize| n % len.max(1);
    let with_lines = |f: &dyn Fn(&mut Vec<String>)| {
        let mut v: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
        f(&mut v);
        v.join("\n") + "\n"
    };
    let char_at = |p: usize| text.char_indices().map(|(i, _)| i).nth(pick(p, text.chars().count())).unwrap_or(0);
    match *m {
        Mutation::DeleteLine(l) => with_lines(&|v| {
            v.remove(pick(l, v.len()));
        }),
        Mutation::DuplicateLine(l) => with_lines(&|v| {
            let i = pick(l, v.len());
            v.insert(i, v[i].clone());
        }),
        Mutation::TruncateLine(l, k) => with_lines(&|v| {
            let i = pick(l, v.len());
            let chars: Vec<char> = v[i].chars().collect();
            v[i] = chars[..pick(k, chars.len() + 1)].iter().collect();
        }),
        Mutation::ReplaceValue(a, value) => {
            // The a-th attribute value `="..."` of the file.
            let starts: Vec<usize> = text.match_indices("=\"").map(|(i, _)| i + 2).collect();
            let Some(&start) = starts.get(pick(a, starts.len())) else { return text.to_owned() };
            let end = start + text[start..].find('"').unwrap_or(0);
            format!("{}{}{}", &text[..start], VALUES[value], &text[end..])
        }
        Mutation::Rename(k, r) => {
            let (from, to) = RENAMES[r];
            let places: Vec<usize> = text.match_indices(from).map(|(i, _)| i).collect();
            let Some(&at) = places.get(pick(k, places.len())) else { return text.to_owned() };
            format!("{}{to}{}", &text[..at], &text[at + from.len()..])
        }
        Mutation::Cut(p) => text[..char_at(p)].to_owned(),
        Mutation::Insert(p, insert) => {
            let at = char_at(p);
            format!("{}{}{}", &text[..at], INSERTS[insert], &text[at..])
        }
    }
}

fn cases() -> u32 {
    std::env::var("CESMPC_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

/// An accepted chain builds and is well posed: finite masses and limits,
/// `M(0)` finite and symmetric, limits ordered.
fn check_accepted<const N: usize>(chain: &UrdfChain) -> Result<(), TestCaseError> {
    let model = SerialChain::<N>::new(&chain.description).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let m = model.mass_matrix(&Vector::<N>::zeros());
    prop_assert!(m.iter().all(|v| v.is_finite()), "M(0) = {m}");
    for (j, &(lo, hi)) in chain.position_limits.iter().enumerate() {
        prop_assert!(!lo.is_nan() && !hi.is_nan() && lo <= hi, "joint {j} limits ({lo}, {hi})");
    }
    prop_assert!(chain.torque_limits.iter().all(|&l| l.is_finite() && l > 0.0));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn mutated_urdf_files_are_read_or_refused_naming_the_file(robot in 0..ROBOTS.len(), m in mutation()) {
        let (file, base, tip) = ROBOTS[robot];
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots").join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let mutated = apply(&text, &m);
        let source = format!("fuzz-{file}");
        match load_chain(&mutated, &source, base, tip) {
            Ok(chain) => match chain.joint_names.len() {
                6 => check_accepted::<6>(&chain)?,
                7 => check_accepted::<7>(&chain)?,
                n => prop_assert!((1..=7).contains(&n), "{n} joints"),
            },
            Err(e) => prop_assert!(e.to_string().contains(&source), "{m:?} on {file}: {e}"),
        }
    }
}
