use std::io::Write;

use cesmpc_control::{Mode, Reference, ReportFields, StepReport};

use crate::engine::RunLog;
use crate::metrics::Metrics;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Columns of the QP part of a step report.
const QP_COLUMNS: [&str; 4] =
    ["qp_status [0 optimal, 1 iteration limit, 2 failed]", "qp_iterations [-]", "active_bounds [-]", "qp_time [us]"];
/// Column of the synchronisation error.
const SYNC_COLUMN: &str = "sync_error_norm [rad]";
/// Columns of the dual-mode part of a step report.
const DUAL_COLUMNS: [&str; 3] =
    ["mode [0 mpc, 1 local law]", "terminal_value [delta'P delta]", "terminal_relaxation [-]"];
/// Columns of the guard's part of a step report.
const FAULT_COLUMNS: [&str; 4] = [
    "measurement_fault [0 none, 1 non-finite, 2 stale, 3 jump]",
    "torque_fallback [0 none, 1 controller error, 2 non-finite torque, 3 no state]",
    "torque_held [0/1]",
    "torque_clamped [0/1]",
];

/// The CSV columns (unit in brackets) of the step reports of a controller
/// that fills `fields`, in log order: QP status, iterations, active bounds,
/// solve time; synchronisation error; mode, `δᵀPδ`, relaxation; the
/// guard's measurement fault, fallback and clamp.
pub fn report_columns(fields: ReportFields) -> Vec<&'static str> {
    let mut names = Vec::new();
    if fields.qp {
        names.extend(QP_COLUMNS);
    }
    if fields.sync_error {
        names.push(SYNC_COLUMN);
    }
    if fields.dual_mode {
        names.extend(DUAL_COLUMNS);
    }
    if fields.faults {
        names.extend(FAULT_COLUMNS);
    }
    names
}

/// One step report as `(column, value)` pairs, named as [`report_columns`]
/// (what the CSV log and the Python package show of a step).
pub fn report_record(fields: ReportFields, report: &StepReport) -> Vec<(&'static str, f64)> {
    let mut values = Vec::new();
    report_values(fields, report, &mut values);
    report_columns(fields).into_iter().zip(values).collect()
}

/// The values of [`report_columns`] for one step. A step without a QP (the
/// dual mode's local law) writes status, iterations and active bounds as 0
/// and its local-law time as the solve time; a part a step left out is NaN.
fn report_values(fields: ReportFields, report: &StepReport, out: &mut Vec<f64>) {
    if fields.qp {
        let (status, iterations, active) =
            report.qp.map_or((0.0, 0.0, 0.0), |qp| (qp.status.code(), qp.iterations as f64, qp.active_bounds as f64));
        out.extend([status, iterations, active, report.solve_time.map_or(f64::NAN, |t| t * 1e6)]);
    }
    if fields.sync_error {
        out.push(report.sync_error.unwrap_or(f64::NAN));
    }
    if fields.dual_mode {
        match report.dual_mode {
            Some(d) => out.extend([
                match d.mode {
                    Mode::Mpc => 0.0,
                    Mode::LocalLaw => 1.0,
                },
                d.terminal_value,
                d.relaxation,
            ]),
            None => out.extend([f64::NAN; 3]),
        }
    }
    if fields.faults {
        match report.faults {
            Some(f) => out.extend([
                f.measurement.map_or(0.0, |m| m.code()),
                f.fallback.map_or(0.0, |b| b.code()),
                f64::from(u8::from(f.held)),
                f64::from(u8::from(f.clamped)),
            ]),
            None => out.extend([f64::NAN; 4]),
        }
    }
}

/// How a column is printed in the CSV log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnFormat {
    /// Fixed point with this many decimals (time, step time).
    Fixed(usize),
    /// Scientific with 9 decimals (every other value).
    Scientific,
}

/// One time series of a run: its name with the unit in brackets (the CSV
/// header), one value per control step, and its CSV format.
#[derive(Debug, Clone, PartialEq)]
pub struct LogColumn {
    /// Name and unit, e.g. `q1_true [rad]`.
    pub name: String,
    /// One value per control step.
    pub values: Vec<f64>,
    /// How [`write_csv`] prints it.
    pub format: ColumnFormat,
}

/// Every time series of a run, in CSV order: time, true and measured joint
/// state, reference, joint error, commanded and applied torque,
/// end-effector and desired position, exact and estimated contour error,
/// step time (µs) and the controller's step reports ([`report_columns`]).
pub fn log_columns<const N: usize, const D: usize>(
    log: &RunLog<N, D>,
    reference: &Reference<N, D>,
    metrics: &Metrics<N>,
) -> Vec<LogColumn> {
    let mut columns = Vec::new();
    let mut add = |name: String, format: ColumnFormat, value: &dyn Fn(usize) -> f64| {
        columns.push(LogColumn { name, values: (0..log.rows.len()).map(value).collect(), format });
    };
    let rows = &log.rows;
    add("t [s]".to_owned(), ColumnFormat::Fixed(4), &|k| rows[k].t);
    let per_joint = |fmt: &str, j: usize| fmt.replace('#', &(j + 1).to_string());
    type JointValue<'a> = &'a dyn Fn(usize, usize) -> f64;
    let joints: [(&str, JointValue<'_>); 8] = [
        ("q#_true [rad]", &|k, j| rows[k].q[j]),
        ("qd#_true [rad/s]", &|k, j| rows[k].qd[j]),
        ("q#_measured [rad]", &|k, j| rows[k].q_measured[j]),
        ("q#_ref [rad]", &|k, j| reference.at(k).q[j]),
        ("qd#_ref [rad/s]", &|k, j| reference.at(k).qd[j]),
        ("e#=q-q_ref [deg]", &|k, j| (rows[k].q[j] - reference.at(k).q[j]).to_degrees()),
        ("tau#_command [N m]", &|k, j| rows[k].tau_command[j]),
        ("tau#_applied [N m]", &|k, j| rows[k].tau[j]),
    ];
    for (fmt, value) in joints {
        for j in 0..N {
            add(per_joint(fmt, j), ColumnFormat::Scientific, &|k| value(k, j));
        }
    }
    let axis = |i: usize| AXES.get(i).map_or_else(|| format!("x{}", i + 1), |a| (*a).to_owned());
    for i in 0..D {
        add(format!("{} [m]", axis(i)), ColumnFormat::Scientific, &|k| rows[k].position[i]);
    }
    for i in 0..D {
        add(format!("{}_desired [m]", axis(i)), ColumnFormat::Scientific, &|k| reference.at(k).position[i]);
    }
    add("contour_error [m]".to_owned(), ColumnFormat::Scientific, &|k| metrics.contour_error[k]);
    add("contour_estimate_eq9 [m]".to_owned(), ColumnFormat::Scientific, &|k| metrics.contour_estimate[k]);
    add("step_time [us]".to_owned(), ColumnFormat::Fixed(3), &|k| rows[k].step_time * 1e6);
    let reports: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let mut values = Vec::new();
            report_values(log.report_fields, &r.report, &mut values);
            values
        })
        .collect();
    for (c, name) in report_columns(log.report_fields).into_iter().enumerate() {
        add(name.to_owned(), ColumnFormat::Scientific, &|k| reports[k][c]);
    }
    columns
}

/// Writes every time series of a run ([`log_columns`]) as CSV, one row per
/// control step, with units in the header.
///
/// # Errors
/// Any I/O or CSV error of the writer.
pub fn write_csv<W: Write, const N: usize, const D: usize>(
    writer: W,
    log: &RunLog<N, D>,
    reference: &Reference<N, D>,
    metrics: &Metrics<N>,
) -> Result<(), csv::Error> {
    let columns = log_columns(log, reference, metrics);
    let mut w = csv::Writer::from_writer(writer);
    w.write_record(columns.iter().map(|c| c.name.as_str()))?;
    let mut record: Vec<String> = Vec::with_capacity(columns.len());
    for k in 0..log.rows.len() {
        record.clear();
        record.extend(columns.iter().map(|c| match c.format {
            ColumnFormat::Fixed(decimals) => format!("{:.*}", decimals, c.values[k]),
            ColumnFormat::Scientific => format!("{:.9e}", c.values[k]),
        }));
        w.write_record(&record)?;
    }
    w.flush()?;
    Ok(())
}
