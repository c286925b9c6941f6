//! The closed-loop engine and the metrics on small, hand-checkable cases.

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{
    Breakdown, Controller, ControllerError, DualModeReport, JointState, Mode, QpReport, QpStatus, Reference,
    ReferenceWindow, ReportFields, Step, StepReport,
};
use cesmpc_model::{Dynamics, Elbow, JointLimits, Plant, PlantSettings, Sensors, TwoLinkArm, TwoLinkParams, Vector};
use cesmpc_sim::{LimitUse, MetricSettings, Metrics, Outcome, format_metric, simulate, write_csv};
use nalgebra::Vector2;

const T: f64 = 0.002;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn circle() -> PlanarPath {
    PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 }
}

fn reference(count: usize) -> Reference<2, 2> {
    let arm = arm();
    Reference::from_inverse_kinematics(
        &Trajectory { path: circle(), timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } },
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        T,
        count,
    )
    .unwrap()
}

/// The paper's torque limits without position or speed limits.
fn limits() -> JointLimits<2> {
    JointLimits::torque_only(Vector::<2>::new(10.0, 1.0))
}

fn plant(q0: Vector2<f64>) -> Plant<TwoLinkArm, 2> {
    let settings = PlantSettings {
        period: T,
        substeps: 10,
        torque_limit: Vector2::new(10.0, 1.0),
        friction: None,
        noise: None,
        sensors: Sensors::default(),
    };
    Plant::new(arm(), settings, q0, Vector2::zeros()).unwrap()
}

/// Feedforward of the exact reference torque, with a step report (the sample
/// index as the QP iterations, odd steps in the local law) and a fault
/// injected at a chosen step.
struct Feedforward {
    fail_at: Option<(usize, bool)>,
}

impl Controller<2, 2> for Feedforward {
    fn name(&self) -> &str {
        "feedforward"
    }
    fn report_fields(&self) -> ReportFields {
        ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false }
    }
    fn step(
        &mut self,
        k: usize,
        _state: &JointState<2>,
        window: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        match self.fail_at {
            Some((at, true)) if at == k => return Ok(Step::torque(Vector2::new(f64::NAN, 0.0))),
            Some((at, false)) if at == k => return Err(ControllerError::Numerical(Breakdown::Injected { step: k })),
            _ => {}
        }
        let r = window.current();
        let local = k % 2 == 1;
        let report = StepReport {
            qp: (!local).then_some(QpReport { status: QpStatus::MaxIterations, iterations: k, active_bounds: 3 }),
            solve_time: Some(1e-6),
            sync_error: None,
            dual_mode: Some(DualModeReport {
                mode: if local { Mode::LocalLaw } else { Mode::Mpc },
                terminal_value: 0.5,
                relaxation: 0.25,
            }),
            faults: None,
        };
        Ok(Step { torque: arm().inverse_dynamics(&r.q, &r.qd, &r.qdd), report })
    }
}

#[test]
fn feedforward_from_the_reference_state_tracks_the_path_and_logs_reports() {
    let r = reference(251);
    let mut p = plant(r.at(0).q);
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 250);
    assert_eq!(log.outcome, Outcome::Completed);
    assert_eq!(log.rows.len(), 250);
    assert_eq!(log.rows[8].report.qp.unwrap().iterations, 8);
    assert_eq!(log.rows[7].report.dual_mode.unwrap().mode, Mode::LocalLaw);
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 4096 };
    let m = Metrics::evaluate(&log, &r, &circle(), Some(&limits()), &settings);
    // Open loop on the exact model: only the zero-order hold separates the
    // plant from the reference; over 0.5 s the drift stays below 1 um
    // (measured 0.2 um; open loop is unstable and reaches 8 mm by 2 s).
    assert!(m.contour_max < 1e-6, "{}", m.contour_max);
    assert_eq!(m.settle_time, Some(0.0));
    assert!(m.completed);
    assert!(m.saturated_fraction < 1e-12);
}

#[test]
fn non_finite_torque_and_controller_errors_stop_the_run_with_a_reason() {
    let r = reference(101);
    for (nan, needle) in [(true, "not finite"), (false, "injected")] {
        let mut p = plant(r.at(0).q);
        let log = simulate(&mut p, &mut Feedforward { fail_at: Some((50, nan)) }, &r, 100);
        assert_eq!(log.rows.len(), 50);
        match &log.outcome {
            Outcome::Failed { t, reason } => {
                assert!((t - 0.1).abs() < 1e-12);
                assert!(reason.contains(needle), "{reason}");
            }
            Outcome::Completed => panic!("must fail"),
        }
    }
}

#[test]
fn a_short_reference_is_reported_not_a_panic() {
    let r = reference(10);
    let mut p = plant(r.at(0).q);
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 20);
    assert_eq!(log.rows.len(), 10);
    assert!(matches!(log.outcome, Outcome::Failed { .. }));
}

/// From an initial offset the settle time is the last exit from the
/// tolerance tube, and the settled metrics exclude the window.
#[test]
fn settle_time_and_settled_metrics_follow_their_definitions() {
    let r = reference(1001);
    let mut p = plant(r.at(0).q + Vector2::new(0.02, 0.0));
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 1000);
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 4096 };
    let m = Metrics::evaluate(&log, &r, &circle(), Some(&limits()), &settings);
    let last_out = m.contour_error.iter().rposition(|&e| e > 1e-3);
    match (last_out, m.settle_time) {
        (Some(k), Some(t)) => assert!((t - log.rows[k + 1].t).abs() < 1e-12),
        (Some(k), None) => assert_eq!(k, log.rows.len() - 1),
        (None, s) => assert_eq!(s, Some(0.0)),
    }
    let settled: Vec<f64> = m.contour_error[500..].to_vec();
    let max = settled.iter().copied().fold(0.0, f64::max);
    assert!((m.contour_max_settled - max).abs() < 1e-15);
    assert!(m.contour_max >= m.contour_max_settled);
}

/// The step reports become CSV columns in one place: the declared fields'
/// columns in order, a step without a QP written as status 0 with no
/// iterations, and an undeclared part absent.
#[test]
fn step_reports_become_csv_columns() {
    let r = reference(11);
    let mut p = plant(r.at(0).q);
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 10);
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 64 };
    let m = Metrics::evaluate(&log, &r, &circle(), Some(&limits()), &settings);
    let mut out = Vec::new();
    write_csv(&mut out, &log, &r, &m).unwrap();
    let mut reader = csv::ReaderBuilder::new().has_headers(false).from_reader(out.as_slice());
    let records: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let lines: Vec<Vec<&str>> = records.iter().map(|r| r.iter().collect()).collect();
    let columns = log.report_fields.columns();
    assert_eq!(columns.len(), 7, "QP (4) and dual mode (3), no synchronisation error");
    assert_eq!(log.local_law_steps(), Some(5), "the odd steps of ten");
    let header = &lines[0];
    let first = header.len() - columns.len();
    for (i, c) in columns.iter().enumerate() {
        assert_eq!(header[first + i], *c);
    }
    let mpc_step = &lines[1 + 4][first..];
    assert_eq!(
        mpc_step,
        [
            "1.000000000e0",
            "4.000000000e0",
            "3.000000000e0",
            "1.000000000e0",
            "0.000000000e0",
            "5.000000000e-1",
            "2.500000000e-1"
        ]
    );
    let local_step = &lines[1 + 5][first..];
    assert_eq!(
        local_step,
        [
            "0.000000000e0",
            "0.000000000e0",
            "0.000000000e0",
            "1.000000000e0",
            "1.000000000e0",
            "5.000000000e-1",
            "2.500000000e-1"
        ]
    );
}

/// The limit use counts the steps whose true state is beyond a limit and
/// the worst ratio, against a count made here from the log.
#[test]
fn limit_use_counts_the_steps_beyond_a_limit() {
    let r = reference(301);
    let mut p = plant(r.at(0).q + Vector2::new(0.02, 0.0));
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 300);
    let peak = log.rows.iter().map(|row| row.qd[1].abs()).fold(0.0, f64::max);
    let q0 = log.rows.iter().map(|row| row.q[0]).fold(f64::NEG_INFINITY, f64::max);
    let limits = JointLimits {
        lower: Vector::<2>::new(f64::NEG_INFINITY, -10.0),
        upper: Vector::<2>::new(q0 - 1e-3, 10.0),
        velocity: Vector::<2>::new(f64::INFINITY, 0.5 * peak),
        ..limits()
    };
    let used = LimitUse::of(&log, &limits);
    let fast = log.rows.iter().filter(|row| row.qd[1].abs() > 0.5 * peak).count();
    let high = log.rows.iter().filter(|row| row.q[0] > q0 - 1e-3).count();
    assert!(fast > 0 && high > 0);
    assert_eq!((used.velocity_steps, used.position_steps), (fast, high));
    assert!((used.velocity_worst - 2.0).abs() < 1e-12, "{}", used.velocity_worst);
    assert!((used.position_worst - 1.0 - 1e-3).abs() < 1e-12, "{}", used.position_worst);
    assert!(!used.within());
    assert!(LimitUse::of(&log, &self::limits()).within());
}

#[test]
fn counts_are_written_as_integers_and_other_metrics_read_back_exactly() {
    assert_eq!(format_metric("velocity_limit_steps [-]", 1106.0), "1106");
    assert_eq!(format_metric("completed [0/1]", 1.0), "1");
    assert_eq!(format_metric("velocity_limit_steps [-]", f64::NAN), "NaN");
    assert_eq!(format_metric("velocity_limit_use [-]", 3.0), "3e0");
    for v in [0.1, 1.0 / 3.0, 2.2e-5, 1106.0] {
        assert_eq!(format_metric("contour_rms [m]", v).parse::<f64>().unwrap().to_bits(), v.to_bits());
    }
}
