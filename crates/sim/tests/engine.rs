//! The closed-loop engine and the metrics on small, hand-checkable cases.

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{
    Breakdown, Controller, ControllerError, DualModeReport, JointState, Mode, QpReport, QpStatus, Reference,
    ReferenceWindow, ReportFields, Step, StepReport,
};
use cesmpc_model::{Dynamics, Elbow, JointLimits, Plant, PlantSettings, TwoLinkArm, TwoLinkParams, Vector};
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
    let settings = PlantSettings::new(T, 10, Vector2::new(10.0, 1.0));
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
    match log.outcome {
        Outcome::Failed { t, .. } => assert!((t - 10.0 * T).abs() < 1e-15, "failed at {t}"),
        Outcome::Completed => panic!("20 steps on 10 samples completed"),
    }
    // As many steps as samples is a whole run.
    let log = simulate(&mut plant(r.at(0).q), &mut Feedforward { fail_at: None }, &r, 10);
    assert_eq!((log.rows.len(), log.outcome), (10, Outcome::Completed));
    // Eleven steps, the odd ones in the local law: five of them.
    let r = reference(11);
    let log = simulate(&mut plant(r.at(0).q), &mut Feedforward { fail_at: None }, &r, 11);
    assert_eq!(log.local_law_steps(), Some(5));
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
    // Beyond one kind of limit alone is not within; exactly at a speed limit is.
    assert!(!LimitUse { position_steps: 0, velocity_steps: 1, ..used }.within());
    assert!(!LimitUse { position_steps: 1, velocity_steps: 0, ..used }.within());
    let at_peak = JointLimits { velocity: Vector::<2>::new(f64::INFINITY, peak), ..self::limits() };
    assert_eq!(LimitUse::of(&log, &at_peak).velocity_steps, 0);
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

/// The named metrics are the columns of `metric_columns`, in order, each
/// with its field's value (counts as counts, a missing limit use as NaN).
#[test]
fn the_named_metrics_are_the_columns_with_their_values() {
    let r = reference(301);
    let mut p = plant(r.at(0).q + Vector2::new(0.02, 0.0));
    let log = simulate(&mut p, &mut Feedforward { fail_at: None }, &r, 300);
    let settings = MetricSettings { settling_window: 0.2, contour_tolerance: 1e-3, path_resolution: 1024 };
    let m = Metrics::evaluate(&log, &r, &circle(), Some(&limits()), &settings);
    let named = m.named_values();
    let names: Vec<&str> = named.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, cesmpc_sim::metric_columns(2).iter().map(String::as_str).collect::<Vec<_>>());
    let value = |name: &str| named.iter().find(|(n, _)| n.starts_with(name)).map(|(_, v)| *v).unwrap();
    assert_eq!(value("completed").to_bits(), 1.0_f64.to_bits());
    assert_eq!(value("contour_rms [").to_bits(), m.contour_rms.to_bits());
    assert_eq!(value("contour_max_settled").to_bits(), m.contour_max_settled.to_bits());
    assert_eq!(value("step_time_p99").to_bits(), m.step_time_p99.to_bits());
    assert!(m.contour_rms > 0.0 && m.contour_max_settled > 0.0 && m.step_time_p99 > 0.0);
    let without_limits = Metrics::evaluate(&log, &r, &circle(), None, &settings);
    let position_steps = without_limits.named_values().into_iter().find(|(n, _)| n.starts_with("position_limit_steps"));
    assert!(position_steps.is_some_and(|(_, v)| v.is_nan()));
}

/// The engine prepares the controller once, before its first step, at the
/// plant's true start and the first window (and not for a run of no step).
#[test]
fn the_engine_prepares_the_controller_at_the_start() {
    /// Records its preparations, then holds a torque.
    #[derive(Default)]
    struct Prepared {
        at: Vec<(JointState<2>, usize)>,
        steps_before: Vec<usize>,
        steps: usize,
    }
    impl Controller<2, 2> for Prepared {
        fn name(&self) -> &str {
            "prepared"
        }
        fn prepare(
            &mut self,
            state: &JointState<2>,
            window: &ReferenceWindow<'_, 2, 2>,
        ) -> Result<(), ControllerError> {
            self.at.push((*state, window.len()));
            self.steps_before.push(self.steps);
            Ok(())
        }
        fn step(
            &mut self,
            _: usize,
            _: &JointState<2>,
            _: &ReferenceWindow<'_, 2, 2>,
        ) -> Result<Step<2>, ControllerError> {
            self.steps += 1;
            Ok(Step::torque(Vector2::zeros()))
        }
    }
    let r = reference(11);
    let start = r.at(0).q + Vector2::new(0.01, -0.02);
    let mut controller = Prepared::default();
    simulate(&mut plant(start), &mut controller, &r, 0);
    assert!(controller.at.is_empty(), "prepared for a run of no step");
    simulate(&mut plant(start), &mut controller, &r, 10);
    assert_eq!(controller.steps_before, vec![0]);
    assert_eq!(controller.at.len(), 1);
    let (state, len) = controller.at[0];
    assert_eq!((state.q, state.qd, len), (start, Vector2::zeros(), 1));
    assert_eq!(controller.steps, 10);
}

/// The metrics of a hand-made log of four rows, 0.5 s apart, against the
/// first four samples of the reference: joint errors (degrees: mean of the absolute values, mean,
/// largest), torque ranges (over the first second and the whole run) and
/// variation, saturated fraction, mean step time, and the settle time (the
/// row after the last one out of tolerance), each known by hand.
#[test]
fn the_metrics_of_a_hand_made_log_are_known() {
    use cesmpc_sim::{LogRow, RunLog};
    let r = reference(4);
    let offsets = [Vector2::new(1.0, -2.0), Vector2::new(-3.0, 0.5), Vector2::new(0.0, 1.0), Vector2::new(2.0, 0.0)];
    let taus = [Vector2::new(1.0, 0.2), Vector2::new(-2.0, 0.1), Vector2::new(0.5, -0.3), Vector2::new(0.0, 0.0)];
    // Off the path by 2 mm at rows 0 and 2 (the tolerance is 1 mm): settled from row 3.
    let off = [0.002, 0.0, 0.002, 0.0];
    let rows: Vec<LogRow<2, 2>> = (0..4)
        .map(|i| {
            // Row i is compared with reference sample i; its time is 0.5 i s.
            let sample = r.at(i);
            let outward = (sample.position - circle_center()).normalize();
            LogRow {
                t: 0.5 * i as f64,
                q: sample.q + offsets[i].map(f64::to_radians),
                qd: Vector2::zeros(),
                q_measured: sample.q,
                tau_command: taus[i],
                tau: taus[i],
                saturated: i == 1,
                position: sample.position + outward * off[i],
                step_time: [1e-6, 3e-6, 2e-6, 6e-6][i],
                report: StepReport::default(),
            }
        })
        .collect();
    let log =
        RunLog { controller: "hand".into(), report_fields: ReportFields::NONE, rows, outcome: Outcome::Completed };
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 4096 };
    let m = Metrics::evaluate(&log, &r, &circle(), None, &settings);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
    assert!(
        close(m.joint_error_mean_abs.x, 1.5) && close(m.joint_error_mean_abs.y, 0.875),
        "{}",
        m.joint_error_mean_abs
    );
    assert!(close(m.joint_error_mean.x, 0.0) && close(m.joint_error_mean.y, -0.125), "{}", m.joint_error_mean);
    assert!(close(m.joint_error_max.x, 3.0) && close(m.joint_error_max.y, 2.0), "{}", m.joint_error_max);
    // Rows at 0, 0.5, 1 and 1.5 s: the first second (t < 1 s) holds the first two.
    let first = m.torque_first_second;
    let bits = |v: [f64; 4]| v.map(f64::to_bits);
    assert_eq!(bits([first[0].min, first[0].max, first[1].min, first[1].max]), bits([-2.0, 1.0, 0.1, 0.2]));
    let range = m.torque_range;
    assert_eq!(bits([range[0].min, range[0].max, range[1].min, range[1].max]), bits([-2.0, 1.0, -0.3, 0.2]));
    assert!(close(m.torque_variation.x, 3.0 + 2.5 + 0.5) && close(m.torque_variation.y, 0.1 + 0.4 + 0.3));
    assert!(close(m.saturated_fraction, 0.25) && close(m.step_time_mean, 3e-6));
    assert_eq!(m.settle_time, Some(log.rows[3].t));
    // The settled metrics are over the rows from the settling window, t >= 1 s: rows 2 and 3.
    assert!(close(m.contour_max_settled, 0.002) && close(m.contour_rms_settled, 0.002 / 2.0_f64.sqrt()));
    assert!(close(m.contour_max, 0.002) && close(m.contour_rms, (2.0 * 0.002_f64.powi(2) / 4.0).sqrt()));
    // Off the circle along its normal, the estimate of eq. (9) is the offset too.
    assert!(close(m.estimate_max, 0.002) && close(m.estimate_rms, m.contour_rms), "{}", m.estimate_max);
    assert!(m.completed && m.limit_use.is_none());
}

fn circle_center() -> Vector2<f64> {
    Vector2::new(0.25, 0.05)
}

/// The log's columns: per joint, numbered from 1, the joint error in
/// degrees (`q - q_ref`) and the step time in microseconds.
#[test]
fn the_log_columns_are_numbered_from_one_in_their_units() {
    let r = reference(5);
    let start = r.at(0).q + Vector2::new(0.01, -0.02);
    let log = simulate(&mut plant(start), &mut Feedforward { fail_at: None }, &r, 5);
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 64 };
    let m = Metrics::evaluate(&log, &r, &circle(), None, &settings);
    let columns = cesmpc_sim::log_columns(&log, &r, &m);
    let column = |name: &str| columns.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no column {name}"));
    assert_eq!(column("q1_true [rad]").values[0].to_bits(), start.x.to_bits());
    assert_eq!(column("q2_true [rad]").values[0].to_bits(), start.y.to_bits());
    let error = column("e2=q-q_ref [deg]").values[0];
    assert!((error - (-0.02_f64).to_degrees()).abs() < 1e-12, "{error}");
    let time = column("step_time [us]").values[3];
    assert!((time - log.rows[3].step_time * 1e6).abs() < 1e-9 && time > 0.0, "{time}");
}
