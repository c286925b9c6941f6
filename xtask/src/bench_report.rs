//! `cargo xtask bench-report`: runs the criterion benchmarks, measures the
//! closed-loop step-time percentiles of the default scenario per QP backend,
//! and writes the generated part of `docs/benchmarks.md` (between the
//! `bench-report` markers) and the figure of step time against the horizon.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

use crate::bench_results::{BENCHES, collect, criterion_args};
use crate::bench_tables::{self, ClosedLoop, Machine};
use crate::console::say;
use crate::output::{splice, with_output_folder};
use crate::{bench_plot, figure};
use anyhow::{Context, Result, bail};
use cesmpc_scenario::Scenario;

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
    say!("collected {} benchmark results from {}", estimates.len(), dir.display())?;
    say!("closed loop: the default scenario's MPC controllers with every QP backend ...")?;
    let mut closed_loop = closed_loop_percentiles()?;
    say!("closed loop: the UR5 scenario's predictive controllers ...")?;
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
    figure::register_font();
    let horizon = bench_tables::horizon_points(&estimates);
    let growth = bench_tables::growth_points(&estimates);
    with_output_folder(opts.img, |img| {
        if horizon.len() >= 2 {
            figure::save(&bench_plot::StepVsHorizon { points: &horizon }, img)?;
        }
        if !growth.is_empty() {
            figure::save(&bench_plot::StepVsJoints { lines: &growth }, img)?;
        }
        Ok(())
    })?;
    say!("wrote {} and the figures step_vs_horizon, step_vs_joints in {}", opts.doc.display(), opts.img.display())?;
    Ok(())
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from)
}

fn run_benches(root: &Path, quick: bool) -> Result<()> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    for (package, bench) in BENCHES {
        say!("running cargo bench -p {package} --bench {bench}")?;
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
