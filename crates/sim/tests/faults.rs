//! Each injected fault does what its documentation says, seen from the
//! controller (what it is given) and from the plant (what it applies).

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{
    Controller, ControllerError, GuardSettings, Guarded, JointState, ModelPrediction, Reference, ReferenceWindow, Step,
};
use cesmpc_model::{Elbow, Plant, PlantSettings, Sensors, TwoLinkArm, TwoLinkParams, Vector};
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
    let settings = PlantSettings {
        period: T,
        substeps: 4,
        torque_limit: Vector2::new(10.0, 1.0),
        friction: None,
        noise: None,
        sensors: Sensors::default(),
    };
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
