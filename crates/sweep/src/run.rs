//! Running the points and the results file.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use cesmpc_scenario::ErrorChain;
use cesmpc_sim::{Outcome, format_metric, metric_columns};
use rayon::prelude::*;

use crate::spec::{Point, Sweep};
use crate::{FileError, ResultsProblem, SweepError};

/// Summaries of the step reports added to each row.
const EXTRA: [&str; 6] = [
    "qp_failures [-]",
    "qp_iterations_max [-]",
    "local_law_fraction [-]",
    "relaxed_steps [-]",
    "readings_replaced [-]",
    "fallback_steps [-]",
];

/// The header of `results.csv` for a sweep.
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut h = vec!["point".to_owned()];
    h.extend(sweep.axes.iter().map(|a| a.field.clone()));
    h.extend(["controller", "status", "message", "wall_time [s]"].map(String::from));
    h.extend(metric_columns(sweep.joints));
    h.extend(EXTRA.map(String::from));
    h
}

/// The rows of one point: one per controller, or one error row.
pub fn run_point(sweep: &Sweep, point: &Point) -> Vec<Vec<String>> {
    let prefix = || {
        let mut r = vec![point.index.to_string()];
        r.extend(point.values.iter().map(crate::spec::value_text));
        r
    };
    let width = header(sweep).len();
    let error_row = |message: String, wall: f64| {
        let mut r = prefix();
        r.extend(["-".to_owned(), "error".to_owned(), message.replace(['\n', '\r'], " "), format!("{wall:.6}")]);
        r.resize(width, String::new());
        r
    };
    let start = Instant::now();
    let runs = sweep.scenario(point).and_then(|s| Ok(s.build()?.run_summaries()?));
    let runs = match runs {
        Ok(runs) => runs,
        Err(e) => return vec![error_row(ErrorChain(&e).to_string(), start.elapsed().as_secs_f64())],
    };
    runs.iter()
        .map(|run| {
            let (status, message) = match &run.outcome {
                Outcome::Completed => ("ok".to_owned(), String::new()),
                Outcome::Failed { t, reason } => ("failed".to_owned(), format!("at t = {t:.4} s: {reason}")),
            };
            let mut r = prefix();
            r.extend([run.name.clone(), status, message.replace(['\n', '\r'], " "), format!("{:.6}", run.wall_time)]);
            r.extend(run.metrics.iter().map(|(n, v)| format_metric(n, *v)));
            let s = &run.faults;
            r.extend([
                s.qp_failed.to_string(),
                run.qp_iterations_max.to_string(),
                format!("{:e}", run.local_law_fraction),
                s.relaxed.to_string(),
            ]);
            r.extend([s.measurement.to_string(), s.fallback.to_string()]);
            r
        })
        .collect()
}

/// Points already complete in an existing `results.csv`: the file is
/// replaced by one holding the complete points only, so that a resumed run
/// never duplicates a row. A point is complete when all its rows are there,
/// each ended by its newline: whatever follows the last newline is a write
/// cut short by a crash and is dropped, with the rest of its point. The
/// replacement is written beside the file and renamed over it, so that a
/// crash during the resume itself loses nothing.
///
/// # Errors
/// [`SweepError::Results`] when the file has another sweep's header,
/// [`SweepError::ResultsFile`] when it cannot be replaced.
pub fn resume(path: &Path, sweep: &Sweep) -> Result<Vec<usize>, SweepError> {
    let bad = |problem: ResultsProblem| SweepError::Results { file: path.display().to_string(), problem };
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(Vec::new()) };
    let complete_lines = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let head = header(sweep);
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(complete_lines.as_bytes());
    let mut records = reader.records();
    if let Some(found) = records.next() {
        let found = found.map_err(|e| file_error(path, e))?;
        if found.iter().ne(head.iter().map(String::as_str)) {
            return Err(bad(ResultsProblem::OtherSweep));
        }
    }
    let expected = sweep.controllers.as_ref().map(Vec::len);
    let mut by_point: BTreeMap<usize, Vec<csv::StringRecord>> = BTreeMap::new();
    for record in records.flatten() {
        if record.len() != head.len() {
            continue;
        }
        if let Ok(p) = record[0].parse::<usize>() {
            by_point.entry(p).or_default().push(record);
        }
    }
    let controllers_in_base = sweep.base.get("controller").and_then(|c| c.as_table()).map_or(0, |t| t.len());
    let want = expected.unwrap_or(controllers_in_base);
    let status = sweep.axes.len() + 2;
    let complete: Vec<usize> = by_point
        .iter()
        .filter(|(_, rows)| rows.len() == want || (rows.len() == 1 && &rows[0][status] == "error"))
        .map(|(p, _)| *p)
        .collect();
    replace_with_rows(path, Some(&head), complete.iter().flat_map(|p| &by_point[p]))
        .map_err(|e| file_error(path, e))?;
    Ok(complete)
}

/// Replaces `path` ([`replace_file`]) with the CSV file of `head` (none:
/// no header line) and `rows`.
fn replace_with_rows<'a, H>(
    path: &Path,
    head: Option<H>,
    rows: impl IntoIterator<Item = &'a csv::StringRecord>,
) -> Result<(), FileError>
where
    H: IntoIterator,
    H::Item: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    if let Some(h) = head {
        w.write_record(h)?;
    }
    for r in rows {
        w.write_record(r)?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(replace_file(path, &bytes)?)
}

/// [`SweepError::ResultsFile`] for `path`.
fn file_error(path: &Path, cause: impl Into<FileError>) -> SweepError {
    SweepError::ResultsFile { file: path.display().to_string(), cause: cause.into() }
}

/// Writes `bytes` to a hidden file beside `path`, flushed to disk, then
/// renames it over `path`: readers see the old file or the new one, never
/// a part.
fn replace_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let partial = path.with_file_name(format!(".partial-{name}"));
    let written = File::create(&partial).and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()));
    match written.and_then(|()| std::fs::rename(&partial, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            Err(e)
        }
    }
}

/// Totals of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Totals {
    /// Points run now.
    pub run: usize,
    /// Points skipped because `--resume` found them complete.
    pub skipped: usize,
    /// Points with an error row or a failed controller.
    pub failures: usize,
}

/// Runs `points` on the current rayon pool, appending each point's rows to
/// `path` as one write followed by a flush (a crash loses at most the points
/// in flight), then rewrites the file with its rows in point order (whole or
/// not at all; a point's rows keep the scenario's controller order), so
/// that runs with any thread count, resumed or not, compare with `diff`.
/// `progress` is called after each point with the count done.
///
/// # Errors
/// [`SweepError::ResultsFile`] when the file cannot be written.
pub fn run_points(
    sweep: &Sweep,
    points: &[&Point],
    path: &Path,
    progress: impl Fn(usize) + Sync,
) -> Result<Totals, SweepError> {
    let bad = |problem: ResultsProblem| SweepError::Results { file: path.display().to_string(), problem };
    let exists = path.exists() && std::fs::metadata(path).map(|m| m.len() > 0).unwrap_or(false);
    let mut file = OpenOptions::new().create(true).append(true).open(path).map_err(|e| file_error(path, e))?;
    if !exists {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(header(sweep)).map_err(|e| file_error(path, e))?;
        file.write_all(&w.into_inner().map_err(|e| file_error(path, e.into_error()))?)
            .map_err(|e| file_error(path, e))?;
    }
    let file: Mutex<File> = Mutex::new(file);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::atomic::AtomicUsize::new(0);
    points.par_iter().try_for_each(|point| -> Result<(), SweepError> {
        let rows = run_point(sweep, point);
        if rows.iter().any(|r| r[sweep.axes.len() + 2] != "ok") {
            failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        for r in &rows {
            w.write_record(r).map_err(|e| file_error(path, e))?;
        }
        let bytes = w.into_inner().map_err(|e| file_error(path, e.into_error()))?;
        {
            let mut f = file.lock().map_err(|_| bad(ResultsProblem::Poisoned))?;
            f.write_all(&bytes).and_then(|_| f.flush()).map_err(|e| file_error(path, e))?;
        }
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(n);
        Ok(())
    })?;
    drop(file);
    sort_by_point(path)?;
    Ok(Totals { run: done.into_inner(), skipped: 0, failures: failures.into_inner() })
}

/// Rewrites the results file `path` with its rows in point order (a stable
/// sort: a point's rows keep their order), whole or not at all.
fn sort_by_point(path: &Path) -> Result<(), SweepError> {
    let bad = |problem: ResultsProblem| SweepError::Results { file: path.display().to_string(), problem };
    let mut reader = csv::Reader::from_path(path).map_err(|e| file_error(path, e))?;
    let head = reader.headers().map_err(|e| file_error(path, e))?.clone();
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| file_error(path, e))?;
        let point: usize = record[0].parse().map_err(|_| bad(ResultsProblem::BadPointIndex(record[0].to_owned())))?;
        rows.push((point, record));
    }
    if rows.windows(2).all(|w| w[0].0 <= w[1].0) {
        return Ok(());
    }
    rows.sort_by_key(|(point, _)| *point);
    replace_with_rows(path, Some(&head), rows.iter().map(|(_, r)| r)).map_err(|e| file_error(path, e))
}

/// Merges shard result files: checks that every point of the sweep appears
/// exactly once ([`check_shards`]) and writes the union, sorted by point, to
/// `out` (whole or not at all). Returns the number of points.
///
/// # Errors
/// As [`check_shards`]; [`SweepError::ResultsFile`] when `out` cannot be
/// written.
pub fn merge(inputs: &[&Path], out: &Path, total: usize) -> Result<usize, SweepError> {
    let bad = |problem: ResultsProblem| SweepError::Results { file: out.display().to_string(), problem };
    let (head, by_point) = read_shards(inputs, total, &bad)?;
    replace_with_rows(out, head.as_ref(), by_point.values().flat_map(|(_, rows)| rows))
        .map_err(|e| file_error(out, e))?;
    Ok(total)
}

/// Checks shard result files without writing anything: every point of a
/// sweep of `total` points appears in exactly one input. Returns the number
/// of points.
///
/// # Errors
/// [`SweepError::Results`] naming every missing point, or a duplicated one,
/// a point beyond the sweep or a different header;
/// [`SweepError::ResultsFile`] for an unreadable file.
pub fn check_shards(inputs: &[&Path], total: usize) -> Result<usize, SweepError> {
    let first = inputs.first().map_or_else(String::new, |p| p.display().to_string());
    read_shards(inputs, total, &|problem| SweepError::Results { file: first.clone(), problem })?;
    Ok(total)
}

/// The header and the rows by point of shard result files, checked.
type Shards = (Option<csv::StringRecord>, BTreeMap<usize, (usize, Vec<csv::StringRecord>)>);

fn read_shards(
    inputs: &[&Path],
    total: usize,
    bad: &dyn Fn(ResultsProblem) -> SweepError,
) -> Result<Shards, SweepError> {
    let mut head: Option<csv::StringRecord> = None;
    let mut by_point: BTreeMap<usize, (usize, Vec<csv::StringRecord>)> = BTreeMap::new();
    // A shard that never started (a queued task that never ran) has no
    // results file: its points are reported missing like a partial shard's.
    let mut absent = Vec::new();
    for (shard, input) in inputs.iter().enumerate() {
        if !input.exists() {
            absent.push(input.display().to_string());
            continue;
        }
        let mut reader = csv::Reader::from_path(input).map_err(|e| file_error(input, e))?;
        let h = reader.headers().map_err(|e| file_error(input, e))?.clone();
        match &head {
            Some(existing) if *existing != h => {
                return Err(bad(ResultsProblem::DifferentHeader(input.display().to_string())));
            }
            _ => head = Some(h),
        }
        for record in reader.records() {
            let record = record.map_err(|e| file_error(input, e))?;
            let p: usize = record[0].parse().map_err(|_| bad(ResultsProblem::BadPointIndex(record[0].to_owned())))?;
            let entry = by_point.entry(p).or_insert((shard, Vec::new()));
            if entry.0 != shard {
                return Err(bad(ResultsProblem::Duplicated(p)));
            }
            entry.1.push(record);
        }
    }
    let missing: Vec<usize> = (0..total).filter(|p| !by_point.contains_key(p)).collect();
    if !missing.is_empty() {
        return Err(bad(ResultsProblem::Missing { missing, present: by_point.len(), total, absent }));
    }
    if let Some(extra) = by_point.keys().find(|&&p| p >= total) {
        return Err(bad(ResultsProblem::Beyond { point: *extra, total }));
    }
    Ok((head, by_point))
}
