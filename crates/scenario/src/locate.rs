//! Where a field path (`controller.ctc.kp[0]`, `fault[1].std`,
//! `run.duration`) is written in a scenario's TOML text.

use toml::de::{DeTable, DeValue};

/// Line and column (from 1) of the deepest written part of `path`: the
/// value itself, or the key or table that holds the first part not written.
/// `None` for an empty path, text that does not parse, or a first part that
/// is not written. Public as [`crate::locate`] (the sweep reader uses it).
pub fn position(text: &str, path: &str) -> Option<(usize, usize)> {
    let document = DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut rest = path;
    let mut found: Option<std::ops::Range<usize>> = None;
    // The longest key of this table that `rest` starts with (controller
    // names may hold dots).
    while let Some((key, value)) = table
        .iter()
        .filter(|(k, _)| {
            let k = k.get_ref().as_ref();
            rest.starts_with(k) && matches!(rest.as_bytes().get(k.len()), None | Some(b'.' | b'['))
        })
        .max_by_key(|(k, _)| k.get_ref().len())
    {
        let key_len = key.get_ref().len();
        found = Some(key.span());
        let mut value = value;
        rest = &rest[key_len..];
        // Indices: `[i]` into arrays (of numbers or of tables).
        while let Some(after) = rest.strip_prefix('[') {
            let (index, tail) = after.split_once(']')?;
            let element = match (value.get_ref(), index.parse::<usize>()) {
                (DeValue::Array(items), Ok(i)) => items.get(i),
                _ => None,
            };
            let Some(element) = element else { break };
            found = Some(element.span());
            value = element;
            rest = tail;
        }
        match (rest.strip_prefix('.'), value.get_ref()) {
            (Some(tail), DeValue::Table(t)) => {
                table = t;
                rest = tail;
            }
            (None, _) if rest.is_empty() => {
                found = Some(value.span()).filter(|s| !s.is_empty()).or(found);
                break;
            }
            _ => break,
        }
    }
    let start = found?.start;
    let line = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    Some((line, text[line_start..start].chars().count() + 1))
}

#[cfg(test)]
mod tests {
    use super::position;

    const TEXT: &str = "name = \"x\"\n[run]\nduration = 5.0\n[controller.ctc]\nkp = [300, -3]\n[controller.a.b]\nkind = \"ctc\"\n[[fault]]\nkind = \"nan\"\n[[fault]]\nkind = \"noise-burst\"\nstd = 0.1\n";

    #[test]
    fn fields_are_found_at_their_values_or_their_nearest_written_parent() {
        assert_eq!(position(TEXT, "run.duration"), Some((3, 12)));
        assert_eq!(position(TEXT, "controller.ctc.kp[1]"), Some((5, 12)));
        assert_eq!(position(TEXT, "controller.ctc.kd"), Some((4, 13)), "not written: its table");
        assert_eq!(position(TEXT, "controller.a.b.kind"), Some((7, 8)), "a name with a dot");
        assert_eq!(position(TEXT, "fault[1].std"), Some((12, 7)));
        assert_eq!(position(TEXT, "fault[0].std"), Some((8, 1)), "not written: its [[fault]] header");
        assert_eq!(position(TEXT, "metrics.path_resolution"), None);
        assert_eq!(position("not toml [", "run"), None);
    }
}
