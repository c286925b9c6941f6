//! The estimator in front of the predictive controller, in closed loop on
//! the RK4 plant: a constant input disturbance leaves no steady-state error
//! (offset-free), and the delay compensation hands the controller the state
//! at the instant its command acts.

use crate::common;

use cesmpc_control::{
    Controller, ControllerError, Estimated, EstimatorSettings, JointState, ReferenceSample, ReferenceWindow, Step,
};
use cesmpc_model::{Dynamics, Kinematics, Plant, PlantSettings, Sensors, Vector};
use cesmpc_mpc::{MpcProblem, PredictiveController, Weights};
use common::{T, arm, solver};
use nalgebra::Vector2;
use proptest::prelude::*;

fn plant_settings(sensors: Sensors<2>) -> PlantSettings<2> {
    // Wide plant limits: the disturbance is added to the command outside
    // the controller's limits.
    PlantSettings { sensors, ..PlantSettings::new(T, 10, Vector2::repeat(1e3)) }
}

/// The MPC (λ = 0) with a torque-rate weight and no torque weight (which
/// would trade a small offset for a smaller holding torque: 1e-6 rad at
/// R = 1e-6 here).
fn mpc() -> PredictiveController<cesmpc_model::TwoLinkArm, 2> {
    let weights = Weights {
        rate: Vector2::repeat(1e-4),
        ..Weights::new(Vector2::repeat(10.0), Vector2::zeros(), Vector2::zeros())
    };
    let problem = MpcProblem { lambda: 0.0, ..MpcProblem::new(T, Vector2::new(10.0, 1.0), weights) };
    PredictiveController::new("mpc", arm(), problem, solver(cesmpc_mpc::Backend::ActiveSet)).unwrap()
}

/// The largest joint error over the last 0.5 s of 4 s holding `q_r` with
/// the disturbance `tau_d` acting on the plant, from 0.02 rad off.
fn held_error<C: Controller<2, 2>>(controller: &mut C, tau_d: Vector2<f64>) -> f64 {
    let q_r = Vector2::new(0.4, 1.3);
    let rest = ReferenceSample {
        q: q_r,
        qd: Vector2::zeros(),
        qdd: Vector2::zeros(),
        position: arm().position(&q_r),
        tangent: Vector2::new(0.0, 1.0),
    };
    let samples = vec![rest; controller.window_len()];
    let window = ReferenceWindow::new(&samples).unwrap();
    let mut plant =
        Plant::new(arm(), plant_settings(Sensors::default()), q_r + Vector2::new(0.02, -0.02), Vector2::zeros())
            .unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..2000 {
        let (q, qd) = plant.state();
        if k >= 1750 {
            worst = worst.max((q - q_r).amax());
        }
        let step = controller.step(k, &JointState { q, qd }, &window).unwrap();
        plant.step(&(step.torque + tau_d)).unwrap();
    }
    worst
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// A constant disturbance torque within a quarter of the limits leaves
    /// no steady-state error behind the estimator (its disturbance state
    /// takes it up); without the estimator the same controller keeps an
    /// offset.
    #[test]
    fn a_constant_disturbance_leaves_no_steady_state_error(d1 in -2.5..2.5f64, d2 in -0.25..0.25f64) {
        prop_assume!(d1.abs() > 0.2 && d2.abs() > 0.02);
        let tau_d = Vector2::new(d1, d2);
        let settings = EstimatorSettings { velocity_std: Some(Vector2::repeat(1e-3)), ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5)) };
        let mut estimated = Estimated::new(mpc(), arm(), settings).unwrap();
        let with = held_error(&mut estimated, tau_d);
        let without = held_error(&mut mpc(), tau_d);
        prop_assert!(with <= 1e-9, "offset {with:e} rad behind the estimator");
        prop_assert!(without >= 1e-5, "offset {without:e} rad without it (the test would not tell)");
        // The estimate is the disturbance acceleration M⁻¹ τ_d.
        let (q, _, d) = estimated.estimate();
        let expected = arm().mass_matrix(&q).cholesky().unwrap().solve(&tau_d);
        prop_assert!((d - expected).amax() <= 1e-6 * expected.amax(), "d = {d}, M⁻¹ τ_d = {expected}");
    }
}

/// Positions only works too (velocities from the filter alone).
#[test]
fn positions_only_is_offset_free_too() {
    let settings = EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5));
    let mut estimated = Estimated::new(mpc(), arm(), settings).unwrap();
    let error = held_error(&mut estimated, Vector2::new(1.0, -0.1));
    assert!(error <= 1e-9, "{error:e}");
}

/// A PD law about a swinging set point on the states it is given, which it
/// records.
struct Probe {
    states: Vec<JointState<2>>,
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
        let t = k as f64 * T;
        let set_point = Vector2::new(0.4 + 0.2 * (3.0 * t).sin(), 1.3 + 0.2 * (5.0 * t).cos());
        let v = (set_point - state.q) * 100.0 - state.qd * 20.0;
        Ok(Step::torque(arm().inverse_dynamics(&state.q, &state.qd, &v)))
    }
}

/// The largest distance of the state the probe is given at step k from the
/// true state at k + a, over 1.5 s with readings `m` samples late and
/// commands acting `a` samples late, when the estimator is told the delays
/// `(told_m, told_a)`.
fn prediction_error(m: usize, a: usize, told: (usize, usize)) -> f64 {
    let sensors = Sensors { delay: m, ..Sensors::default() };
    let start = Vector2::new(0.4, 1.3);
    let mut plant = Plant::new(arm(), plant_settings(sensors), start, Vector2::zeros()).unwrap();
    let settings = EstimatorSettings {
        velocity_std: Some(Vector2::repeat(1e-3)),
        measurement_delay: told.0,
        actuation_delay: told.1,
        ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-5))
    };
    let mut estimated = Estimated::new(Probe { states: Vec::new() }, arm(), settings).unwrap();
    let rest = ReferenceSample {
        q: start,
        qd: Vector2::zeros(),
        qdd: Vector2::zeros(),
        position: arm().position(&start),
        tangent: Vector2::new(0.0, 1.0),
    };
    let samples = vec![rest; 4];
    let window = ReferenceWindow::new(&samples).unwrap();
    let mut commands = Vec::new();
    let mut truth = Vec::new();
    for k in 0..750 {
        truth.push(plant.state());
        let (q, qd) = plant.measure();
        let step = estimated.step(k, &JointState { q, qd }, &window).unwrap();
        commands.push(step.torque);
        // The drives apply the command of `a` samples ago (the first one before that).
        plant.step(&commands[k.saturating_sub(a)]).unwrap();
    }
    let given = &estimated.inner().states;
    (250..750 - a).map(|k| (given[k].q - truth[k + a].0).amax()).fold(0.0, f64::max)
}

#[test]
fn delay_compensation_gives_the_state_at_the_instant_the_command_acts() {
    let compensated = prediction_error(2, 1, (2, 1));
    let ignored = prediction_error(2, 1, (0, 0));
    let none = prediction_error(0, 0, (0, 0));
    // Measured: 1.8e-7 rad compensated, 1.0e-7 without delays (the Taylor
    // model against RK4), 4.9e-3 rad with the delays ignored.
    assert!(compensated <= 1e-6, "compensated: {compensated:e} rad");
    assert!(none <= 1e-6, "no delay: {none:e} rad");
    assert!(ignored >= 100.0 * compensated, "delays ignored: {ignored:e} rad, compensated {compensated:e}");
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
