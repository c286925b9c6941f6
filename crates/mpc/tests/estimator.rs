//! The estimator in front of the predictive controller, in closed loop on
//! the RK4 plant: a constant input disturbance leaves no steady-state error
//! (offset-free). The estimator's own tests (delay compensation, the
//! disturbance estimate behind a simple law) are `cesmpc-control`'s.

use crate::common;

use cesmpc_control::{Controller, Estimated, EstimatorSettings, JointState, ReferenceSample, ReferenceWindow};
use cesmpc_model::{Dynamics, Kinematics, Plant, PlantSettings, Sensors};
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
