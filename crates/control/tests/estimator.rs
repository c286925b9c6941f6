//! The estimator in front of a controller, in closed loop on the RK4
//! plant: the delay compensation hands the controller the state at the
//! instant its command acts, a constant input disturbance is estimated as
//! its acceleration `M⁻¹ τ_d` (and a law that cancels it holds its set
//! point), and a controller that takes no disturbance is refused.

use cesmpc_control::{
    Controller, ControllerError, Estimated, EstimatorSettings, JointState, ReferenceSample, ReferenceWindow,
    ReportFields, Step,
};
use cesmpc_model::{Dynamics, Kinematics, Plant, PlantSettings, Sensors, Vector};
use nalgebra::Vector2;

use crate::controller::Distinct;
use crate::reference::arm;

const T: f64 = 0.002;

fn plant_settings(sensors: Sensors<2>) -> PlantSettings<2> {
    // Wide plant limits: the disturbance is added to the command outside
    // the controller's limits.
    PlantSettings { sensors, ..PlantSettings::new(T, 10, Vector2::repeat(1e3)) }
}

/// A reference sample at rest at `q`.
fn rest_at(q: Vector<2>) -> ReferenceSample<2, 2> {
    ReferenceSample {
        q,
        qd: Vector2::zeros(),
        qdd: Vector2::zeros(),
        position: arm().position(&q),
        tangent: Vector2::new(0.0, 1.0),
    }
}

/// A PD law about a swinging set point on the states it is given, which it
/// records; its steps in `failing` fail.
struct Probe {
    states: Vec<JointState<2>>,
    failing: std::ops::Range<usize>,
}

impl Controller<2, 2> for Probe {
    fn name(&self) -> &str {
        "probe"
    }

    fn set_disturbance(&mut self, _: &Vector<2>) -> Result<(), ControllerError> {
        Ok(())
    }

    fn step(
        &mut self,
        k: usize,
        state: &JointState<2>,
        _: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        self.states.push(*state);
        if self.failing.contains(&k) {
            return Err(ControllerError::Numerical(cesmpc_control::Breakdown::Injected { step: k }));
        }
        let t = k as f64 * T;
        let set_point = Vector2::new(0.4 + 0.2 * (3.0 * t).sin(), 1.3 + 0.2 * (5.0 * t).cos());
        let v = (set_point - state.q) * 100.0 - state.qd * 20.0;
        Ok(Step::torque(arm().inverse_dynamics(&state.q, &state.qd, &v)))
    }
}

/// The largest distance of the state the probe is given at step k from the
/// true state at k + a, over 1.5 s with readings `m` samples late and
/// commands acting `a` samples late, when the estimator is told the delays
/// `(told_m, told_a)`; where a step of the probe fails, the drives hold the
/// last command.
fn prediction_error(m: usize, a: usize, told: (usize, usize), failing: std::ops::Range<usize>) -> f64 {
    let sensors = Sensors { delay: m, ..Sensors::default() };
    let start = Vector2::new(0.4, 1.3);
    let mut plant = Plant::new(arm(), plant_settings(sensors), start, Vector2::zeros()).unwrap();
    let settings = EstimatorSettings {
        velocity_std: Some(Vector2::repeat(1e-3)),
        measurement_delay: told.0,
        actuation_delay: told.1,
        ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5))
    };
    let mut estimated = Estimated::new(Probe { states: Vec::new(), failing }, arm(), settings).unwrap();
    let rest = rest_at(start);
    let samples = vec![rest; 4];
    let window = ReferenceWindow::new(&samples).unwrap();
    let mut commands = Vec::new();
    let mut truth = Vec::new();
    for k in 0..750 {
        truth.push(plant.state());
        let (q, qd) = plant.measure();
        let held = commands.last().copied().unwrap_or_else(|| arm().gravity(&start));
        commands.push(estimated.step(k, &JointState { q, qd }, &window).map_or(held, |step| step.torque));
        // The drives apply the command of `a` samples ago (the first one before that).
        plant.step(&commands[k.saturating_sub(a)]).unwrap();
    }
    let given = &estimated.inner().states;
    (250..750 - a).map(|k| (given[k].q - truth[k + a].0).amax()).fold(0.0, f64::max)
}

#[test]
fn delay_compensation_gives_the_state_at_the_instant_the_command_acts() {
    let compensated = prediction_error(2, 1, (2, 1), 0..0);
    let ignored = prediction_error(2, 1, (0, 0), 0..0);
    let none = prediction_error(0, 0, (0, 0), 0..0);
    // Measured: 1.8e-7 rad compensated, 1.0e-7 without delays (the Taylor
    // model against RK4), 4.9e-3 rad with the delays ignored.
    assert!(compensated <= 1e-6, "compensated: {compensated:e} rad");
    assert!(none <= 1e-6, "no delay: {none:e} rad");
    assert!(ignored >= 100.0 * compensated, "delays ignored: {ignored:e} rad, compensated {compensated:e}");
}

/// Where the controller's step fails, the estimator takes the last command
/// to be held (what a guard does), so the state it predicts stays that of
/// the instant the command acts, with and without delays (measured: 2.2e-7,
/// 9.9e-8 and 3.1e-7 rad; 1.4e-6 and 4.6e-6 rad when the command of a
/// failed step is taken from the wrong slot).
#[test]
fn a_failed_step_is_taken_to_hold_the_last_command() {
    for (m, a) in [(2, 1), (0, 0), (1, 3)] {
        let error = prediction_error(m, a, (m, a), 300..340);
        assert!(error <= 1e-6, "delays {m}, {a}: {error:e} rad");
    }
}

#[test]
fn a_controller_without_disturbance_input_is_refused() {
    struct Plain;
    impl Controller<2, 2> for Plain {
        fn name(&self) -> &str {
            "plain"
        }
        fn step(
            &mut self,
            _: usize,
            _: &JointState<2>,
            _: &ReferenceWindow<'_, 2, 2>,
        ) -> Result<Step<2>, ControllerError> {
            Ok(Step::torque(Vector2::zeros()))
        }
    }
    let settings = EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5));
    let refused = Estimated::new(Plain, arm(), settings).err();
    assert!(matches!(refused, Some(ControllerError::Unsupported(_))), "{refused:?}");
}

/// Holds `set_point` by a PD law through the inverse dynamics, cancelling
/// the disturbance torque it is given.
struct Cancelling {
    set_point: Vector<2>,
    disturbance: Vector<2>,
}

impl Controller<2, 2> for Cancelling {
    fn name(&self) -> &str {
        "cancelling"
    }

    fn set_disturbance(&mut self, torque: &Vector<2>) -> Result<(), ControllerError> {
        self.disturbance = *torque;
        Ok(())
    }

    fn step(
        &mut self,
        _: usize,
        state: &JointState<2>,
        _: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        let v = (self.set_point - state.q) * 100.0 - state.qd * 20.0;
        Ok(Step::torque(arm().inverse_dynamics(&state.q, &state.qd, &v) - self.disturbance))
    }
}

/// A constant torque `τ_d` on the plant beside the command is estimated as
/// the disturbance acceleration `M⁻¹ τ_d`, handed to the controller as the
/// torque `M d̂ = τ_d`, so that a law that cancels it holds its set point
/// with no offset; with positions only too. Without the estimate the same
/// law keeps an offset.
#[test]
fn a_constant_disturbance_is_estimated_and_cancelled() {
    let set_point = Vector2::new(0.4, 1.3);
    let tau_d = Vector2::new(0.8, -0.15);
    let rest = rest_at(set_point);
    let samples = [rest];
    let window = ReferenceWindow::new(&samples).unwrap();
    let held = |controller: &mut dyn Controller<2, 2>| {
        let start = set_point + Vector2::new(0.02, -0.02);
        let mut plant = Plant::new(arm(), plant_settings(Sensors::default()), start, Vector2::zeros()).unwrap();
        for k in 0..2000 {
            let (q, qd) = plant.measure();
            let step = controller.step(k, &JointState { q, qd }, &window).unwrap();
            plant.step(&(step.torque + tau_d)).unwrap();
        }
        (plant.state().0 - set_point).amax()
    };
    for velocity_std in [Some(Vector2::repeat(1e-3)), None] {
        let settings = EstimatorSettings {
            velocity_std,
            ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5))
        };
        let law = Cancelling { set_point, disturbance: Vector2::zeros() };
        let mut estimated = Estimated::new(law, arm(), settings).unwrap();
        let error = held(&mut estimated);
        assert!(error <= 1e-9, "{velocity_std:?}: offset {error:e} rad");
        let (q, _, d) = estimated.estimate();
        let expected = arm().mass_matrix(&q).cholesky().unwrap().solve(&tau_d);
        assert!((d - expected).amax() <= 1e-6 * expected.amax(), "d = {d}, M⁻¹ τ_d = {expected}");
        assert!(
            (estimated.inner().disturbance - tau_d).amax() <= 1e-6 * tau_d.amax(),
            "{}",
            estimated.inner().disturbance
        );
    }
    let offset = held(&mut Cancelling { set_point, disturbance: Vector2::zeros() });
    assert!(offset >= 1e-5, "offset {offset:e} rad without the estimate (the test would not tell)");
}

/// The estimator passes on the controller's name, report and torque limits,
/// reads its window `a` samples further (the reference from the instant
/// the command acts), and refuses a disturbance from outside: it makes its
/// own.
#[test]
fn the_estimator_passes_on_what_it_does_not_change() {
    let settings = EstimatorSettings {
        actuation_delay: 3,
        ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5))
    };
    let mut estimated = Estimated::new(Distinct, arm(), settings).unwrap();
    assert_eq!(estimated.name(), "distinct");
    assert_eq!(estimated.report_fields(), ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false });
    assert_eq!(estimated.window_len(), 7 + 3);
    assert!(matches!(estimated.set_disturbance(&Vector2::zeros()), Err(ControllerError::Unsupported(_))));
    assert!(matches!(estimated.set_torque_limit(&Vector2::new(3.0, 4.0)), Err(ControllerError::Unsupported(_))));
    assert!(matches!(estimated.set_torque_limit(&Vector2::new(3.0, 0.0)), Err(ControllerError::InvalidInput(_))));
}
