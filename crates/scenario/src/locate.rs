//! Where a field path (`controller.ctc.kp[0]`, `fault[1].std`,
//! `run.duration`) is written in a scenario's TOML text.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::field::{FieldPath, Segment};

/// Line and column (from 1) of the deepest written part of `path`: the
/// value itself, or the key or table that holds the first part not written.
/// `None` for an empty path, text that does not parse, or a first part that
/// is not written. Public as [`crate::locate`] (the sweep reader uses it).
pub fn position(text: &str, path: &FieldPath) -> Option<(usize, usize)> {
    let document = DeTable::parse(text).ok()?;
    let mut found: Option<std::ops::Range<usize>> = None;
    // The value reached so far; `None` for the document itself.
    let mut reached: Option<&Spanned<DeValue>> = None;
    let mut written = 0;
    for segment in path.segments() {
        let next = match (segment, reached.map(Spanned::get_ref)) {
            (Segment::Key(key), None) => entry(document.get_ref(), key),
            (Segment::Key(key), Some(DeValue::Table(table))) => entry(table, key),
            (Segment::Index(i), Some(DeValue::Array(items))) => items.get(*i).map(|item| (item.span(), item)),
            _ => None,
        };
        let Some((span, value)) = next else { break };
        found = Some(span);
        reached = Some(value);
        written += 1;
    }
    if written == path.segments().len() {
        found = reached.map(Spanned::span).filter(|s| !s.is_empty()).or(found);
    }
    let start = found?.start;
    let line = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    Some((line, text[line_start..start].chars().count() + 1))
}

/// The span of key `key` of `table` and its value.
fn entry<'a, 't>(table: &'a DeTable<'t>, key: &str) -> Option<(std::ops::Range<usize>, &'a Spanned<DeValue<'t>>)> {
    table.iter().find(|(k, _)| k.get_ref().as_ref() == key).map(|(k, v)| (k.span(), v))
}

#[cfg(test)]
mod tests {
    use super::position;
    use crate::FieldPath;

    fn at(text: &str, path: &str) -> Option<(usize, usize)> {
        position(text, &FieldPath::parse(path))
    }

    const TEXT: &str = "name = \"x\"\n[run]\nduration = 5.0\n[controller.ctc]\nkp = [300, -3]\n[controller.\"a.b\"]\nkind = \"ctc\"\n[[fault]]\nkind = \"nan\"\n[[fault]]\nkind = \"noise-burst\"\nstd = 0.1\n";

    #[test]
    fn fields_are_found_at_their_values_or_their_nearest_written_parent() {
        assert_eq!(at(TEXT, "run.duration"), Some((3, 12)));
        assert_eq!(at(TEXT, "controller.ctc.kp[1]"), Some((5, 12)));
        assert_eq!(at(TEXT, "controller.ctc.kd"), Some((4, 13)), "not written: its table");
        let dotted = FieldPath::parse("controller").key("a.b").key("kind");
        assert_eq!(position(TEXT, &dotted), Some((7, 8)), "a name with a dot: one key");
        assert_eq!(at(TEXT, "controller.a.b.kind"), Some((4, 2)), "keys a and b are not written: `controller`");
        assert_eq!(at(TEXT, "fault[1].std"), Some((12, 7)));
        assert_eq!(at(TEXT, "fault[0].std"), Some((8, 1)), "not written: its [[fault]] header");
        assert_eq!(at(TEXT, "metrics.path_resolution"), None);
        assert_eq!(at("not toml [", "run"), None);
    }
}
