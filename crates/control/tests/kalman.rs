//! The steady-state Kalman filter: the doubling solution of the filter
//! Riccati equation against the closed form of a scalar random walk, the
//! Riccati recursion iterated to its fixed point, and the equation's
//! residual; the estimator's gains are that solution for its model.

use cesmpc_control::{EstimatorSettings, SteadyStateKalman, quantisation_std};
use nalgebra::{DMatrix, Vector2};
use proptest::prelude::*;

/// `A P Aᵀ - A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q`, the Riccati map.
fn riccati(a: &DMatrix<f64>, c: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, p: &DMatrix<f64>) -> DMatrix<f64> {
    let s = c * p * c.transpose() + r;
    let k = a * p * c.transpose() * s.try_inverse().unwrap();
    a * p * a.transpose() - &k * c * p * a.transpose() + q
}

/// The Riccati recursion from `P = Q` until it stops moving (the
/// time-varying filter's covariance; an independent, slow computation).
fn recursion_fixed_point(a: &DMatrix<f64>, c: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> DMatrix<f64> {
    let mut p = q.clone();
    for _ in 0..2_000_000 {
        let next = riccati(a, c, q, r, &p);
        let change = (&next - &p).amax();
        p = next;
        if change <= 1e-15 * p.amax() {
            return p;
        }
    }
    panic!("the recursion did not settle");
}

#[test]
fn a_scalar_random_walk_has_the_closed_form_covariance() {
    // x⁺ = x + w, y = x + v: P = (Q + sqrt(Q² + 4 Q R)) / 2.
    for (q, r) in [(1.0, 1.0), (1e-6, 1e-2), (4.0, 1e-8)] {
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let filter = SteadyStateKalman::solve(&m(1.0), &m(1.0), &m(q), &m(r)).unwrap();
        let p: f64 = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        assert!((filter.covariance[(0, 0)] - p).abs() <= 1e-12 * p, "{} vs {p}", filter.covariance[(0, 0)]);
        let gain = p / (p + r);
        assert!((filter.gain[(0, 0)] - gain).abs() <= 1e-12, "{} vs {gain}", filter.gain[(0, 0)]);
    }
}

/// The quantisation of an encoder is uniform over one count `Δ = 2π /
/// counts`: its standard deviation is that of the rounding error over a
/// fine grid of angles, `Δ / √12`.
#[test]
fn the_quantisation_std_is_that_of_the_rounding_error() {
    for counts in [4096.0, 1000.0, 2.0f64.powi(20)] {
        let step = std::f64::consts::TAU / counts;
        let n = 100_000;
        let mean_square = (0..n)
            .map(|k| 10.0 * step * f64::from(k) / f64::from(n))
            .map(|x| (x - (x / step).round() * step).powi(2))
            .sum::<f64>()
            / f64::from(n);
        let std = quantisation_std(counts);
        assert!((std - mean_square.sqrt()).abs() <= 1e-4 * std, "{counts}: {std} vs {}", mean_square.sqrt());
    }
}

/// The filter's model of a joint over one period `t`: constant
/// acceleration `d` (`q⁺ = q + q' t + d t²/2`, `q'⁺ = q' + d t`), a white
/// acceleration of spread `σ_a` held over the period (`Q` from
/// `g = [t²/2, t, 0]`) and a random-walk `d` of spread `σ_d`; the reading
/// is the position (and velocity) with its own variance.
#[test]
fn the_joint_model_is_constant_acceleration_over_a_period() {
    let t = 0.004;
    let mut settings = EstimatorSettings::new(t, Vector2::repeat(10.0), Vector2::new(1e-4, 3e-4));
    settings.acceleration_std = Vector2::new(2.0, 5.0);
    settings.disturbance_std = Vector2::new(0.1, 0.7);
    let (a, c, q, r) = settings.joint_model(1);
    let x = nalgebra::DVector::from_column_slice(&[0.3, -1.2, 4.0]);
    let next = &a * &x;
    let expected = [0.3 - 1.2 * t + 4.0 * t * t / 2.0, -1.2 + 4.0 * t, 4.0];
    assert!((0..3).all(|i| (next[i] - expected[i]).abs() < 1e-15), "{next}");
    let (sa, sd) = (5.0f64.powi(2), 0.7f64.powi(2));
    let q_expected = DMatrix::from_row_slice(
        3,
        3,
        &[t.powi(4) / 4.0 * sa, t.powi(3) / 2.0 * sa, 0.0, t.powi(3) / 2.0 * sa, t * t * sa, 0.0, 0.0, 0.0, sd],
    );
    assert!((&q - &q_expected).amax() < 1e-18, "{q}");
    assert_eq!(c, DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]));
    assert!((r[(0, 0)] - 9e-8).abs() < 1e-22, "{r}");
    settings.velocity_std = Some(Vector2::new(1e-2, 2e-2));
    let (_, c, _, r) = settings.joint_model(1);
    assert_eq!(c, DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]));
    let r_expected = DMatrix::from_row_slice(2, 2, &[9e-8, 0.0, 0.0, 4e-4]);
    assert!((&r - &r_expected).amax() < 1e-18, "{r}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// For the estimator's own per-joint model (state `[q, q', d]`,
    /// positions only or positions and velocities), the gain it uses is the
    /// gain of the Riccati equation's solution: the doubling solution has a
    /// residual at rounding level, equals the recursion's fixed point, and
    /// its filter is stable.
    #[test]
    fn the_estimator_gain_solves_the_riccati_equation(
        position_std in 1e-6..1e-3f64, velocity_std in prop::option::of(1e-4..1e-1f64),
        acceleration_std in 0.1..20.0f64, disturbance_std in 1e-3..1.0f64,
    ) {
        let mut settings = EstimatorSettings::new(0.002, Vector2::repeat(10.0), Vector2::repeat(position_std));
        settings.velocity_std = velocity_std.map(Vector2::repeat);
        settings.acceleration_std = Vector2::repeat(acceleration_std);
        settings.disturbance_std = Vector2::repeat(disturbance_std);
        let (a, c, q, r) = settings.joint_model(0);
        let filter = SteadyStateKalman::solve(&a, &c, &q, &r).unwrap();
        let p = &filter.covariance;
        let residual = (riccati(&a, &c, &q, &r, p) - p).amax();
        prop_assert!(residual <= 1e-10 * p.amax(), "residual {residual:e} of {:e}", p.amax());
        let slow = recursion_fixed_point(&a, &c, &q, &r);
        prop_assert!((&slow - p).amax() <= 1e-7 * p.amax(), "doubling {p} vs recursion {slow}");
        let gain = p * c.transpose() * (&c * p * c.transpose() + &r).try_inverse().unwrap();
        prop_assert!((&gain - &filter.gain).amax() <= 1e-12 * gain.amax().max(1.0));
        // The error dynamics e⁺ = (A - A L C) e are stable.
        let closed = &a - &a * &filter.gain * &c;
        let radius = closed.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        prop_assert!(radius < 1.0, "spectral radius {radius}");
    }
}

#[test]
fn bad_matrices_are_refused() {
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    assert!(SteadyStateKalman::solve(&m(1.0), &m(1.0), &m(1.0), &m(0.0)).is_err(), "R = 0");
    assert!(SteadyStateKalman::solve(&m(1.0), &m(1.0), &m(f64::NAN), &m(1.0)).is_err(), "NaN");
    assert!(SteadyStateKalman::solve(&DMatrix::identity(2, 2), &m(1.0), &m(1.0), &m(1.0)).is_err(), "shapes");
}

#[test]
fn the_estimator_refuses_non_positive_noise_levels() {
    let good = EstimatorSettings::new(0.002, Vector2::repeat(10.0), Vector2::repeat(1e-4));
    assert!(good.validate().is_ok());
    for (bad, name) in [
        (EstimatorSettings { position_std: Vector2::new(1e-4, 0.0), ..good }, "estimator.position_std[1]"),
        (EstimatorSettings { velocity_std: Some(Vector2::new(-1.0, 1.0)), ..good }, "estimator.velocity_std[0]"),
        (
            EstimatorSettings { acceleration_std: Vector2::repeat(f64::INFINITY), ..good },
            "estimator.acceleration_std[0]",
        ),
        (EstimatorSettings { disturbance_std: Vector2::repeat(0.0), ..good }, "estimator.disturbance_std[0]"),
        (EstimatorSettings { period: 0.0, ..good }, "estimator.period"),
    ] {
        let e = bad.validate().unwrap_err();
        assert_eq!(e.name, name);
    }
}
