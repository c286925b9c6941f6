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

/// Writes every time series of a run as CSV, one row per control step, with
/// units in the header: time, true and measured joint state, reference,
/// joint error, commanded and applied torque, end-effector and desired
/// position, exact and estimated contour error, step time and the
/// controller's step reports ([`report_columns`]).
///
/// # Errors
/// Any I/O or CSV error of the writer.
pub fn write_csv<W: Write, const N: usize, const D: usize>(
    writer: W,
    log: &RunLog<N, D>,
    reference: &Reference<N, D>,
    metrics: &Metrics<N>,
) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(writer);
    let mut header = vec!["t [s]".to_owned()];
    let joint = |fmt: &'static str| (1..=N).map(move |j| fmt.replace('#', &j.to_string()));
    header.extend(joint("q#_true [rad]"));
    header.extend(joint("qd#_true [rad/s]"));
    header.extend(joint("q#_measured [rad]"));
    header.extend(joint("q#_ref [rad]"));
    header.extend(joint("qd#_ref [rad/s]"));
    header.extend(joint("e#=q-q_ref [deg]"));
    header.extend(joint("tau#_command [N m]"));
    header.extend(joint("tau#_applied [N m]"));
    let axis = |i: usize| AXES.get(i).map_or_else(|| format!("x{}", i + 1), |a| (*a).to_owned());
    header.extend((0..D).map(|i| format!("{} [m]", axis(i))));
    header.extend((0..D).map(|i| format!("{}_desired [m]", axis(i))));
    header.push("contour_error [m]".into());
    header.push("contour_estimate_eq9 [m]".into());
    header.push("step_time [us]".into());
    header.extend(report_columns(log.report_fields).into_iter().map(String::from));
    w.write_record(&header)?;
    let mut record: Vec<String> = Vec::with_capacity(header.len());
    let mut values = Vec::new();
    for (k, r) in log.rows.iter().enumerate() {
        let reference = reference.at(k);
        record.clear();
        record.push(format!("{:.4}", r.t));
        let push_all = |rec: &mut Vec<String>, v: &[f64]| rec.extend(v.iter().map(|x| format!("{x:.9e}")));
        push_all(&mut record, r.q.as_slice());
        push_all(&mut record, r.qd.as_slice());
        push_all(&mut record, r.q_measured.as_slice());
        push_all(&mut record, reference.q.as_slice());
        push_all(&mut record, reference.qd.as_slice());
        push_all(&mut record, (r.q - reference.q).map(f64::to_degrees).as_slice());
        push_all(&mut record, r.tau_command.as_slice());
        push_all(&mut record, r.tau.as_slice());
        push_all(&mut record, r.position.as_slice());
        push_all(&mut record, reference.position.as_slice());
        push_all(&mut record, &[metrics.contour_error[k], metrics.contour_estimate[k]]);
        record.push(format!("{:.3}", r.step_time * 1e6));
        values.clear();
        report_values(log.report_fields, &r.report, &mut values);
        push_all(&mut record, &values);
        w.write_record(&record)?;
    }
    w.flush()?;
    Ok(())
}
