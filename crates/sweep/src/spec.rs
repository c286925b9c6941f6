//! The sweep file and its points.

use std::path::{Path, PathBuf};

use cesmpc_scenario::{FieldPath, Location, Scenario, ScenarioError};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Deserialize;

use crate::{PointError, SweepError, SweepFileError};

/// A sweep file (TOML), strictly parsed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    #[serde(default)]
    description: String,
    /// Base scenario file, relative to the sweep file.
    base: Option<String>,
    /// Inline base scenario.
    scenario: Option<toml::Table>,
    /// Controllers to run (default: all of the base scenario).
    controllers: Option<Vec<String>>,
    #[serde(default)]
    axis: Vec<AxisFile>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    field: String,
    values: Option<Vec<toml::Value>>,
    linear: Option<RangeFile>,
    log: Option<RangeFile>,
    random: Option<RandomFile>,
    zip: Option<String>,
    #[serde(default)]
    integer: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    from: f64,
    to: f64,
    count: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RandomFile {
    from: f64,
    to: f64,
    count: usize,
    seed: u64,
    #[serde(default)]
    log: bool,
}

/// One swept field and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted path of a numeric scenario field, e.g. `controller.ces-mpc.lambda`.
    pub field: String,
    /// The values, as TOML numbers.
    pub values: Vec<toml::Value>,
    /// Zip group: axes of one group advance together.
    pub zip: Option<String>,
}

/// One point of the sweep: an index (stable across runs, shards and resumes)
/// and one value per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Position in the full grid, 0-based.
    pub index: usize,
    /// One value per axis, in axis order.
    pub values: Vec<toml::Value>,
}

/// A parsed and validated sweep: every point's scenario parses and validates.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Sweep name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// Where it came from.
    pub source: PathBuf,
    /// The base scenario.
    pub base: toml::Table,
    /// Controllers to run (all of the base scenario when `None`).
    pub controllers: Option<Vec<String>>,
    /// The axes.
    pub axes: Vec<Axis>,
    /// Every point, in index order.
    pub points: Vec<Point>,
    /// Number of joints of the base scenario's arm (the same at every
    /// point: axes are numeric).
    pub joints: usize,
    /// The first point's scenario, whose files (a URDF chain) every point
    /// reuses: a sweep reads them once.
    first: Option<Box<Scenario>>,
}

fn number(v: f64, integer: bool) -> toml::Value {
    if integer { toml::Value::Integer(v.round() as i64) } else { toml::Value::Float(v) }
}

/// Text of an axis value (numbers as Rust prints them, shortest round trip).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        other => format!("{other:?}"),
    }
}

/// Numeric value of a TOML number.
pub fn as_f64(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

impl AxisFile {
    fn values(&self, file: &str) -> Result<Vec<toml::Value>, SweepError> {
        let bad = |reason: String| SweepError::Axis {
            file: file.to_owned(),
            location: None,
            field: self.field.clone(),
            reason,
        };
        let given = [self.values.is_some(), self.linear.is_some(), self.log.is_some(), self.random.is_some()];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(bad("give exactly one of `values`, `linear`, `log`, `random`".into()));
        }
        let range = |r: &RangeFile, log: bool| -> Result<Vec<toml::Value>, SweepError> {
            if r.count == 0 || !r.from.is_finite() || !r.to.is_finite() || (log && (r.from <= 0.0 || r.to <= 0.0)) {
                return Err(bad(format!("bad range from {} to {} count {}", r.from, r.to, r.count)));
            }
            Ok((0..r.count)
                .map(|i| {
                    let u = if r.count == 1 { 0.0 } else { i as f64 / (r.count - 1) as f64 };
                    let v = if log {
                        (r.from.ln() + u * (r.to.ln() - r.from.ln())).exp()
                    } else {
                        r.from + u * (r.to - r.from)
                    };
                    number(v, self.integer)
                })
                .collect())
        };
        let values = match (&self.values, &self.linear, &self.log, &self.random) {
            (Some(v), _, _, _) => v.clone(),
            (_, Some(r), _, _) => range(r, false)?,
            (_, _, Some(r), _) => range(r, true)?,
            (_, _, _, Some(r)) => {
                if r.count == 0 || !r.from.is_finite() || !r.to.is_finite() || r.to < r.from || (r.log && r.from <= 0.0)
                {
                    return Err(bad(format!("bad random range from {} to {} count {}", r.from, r.to, r.count)));
                }
                let mut rng = StdRng::seed_from_u64(r.seed);
                (0..r.count)
                    .map(|_| {
                        let u: f64 = rng.random();
                        let v = if r.log {
                            (r.from.ln() + u * (r.to.ln() - r.from.ln())).exp()
                        } else {
                            r.from + u * (r.to - r.from)
                        };
                        number(v, self.integer)
                    })
                    .collect()
            }
            _ => unreachable!("exactly one is given"),
        };
        if values.is_empty() {
            return Err(bad("the axis has no values".into()));
        }
        if let Some(v) = values.iter().find(|v| as_f64(v).is_none_or(|x| !x.is_finite())) {
            return Err(bad(format!("value {} is not a finite number", value_text(v))));
        }
        Ok(values)
    }
}

/// Why an axis's dotted field cannot be set in the base scenario's table.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FieldError {
    /// A part of the path before the leaf holds a value, not a table.
    #[error("`{0}` is not a table")]
    NotATable(String),
    /// A table on the way is not in the base scenario.
    #[error("`{0}` is not in the base scenario")]
    Missing(String),
    /// The field exists and holds neither a number nor an array.
    #[error("`{0}` is not a numeric field")]
    NotNumeric(String),
}

/// Sets the dotted `field` of `table` to `value`. Every table on the way
/// must exist in the base scenario; the leaf may be new (a field left at its
/// default), and the scenario's strict parsing rejects an unknown one.
///
/// # Errors
/// [`FieldError`] naming the part of the path at fault.
pub fn set_field(table: &mut toml::Table, field: &str, value: toml::Value) -> Result<(), FieldError> {
    let parts: Vec<&str> = field.split('.').collect();
    let (leaf, path) = parts.split_last().expect("a split yields at least one part");
    let mut t = table;
    for (i, p) in path.iter().enumerate() {
        t = match t.get_mut(*p) {
            Some(toml::Value::Table(next)) => next,
            Some(_) => return Err(FieldError::NotATable(parts[..=i].join("."))),
            None => return Err(FieldError::Missing(parts[..=i].join("."))),
        };
    }
    if let Some(existing) = t.get(*leaf)
        && as_f64(existing).is_none()
        && !matches!(existing, toml::Value::Array(_))
    {
        return Err(FieldError::NotNumeric(field.to_owned()));
    }
    t.insert((*leaf).to_owned(), value);
    Ok(())
}

impl Sweep {
    /// Reads, parses and validates a sweep file: the axes, the points, and
    /// every point's scenario (parse and validation, not the build).
    ///
    /// # Errors
    /// [`SweepError`] naming the file, the axis and the value at fault.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|cause| SweepError::Io { file: file.clone(), cause })?;
        Self::from_toml(&text, path)
    }

    /// As [`Sweep::load`] for text whose base path is relative to `path`.
    ///
    /// # Errors
    /// As [`Sweep::load`].
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, SweepError> {
        Self::parse(text, path).map_err(|e| located(e, text))
    }

    fn parse(text: &str, path: &Path) -> Result<Self, SweepError> {
        let file = path.display().to_string();
        let refused = |cause: SweepFileError| SweepError::Parse { file: file.clone(), location: None, cause };
        let spec: SweepFile = toml::from_str(text).map_err(|e| refused(e.into()))?;
        let base = match (&spec.base, &spec.scenario) {
            (Some(b), None) => {
                let base_path = path.parent().unwrap_or(Path::new(".")).join(b);
                let path_text = || base_path.display().to_string();
                let text = std::fs::read_to_string(&base_path)
                    .map_err(|cause| refused(SweepFileError::BaseUnreadable { path: path_text(), cause }))?;
                let mut table = toml::from_str::<toml::Table>(&text)
                    .map_err(|e| refused(SweepFileError::BaseSyntax { path: path_text(), cause: Box::new(e) }))?;
                // A URDF file is found next to the base scenario.
                let arm = table.get_mut("arm").and_then(|a| a.as_table_mut());
                if let Some(toml::Value::String(urdf)) = arm.and_then(|a| a.get_mut("file"))
                    && Path::new(urdf.as_str()).is_relative()
                {
                    *urdf = base_path.parent().unwrap_or(Path::new(".")).join(urdf.as_str()).display().to_string();
                }
                table
            }
            (None, Some(t)) => t.clone(),
            _ => return Err(refused(SweepFileError::NoScenario)),
        };
        if spec.axis.is_empty() {
            return Err(refused(SweepFileError::NoAxis));
        }
        if !cesmpc_scenario::spec::is_file_name(&spec.name) {
            return Err(refused(SweepFileError::Name(spec.name)));
        }
        let mut axes = Vec::new();
        for a in &spec.axis {
            axes.push(Axis { field: a.field.clone(), values: a.values(&file)?, zip: a.zip.clone() });
        }
        let points = grid(&axes, &file)?;
        let mut sweep = Self {
            name: spec.name,
            description: spec.description,
            source: path.to_path_buf(),
            base,
            controllers: spec.controllers,
            axes,
            points,
            joints: 0,
            first: None,
        };
        if let Some(names) = &sweep.controllers {
            let table = sweep.base.get("controller").and_then(|c| c.as_table());
            if let Some(missing) = names.iter().find(|n| table.is_none_or(|t| !t.contains_key(n.as_str()))) {
                return Err(refused(SweepFileError::UnknownController(missing.clone())));
            }
        }
        for point in &sweep.points {
            let scenario = sweep.scenario(point).map_err(|e| match e {
                SweepError::Point { cause, axis, .. } => SweepError::Point {
                    file: file.clone(),
                    location: None,
                    point: point.index,
                    values: sweep.describe(point),
                    axis,
                    cause,
                },
                other => other,
            })?;
            if sweep.first.is_none() {
                sweep.joints = scenario.arm().joints();
                sweep.first = Some(Box::new(scenario));
            }
        }
        Ok(sweep)
    }

    /// `field = value` pairs of a point, for messages.
    pub fn describe(&self, point: &Point) -> String {
        self.axes
            .iter()
            .zip(&point.values)
            .map(|(a, v)| format!("{} = {}", a.field, value_text(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The scenario of a point: the base with the point's values set.
    ///
    /// # Errors
    /// [`SweepError::Point`] when a field path is wrong or the resulting
    /// scenario is invalid.
    pub fn scenario(&self, point: &Point) -> Result<Scenario, SweepError> {
        let fail = |cause: PointError, axis: Option<&Axis>| SweepError::Point {
            file: self.source.display().to_string(),
            location: None,
            point: point.index,
            values: self.describe(point),
            axis: axis.map(|a| a.field.clone()),
            cause,
        };
        let mut table = self.base.clone();
        for (axis, value) in self.axes.iter().zip(&point.values) {
            set_field(&mut table, &axis.field, value.clone())
                .map_err(|e| fail(PointError::Field(Box::new(e)), Some(axis)))?;
        }
        if let Some(names) = &self.controllers
            && let Some(toml::Value::Table(c)) = table.get_mut("controller")
        {
            c.retain(|k, _| names.iter().any(|n| n == k));
        }
        let source = format!("{} point {}", self.name, point.index);
        match &self.first {
            Some(first) => Scenario::from_table_reusing(table, &source, first),
            None => Scenario::from_table(table, &source),
        }
        .map_err(|e| {
            let axis = self.axis_at_fault(&e, point);
            fail(PointError::Scenario(Box::new(e)), axis)
        })
    }

    /// The axis that made `point`'s scenario refuse with `e`: the first
    /// axis at or under the field the error names, else the first whose
    /// value alone the base scenario does not deserialize with.
    fn axis_at_fault(&self, e: &ScenarioError, point: &Point) -> Option<&Axis> {
        let named = match e {
            ScenarioError::Invalid { field, .. } => Some(field),
            ScenarioError::Parse { context, .. } if !context.is_empty() => Some(context),
            _ => None,
        }
        .map(ToString::to_string);
        let by_name = named.and_then(|named| {
            self.axes.iter().find(|a| named.starts_with(a.field.as_str()) || a.field.starts_with(named.as_str()))
        });
        by_name.or_else(|| {
            self.axes.iter().zip(&point.values).find_map(|(axis, value)| {
                let mut table = self.base.clone();
                set_field(&mut table, &axis.field, value.clone()).ok()?;
                let spec = cesmpc_scenario::ScenarioSpec::deserialize(toml::Value::Table(table));
                spec.is_err().then_some(axis)
            })
        })
    }

    /// The points of shard `k` of `n` (0-based): those with `index % n == k`.
    pub fn shard(&self, k: usize, n: usize) -> impl Iterator<Item = &Point> {
        self.points.iter().filter(move |p| p.index % n.max(1) == k)
    }
}

/// Fills in where an error is in the sweep text: the `[[axis]]` entry of
/// the field (for a point: of the axis at fault, or the sweep's
/// `controllers` when no controller is left), or the sweep's own key
/// (`name`, `controllers`, `base`).
fn located(mut e: SweepError, text: &str) -> SweepError {
    let Ok(file) = toml::from_str::<SweepFile>(text) else { return e };
    let at = |path: &FieldPath| Location::of(text, path);
    let axis_of = |field: &str| {
        let i = file.axis.iter().position(|a| a.field == field)?;
        at(&FieldPath::parse("axis").index(i).key("field"))
    };
    match &mut e {
        SweepError::Axis { field, location, .. } => *location = axis_of(field),
        SweepError::Point { axis, cause, location, .. } => {
            let none_left = matches!(cause, PointError::Scenario(s)
                if matches!(s.as_ref(), ScenarioError::Invalid { field, .. } if *field == FieldPath::parse("controller")));
            *location = axis
                .as_deref()
                .and_then(axis_of)
                .or_else(|| none_left.then(|| at(&FieldPath::parse("controllers")))?);
        }
        SweepError::Parse { cause, location, .. } => {
            *location = cause.key().and_then(|key| at(&FieldPath::parse(key)));
        }
        _ => {}
    }
    e
}

/// The Cartesian product of the zip groups (an axis without a group is its
/// own group); axes of one group must have the same length. The last group
/// varies fastest.
fn grid(axes: &[Axis], file: &str) -> Result<Vec<Point>, SweepError> {
    let mut groups: Vec<(Option<String>, Vec<usize>)> = Vec::new();
    for (i, a) in axes.iter().enumerate() {
        match groups.iter_mut().find(|(g, _)| g.is_some() && *g == a.zip) {
            Some((_, members)) => members.push(i),
            None => groups.push((a.zip.clone(), vec![i])),
        }
    }
    let mut lengths = Vec::new();
    for (_, members) in &groups {
        let n = axes[members[0]].values.len();
        if let Some(&bad) = members.iter().find(|&&m| axes[m].values.len() != n) {
            return Err(SweepError::Axis {
                file: file.to_owned(),
                location: None,
                field: axes[bad].field.clone(),
                reason: format!("zipped axes need the same number of values ({} vs {n})", axes[bad].values.len()),
            });
        }
        lengths.push(n);
    }
    let total: usize = lengths.iter().product();
    Ok((0..total)
        .map(|index| {
            let mut rest = index;
            let mut values = vec![toml::Value::Integer(0); axes.len()];
            for (g, (_, members)) in groups.iter().enumerate().rev() {
                let i = rest % lengths[g];
                rest /= lengths[g];
                for &m in members {
                    values[m] = axes[m].values[i].clone();
                }
            }
            Point { index, values }
        })
        .collect())
}
