//! The guard: each measurement fault detected and replaced by the
//! prediction, each failed step replaced by the held torque, and (property)
//! every torque finite and within the limits whatever the controller and the
//! sensors do.

use cesmpc_control::{
    Breakdown, ConstantVelocity, Controller, ControllerError, Fallback, GuardSettings, Guarded, HoldTorque, JointState,
    MAX_REJECTED_JUMPS, MeasurementFault, ModelPrediction, Predictor, ReferenceSample, ReferenceWindow, ReportFields,
    Step,
};
use cesmpc_model::{Dynamics, Matrix, Vector, rk4_step};
use nalgebra::Vector2;
use proptest::prelude::*;

const T: f64 = 0.002;

/// Plays back scripted outcomes and records the states it was given.
struct Scripted {
    outcomes: Vec<Result<Vector<2>, ()>>,
    seen: Vec<JointState<2>>,
    limit: Option<Vector<2>>,
    reads: usize,
}

impl Controller<2, 2> for Scripted {
    fn name(&self) -> &str {
        "scripted"
    }
    fn window_len(&self) -> usize {
        self.reads
    }
    fn set_torque_limit(&mut self, limit: &Vector<2>) -> Result<(), ControllerError> {
        self.limit = Some(*limit);
        Ok(())
    }
    fn step(
        &mut self,
        k: usize,
        state: &JointState<2>,
        _: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        self.seen.push(*state);
        match self.outcomes.get(k).copied().unwrap_or(Ok(Vector2::zeros())) {
            Ok(tau) => Ok(Step::torque(tau)),
            Err(()) => Err(ControllerError::Numerical(Breakdown::Injected { step: k })),
        }
    }
}

fn sample() -> ReferenceSample<2, 2> {
    let z = Vector2::zeros();
    ReferenceSample { q: z, qd: z, qdd: z, position: z, tangent: Vector2::new(1.0, 0.0) }
}

fn guarded(outcomes: Vec<Result<Vector<2>, ()>>) -> Guarded<Scripted, 2> {
    let inner = Scripted { outcomes, seen: Vec::new(), limit: None, reads: 1 };
    Guarded::new(inner, GuardSettings::new(T, Vector2::new(10.0, 1.0))).unwrap()
}

fn state(q: [f64; 2], qd: [f64; 2]) -> JointState<2> {
    JointState { q: Vector2::from(q), qd: Vector2::from(qd) }
}

#[test]
fn bad_readings_are_replaced_by_the_constant_velocity_prediction() {
    let mut g = guarded(vec![]);
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    let good = state([0.1, 0.2], [1.0, -1.0]);
    let step = g.step(0, &good, &w).unwrap();
    assert_eq!(step.report.faults.unwrap().measurement, None);
    let predicted = state([0.1 + T, 0.2 - T], [1.0, -1.0]);
    // NaN, a repeated position while moving, a jump: each replaced by the prediction.
    let cases = [
        (state([f64::NAN, 0.2], [1.0, -1.0]), MeasurementFault::NonFinite),
        (state([0.1, 0.2], [1.0, -1.0]), MeasurementFault::Stale),
        (state([0.1 + T + 0.06, 0.2 - T], [1.0, -1.0]), MeasurementFault::Jump),
    ];
    for (k, (reading, fault)) in cases.into_iter().enumerate() {
        let mut g = guarded(vec![]);
        g.step(0, &good, &w).unwrap();
        let step = g.step(1, &reading, &w).unwrap();
        let report = step.report.faults.unwrap();
        assert_eq!(report.measurement, Some(fault), "case {k}");
        assert_eq!(report.counts.measurement, 1);
        let seen = g.inner().seen[1];
        assert!((seen.q - predicted.q).amax() < 1e-15 && seen.qd == predicted.qd, "case {k}: {seen:?}");
    }
    // A reading within the threshold passes unchanged.
    let near = state([0.1 + T + 0.04, 0.2 - T], [1.0, -1.0]);
    g.step(1, &near, &w).unwrap();
    assert_eq!(g.inner().seen[1], near);
}

/// A reading repeated several times in a row while the arm moves is stale
/// every time, and the state given advances along the prediction; a reading
/// that moves again is accepted.
#[test]
fn every_repeat_of_a_stale_reading_is_detected() {
    let mut g = guarded(vec![]);
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    let good = state([0.1, 0.2], [1.0, -1.0]);
    g.step(0, &good, &w).unwrap();
    for k in 1..=6 {
        let report = g.step(k, &good, &w).unwrap().report.faults.unwrap();
        assert_eq!(report.measurement, Some(MeasurementFault::Stale), "repeat {k}");
        assert_eq!(report.counts.measurement, k as u32);
        let seen = g.inner().seen[k];
        let expected = state([0.1 + k as f64 * T, 0.2 - k as f64 * T], [1.0, -1.0]);
        assert!((seen.q - expected.q).amax() < 1e-14, "repeat {k}: {seen:?}");
    }
    let fresh = state([0.1 + 7.0 * T, 0.2 - 7.0 * T], [1.0, -1.0]);
    assert_eq!(g.step(7, &fresh, &w).unwrap().report.faults.unwrap().measurement, None);
}

/// With an encoder resolution, a repeated count of an arm moving less than
/// a count per period is a good reading; one moving faster is stale.
#[test]
fn a_repeated_count_of_a_slow_arm_is_not_stale() {
    let settings =
        GuardSettings { resolution: Vector2::repeat(1e-3), ..GuardSettings::new(T, Vector2::new(10.0, 1.0)) };
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    for (qd, stale) in [([0.1, -0.2], false), ([0.1, -0.6], true)] {
        let inner = Scripted { outcomes: vec![], seen: Vec::new(), limit: None, reads: 1 };
        let mut g = Guarded::new(inner, settings).unwrap();
        let reading = state([0.1, 0.2], qd);
        g.step(0, &reading, &w).unwrap();
        let fault = g.step(1, &reading, &w).unwrap().report.faults.unwrap().measurement;
        assert_eq!(fault.is_some(), stale, "qd = {qd:?}: {fault:?}");
    }
}

#[test]
fn a_persistent_jump_is_accepted_after_the_rejection_limit() {
    let mut g = guarded(vec![]);
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    g.step(0, &state([0.0, 0.0], [0.0, 0.0]), &w).unwrap();
    let moved = state([0.5, 0.0], [0.0, 0.0]);
    let faults: Vec<_> =
        (1..=MAX_REJECTED_JUMPS as usize + 2).map(|k| g.step(k, &moved, &w).unwrap().report.faults.unwrap()).collect();
    let rejected = faults.iter().take_while(|f| f.measurement == Some(MeasurementFault::Jump)).count();
    assert_eq!(rejected, MAX_REJECTED_JUMPS as usize);
    assert_eq!(faults[rejected].measurement, None, "then trusted");
    assert_eq!(*g.inner().seen.last().unwrap(), moved);
}

#[test]
fn a_failed_step_holds_the_last_torque_and_torques_are_clamped() {
    let big = Vector2::new(30.0, -0.5);
    let outcomes = vec![Ok(Vector2::new(2.0, 0.5)), Err(()), Ok(Vector2::new(f64::NAN, 0.0)), Ok(big)];
    let mut g = guarded(outcomes);
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    let mut torques = Vec::new();
    let mut reports = Vec::new();
    for k in 0..4 {
        let s = state([0.001 * k as f64, 0.0], [0.5, 0.0]);
        let step = g.step(k, &s, &w).unwrap();
        torques.push(step.torque);
        reports.push(step.report.faults.unwrap());
    }
    assert_eq!(torques[1], Vector2::new(2.0, 0.5));
    assert_eq!(reports[1].fallback, Some(Fallback::ControllerError));
    assert_eq!(torques[2], Vector2::new(2.0, 0.5));
    assert_eq!(reports[2].fallback, Some(Fallback::NonFiniteTorque));
    assert_eq!(torques[3], Vector2::new(10.0, -0.5));
    assert!(reports[3].clamped && reports[3].fallback.is_none());
    assert_eq!((reports[3].counts.fallback, reports[3].counts.clamped), (2, 1));
    assert_eq!(g.counts(), reports[3].counts, "the counts since the start are the last report's");
    // A lower limit from the drive: passed on to the controller and clamped to.
    let low = Vector2::new(5.0, 0.2);
    Controller::<2, 2>::set_torque_limit(&mut g, &low).unwrap();
    assert_eq!(g.inner().limit, Some(low));
    let step = g.step(4, &state([0.004, 0.0], [0.5, 0.0]), &w).unwrap();
    assert_eq!(step.torque, Vector2::zeros());
    assert!(Controller::<2, 2>::set_torque_limit(&mut g, &Vector2::new(f64::NAN, 1.0)).is_err());
    // A first reading that is not finite: no state to predict from, zero torque.
    let mut g = guarded(vec![]);
    let step = g.step(0, &state([f64::NAN, 0.0], [0.0, 0.0]), &w).unwrap();
    assert_eq!(step.torque, Vector2::zeros());
    assert_eq!(step.report.faults.unwrap().fallback, Some(Fallback::NoState));
    assert!(g.inner().seen.is_empty(), "the controller never saw the NaN");
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -50.0..50.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever the controller returns and the sensors read, the guard's
    /// torque is finite and within the limits, and the controller is only
    /// ever given finite states.
    #[test]
    fn every_torque_is_finite_and_within_the_limits(
        script in prop::collection::vec(prop::option::of((value(), value())), 1..40),
        readings in prop::collection::vec((value(), value(), value(), value()), 1..40),
    ) {
        let outcomes = script.iter().map(|o| o.map(|(a, b)| Vector2::new(a, b)).ok_or(())).collect();
        let mut g = guarded(outcomes);
        let samples = [sample()];
        let w = ReferenceWindow::new(&samples).unwrap();
        for (k, (a, b, c, d)) in readings.iter().enumerate() {
            let step = g.step(k, &state([*a, *b], [*c, *d]), &w).unwrap();
            prop_assert!(step.torque[0].abs() <= 10.0 && step.torque[1].abs() <= 1.0, "{:?}", step.torque);
        }
        prop_assert!(g.inner().seen.iter().all(|s| s.validate().is_ok()));
    }
}

/// A window shorter than the wrapped controller reads is the caller's
/// mistake: the guard returns the error instead of hiding it behind a
/// fallback torque, and the inner controller is not stepped.
#[test]
fn the_guard_refuses_a_short_window_instead_of_falling_back() {
    let inner = Scripted { outcomes: vec![], seen: Vec::new(), limit: None, reads: 3 };
    let mut g = Guarded::new(inner, GuardSettings::new(T, Vector2::new(10.0, 1.0))).unwrap();
    let samples = [sample(), sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    let e = g.step(0, &state([0.1, 0.2], [0.0, 0.0]), &w).unwrap_err();
    assert!(e.to_string().contains("reads 3 samples"), "{e}");
    assert!(g.step(0, &state([0.1, 0.2], [0.0, 0.0]), &w.holding_last()).is_ok());
    assert_eq!(g.inner().seen.len(), 1, "the refused step did not reach the controller");
}

/// Records `prepare` and refuses it.
struct Preparing {
    prepared: usize,
}

impl Controller<2, 2> for Preparing {
    fn name(&self) -> &str {
        "preparing"
    }
    fn report_fields(&self) -> ReportFields {
        ReportFields { qp: true, ..ReportFields::NONE }
    }
    fn prepare(&mut self, _: &JointState<2>, _: &ReferenceWindow<'_, 2, 2>) -> Result<(), ControllerError> {
        self.prepared += 1;
        Err(ControllerError::Numerical(Breakdown::NoLaw))
    }
    fn step(&mut self, _: usize, _: &JointState<2>, _: &ReferenceWindow<'_, 2, 2>) -> Result<Step<2>, ControllerError> {
        Ok(Step::torque(Vector2::zeros()))
    }
}

/// The guard keeps the controller's name, adds its fault report to the
/// controller's fields, and has it prepare (a failure there is not the
/// arm's fault: the first step meets it and falls back); without a backup
/// law it holds the torque (`hold`, whose own step always fails).
#[test]
fn the_guard_passes_on_the_name_fields_and_preparation() {
    let mut g = Guarded::new(Preparing { prepared: 0 }, GuardSettings::new(T, Vector2::new(10.0, 1.0))).unwrap();
    assert_eq!(g.name(), "preparing");
    assert_eq!(g.report_fields(), ReportFields { qp: true, faults: true, ..ReportFields::NONE });
    let samples = [sample()];
    let w = ReferenceWindow::new(&samples).unwrap();
    assert!(g.prepare(&state([0.0, 0.0], [0.0, 0.0]), &w).is_ok());
    assert_eq!(g.inner().prepared, 1);
    let mut hold = HoldTorque;
    assert_eq!(Controller::<2, 2>::name(&hold), "hold");
    assert!(Controller::<2, 2>::step(&mut hold, 0, &state([0.0, 0.0], [0.0, 0.0]), &w).is_err());
}

/// A unit point mass per joint under the largest finite gravity: each RK4
/// stage is finite, their sum is not.
struct Overflowing;

impl Dynamics<2> for Overflowing {
    fn mass_matrix(&self, _: &Vector<2>) -> Matrix<2> {
        Matrix::<2>::identity()
    }
    fn coriolis_matrix(&self, _: &Vector<2>, _: &Vector<2>) -> Matrix<2> {
        Matrix::<2>::zeros()
    }
    fn gravity(&self, _: &Vector<2>) -> Vector<2> {
        Vector2::new(f64::MAX, 0.0)
    }
    fn potential_energy(&self, _: &Vector<2>) -> f64 {
        0.0
    }
}

/// The model's prediction is RK4 over the period where it stays finite,
/// and the constant-velocity prediction where it does not.
#[test]
fn the_model_prediction_falls_back_to_constant_velocity_where_it_overflows() {
    let arm = crate::reference::arm();
    let tau = Vector2::new(0.5, -0.1);
    let calm = state([0.3, 0.8], [1.0, -2.0]);
    let f = |q: &Vector<2>, qd: &Vector<2>| arm.forward_dynamics(q, qd, &tau);
    let (q, qd) = rk4_step(f, &calm.q, &calm.qd, T).unwrap();
    assert_eq!(ModelPrediction(arm).predict(&calm, &tau, T), JointState { q, qd });
    let next = ModelPrediction(Overflowing).predict(&calm, &tau, T);
    assert_eq!(next, ConstantVelocity.predict(&calm, &tau, T), "{next:?}");
}
