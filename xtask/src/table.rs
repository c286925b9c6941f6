//! Plain-text metrics tables and the summary CSV.

use std::fmt::Write;

use cesmpc_control::{DualModeReport, Mode};
use cesmpc_scenario::{ControllerRun, Setup};
use cesmpc_sim::{Fault, FaultKind, FaultSummary, format_metric};

/// A table: a title, a header row and rows of cells, printed as text (right-
/// aligned cells, a rule under the header), HTML or Markdown.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// Leading columns of labels, left-aligned in text (the rest are
    /// numbers, right-aligned).
    pub labels: usize,
}

impl Table {
    pub fn new(title: &str, header: &[&str], rows: Vec<Vec<String>>) -> Self {
        Self { title: title.to_owned(), header: header.iter().map(|h| (*h).to_owned()).collect(), rows, labels: 1 }
    }

    /// The table with `labels` leading label columns.
    pub fn with_labels(self, labels: usize) -> Self {
        Self { labels, ..self }
    }

    /// The table as an HTML `<table>` with its title as the caption.
    pub fn html(&self) -> String {
        let mut s = format!("<table>\n<caption>{}</caption>\n<thead><tr>", escape(&self.title));
        for h in &self.header {
            let _ = write!(s, "<th>{}</th>", escape(h));
        }
        s.push_str("</tr></thead>\n<tbody>\n");
        for r in &self.rows {
            s.push_str("<tr>");
            for (i, c) in r.iter().enumerate() {
                let tag = if i == 0 { "th" } else { "td" };
                let class = if c.contains(VIOLATION) { " class=\"violation\"" } else { "" };
                let _ = write!(s, "<{tag}{class}>{}</{tag}>", escape(c));
            }
            s.push_str("</tr>\n");
        }
        s.push_str("</tbody>\n</table>\n");
        s
    }

    /// The table in Markdown (the title is not part of it).
    pub fn markdown(&self) -> String {
        let cells =
            |r: &[String]| format!("| {} |", r.iter().map(|c| c.replace('|', "\\|")).collect::<Vec<_>>().join(" | "));
        let mut s = cells(&self.header);
        s.push('\n');
        s.push_str(&format!("|{}", " --- |".repeat(self.header.len())));
        for r in &self.rows {
            s.push('\n');
            s.push_str(&cells(r));
        }
        s.push('\n');
        s
    }
}

impl std::fmt::Display for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let widths: Vec<usize> = (0..self.header.len())
            .map(|c| self.rows.iter().map(|r| r[c].len()).chain([self.header[c].len()]).max().unwrap_or(0))
            .collect();
        let line = |cells: Vec<&str>| {
            cells
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(i, (c, w))| if i < self.labels { format!("{c:<w$}") } else { format!("{c:>w$}") })
                .collect::<Vec<_>>()
                .join("  ")
        };
        write!(f, "\n{}\n{}\n", self.title, line(self.header.iter().map(String::as_str).collect()))?;
        f.write_str(&"-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1)))?;
        for r in &self.rows {
            write!(f, "\n{}", line(r.iter().map(String::as_str).collect()))?;
        }
        Ok(())
    }
}

/// `text` with `&`, `<`, `>` and `"` escaped for HTML.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `text` broken into lines of at most `width` characters at spaces (a
/// longer word stays whole).
fn wrap(text: &str, width: usize) -> String {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(line) if line.chars().count() + 1 + word.chars().count() <= width => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_owned()),
        }
    }
    lines.join("\n")
}

/// The scenario's name and description (wrapped at 100 characters), the
/// run's length (with its approach to the path, if any) and the metrics'
/// settings.
pub fn header<R, const N: usize, const D: usize>(setup: &Setup<R, N, D>, description: &str) -> String {
    let t = setup.reference.period();
    let approach = match setup.reference.approach_steps() {
        0 => String::new(),
        k => format!(", the first {} s an approach to the path from rest", rounded(k as f64 * t)),
    };
    format!(
        "{}\n{} steps of {} ms ({:.2} s{approach}); settled = after {} s; settle time = last exit from a {} mm tube",
        wrap(&format!("{}: {description}", setup.name), 100),
        setup.steps,
        t * 1e3,
        setup.steps as f64 * t,
        rounded(setup.metric_settings.settling_window),
        setup.metric_settings.contour_tolerance * 1e3,
    )
}

/// `v` rounded to µs-sized decimals and printed without trailing zeros
/// (`1`, `1.76`): a time that is a whole number of periods.
fn rounded(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// `v` with at least three significant digits: fixed notation with the
/// decimals that shows them (`0.000123`, `1.23`, `1234`), scientific below
/// 1e-4 (`1.23e-5`); zero, infinities and NaN as Rust prints them.
pub fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    if magnitude < -4 {
        return format!("{v:.2e}");
    }
    let decimals = (2 - magnitude).max(0) as usize;
    format!("{v:.decimals$}")
}

/// A length in m as mm, with at least three significant digits.
fn mm(v: f64) -> String {
    significant(v * 1e3)
}

pub fn contour_table<const N: usize, const D: usize>(runs: &[ControllerRun<N, D>]) -> Table {
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            let m = &r.metrics;
            vec![
                r.name.clone(),
                mm(m.contour_rms),
                mm(m.contour_max),
                mm(m.contour_rms_settled),
                mm(m.contour_max_settled),
                m.settle_time.map_or("never".into(), |t| format!("{t:.3}")),
                mm(m.estimate_rms),
            ]
        })
        .collect();
    Table::new(
        "Contour error (exact: distance to the nearest point of the path)",
        &[
            "controller",
            "RMS [mm]",
            "max [mm]",
            "RMS settled [mm]",
            "max settled [mm]",
            "settle [s]",
            "eq.9 estimate RMS [mm]",
        ],
        rows,
    )
}

/// The per-joint metrics, one column per joint and one row per quantity,
/// in a block per controller (so that a 7-joint arm fits 160 columns).
pub fn joint_table<const N: usize, const D: usize>(runs: &[ControllerRun<N, D>]) -> Table {
    let mut rows = Vec::new();
    for r in runs {
        let m = &r.metrics;
        let each = |v: &[f64]| v.iter().map(|x| significant(*x)).collect::<Vec<_>>();
        let quantities: [(&str, Vec<String>); 5] = [
            ("mean |e| [deg]", each(m.joint_error_mean_abs.as_slice())),
            ("mean e [deg]", each(m.joint_error_mean.as_slice())),
            ("max |e| [deg]", each(m.joint_error_max.as_slice())),
            (
                "tau first 1 s [N m]",
                m.torque_first_second
                    .iter()
                    .map(|t| format!("{}..{}", significant(t.min), significant(t.max)))
                    .collect(),
            ),
            ("variation [N m]", each(m.torque_variation.as_slice())),
        ];
        for (i, (quantity, values)) in quantities.into_iter().enumerate() {
            let name = if i == 0 { r.name.clone() } else { String::new() };
            rows.push([name, quantity.to_owned()].into_iter().chain(values).collect());
        }
    }
    let joints: Vec<String> = (1..=N).map(|j| format!("joint {j}")).collect();
    let mut header = vec!["controller", "quantity"];
    header.extend(joints.iter().map(String::as_str));
    Table::new("Joint tracking (e = q - q_r) and torque", &header, rows).with_labels(2)
}

/// The share of steps with a torque at its bound, the use of the position
/// and speed limits (the largest ratio, and the steps beyond a limit, marked
/// as a violation), the steps whose torque is not a QP's optimum (a
/// certified answer out of iterations, or a failed solve; `-` for a law
/// without a QP) and the step-time percentiles.
pub fn step_table<const N: usize, const D: usize>(runs: &[ControllerRun<N, D>]) -> Table {
    let limit = |worst: f64, steps: usize| match steps {
        0 => format!("{worst:.3}"),
        n => format!("{worst:.3} {VIOLATION} {n} steps beyond"),
    };
    let rows = runs
        .iter()
        .map(|r| {
            let m = &r.metrics;
            let (position, speed) = match &m.limit_use {
                Some(u) => (limit(u.position_worst, u.position_steps), limit(u.velocity_worst, u.velocity_steps)),
                None => ("-".to_owned(), "-".to_owned()),
            };
            vec![
                r.name.clone(),
                significant(100.0 * m.saturated_fraction),
                position,
                speed,
                if r.log.report_fields.qp { m.qp_fallback_steps.to_string() } else { "-".to_owned() },
                format!("{:.2} / {:.1} / {:.1}", m.step_time_p50 * 1e6, m.step_time_p99 * 1e6, m.step_time_max * 1e6),
            ]
        })
        .collect();
    let header = [
        "controller",
        "saturated [%]",
        "position use [-]",
        "speed use [-]",
        "QP fallbacks",
        "step p50 / p99 / max [us]",
    ];
    Table::new(
        "Limits and step time (use: largest |q - centre| / half-range and |q'| / limit; 1 at a limit)",
        &header,
        rows,
    )
}

/// What marks a cell that reports a limit violation (drawn as one in HTML).
pub const VIOLATION: &str = "!!";

/// The columns `metrics.csv` adds for a guarded run (from [`FaultSummary`]).
const GUARD_COLUMNS: [&str; 5] =
    ["readings_replaced [-]", "fallback_steps [-]", "held_steps [-]", "clamped_steps [-]", "max_torque_ratio [-]"];

/// `metrics.csv`: one row per controller, the metrics by name, and with a
/// guard what it did.
pub fn metrics_csv<R, const N: usize, const D: usize>(setup: &Setup<R, N, D>, runs: &[ControllerRun<N, D>]) -> String {
    let mut s = String::new();
    if let Some(first) = runs.first() {
        let mut names: Vec<String> = first.metrics.named_values().into_iter().map(|(n, _)| n).collect();
        if setup.guard().is_some() {
            names.extend(GUARD_COLUMNS.map(String::from));
        }
        let _ = writeln!(s, "controller,{}", names.join(","));
    }
    for r in runs {
        let mut values: Vec<String> = r.metrics.named_values().into_iter().map(|(n, v)| format_metric(&n, v)).collect();
        if setup.guard().is_some() {
            let f = FaultSummary::evaluate(&r.log, &setup.faults, &setup.plant_settings.torque_limit);
            values.extend([f.measurement, f.fallback, f.held, f.clamped].map(|c| c.to_string()));
            values.push(format!("{:e}", f.max_torque_ratio));
        }
        let _ = writeln!(s, "{},{}", r.name, values.join(","));
    }
    s
}

/// The dual-mode reports of a run, one per row; `None` when the controller
/// has no dual mode.
pub fn dual_reports<const N: usize, const D: usize>(run: &ControllerRun<N, D>) -> Option<Vec<Option<DualModeReport>>> {
    run.log.report_fields.dual_mode.then(|| run.log.rows.iter().map(|r| r.report.dual_mode).collect())
}

/// Whether a dual-mode report is in the local law.
pub fn is_local(report: &Option<DualModeReport>) -> bool {
    report.is_some_and(|d| d.mode == Mode::LocalLaw)
}

/// The dual-mode table: time in the local law, switches, terminal-constraint
/// relaxations. `None` when no controller runs in dual mode.
pub fn dual_mode_table<const N: usize, const D: usize>(runs: &[ControllerRun<N, D>]) -> Option<Table> {
    let rows: Vec<Vec<String>> = runs
        .iter()
        .filter_map(|r| {
            let modes = dual_reports(r)?;
            let steps = r.log.rows.len();
            let local = r.log.local_law_steps().unwrap_or(0);
            let switches = modes.windows(2).filter(|w| is_local(&w[0]) != is_local(&w[1])).count();
            let relaxations: Vec<f64> = modes
                .iter()
                .filter(|m| !is_local(m))
                .filter_map(|m| m.map(|d| d.relaxation))
                .filter(|x| x.is_finite())
                .collect();
            let relaxed = relaxations.iter().filter(|&&x| x > 1e-6).count();
            let worst = relaxations.iter().copied().fold(0.0, f64::max);
            let first_local =
                modes.iter().position(is_local).map_or("never".into(), |k| format!("{:.3}", r.log.rows[k].t));
            Some(vec![
                r.name.clone(),
                format!("{:.1}", 100.0 * local as f64 / steps.max(1) as f64),
                first_local,
                switches.to_string(),
                format!("{} / {}", relaxed, steps - local),
                format!("{worst:.2e}"),
            ])
        })
        .collect();
    (!rows.is_empty()).then(|| {
        Table::new(
            "Terminal ingredients (terminal mode: the MPC with terminal cost and constraint every step; dual mode: the local law inside the terminal set, the MPC outside)",
            &[
                "controller",
                "local law [%]",
                "first local [s]",
                "switches",
                "relaxed / MPC steps",
                "max relaxation [-]",
            ],
            rows,
        )
    })
}

/// What the guard and the solvers did under the scenario's faults, per
/// controller. `None` when the scenario has no guard.
pub fn fault_table<R, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
) -> Option<Table> {
    setup.guard()?;
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            let s = FaultSummary::evaluate(&r.log, &setup.faults, &setup.plant_settings.torque_limit);
            vec![
                r.name.clone(),
                s.measurement.to_string(),
                format!("{} / {}", s.fallback - s.held, s.held),
                s.clamped.to_string(),
                format!("{} / {}", s.qp_capped, s.qp_failed),
                s.relaxed.to_string(),
                format!("{:.3}", s.max_torque_ratio),
            ]
        })
        .collect();
    let faults: Vec<String> = setup.faults.iter().map(describe_fault).collect();
    let title = if faults.is_empty() { "no faults".to_owned() } else { faults.join("; ") };
    Some(Table::new(
        &format!("Guard ({title})"),
        &[
            "controller",
            "readings replaced",
            "fallback: backup / held",
            "clamped",
            "QP capped / failed",
            "relaxed",
            "max |tau|/limit",
        ],
        rows,
    ))
}

/// One line for a fault: its kind, parameters and window.
pub fn describe_fault(f: &Fault) -> String {
    let kind = match f.kind {
        FaultKind::NanMeasurement => "NaN readings".to_owned(),
        FaultKind::InfiniteMeasurement => "infinite readings".to_owned(),
        FaultKind::DroppedSamples => "every other sample dropped".to_owned(),
        FaultKind::FrozenEncoder => "frozen encoder".to_owned(),
        FaultKind::NoiseBurst { std, .. } => format!("noise burst, std {std}"),
        FaultKind::TorqueLimitDrop { factor } => format!("torque limits x {factor}"),
        FaultKind::ActuationDelay => "one sample of actuation delay".to_owned(),
        FaultKind::SolverError => "every step fails".to_owned(),
        _ => "other".to_owned(),
    };
    let end = if f.end.is_finite() { format!("{} s", f.end) } else { "end".to_owned() };
    format!("{kind} from {} s to {end}", f.start)
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn descriptions_wrap_at_spaces() {
        assert_eq!(super::wrap("a bb ccc dddd", 6), "a bb\nccc\ndddd");
        assert_eq!(super::wrap("abcdefgh ij", 4), "abcdefgh\nij");
    }

    #[test]
    fn figures_keep_three_significant_digits() {
        let cases = [
            (0.0, "0"),
            (1.23456e-4, "0.000123"),
            (1.23456e-5, "1.23e-5"),
            (0.0123456, "0.0123"),
            (1.23456, "1.23"),
            (-12.3456, "-12.3"),
            (123.456, "123"),
            (71436.2, "71436"),
            (f64::NAN, "NaN"),
        ];
        for (v, text) in cases {
            assert_eq!(significant(v), text, "{v}");
        }
    }
}
