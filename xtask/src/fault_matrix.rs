//! `cargo xtask fault-matrix`: every fault of the injection catalogue on
//! every controller of three base scenarios (exact model; model mismatch
//! with friction and noise; the experiment-like condition with the
//! deployable configurations behind the estimator), inside the guard; the
//! matrix of outcomes is written between the `fault-matrix` markers of
//! `docs/fault-matrix.md`.

use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use cesmpc_scenario::{ControllerRun, Robot, RunsVisitor, Scenario, Setup};
use cesmpc_sim::{FaultSummary, Outcome};

use crate::console::say;
use crate::output::splice;

/// The base scenarios and the controllers kept (`None`: all): the paper's
/// setting (exact model), the lemniscate with payload mismatch, friction
/// and measurement noise, and the experiment-like condition with CTC, the
/// terminal mode reading raw and the deployable CTC and CES-MPC behind the
/// estimator (the deployable MPC, unstable without any fault, is left
/// out).
const BASES: [(&str, Option<&[&str]>); 3] = [
    ("scenarios/paper-circle.toml", None),
    ("scenarios/lemniscate-mismatch.toml", None),
    (
        "scenarios/reproduction/experiment-like.toml",
        Some(&["ctc", "ces-mpc-terminal", "ctc-deployable", "ces-mpc-deployable"]),
    ),
];

/// When the timed faults act, s: after the initial transient, inside the
/// settled window.
const WINDOW: &str = "start = 2.0\nend = 2.2";

/// One row of the matrix: a label and what it adds to the base scenario.
struct Case {
    label: &'static str,
    /// TOML appended to the base scenario text.
    toml: String,
    /// Whether every predictive controller gets `max_iterations = 1`.
    iteration_cap: bool,
    /// A replacement of `run.initial_error` (every joint), rad.
    initial_error: Option<f64>,
}

fn fault(kind: &str, extra: &str) -> String {
    format!("\n[[fault]]\nkind = \"{kind}\"\n{WINDOW}\n{extra}\n")
}

fn cases() -> Vec<Case> {
    let case = |label, toml: String| Case { label, toml, iteration_cap: false, initial_error: None };
    vec![
        case("none (guard only)", "\n[guard]\n".into()),
        case("NaN readings, 0.2 s", fault("nan-measurement", "")),
        case("infinite readings, 0.2 s", fault("infinite-measurement", "")),
        case("every other sample dropped, 0.2 s", fault("dropped-samples", "")),
        case("frozen encoder, 0.2 s", fault("frozen-encoder", "")),
        case("noise burst std 0.01 rad, 0.2 s", fault("noise-burst", "std = 0.01\nseed = 7")),
        case("noise burst std 0.1 rad, 0.2 s", fault("noise-burst", "std = 0.1\nseed = 7")),
        case(
            "torque limits halved from 2 s on",
            "\n[[fault]]\nkind = \"torque-limit-drop\"\nstart = 2.0\nfactor = 0.5\n".into(),
        ),
        case(
            "one sample of actuation delay, whole run",
            "\n[[fault]]\nkind = \"actuation-delay\"\nstart = 0.0\n".into(),
        ),
        case("every step fails, 0.2 s (CTC backup)", fault("solver-error", "")),
        case("every step fails, 0.2 s (hold backup)", fault("solver-error", "") + "\n[guard]\nbackup = \"hold\"\n"),
        Case { iteration_cap: true, ..case("QP iteration cap 1, whole run", "\n[guard]\n".into()) },
        Case { initial_error: Some(0.5), ..case("initial error 0.5 rad on each joint", "\n[guard]\n".into()) },
    ]
}

/// The scenario of `case` on the base `text`.
fn scenario(text: &str, source: &str, case: &Case, keep: Option<&[&str]>) -> Result<Scenario> {
    let mut table: toml::Table = format!("{text}\n{}", case.toml).parse().context("case TOML")?;
    if let Some(keep) = keep
        && let Some(controllers) = table.get_mut("controller").and_then(|c| c.as_table_mut())
    {
        controllers.retain(|name, _| keep.contains(&name));
    }
    if case.iteration_cap
        && let Some(controllers) = table.get_mut("controller").and_then(|c| c.as_table_mut())
    {
        for (name, c) in controllers.iter_mut() {
            let Some(c) = c.as_table_mut() else { continue };
            // A controller's kind defaults to its table's name.
            let kind = c.get("kind").and_then(|k| k.as_str()).unwrap_or(name.as_str());
            if matches!(kind, "ces-mpc" | "mpc") {
                c.insert("max_iterations".into(), toml::Value::Integer(1));
            }
        }
    }
    if let Some(e) = case.initial_error {
        let run = table.get_mut("run").and_then(|r| r.as_table_mut()).context("no [run]")?;
        run.insert("initial_error".into(), toml::Value::Float(e));
    }
    Ok(Scenario::from_table(table, &format!("{source} + {}", case.label))?)
}

/// A cell: settled max contour error, fallback steps, and what else happened.
struct Cell {
    text: String,
    within_limits: bool,
    completed: bool,
}

struct Cells;

impl RunsVisitor for Cells {
    type Output = Vec<(String, Cell)>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        setup: &Setup<R, N, D>,
        runs: &[ControllerRun<N, D>],
    ) -> Self::Output {
        runs.iter()
            .map(|r| {
                let s = FaultSummary::evaluate(&r.log, &setup.faults, &setup.plant_settings.torque_limit);
                let mut text = format!("{:.2}", r.metrics.contour_max_settled * 1e3);
                if s.fallback > 0 {
                    let _ = write!(text, " · fb {}", s.fallback);
                }
                if s.measurement > 0 {
                    let _ = write!(text, " · rd {}", s.measurement);
                }
                if s.qp_capped > 0 {
                    let _ = write!(text, " · cap {}", s.qp_capped);
                }
                if s.relaxed > 0 {
                    let _ = write!(text, " · rlx {}", s.relaxed);
                }
                let completed = r.log.outcome == Outcome::Completed;
                if let Outcome::Failed { t, .. } = &r.log.outcome {
                    let _ = write!(text, " · **stopped at {t:.3} s**");
                }
                (r.name.clone(), Cell { text, within_limits: s.max_torque_ratio <= 1.0 + 1e-12, completed })
            })
            .collect()
    }
}

pub fn fault_matrix(doc: &Path) -> Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let clock = Instant::now();
    let mut section = String::new();
    let mut violations = Vec::new();
    for (base, keep) in BASES {
        let text = std::fs::read_to_string(root.join(base)).with_context(|| format!("cannot read {base}"))?;
        let mut header: Option<Vec<String>> = None;
        let mut rows = String::new();
        for case in cases() {
            let cells = scenario(&text, base, &case, keep)?.build()?.run_all_visit(Cells)?;
            let names: Vec<String> = cells.iter().map(|(n, _)| n.clone()).collect();
            header.get_or_insert(names);
            let _ = writeln!(
                rows,
                "| {} | {} |",
                case.label,
                cells.iter().map(|(_, c)| c.text.as_str()).collect::<Vec<_>>().join(" | ")
            );
            for (name, c) in &cells {
                if !c.within_limits || !c.completed {
                    violations.push(format!("{base}, {}, {name}", case.label));
                }
            }
            eprintln!("{base}: {} done ({:.0} s)", case.label, clock.elapsed().as_secs_f64());
        }
        let header = header.unwrap_or_default();
        let _ = writeln!(section, "\n### `{base}`\n");
        let _ = writeln!(section, "| fault | {} |", header.join(" | "));
        let _ = writeln!(section, "|---|{}", "---|".repeat(header.len()));
        section.push_str(&rows);
    }
    let _ = write!(
        section,
        "\nEach cell: maximum contour error after the first second (the settled window; the timed faults act from 2 s) [mm]; `fb N`: steps whose torque was not the controller's (backup law or held); `rd N`: readings replaced by the prediction; `cap N`: QPs stopped at the iteration cap; `rlx N`: steps with the terminal constraint relaxed. {}\n\nGenerated by `cargo xtask fault-matrix` in {:.0} s.\n",
        if violations.is_empty() {
            "Every run completed, and every commanded torque was finite and within the limits of its time.".to_owned()
        } else {
            format!("**Violations** (a run stopped or a torque beyond its limit): {}.", violations.join("; "))
        },
        clock.elapsed().as_secs_f64()
    );
    splice(doc, "fault-matrix", section.trim())?;
    say!("{section}")?;
    say!("wrote {}", doc.display())?;
    if !violations.is_empty() {
        bail!("{} runs stopped or exceeded their torque limits", violations.len());
    }
    Ok(())
}
