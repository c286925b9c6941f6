use std::io::Write;

use crate::engine::RunLog;
use crate::metrics::Metrics;
use crate::reference::Reference;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Writes every time series of a run as CSV, one row per control step, with
/// units in the header: time, true and measured joint state, reference,
/// joint error, commanded and applied torque, end-effector and desired
/// position, exact and estimated contour error, step time and the
/// controller's diagnostics.
///
/// # Errors
/// Any I/O or CSV error of the writer.
pub fn write_csv<W: Write, const N: usize>(
    writer: W,
    log: &RunLog<N, N>,
    reference: &Reference<N, N>,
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
    header.extend(AXES[..N].iter().map(|a| format!("{a} [m]")));
    header.extend(AXES[..N].iter().map(|a| format!("{a}_desired [m]")));
    header.push("contour_error [m]".into());
    header.push("contour_estimate_eq9 [m]".into());
    header.push("step_time [us]".into());
    header.extend(log.diagnostic_names.iter().map(|s| s.to_string()));
    w.write_record(&header)?;
    let mut record: Vec<String> = Vec::with_capacity(header.len());
    for (k, r) in log.rows.iter().enumerate() {
        let reference = reference.at(k);
        record.clear();
        record.push(format!("{:.4}", r.t));
        let push_all = |rec: &mut Vec<String>, v: &[f64]| rec.extend(v.iter().map(|x| format!("{x:.9e}")));
        push_all(&mut record, r.q.as_slice());
        push_all(&mut record, r.qd.as_slice());
        push_all(&mut record, r.q_measured.as_slice());
        push_all(&mut record, reference.joint.q.as_slice());
        push_all(&mut record, reference.joint.qd.as_slice());
        push_all(&mut record, (r.q - reference.joint.q).map(f64::to_degrees).as_slice());
        push_all(&mut record, r.tau_command.as_slice());
        push_all(&mut record, r.tau.as_slice());
        push_all(&mut record, r.position.as_slice());
        push_all(&mut record, reference.task.position.as_slice());
        push_all(&mut record, &[metrics.contour_error[k], metrics.contour_estimate[k]]);
        record.push(format!("{:.3}", r.step_time * 1e6));
        push_all(&mut record, log.diagnostics_of(k));
        w.write_record(&record)?;
    }
    w.flush()?;
    Ok(())
}
