//! Each injected fault does what its documentation says, seen from the
//! controller (what it is given) and from the plant (what it applies).

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{
    Controller, ControllerError, GuardSettings, Guarded, JointState, ModelPrediction, Reference, ReferenceWindow, Step,
};
use cesmpc_model::{Elbow, Plant, PlantSettings, TwoLinkArm, TwoLinkParams, Vector};
use cesmpc_sim::{FailingSteps, Fault, FaultKind, FaultSummary, Outcome, RunLog, simulate, simulate_with_faults};
use nalgebra::Vector2;

const T: f64 = 0.002;
const STEPS: usize = 200;
/// The faults act over samples 50..100.
const START: f64 = 50.0 * T;
const END: f64 = 100.0 * T;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn reference() -> Reference<2, 2> {
    let arm = arm();
    let path = PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 };
    Reference::from_inverse_kinematics(
        &Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } },
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        T,
        STEPS + 1,
    )
    .unwrap()
}

fn plant() -> Plant<TwoLinkArm, 2> {
    let settings = PlantSettings::new(T, 4, Vector2::new(10.0, 1.0));
    let r = reference();
    Plant::new(arm(), settings, r.at(0).q, r.at(0).qd).unwrap()
}

/// Records what it is given and commands a torque that changes every step
/// (so that a delay is visible), or fails on a NaN reading.
#[derive(Default)]
struct Recorder {
    seen: Vec<JointState<2>>,
    limits: Vec<(usize, Vector<2>)>,
}

impl Controller<2, 2> for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn set_torque_limit(&mut self, limit: &Vector<2>) -> Result<(), ControllerError> {
        self.limits.push((self.seen.len(), *limit));
        Ok(())
    }
    fn step(
        &mut self,
        k: usize,
        state: &JointState<2>,
        _: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        state.validate()?;
        self.seen.push(*state);
        Ok(Step::torque(Vector2::new(2.0 + 0.01 * k as f64, 0.3 + 0.001 * k as f64)))
    }
}

fn run(kind: FaultKind) -> (RunLog<2, 2>, Recorder, RunLog<2, 2>) {
    let r = reference();
    let mut clean = Recorder::default();
    let clean_log = simulate(&mut plant(), &mut clean, &r, STEPS);
    let mut c = Recorder::default();
    let log = simulate_with_faults(&mut plant(), &mut c, &r, STEPS, &[Fault { kind, start: START, end: END }]);
    (log, c, clean_log)
}

fn inside(k: usize) -> bool {
    (50..100).contains(&k)
}

#[test]
fn an_unguarded_controller_stops_at_the_first_nan_reading() {
    let (log, c, _) = run(FaultKind::NanMeasurement);
    assert_eq!(c.seen.len(), 50);
    assert!(
        matches!(&log.outcome, Outcome::Failed { t, reason } if (*t - START).abs() < 1e-12 && reason.contains("finite"))
    );
}

#[test]
fn dropped_samples_repeat_the_previous_reading_on_every_other_sample() {
    let (log, c, clean) = run(FaultKind::DroppedSamples);
    assert_eq!(log.outcome, Outcome::Completed);
    for k in 1..STEPS {
        let expected_repeat = inside(k) && k % 2 == 1;
        assert_eq!(c.seen[k] == c.seen[k - 1], expected_repeat, "sample {k}");
    }
    // The plant is unaffected before the fault.
    assert_eq!(log.rows[49].q, clean.rows[49].q);
}

#[test]
fn a_frozen_encoder_holds_the_position_and_keeps_the_velocity_live() {
    let (log, c, _) = run(FaultKind::FrozenEncoder);
    for k in 50..100 {
        assert_eq!(c.seen[k].q, log.rows[50].q, "sample {k}");
        assert_eq!(c.seen[k].qd, log.rows[k].qd, "sample {k}");
    }
    assert_eq!(c.seen[100].q, log.rows[100].q);
}

#[test]
fn a_noise_burst_has_the_given_spread_and_only_in_its_window() {
    let std = 0.01;
    let (log, c, _) = run(FaultKind::NoiseBurst { std, seed: 3 });
    let errors: Vec<f64> =
        (0..STEPS).flat_map(|k| (0..2).map(move |j| (k, j))).map(|(k, j)| c.seen[k].q[j] - log.rows[k].q[j]).collect();
    let in_window: Vec<f64> = errors.iter().enumerate().filter(|(i, _)| inside(i / 2)).map(|(_, e)| *e).collect();
    assert!(errors.iter().enumerate().filter(|(i, _)| !inside(i / 2)).all(|(_, e)| *e == 0.0));
    let rms = (in_window.iter().map(|e| e * e).sum::<f64>() / in_window.len() as f64).sqrt();
    // 100 samples: the RMS of N(0, σ) is within 25 % of σ with overwhelming probability.
    assert!((rms / std - 1.0).abs() < 0.25, "rms {rms}");
    // The velocity readings carry the same spread.
    let velocity: Vec<f64> =
        (50..100).flat_map(|k| (0..2).map(move |j| (k, j))).map(|(k, j)| c.seen[k].qd[j] - log.rows[k].qd[j]).collect();
    let rms = (velocity.iter().map(|e| e * e).sum::<f64>() / velocity.len() as f64).sqrt();
    assert!((rms / std - 1.0).abs() < 0.25, "velocity rms {rms}");
}

#[test]
fn an_unguarded_controller_stops_at_the_first_infinite_reading() {
    let (log, c, _) = run(FaultKind::InfiniteMeasurement);
    assert_eq!(c.seen.len(), 50);
    assert!(
        matches!(&log.outcome, Outcome::Failed { t, reason } if (*t - START).abs() < 1e-12 && reason.contains("finite"))
    );
}

#[test]
fn a_torque_limit_drop_saturates_the_plant_and_is_announced() {
    let (log, c, _) = run(FaultKind::TorqueLimitDrop { factor: 0.5 });
    assert_eq!(c.limits, [(50, Vector2::new(5.0, 0.5)), (100, Vector2::new(10.0, 1.0))]);
    for k in 0..STEPS {
        let limit = if inside(k) { 0.5 } else { 1.0 };
        let expected = log.rows[k].tau_command[1].min(limit);
        assert!((log.rows[k].tau[1] - expected).abs() < 1e-15, "sample {k}");
    }
}

#[test]
fn a_step_is_saturated_when_the_drives_clamp_it() {
    // Limits (2, 0.2) N m in the window, where joint 1 asks 2.5..3 N m.
    let (log, _, _) = run(FaultKind::TorqueLimitDrop { factor: 0.2 });
    for (k, row) in log.rows.iter().enumerate() {
        assert_eq!(row.saturated, inside(k), "sample {k}");
    }
}

#[test]
fn an_actuation_delay_applies_the_previous_command() {
    let (log, _, _) = run(FaultKind::ActuationDelay);
    for k in 1..STEPS {
        let expected = if inside(k) { log.rows[k - 1].tau_command } else { log.rows[k].tau_command };
        assert_eq!(log.rows[k].tau, expected, "sample {k}");
        // A delayed torque within the limits is not a saturated one.
        assert!(!log.rows[k].saturated, "sample {k}");
    }
}

#[test]
fn solver_errors_fail_the_steps_of_their_window_and_the_guard_covers_them() {
    let faults = [Fault { kind: FaultKind::SolverError, start: START, end: END }];
    let r = reference();
    let mut failing = FailingSteps::new(Recorder::default(), &faults, T);
    let log = simulate_with_faults(&mut plant(), &mut failing, &r, STEPS, &faults);
    assert!(
        matches!(&log.outcome, Outcome::Failed { t, reason } if (*t - START).abs() < 1e-12 && reason.contains("injected"))
    );
    // Guarded (hold-last fallback): the run completes, 50 fallback steps.
    let inner = FailingSteps::new(Recorder::default(), &faults, T);
    let mut guarded = Guarded::new(inner, GuardSettings::new(T, Vector2::new(10.0, 1.0))).unwrap();
    let log = simulate_with_faults(&mut plant(), &mut guarded, &r, STEPS, &faults);
    assert_eq!(log.outcome, Outcome::Completed);
    let summary = FaultSummary::evaluate(&log, &faults, &Vector2::new(10.0, 1.0));
    assert_eq!((summary.fallback, summary.held, summary.measurement), (50, 50, 0));
    assert_eq!(log.rows[60].tau_command, log.rows[49].tau_command, "the last good torque is held");
    assert!(summary.max_torque_ratio <= 1.0);
}

#[test]
fn the_guard_carries_a_nan_window_on_the_model_prediction() {
    let faults = [Fault { kind: FaultKind::NanMeasurement, start: START, end: END }];
    let r = reference();
    let settings = GuardSettings::new(T, Vector2::new(10.0, 1.0));
    let mut guarded =
        Guarded::with_parts(Recorder::default(), settings, ModelPrediction(arm()), cesmpc_control::HoldTorque).unwrap();
    let log = simulate_with_faults(&mut plant(), &mut guarded, &r, STEPS, &faults);
    assert_eq!(log.outcome, Outcome::Completed);
    let summary = FaultSummary::evaluate(&log, &faults, &Vector2::new(10.0, 1.0));
    assert_eq!((summary.measurement, summary.fallback), (50, 0));
    // Exact model: the prediction stays on the true state (RK4 with one
    // step against the plant's four substeps).
    let seen = &guarded.inner().seen;
    let drift = (50..100).map(|k| (seen[k].q - log.rows[k].q).amax()).fold(0.0, f64::max);
    assert!(drift < 1e-6, "drift {drift} rad");
}

/// A fault's window and parameters are checked, each bound on its own
/// side: a start before 0, an end not after the start (or NaN), a noise
/// burst's spread not positive, a limit drop's factor outside (0, 1]; the
/// values at the edges that are allowed pass.
#[test]
fn a_faults_window_and_parameters_are_checked_at_each_edge() {
    let fault = |kind: FaultKind, start: f64, end: f64| Fault { kind, start, end };
    let noise = |std: f64| FaultKind::NoiseBurst { std, seed: 1 };
    let drop = |factor: f64| FaultKind::TorqueLimitDrop { factor };
    let refused = [
        fault(FaultKind::FrozenEncoder, -1e-9, 1.0),
        fault(FaultKind::FrozenEncoder, 0.5, 0.5),
        fault(FaultKind::FrozenEncoder, 0.5, 0.4),
        fault(FaultKind::FrozenEncoder, 0.5, f64::NAN),
        fault(noise(0.0), 0.0, 1.0),
        fault(noise(-1e-3), 0.0, 1.0),
        fault(drop(0.0), 0.0, 1.0),
        fault(drop(-0.5), 0.0, 1.0),
        fault(drop(1.0 + 1e-12), 0.0, 1.0),
        fault(drop(f64::NAN), 0.0, 1.0),
    ];
    for f in refused {
        assert!(f.validate().is_err(), "{f:?} accepted");
    }
    let accepted = [
        fault(FaultKind::FrozenEncoder, 0.0, 1e-9),
        fault(FaultKind::NanMeasurement, 0.5, f64::INFINITY),
        fault(noise(1e-6), 0.0, 1.0),
        fault(drop(1.0), 0.0, 1.0),
        fault(drop(1e-9), 0.0, 1.0),
    ];
    for f in accepted {
        assert!(f.validate().is_ok(), "{f:?} refused");
    }
}

/// Around a controller, [`FailingSteps`] is that controller for everything
/// but the failing steps: its name, report fields, window, limit and
/// disturbance changes and its preparation reach the inner one.
#[test]
fn failing_steps_forward_everything_but_the_failures() {
    use cesmpc_control::ReportFields;
    use std::cell::RefCell;
    use std::rc::Rc;
    /// What reaches the inner controller.
    #[derive(Default)]
    struct Seen {
        limits: Vec<Vector<2>>,
        disturbances: Vec<Vector<2>>,
        prepared: usize,
    }
    /// Says who it is and records what reaches it.
    struct Inner(Rc<RefCell<Seen>>);
    impl Controller<2, 2> for Inner {
        fn name(&self) -> &str {
            "inner"
        }
        fn report_fields(&self) -> ReportFields {
            ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false }
        }
        fn window_len(&self) -> usize {
            7
        }
        fn set_torque_limit(&mut self, limit: &Vector<2>) -> Result<(), ControllerError> {
            self.0.borrow_mut().limits.push(*limit);
            Err(ControllerError::Unsupported("limits"))
        }
        fn set_disturbance(&mut self, torque: &Vector<2>) -> Result<(), ControllerError> {
            self.0.borrow_mut().disturbances.push(*torque);
            Err(ControllerError::Unsupported("disturbances"))
        }
        fn prepare(&mut self, _: &JointState<2>, _: &ReferenceWindow<'_, 2, 2>) -> Result<(), ControllerError> {
            self.0.borrow_mut().prepared += 1;
            Err(ControllerError::Unsupported("preparing"))
        }
        fn step(
            &mut self,
            _: usize,
            _: &JointState<2>,
            _: &ReferenceWindow<'_, 2, 2>,
        ) -> Result<Step<2>, ControllerError> {
            Ok(Step::torque(Vector2::new(1.0, 0.1)))
        }
    }
    let r = reference();
    let seen = Rc::new(RefCell::new(Seen::default()));
    let solver_error = [Fault { kind: FaultKind::SolverError, start: START, end: END }];
    let mut failing = FailingSteps::new(Inner(Rc::clone(&seen)), &solver_error, T);
    assert_eq!(failing.name(), "inner");
    assert_eq!(failing.report_fields(), ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false });
    assert_eq!(failing.window_len(), 7);
    let v = Vector2::new(3.0, 0.5);
    assert!(matches!(failing.set_torque_limit(&v), Err(ControllerError::Unsupported("limits"))));
    assert!(matches!(failing.set_disturbance(&v), Err(ControllerError::Unsupported("disturbances"))));
    let state = JointState { q: r.at(0).q, qd: r.at(0).qd };
    assert!(matches!(failing.prepare(&state, &r.window(0, 7)), Err(ControllerError::Unsupported("preparing"))));
    let seen = seen.borrow();
    assert_eq!((seen.limits.as_slice(), seen.disturbances.as_slice(), seen.prepared), (&[v][..], &[v][..], 1));
}

/// The fault summary of a hand-made log counts each kind of step once per
/// step that has it (the guard's readings, fallbacks, holds and clamps; QP
/// steps out of iterations whatever answer they took, and failed ones
/// apart; relaxed terminal constraints above 1e-6) and takes the largest
/// command over the limits of its time (here halved over a drop).
#[test]
fn the_fault_summary_of_a_hand_made_log_is_known() {
    use cesmpc_control::{
        DualModeReport, Fallback, FaultReport, MeasurementFault, Mode, QpReport, QpStatus, ReportFields, StepReport,
    };
    use cesmpc_sim::LogRow;
    let guard = |measurement: bool, fallback: bool, held: bool, clamped: bool| FaultReport {
        measurement: measurement.then_some(MeasurementFault::Jump),
        fallback: fallback.then_some(Fallback::ControllerError),
        held,
        clamped,
        counts: Default::default(),
    };
    let qp = |status: QpStatus| QpReport { status, iterations: 3, active_bounds: 0 };
    let dual = |relaxation: f64| DualModeReport { mode: Mode::Mpc, terminal_value: 2.0, relaxation };
    let reports = [
        StepReport {
            faults: Some(guard(true, true, true, false)),
            qp: Some(qp(QpStatus::Optimal)),
            dual_mode: Some(dual(3e-6)),
            ..Default::default()
        },
        StepReport {
            faults: Some(guard(false, true, false, true)),
            qp: Some(qp(QpStatus::LocalLaw)),
            ..Default::default()
        },
        StepReport {
            faults: Some(guard(true, false, false, true)),
            qp: Some(qp(QpStatus::Failed)),
            ..Default::default()
        },
        StepReport { qp: Some(qp(QpStatus::MaxIterations)), dual_mode: Some(dual(2e-6)), ..Default::default() },
        StepReport { qp: Some(qp(QpStatus::ShiftedPlan)), dual_mode: Some(dual(1e-6)), ..Default::default() },
    ];
    // The limits (10, 1) halve from 0.02 s on: at 0.03 s, 2.4 N m on the first joint is 0.48 of 5.
    let commands = [(0.0, 5.0, 0.5), (0.01, -8.0, 0.2), (0.02, 1.0, 0.45), (0.03, 2.4, 0.1), (0.04, 0.0, 0.0)];
    let rows: Vec<LogRow<2, 2>> = reports
        .iter()
        .zip(commands)
        .map(|(report, (t, a, b))| LogRow {
            t,
            q: Vector2::zeros(),
            qd: Vector2::zeros(),
            q_measured: Vector2::zeros(),
            tau_command: Vector2::new(a, b),
            tau: Vector2::new(a, b),
            saturated: false,
            position: Vector2::zeros(),
            step_time: 0.0,
            report: *report,
        })
        .collect();
    let log =
        RunLog { controller: "hand".into(), report_fields: ReportFields::NONE, rows, outcome: Outcome::Completed };
    let drop = [Fault { kind: FaultKind::TorqueLimitDrop { factor: 0.5 }, start: 0.02, end: f64::INFINITY }];
    let s = FaultSummary::evaluate(&log, &drop, &Vector2::new(10.0, 1.0));
    let counts = [s.measurement, s.fallback, s.held, s.clamped, s.qp_capped, s.qp_failed, s.relaxed];
    assert_eq!(counts, [2, 2, 1, 2, 3, 1, 2]);
    // The largest ratio is 0.45 / 0.5 = 0.9 at 0.02 s (0.45 without the drop; 0.8 before it).
    assert!((s.max_torque_ratio - 0.9).abs() < 1e-12, "{}", s.max_torque_ratio);
}
