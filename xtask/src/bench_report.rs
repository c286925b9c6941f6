//! `cargo xtask bench-report`: runs the criterion benchmarks, measures the
//! closed-loop step-time percentiles of the default scenario per QP backend,
//! and writes the generated part of `docs/performance.md` (between the
//! `bench-report` markers) and the figure of step time against the horizon.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

use anyhow::{Context, Result, bail};
use cesmpc_scenario::Scenario;
use serde_json::Value;

use crate::bench_tables::{self, ClosedLoop, Machine};
use crate::output::{splice, with_output_folder};
use crate::{bench_plot, plot};

/// The benchmarks the report runs: (package, bench target).
pub(crate) const BENCHES: [(&str, &str); 5] = [
    ("cesmpc-mpc", "step"),
    ("cesmpc-mpc", "kernels"),
    ("cesmpc-lmi", "synthesis"),
    ("cesmpc-scenario", "controllers"),
    ("cesmpc-urdf", "step"),
];

/// Options of `cargo xtask bench-report`.
pub struct Options<'a> {
    /// Shorter warm-up and measurement (noisier numbers).
    pub quick: bool,
    /// Report existing criterion results from this folder instead of running.
    pub from: Option<&'a Path>,
    /// The Markdown file to update.
    pub doc: &'a Path,
    /// Folder of the figure.
    pub img: &'a Path,
}

/// One benchmark's median time per iteration and its 95 % confidence
/// interval, ns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Estimate {
    pub median: f64,
    pub low: f64,
    pub high: f64,
}

/// Criterion arguments: warm-up and measurement time, s.
fn criterion_args(quick: bool) -> [&'static str; 4] {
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

pub fn bench_report(opts: &Options) -> Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let (dir, since) = match opts.from {
        Some(dir) => (dir.to_path_buf(), None),
        None => {
            let start = SystemTime::now();
            run_benches(&root, opts.quick)?;
            (target_dir(&root).join("criterion"), Some(start))
        }
    };
    let estimates = collect(&dir, since)?;
    if estimates.is_empty() {
        bail!("no criterion results in {} (run without --from to measure)", dir.display());
    }
    println!("collected {} benchmark results from {}", estimates.len(), dir.display());
    println!("closed loop: the default scenario's MPC controllers with every QP backend ...");
    let mut closed_loop = closed_loop_percentiles()?;
    println!("closed loop: the UR5 scenario's predictive controllers ...");
    closed_loop.extend(ur5_closed_loop(&root)?);
    let machine = Machine::detect(&root);
    let invocation = if opts.from.is_some() {
        format!("cargo xtask bench-report --from {}", dir.display())
    } else if opts.quick {
        "cargo xtask bench-report --quick".to_owned()
    } else {
        "cargo xtask bench-report".to_owned()
    };
    let section = bench_tables::render(&estimates, &closed_loop, &machine, &invocation, opts.quick);
    splice(opts.doc, "bench-report", &section)?;
    plot::register_font();
    let horizon = bench_tables::horizon_points(&estimates);
    let growth = bench_tables::growth_points(&estimates);
    with_output_folder(opts.img, |img| {
        if horizon.len() >= 2 {
            plot::save(&bench_plot::StepVsHorizon { points: &horizon }, img)?;
        }
        if !growth.is_empty() {
            plot::save(&bench_plot::StepVsJoints { lines: &growth }, img)?;
        }
        Ok(())
    })?;
    println!("wrote {} and the figures step_vs_horizon, step_vs_joints in {}", opts.doc.display(), opts.img.display());
    Ok(())
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from)
}

fn run_benches(root: &Path, quick: bool) -> Result<()> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    for (package, bench) in BENCHES {
        println!("running cargo bench -p {package} --bench {bench}");
        let status = Command::new(&cargo)
            .args(["bench", "-p", package, "--bench", bench, "--"])
            .args(criterion_args(quick))
            .current_dir(root)
            .status()
            .with_context(|| format!("cannot start cargo bench -p {package} --bench {bench}"))?;
        if !status.success() {
            bail!("cargo bench -p {package} --bench {bench} failed ({status})");
        }
    }
    Ok(())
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

/// The predictive controllers of `scenarios/ur5-circle.toml` (the UR5 from
/// its URDF, Z = 10: 60 torque variables) with their own backends, run in
/// closed loop in this process: step-time percentiles.
fn ur5_closed_loop(root: &Path) -> Result<Vec<ClosedLoop>> {
    let scenario = Scenario::load(&root.join("scenarios/ur5-circle.toml"))?;
    let runs = scenario.build()?.run_all_metrics()?;
    Ok(runs
        .into_iter()
        .filter(|(name, _)| name.starts_with("mpc") || name.starts_with("ces-mpc"))
        .filter(|(name, _)| !name.starts_with("mpc33"))
        .map(|(name, metrics)| step_percentiles(format!("ur5-circle/{name}"), "auto", &metrics))
        .collect())
}

/// The step-time percentiles (µs) of a run's metrics.
fn step_percentiles(controller: String, backend: &'static str, metrics: &[(String, f64)]) -> ClosedLoop {
    let micros = |name: &str| metrics.iter().find(|(n, _)| n == name).map_or(f64::NAN, |(_, v)| v * 1e6);
    ClosedLoop {
        controller,
        backend,
        p50: micros("step_time_p50 [s]"),
        p99: micros("step_time_p99 [s]"),
        max: micros("step_time_max [s]"),
    }
}

/// The default scenario's single-mode predictive controllers, each with every
/// QP backend, run in closed loop in this process: step-time percentiles.
fn closed_loop_percentiles() -> Result<Vec<ClosedLoop>> {
    let mut table: toml::Table =
        toml::from_str(crate::run::DEFAULT_SCENARIO).context("the built-in scenario is valid TOML")?;
    let controllers = table.get("controller").and_then(toml::Value::as_table).cloned().unwrap_or_default();
    let mut variants = toml::Table::new();
    let mut labels = Vec::new();
    for (name, spec) in &controllers {
        let Some(spec) = spec.as_table() else { continue };
        let kind = spec.get("kind").and_then(toml::Value::as_str).unwrap_or(name);
        let single = kind == "mpc" || spec.get("mode").and_then(toml::Value::as_str) == Some("single");
        if !single || !(kind == "mpc" || kind == "ces-mpc") {
            continue;
        }
        for backend in ["active-set", "dual-active-set", "clarabel"] {
            let mut spec = spec.clone();
            spec.insert("kind".into(), kind.into());
            spec.insert("backend".into(), backend.into());
            let variant = format!("{name}.{backend}");
            variants.insert(variant.clone(), toml::Value::Table(spec));
            labels.push((variant, name.clone(), backend));
        }
    }
    table.insert("controller".into(), toml::Value::Table(variants));
    let scenario = Scenario::from_table(table, "built-in paper-circle, backend variants")?;
    let runs = scenario.build()?.run_all_metrics()?;
    Ok(labels
        .into_iter()
        .zip(&runs)
        .map(|((_, controller, backend), (_, metrics))| step_percentiles(controller, backend, metrics))
        .collect())
}
