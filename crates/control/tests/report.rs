//! The step report's log schema: each code is the one its column's legend
//! gives it, and a step's values line up with the columns, in their units.

use cesmpc_control::{
    DualModeReport, Fallback, FaultCounts, FaultReport, MeasurementFault, Mode, QpReport, QpStatus, ReportFields,
    StepReport,
};

/// The legend of a column, `name [0 a, 1 b, ...]`, as `(code, label)`.
fn legend(column: &str) -> Vec<(f64, String)> {
    let inside = column.split_once('[').and_then(|(_, rest)| rest.strip_suffix(']')).expect("a legend in brackets");
    inside
        .split(", ")
        .map(|entry| {
            let (code, label) = entry.split_once(' ').expect("a code and a label");
            (code.parse().expect("a numeric code"), label.to_owned())
        })
        .collect()
}

/// The label that the column of `code`'s field gives it.
fn label(column: &str, code: f64) -> String {
    legend(column).into_iter().find(|(c, _)| c.to_bits() == code.to_bits()).map(|(_, l)| l).unwrap_or_default()
}

const ALL: ReportFields = ReportFields { qp: true, sync_error: true, dual_mode: true, faults: true };

#[test]
fn each_code_is_the_one_its_columns_legend_gives() {
    let columns = ALL.columns();
    let column = |prefix: &str| *columns.iter().find(|c| c.starts_with(prefix)).expect(prefix);
    for (status, expected) in [
        (QpStatus::Optimal, "optimal"),
        (QpStatus::MaxIterations, "out of iterations: iterate"),
        (QpStatus::Failed, "failed"),
        (QpStatus::LocalLaw, "out of iterations: local law"),
        (QpStatus::ShiftedPlan, "out of iterations: shifted plan"),
        (QpStatus::ClampedLaw, "out of iterations: clamped local law"),
    ] {
        assert_eq!(label(column("qp_status"), status.code()), expected, "{status:?}");
        assert_eq!(status.is_fallback(), status != QpStatus::Optimal, "{status:?}");
    }
    for (mode, expected) in [(Mode::Mpc, "mpc"), (Mode::LocalLaw, "local law")] {
        assert_eq!(label(column("mode"), mode.code()), expected, "{mode:?}");
    }
    for (fault, expected) in [
        (MeasurementFault::NonFinite, "non-finite"),
        (MeasurementFault::Stale, "stale"),
        (MeasurementFault::Jump, "jump"),
    ] {
        assert_eq!(label(column("measurement_fault"), fault.code()), expected, "{fault:?}");
    }
    for (fallback, expected) in [
        (Fallback::ControllerError, "controller error"),
        (Fallback::NonFiniteTorque, "non-finite torque"),
        (Fallback::NoState, "no state"),
    ] {
        assert_eq!(label(column("torque_fallback"), fallback.code()), expected, "{fallback:?}");
    }
    assert_eq!(label(column("measurement_fault"), 0.0), "none");
    assert_eq!(label(column("torque_fallback"), 0.0), "none");
}

#[test]
fn a_steps_values_line_up_with_its_columns_in_their_units() {
    let report = StepReport {
        qp: Some(QpReport { status: QpStatus::ShiftedPlan, iterations: 7, active_bounds: 3 }),
        solve_time: Some(125e-6),
        sync_error: Some(0.25),
        dual_mode: Some(DualModeReport { mode: Mode::LocalLaw, terminal_value: 0.5, relaxation: 0.0 }),
        faults: Some(FaultReport {
            measurement: Some(MeasurementFault::Stale),
            fallback: None,
            held: true,
            clamped: false,
            counts: FaultCounts::default(),
        }),
    };
    let record = report.record(ALL);
    let expected = [4.0, 7.0, 3.0, 125.0, 0.25, 1.0, 0.5, 0.0, 2.0, 0.0, 1.0, 0.0];
    assert_eq!(record.len(), 12);
    for ((column, value), (name, want)) in record.iter().zip(ALL.columns().into_iter().zip(expected)) {
        assert_eq!(*column, name);
        assert!((value - want).abs() <= 1e-9 * want.abs(), "{column}: {value} vs {want}");
    }
    assert!(ALL.columns()[3].ends_with("[us]"), "{}", ALL.columns()[3]);
    // Only the chosen parts, in the same order; a part the step left out is NaN.
    let some = ReportFields { sync_error: true, faults: true, ..ReportFields::NONE };
    assert_eq!(some.columns().len(), 5);
    let mut values = Vec::new();
    StepReport { sync_error: Some(0.25), ..StepReport::default() }.write_values(some, &mut values);
    assert_eq!(values[0].to_bits(), 0.25f64.to_bits());
    assert!(values.len() == 5 && values[1..].iter().all(|v| v.is_nan()), "{values:?}");
    assert!(ReportFields::NONE.columns().is_empty());
}
