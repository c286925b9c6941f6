//! Field paths as data: the keys and indices that lead to a value of a
//! scenario file.

/// One step of a [`FieldPath`]: a key of a table or an index into an array.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Segment {
    /// A key, as written in the file (one key even if it holds dots, as a
    /// controller named `"v1.2"` does).
    Key(String),
    /// An index into an array (of numbers, or of tables such as `[[fault]]`), from 0.
    Index(usize),
}

/// Where a value is in a scenario file, as the keys and indices that lead
/// to it, e.g. `controller`, `ces-mpc`, `q1`, `[1]`. Displayed as the
/// messages write it: keys joined by dots, indices in brackets
/// (`controller.ces-mpc.q1[1]`); the segments stay unambiguous where the
/// text is not (a controller name with a dot).
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct FieldPath(Vec<Segment>);

impl FieldPath {
    /// The path of the file as a whole (no segment).
    pub fn root() -> Self {
        Self::default()
    }

    /// A path from dotted text whose keys hold no dot: `run.duration`,
    /// `fault[1].std`, `torque_limit[0]`. A bracket that does not hold an
    /// index stays part of its key.
    pub fn parse(dotted: &str) -> Self {
        Self::root().join(dotted)
    }

    /// The keys and indices, outermost first.
    pub fn segments(&self) -> &[Segment] {
        &self.0
    }

    /// Whether the path has no segment (the file as a whole).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The path of key `key` under this one.
    pub fn key(&self, key: &str) -> Self {
        self.with(Segment::Key(key.to_owned()))
    }

    /// The path of element `index` of the array at this path.
    pub fn index(&self, index: usize) -> Self {
        self.with(Segment::Index(index))
    }

    /// `relative`, dotted text as [`FieldPath::parse`] reads it (a
    /// component's parameter name such as `friction.smoothing_velocity` or
    /// `torque_limit[1]`), under this path.
    pub fn join(&self, relative: &str) -> Self {
        let mut path = self.clone();
        for part in relative.split('.').filter(|p| !p.is_empty()) {
            path.0.extend(part_segments(part).unwrap_or_else(|| vec![Segment::Key(part.to_owned())]));
        }
        path
    }

    /// Whether `prefix`'s segments begin this path.
    pub fn starts_with(&self, prefix: &FieldPath) -> bool {
        self.0.starts_with(&prefix.0)
    }

    fn with(&self, segment: Segment) -> Self {
        let mut path = self.clone();
        path.0.push(segment);
        path
    }
}

/// `key[i][j]` as its key and indices; `None` when a bracket holds no index.
fn part_segments(part: &str) -> Option<Vec<Segment>> {
    let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
    let mut segments = if key.is_empty() { Vec::new() } else { vec![Segment::Key(key.to_owned())] };
    while !rest.is_empty() {
        let (index, tail) = rest.strip_prefix('[')?.split_once(']')?;
        segments.push(Segment::Index(index.parse().ok()?));
        rest = tail;
    }
    Some(segments)
}

impl From<&str> for FieldPath {
    /// [`FieldPath::parse`].
    fn from(dotted: &str) -> Self {
        Self::parse(dotted)
    }
}

impl From<&FieldPath> for FieldPath {
    fn from(path: &FieldPath) -> Self {
        path.clone()
    }
}

impl std::fmt::Display for FieldPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, segment) in self.0.iter().enumerate() {
            match segment {
                Segment::Key(key) if i == 0 => f.write_str(key)?,
                Segment::Key(key) => write!(f, ".{key}")?,
                Segment::Index(index) => write!(f, "[{index}]")?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::{FieldPath, Segment};

    fn key(k: &str) -> Segment {
        Segment::Key(k.to_owned())
    }

    #[test]
    fn dotted_text_parses_into_keys_and_indices_and_displays_back() {
        for text in ["run.duration", "controller.ctc.kp[1]", "fault[0].std", "x[1][2]", "plant", ""] {
            assert_eq!(FieldPath::parse(text).to_string(), text);
        }
        assert_eq!(FieldPath::parse("fault[1].std").segments(), [key("fault"), Segment::Index(1), key("std")],);
        assert_eq!(FieldPath::parse("a[x].b").segments(), [key("a[x]"), key("b")], "not an index: part of the key");
    }

    #[test]
    fn a_name_with_a_dot_stays_one_key() {
        let path = FieldPath::parse("controller").key("v1.2").join("torque_limit[0]");
        assert_eq!(path.segments(), [key("controller"), key("v1.2"), key("torque_limit"), Segment::Index(0)]);
        assert_eq!(path.to_string(), "controller.v1.2.torque_limit[0]");
        assert!(path.starts_with(&FieldPath::parse("controller").key("v1.2")));
        assert!(!path.starts_with(&FieldPath::parse("controller.v1")));
    }
}
