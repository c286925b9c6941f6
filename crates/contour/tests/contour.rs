//! Eq. (9)-(13) against their defining properties and closed forms.

use approx::assert_relative_eq;
use cesmpc_contour::{ContourDistance, PlanarPath, Synchronisation, contour_projection, damped_pseudo_inverse};
use cesmpc_model::{Kinematics, TwoLinkArm, TwoLinkParams};
use nalgebra::{Matrix3x2, Vector2, Vector3};
use proptest::prelude::*;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn unit2() -> impl Strategy<Value = Vector2<f64>> {
    (-3.2..3.2f64).prop_map(|a| Vector2::new(a.cos(), a.sin()))
}

fn unit3() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -3.2..3.2f64).prop_map(|(z, a)| {
        let r = (1.0 - z * z).sqrt();
        Vector3::new(r * a.cos(), r * a.sin(), z)
    })
}

/// A configuration away from the singularity (|sin q2| >= 0.3).
fn regular_q() -> impl Strategy<Value = Vector2<f64>> {
    (-3.0..3.0f64, 0.3..2.8f64).prop_map(|(a, b)| Vector2::new(a, b))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn projection_is_symmetric_idempotent_and_annihilates_the_tangent(t2 in unit2(), t3 in unit3()) {
        let p = contour_projection(&t2);
        prop_assert!((p - p.transpose()).abs().max() < 1e-15);
        prop_assert!((p * p - p).abs().max() < 1e-15);
        prop_assert!((p * t2).norm() < 1e-15);
        let p = contour_projection(&t3);
        prop_assert!((p - p.transpose()).abs().max() < 1e-15);
        prop_assert!((p * p - p).abs().max() < 1e-15);
        prop_assert!((p * t3).norm() < 1e-15);
        prop_assert!((p.trace() - 2.0).abs() < 1e-14, "rank D - 1");
    }

    /// With a square regular J (mu = 0): a purely tangential task error gives
    /// eps = 0, a purely normal one gives eps = e1; any error splits as
    /// e1 = eps + tangential with J tangential parallel to t.
    #[test]
    fn synchronisation_error_separates_normal_from_tangential(
        q in regular_q(), t in unit2(), a in -1e-2..1e-2f64, b in -1e-2..1e-2f64,
    ) {
        let j = arm().jacobian(&q);
        let j_inv = j.try_inverse().unwrap();
        let n = Vector2::new(-t.y, t.x);
        let tangential = j_inv * (t * a);
        let normal = j_inv * (n * b);
        let s = Synchronisation::new(&tangential, &j, &t, 0.0).unwrap();
        prop_assert!(s.epsilon.norm() <= 1e-12 * (1.0 + tangential.norm()));
        let s = Synchronisation::new(&normal, &j, &t, 0.0).unwrap();
        prop_assert!((s.epsilon - normal).norm() <= 1e-12 * (1.0 + normal.norm()));
        let e1 = tangential + normal;
        let s = Synchronisation::new(&e1, &j, &t, 0.0).unwrap();
        let jt = j * s.tangential;
        prop_assert!((jt - t * t.dot(&jt)).norm() < 1e-13);
    }

    /// Eq. (13) written literally equals the offset form; lambda = 0 is the
    /// plain reference and lambda -> infinity tends to q - eps.
    #[test]
    fn corrected_reference_limits(q in regular_q(), t in unit2(), e in (-0.05..0.05f64, -0.05..0.05f64), lambda in 0.0..50.0f64) {
        let e1 = Vector2::new(e.0, e.1);
        let q_ref = q - e1;
        let s = Synchronisation::new(&e1, &arm().jacobian(&q), &t, 1e-3).unwrap();
        let literal = s.corrected_position(&q_ref, &q, lambda);
        prop_assert!((literal - (q_ref + s.reference_offset(lambda))).norm() < 1e-14);
        prop_assert!((s.corrected_position(&q_ref, &q, 0.0) - q_ref).norm() < 1e-15);
        let far = s.corrected_position(&q_ref, &q, 1e9);
        prop_assert!((far - (q - s.epsilon)).norm() < 1e-9);
        // The position part of delta = x - x_rc is (e1 + lambda eps) / (1 + lambda).
        let delta = q - literal;
        prop_assert!((delta - (e1 + s.epsilon * lambda) / (1.0 + lambda)).norm() < 1e-14);
    }

    /// Damped least squares: mu = 0 is the inverse (square) or a left inverse
    /// (tall, full column rank); mu > 0 stays bounded at a singularity.
    #[test]
    fn damped_inverse_limits(q in regular_q(), c in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)) {
        let j = arm().jacobian(&q);
        let inv = damped_pseudo_inverse(&j, 0.0).unwrap();
        prop_assert!((inv * j - nalgebra::Matrix2::identity()).abs().max() < 1e-9);
        let tall = Matrix3x2::from_rows(&[j.row(0).into_owned(), j.row(1).into_owned(), nalgebra::RowVector2::new(c.0, c.1)]);
        let left = damped_pseudo_inverse(&tall, 0.0).unwrap();
        prop_assert!((left * tall - nalgebra::Matrix2::identity()).abs().max() < 1e-9);
        // The two algebraic forms agree for mu > 0.
        let mu = 0.03;
        let wide_form = tall.transpose() * (tall * tall.transpose() + nalgebra::Matrix3::identity() * (mu * mu)).try_inverse().unwrap();
        prop_assert!((damped_pseudo_inverse(&tall, mu).unwrap() - wide_form).abs().max() < 1e-9);
        let singular = arm().jacobian(&Vector2::new(c.2, 0.0));
        let d = damped_pseudo_inverse(&singular, 0.05).unwrap();
        prop_assert!(d.abs().max() <= 1.0 / (2.0 * 0.05) + 1e-9, "bounded by 1/(2 mu)");
    }
}

/// On a circle of radius r the tangent estimate |T_c e_o| of eq. (9) and the
/// exact contour error differ by b²/(2r) + O(3) for a tangential offset b:
/// second-order agreement for small errors.
#[test]
fn tangent_estimate_agrees_with_exact_error_to_second_order_on_a_circle() {
    let r = 0.1;
    let circle = PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: r, start_angle: 0.0 };
    let exact = ContourDistance::new(&circle, 4096);
    for (i, theta) in [0.3f64, 1.7, 4.0].iter().enumerate() {
        let d = Vector2::new(0.25, 0.05) + Vector2::new(theta.cos(), theta.sin()) * r;
        let t = Vector2::new(-theta.sin(), theta.cos());
        let n = Vector2::new(theta.cos(), theta.sin());
        let mut previous = f64::INFINITY;
        for scale in [1e-2, 5e-3, 2.5e-3, 1.25e-3] {
            let (a, b) = (scale * (1.0 + i as f64) * 0.3, scale);
            let e_o = n * a + t * b;
            let estimate = (contour_projection(&t) * e_o).norm();
            let gap = (exact.distance(&(d + e_o)) - estimate).abs();
            assert_relative_eq!(gap, b * b / (2.0 * r), max_relative = 0.1);
            if previous.is_finite() {
                assert!((3.5..4.5).contains(&(previous / gap)), "second order: ratio {}", previous / gap);
            }
            previous = gap;
        }
    }
}
