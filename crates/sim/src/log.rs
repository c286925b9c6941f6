use std::io::Write;

use cesmpc_control::Reference;

use crate::engine::RunLog;
use crate::metrics::Metrics;

const AXES: [&str; 3] = ["x", "y", "z"];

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
/// step time (µs) and the controller's step reports
/// ([`cesmpc_control::ReportFields::columns`]).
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
            r.report.write_values(log.report_fields, &mut values);
            values
        })
        .collect();
    for (c, name) in log.report_fields.columns().into_iter().enumerate() {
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
