//! The criterion benchmarks the report runs, and their results as criterion
//! writes them (`target/criterion/**/new/*.json`).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::SystemTime;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// The benchmarks the report runs: (package, bench target).
pub(crate) const BENCHES: [(&str, &str); 6] = [
    ("cesmpc-mpc", "step"),
    ("cesmpc-qp", "solve"),
    ("cesmpc-qp", "kernels"),
    ("cesmpc-lmi", "synthesis"),
    ("cesmpc-scenario", "controllers"),
    ("cesmpc-urdf", "step"),
];

/// One benchmark's median time per iteration and its 95 % confidence
/// interval, ns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Estimate {
    pub median: f64,
    pub low: f64,
    pub high: f64,
}

/// Criterion arguments: warm-up and measurement time, s.
pub(crate) fn criterion_args(quick: bool) -> [&'static str; 4] {
    if quick {
        ["--warm-up-time", "0.5", "--measurement-time", "1"]
    } else {
        ["--warm-up-time", "1", "--measurement-time", "4"]
    }
}

/// The shell commands the report runs, for the record.
pub(crate) fn commands(quick: bool) -> Vec<String> {
    let args = criterion_args(quick).join(" ");
    BENCHES.iter().map(|(p, b)| format!("cargo bench -p {p} --bench {b} -- {args}")).collect()
}

/// Every `<dir>/**/new/benchmark.json` with its `estimates.json`, by full
/// id; with `since`, only results written after it (this invocation's).
pub(crate) fn collect(dir: &Path, since: Option<SystemTime>) -> Result<BTreeMap<String, Estimate>> {
    if !dir.is_dir() {
        bail!("criterion folder {} does not exist", dir.display());
    }
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).with_context(|| format!("cannot read {}", d.display()))? {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.file_name().is_none_or(|n| n != "benchmark.json")
                || path.parent().and_then(Path::file_name).is_none_or(|n| n != "new")
            {
                continue;
            }
            if let Some(since) = since {
                let written = std::fs::metadata(&path).and_then(|m| m.modified())?;
                if written < since {
                    continue;
                }
            }
            let (id, estimate) = read_result(&path)?;
            out.insert(id, estimate);
        }
    }
    Ok(out)
}

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

fn read_result(benchmark: &Path) -> Result<(String, Estimate)> {
    let id = read_json(benchmark)?["full_id"]
        .as_str()
        .map(str::to_owned)
        .with_context(|| format!("{} has no full_id", benchmark.display()))?;
    let estimates = benchmark.with_file_name("estimates.json");
    let e = read_json(&estimates)?;
    let m = &e["median"];
    let number =
        |v: &Value, what: &str| v.as_f64().with_context(|| format!("{}: median {what} missing", estimates.display()));
    let estimate = Estimate {
        median: number(&m["point_estimate"], "point_estimate")?,
        low: number(&m["confidence_interval"]["lower_bound"], "lower_bound")?,
        high: number(&m["confidence_interval"]["upper_bound"], "upper_bound")?,
    };
    Ok((id, estimate))
}
