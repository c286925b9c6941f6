//! Where in a scenario that does not parse the key at fault is.
//!
//! The TOML parser places most errors itself (line, column and the line
//! quoted). A `[controller.<name>]` table is read whole before its kind is
//! known, so the parser can only place an error in one at the first
//! controller table, and a table given as data (a sweep's point) has no
//! text at all. For those the key at fault is found by what it does: the
//! first key, in file order, whose removal makes the scenario deserialize
//! (an unknown key, or a wrongly typed optional one), else the deepest
//! table whose removal does (a missing or wrongly typed required key); no
//! message is read back.

use serde::Deserialize;

use crate::field::FieldPath;
use crate::spec::ScenarioSpec;

/// Whether `table` deserializes as a scenario.
fn parses(table: &toml::Table) -> bool {
    ScenarioSpec::deserialize(toml::Value::Table(table.clone())).is_ok()
}

/// `table` without the value at `path` (a path of keys).
fn without(table: &toml::Table, path: &[&str]) -> toml::Table {
    let mut out = table.clone();
    let mut t = &mut out;
    for key in &path[..path.len() - 1] {
        match t.get_mut(*key) {
            Some(toml::Value::Table(next)) => t = next,
            _ => return out,
        }
    }
    t.remove(path[path.len() - 1]);
    out
}

/// The key paths of `table` under `prefix`, in file order, a table before
/// its keys.
fn key_paths<'a>(table: &'a toml::Table, prefix: &[&'a str], out: &mut Vec<(Vec<&'a str>, bool)>) {
    for (key, value) in table {
        let mut path = prefix.to_vec();
        path.push(key.as_str());
        let is_table = value.is_table();
        out.push((path.clone(), is_table));
        if let toml::Value::Table(inner) = value {
            key_paths(inner, &path, out);
        }
    }
}

/// The key at fault in `table`, a scenario that does not deserialize,
/// searched under `within` (a top-level key, or all keys when `None`): the
/// first key that is not a table whose removal makes it deserialize, else
/// the deepest such table. `None` when no single removal does.
pub(crate) fn culprit(table: &toml::Table, within: Option<&str>) -> Option<FieldPath> {
    let mut paths = Vec::new();
    match within {
        Some(key) => {
            if let Some(toml::Value::Table(inner)) = table.get(key) {
                key_paths(inner, &[key], &mut paths);
            }
        }
        None => key_paths(table, &[], &mut paths),
    }
    let fixing: Vec<&(Vec<&str>, bool)> = paths.iter().filter(|(path, _)| parses(&without(table, path))).collect();
    let leaf = fixing.iter().copied().find(|(_, is_table)| !is_table);
    // The first of the deepest: `max_by_key` keeps the last of equals.
    let deepest_table =
        || fixing.iter().copied().filter(|(_, is_table)| *is_table).rev().max_by_key(|(path, _)| path.len());
    let (path, _) = leaf.or_else(deepest_table)?;
    Some(path.iter().fold(FieldPath::root(), |p, key| p.key(key)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped `paper-circle`: its last table is a CES-MPC's.
    const BASE: &str = include_str!("../../../scenarios/paper-circle.toml");

    fn culprit_of(extra_in_last: &str) -> Option<String> {
        let text = format!("{BASE}\n{extra_in_last}\n");
        let table: toml::Table = toml::from_str(&text).expect("TOML");
        assert!(!parses(&table), "the probe must not parse");
        culprit(&table, None).map(|p| p.to_string())
    }

    /// An unknown key and a wrongly typed optional key are found, a table
    /// that does not parse as a whole is the table; a required key of a
    /// required table has no culprit.
    #[test]
    fn the_key_at_fault_is_found_by_its_removal() {
        assert!(parses(&toml::from_str(BASE).expect("TOML")), "the base parses");
        assert_eq!(culprit_of("horizn = 3").as_deref(), Some("controller.ces-mpc-r1e-8.horizn"));
        assert_eq!(culprit_of("horizon = 2.5").as_deref(), Some("controller.ces-mpc-r1e-8.horizon"));
        assert_eq!(culprit_of("[controller.more]\nkind = \"ctc\"\nkp = 1").as_deref(), Some("controller.more"));
        let table: toml::Table = toml::from_str(&BASE.replace("duration = 5.5", "duration = \"x\"")).expect("TOML");
        assert_eq!(culprit(&table, None), None, "a required key of a required table: no removal parses");
        let table: toml::Table = toml::from_str(&format!("{BASE}horizn = 3\n")).expect("TOML");
        assert_eq!(culprit(&table, Some("run")), None, "not under `run`");
    }
}
