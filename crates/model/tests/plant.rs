//! The RK4 plant and the Taylor prediction model of eq. (4)-(5).

use approx::assert_relative_eq;
use cesmpc_model::{
    Dynamics, Friction, MeasurementNoise, ModelError, Plant, PlantSettings, TaylorStep, TwoLinkArm, TwoLinkParams,
};
use nalgebra::{DVector, Vector2};
use proptest::prelude::*;

fn paper_arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn settings(period: f64, substeps: usize) -> PlantSettings<2> {
    PlantSettings { period, substeps, torque_limit: Vector2::new(1e6, 1e6), friction: None, noise: None }
}

fn energy(arm: &TwoLinkArm, q: &Vector2<f64>, qd: &Vector2<f64>) -> f64 {
    arm.kinetic_energy(q, qd) + arm.potential_energy(q)
}

/// The unforced frictionless arm swinging under gravity for 10 s conserves
/// energy: RK4 at T = 2 ms with 10 substeps drifts by less than 1e-9 of the
/// energy scale (measured: 6e-12).
#[test]
fn unforced_frictionless_plant_conserves_energy_over_10_s() {
    let arm = paper_arm();
    let q0 = Vector2::new(0.3, 0.5);
    let mut plant = Plant::new(arm, settings(0.002, 10), q0, Vector2::new(1.0, -2.0)).unwrap();
    let (q, qd) = plant.state();
    let e0 = energy(&arm, &q, &qd);
    // Energy scale: the potential swing of the arm, (m1 + 2 m2) g (l1 + l2).
    let scale = 1.5 * 9.8 * 0.4;
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        plant.step(&Vector2::zeros()).unwrap();
        let (q, qd) = plant.state();
        worst = worst.max((energy(&arm, &q, &qd) - e0).abs());
    }
    assert_relative_eq!(plant.time(), 10.0, epsilon = 1e-9);
    assert!(worst / scale < 1e-9, "relative energy drift {}", worst / scale);
}

#[test]
fn friction_dissipates_energy() {
    let arm = paper_arm();
    let mut s = settings(0.002, 10);
    s.friction = Some(Friction {
        viscous: Vector2::new(0.05, 0.02),
        coulomb: Vector2::new(0.1, 0.05),
        smoothing_velocity: 0.01,
    });
    let mut plant = Plant::new(arm, s, Vector2::new(0.3, 0.5), Vector2::new(1.0, -2.0)).unwrap();
    let (q, qd) = plant.state();
    let mut e = energy(&arm, &q, &qd);
    for _ in 0..1000 {
        plant.step(&Vector2::zeros()).unwrap();
        let (q, qd) = plant.state();
        let e_next = energy(&arm, &q, &qd);
        assert!(e_next <= e + 1e-10, "energy rose from {e} to {e_next}");
        e = e_next;
    }
}

#[test]
fn torque_is_saturated_and_bad_commands_are_errors() {
    let mut s = settings(0.002, 10);
    s.torque_limit = Vector2::new(10.0, 1.0);
    let mut plant = Plant::new(paper_arm(), s, Vector2::zeros(), Vector2::zeros()).unwrap();
    let applied = plant.step(&Vector2::new(25.0, -3.0)).unwrap();
    assert_relative_eq!(applied, Vector2::new(10.0, -1.0));
    let before = plant.state();
    assert!(matches!(plant.step(&Vector2::new(f64::NAN, 0.0)), Err(ModelError::NonFiniteTorque { .. })));
    assert_eq!(plant.state(), before);
}

#[test]
fn invalid_plant_settings_are_rejected() {
    let mut s = settings(0.002, 0);
    assert!(Plant::new(paper_arm(), s, Vector2::zeros(), Vector2::zeros()).is_err());
    s.substeps = 10;
    s.torque_limit = Vector2::new(10.0, 0.0);
    assert!(Plant::new(paper_arm(), s, Vector2::zeros(), Vector2::zeros()).is_err());
    assert!(Plant::new(paper_arm(), settings(-1.0, 10), Vector2::zeros(), Vector2::zeros()).is_err());
}

#[test]
fn measurement_noise_is_seeded_and_has_the_stated_spread() {
    let mut s = settings(0.002, 10);
    s.noise = Some(MeasurementNoise { position_std: 1e-3, velocity_std: 1e-2, seed: 7 });
    let mut a = Plant::new(paper_arm(), s, Vector2::zeros(), Vector2::zeros()).unwrap();
    let mut b = Plant::new(paper_arm(), s, Vector2::zeros(), Vector2::zeros()).unwrap();
    let samples: Vec<_> = (0..4000).map(|_| a.measure()).collect();
    for s in &samples {
        assert_eq!(*s, b.measure());
    }
    let var_q = samples.iter().map(|(q, _)| q.x * q.x).sum::<f64>() / samples.len() as f64;
    let var_v = samples.iter().map(|(_, v)| v.y * v.y).sum::<f64>() / samples.len() as f64;
    // 4000 samples: the sample std is within 5 % of the true one with overwhelming probability.
    assert_relative_eq!(var_q.sqrt(), 1e-3, max_relative = 0.05);
    assert_relative_eq!(var_v.sqrt(), 1e-2, max_relative = 0.05);
}

/// Eq. (5) in matrix form equals the step `predict` takes.
#[test]
fn taylor_matrices_reproduce_the_prediction() {
    let arm = paper_arm();
    let (q, qd, tau) = (Vector2::new(0.4, 1.1), Vector2::new(0.7, -0.3), Vector2::new(2.0, -0.5));
    let step = TaylorStep::at(&arm, &q, &qd, 0.002).unwrap();
    let x = DVector::from_column_slice(&[q.x, q.y, qd.x, qd.y]);
    let u = DVector::from_column_slice(tau.as_slice());
    let next = step.a() * x + step.b() * u + step.gp();
    let (qn, vn) = step.predict(&q, &qd, &tau);
    assert_relative_eq!(next, DVector::from_column_slice(&[qn.x, qn.y, vn.x, vn.y]), epsilon = 1e-15);
}

/// One-step error of the Taylor model against a fine RK4 solution.
fn taylor_error(q: Vector2<f64>, qd: Vector2<f64>, tau: Vector2<f64>, period: f64) -> (f64, f64) {
    let arm = paper_arm();
    let mut plant = Plant::new(arm, settings(period, 50), q, qd).unwrap();
    plant.step(&tau).unwrap();
    let (qt, vt) = plant.state();
    let (qp, vp) = TaylorStep::at(&arm, &q, &qd, period).unwrap().predict(&q, &qd, &tau);
    ((qp - qt).norm(), (vp - vt).norm())
}

/// At a generic state the velocity error is O(T²) and the position error
/// O(T³): halving T divides them by 4 and 8 once T is small enough for the
/// leading term to dominate (measured ratios: 5.3 and 10.0 at T = 4 ms, 4.10
/// and 8.16 at T = 0.25 ms).
#[test]
fn taylor_one_step_error_has_orders_two_and_three() {
    let (q, qd, tau) = (Vector2::new(0.4, 1.1), Vector2::new(0.7, -0.3), Vector2::new(2.0, -0.5));
    let (eq_a, ev_a) = taylor_error(q, qd, tau, 2.5e-4);
    let (eq_b, ev_b) = taylor_error(q, qd, tau, 1.25e-4);
    assert_relative_eq!(ev_a / ev_b, 4.0, max_relative = 0.05);
    assert_relative_eq!(eq_a / eq_b, 8.0, max_relative = 0.05);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Everywhere the error shrinks at least like T² (at special states, e.g.
    /// at rest, the leading term vanishes and it shrinks faster).
    #[test]
    fn taylor_one_step_error_shrinks_at_least_like_t_squared(
        q1 in -3.0..3.0f64, q2 in 0.3..2.8f64, v1 in -3.0..3.0f64, v2 in -3.0..3.0f64,
        t1 in -3.0..3.0f64, t2 in -0.8..0.8f64,
    ) {
        let (q, qd, tau) = (Vector2::new(q1, q2), Vector2::new(v1, v2), Vector2::new(t1, t2));
        let (eq_a, ev_a) = taylor_error(q, qd, tau, 2.5e-4);
        let (eq_b, ev_b) = taylor_error(q, qd, tau, 1.25e-4);
        prop_assert!(ev_a / ev_b > 3.6, "velocity ratio {}", ev_a / ev_b);
        prop_assert!(eq_a / eq_b > 7.2, "position ratio {}", eq_a / eq_b);
    }
}
