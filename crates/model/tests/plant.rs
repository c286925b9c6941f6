//! The RK4 plant and the Taylor prediction model of eq. (4)-(5).

use approx::assert_relative_eq;
use cesmpc_model::{
    Dynamics, Friction, MeasurementNoise, ModelError, Plant, PlantSettings, Sensors, TaylorStep, TwoLinkArm,
    TwoLinkParams,
};
use nalgebra::{DVector, Vector2};
use proptest::prelude::*;

fn paper_arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn settings(period: f64, substeps: usize) -> PlantSettings<2> {
    PlantSettings::new(period, substeps, Vector2::new(1e6, 1e6))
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

/// The friction law at known speeds: `b q' + c tanh(q' / v_s)`, odd in the
/// speed, `b q' ± c` far beyond the smoothing speed.
#[test]
fn friction_is_viscous_plus_smoothed_coulomb_at_known_speeds() {
    let f = Friction { viscous: Vector2::new(0.5, 0.0), coulomb: Vector2::new(2.0, 0.3), smoothing_velocity: 0.1 };
    let at_smoothing = f.torque(&Vector2::new(0.1, -0.1));
    assert!((at_smoothing[0] - (0.05 + 2.0 * 1f64.tanh())).abs() < 1e-15, "{at_smoothing}");
    assert!((at_smoothing[1] + 0.3 * 1f64.tanh()).abs() < 1e-15, "{at_smoothing}");
    let fast = f.torque(&Vector2::new(-10.0, 10.0));
    assert!((fast[0] - (-5.0 - 2.0)).abs() < 1e-12 && (fast[1] - 0.3).abs() < 1e-12, "{fast}");
    assert_eq!(f.torque(&Vector2::zeros()), Vector2::zeros());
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

/// An encoder reading is the nearest count: a multiple of `2π / counts`
/// within half a count of the true angle, over angles that sweep every
/// fraction of a count (rounding down or up instead would be a whole
/// count off at some of them), on both joints with different counts.
#[test]
fn an_encoder_reading_is_within_half_a_count_of_the_true_angle() {
    let counts = Vector2::new(4096.0, 1000.0);
    let mut s = settings(0.002, 10);
    s.sensors = Sensors { counts_per_revolution: Some(counts), ..Sensors::default() };
    let step = counts.map(|n| std::f64::consts::TAU / n);
    for i in 0..200 {
        let q = Vector2::new(-1.3 + 0.0123 * i as f64, 2.1 - 0.0171 * i as f64);
        let mut plant = Plant::new(paper_arm(), s, q, Vector2::zeros()).unwrap();
        let (reading, _) = plant.measure();
        for j in 0..2 {
            let in_counts = reading[j] / step[j];
            assert!((in_counts - in_counts.round()).abs() < 1e-9, "joint {j}: {in_counts} counts");
            assert!((reading[j] - q[j]).abs() <= step[j] / 2.0 + 1e-12, "joint {j}: {} for {}", reading[j], q[j]);
        }
    }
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

/// One-step error (prediction minus truth) of the Taylor model against a
/// fine RK4 solution, for the position and the velocity.
fn taylor_error_vectors(
    q: Vector2<f64>,
    qd: Vector2<f64>,
    tau: Vector2<f64>,
    period: f64,
) -> (Vector2<f64>, Vector2<f64>) {
    let arm = paper_arm();
    let mut plant = Plant::new(arm, settings(period, 50), q, qd).unwrap();
    plant.step(&tau).unwrap();
    let (qt, vt) = plant.state();
    let (qp, vp) = TaylorStep::at(&arm, &q, &qd, period).unwrap().predict(&q, &qd, &tau);
    (qp - qt, vp - vt)
}

/// The norms of [`taylor_error_vectors`].
fn taylor_error(q: Vector2<f64>, qd: Vector2<f64>, tau: Vector2<f64>, period: f64) -> (f64, f64) {
    let (eq, ev) = taylor_error_vectors(q, qd, tau, period);
    (eq.norm(), ev.norm())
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

/// The jerk `q‴ = ∂f/∂q q' + ∂f/∂q' q''` of the exact trajectory at
/// `(q, q')` under constant `tau`, by central differences of the forward
/// dynamics `f` (independent of the Taylor model), with the magnitude of its
/// two terms, `|∂f/∂q q'| + |∂f/∂q' q''|`, as the scale it is known to.
fn jerk(q: Vector2<f64>, qd: Vector2<f64>, tau: Vector2<f64>) -> (Vector2<f64>, f64) {
    let arm = paper_arm();
    let f = |q: Vector2<f64>, qd: Vector2<f64>| arm.forward_dynamics(&q, &qd, &tau).unwrap();
    let acc = f(q, qd);
    let h = 1e-6;
    let along_q = (f(q + qd * h, qd) - f(q - qd * h, qd)) / (2.0 * h);
    let along_qd = (f(q, qd + acc * h) - f(q, qd - acc * h)) / (2.0 * h);
    (along_q + along_qd, along_q.norm() + along_qd.norm())
}

/// Taylor's theorem with the integral remainder along the exact trajectory
/// `x(t)` under constant `tau` gives the prediction errors of eq. (5):
///
/// $$ e_{q'}(T) = -\int_0^T (T-t)\, q'''(t)\, dt, \qquad
///    e_q(T) = -\int_0^T \tfrac{(T-t)^2}{2}\, q'''(t)\, dt. $$
///
/// Computed by composite Simpson on 16 intervals, with `x(t)` from a fine RK4
/// run and `q‴` from [`jerk`]. Returns the position and velocity integrals and
/// the same integrals of the jerk's scale.
fn remainder_integrals(
    q: Vector2<f64>,
    qd: Vector2<f64>,
    tau: Vector2<f64>,
    period: f64,
) -> ((Vector2<f64>, Vector2<f64>), (f64, f64)) {
    const INTERVALS: usize = 16;
    let h = period / INTERVALS as f64;
    let mut plant = Plant::new(paper_arm(), settings(h, 10), q, qd).unwrap();
    let (mut int_q, mut int_v, mut scale_q, mut scale_v) = (Vector2::zeros(), Vector2::zeros(), 0.0, 0.0);
    for k in 0..=INTERVALS {
        let (qk, vk) = plant.state();
        let (j, scale) = jerk(qk, vk, tau);
        let simpson = if k == 0 || k == INTERVALS {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let rest = period - k as f64 * h;
        let (kernel_q, kernel_v) = (simpson * h / 3.0 * rest * rest / 2.0, simpson * h / 3.0 * rest);
        int_q += j * kernel_q;
        int_v += j * kernel_v;
        scale_q += scale * kernel_q;
        scale_v += scale * kernel_v;
        plant.step(&tau).unwrap();
    }
    ((int_q, int_v), (scale_q, scale_v))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Everywhere, at the paper's T = 2 ms, the one-step errors of eq. (5)
    /// are the integral remainders of a second-order Taylor step (see
    /// [`remainder_integrals`]), to 1e-5 of the jerk's scale plus a round-off
    /// floor of 64 ε per unit of state. A ratio of error norms at two periods
    /// does not test the order everywhere: where the jerk nearly cancels
    /// (|q‴| is down to 1.5 % of its scale in this domain) the T³ term still
    /// dominates at T = 0.25 ms and the velocity ratio falls to 3.5 (the CI
    /// seed in plant.proptest-regressions). Measured over 20 000 states, a
    /// quarter of them at rest (q' = 0, zero jerk) and half with one joint at
    /// rest: at most 5 % of the tolerance. A 0.1 % error in the drift or in
    /// the T²/2 factor fails.
    #[test]
    fn taylor_one_step_error_is_the_taylor_remainder(
        q1 in -3.0..3.0f64, q2 in 0.3..2.8f64, v1 in -3.0..3.0f64, v2 in -3.0..3.0f64,
        t1 in -3.0..3.0f64, t2 in -0.8..0.8f64,
    ) {
        let (q, qd, tau) = (Vector2::new(q1, q2), Vector2::new(v1, v2), Vector2::new(t1, t2));
        let period = 0.002;
        let (eq, ev) = taylor_error_vectors(q, qd, tau, period);
        let ((int_q, int_v), (scale_q, scale_v)) = remainder_integrals(q, qd, tau, period);
        let floor = 64.0 * f64::EPSILON;
        let tol_q = 1e-5 * scale_q + floor * (1.0 + q.norm());
        let tol_v = 1e-5 * scale_v + floor * (1.0 + qd.norm());
        prop_assert!((eq + int_q).norm() <= tol_q, "position error {eq} remainder {int_q} tol {tol_q}");
        prop_assert!((ev + int_v).norm() <= tol_v, "velocity error {ev} remainder {int_v} tol {tol_v}");
    }
}
