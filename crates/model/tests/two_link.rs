//! The paper's two-link arm against independent computations: closed-form
//! values (ERRATA 3), finite differences, the Lagrangian identities.

use approx::assert_relative_eq;
use cesmpc_model::{Dynamics, Elbow, Kinematics, ModelError, Skeleton, TwoLinkArm, TwoLinkParams};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

fn paper_arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

/// Central difference of a matrix-valued function along direction `dir`.
fn dmat(f: impl Fn(&Vector2<f64>) -> Matrix2<f64>, q: &Vector2<f64>, dir: &Vector2<f64>) -> Matrix2<f64> {
    let eps = 1e-6;
    (f(&(q + dir * eps)) - f(&(q - dir * eps))) / (2.0 * eps)
}

fn angles() -> impl Strategy<Value = Vector2<f64>> {
    (-3.2..3.2f64, -3.2..3.2f64).prop_map(|(a, b)| Vector2::new(a, b))
}

fn velocities() -> impl Strategy<Value = Vector2<f64>> {
    (-5.0..5.0f64, -5.0..5.0f64).prop_map(|(a, b)| Vector2::new(a, b))
}

#[test]
fn mass_and_gravity_at_zero_match_errata_3() {
    let arm = paper_arm();
    let q = Vector2::zeros();
    assert_relative_eq!(arm.mass_matrix(&q), Matrix2::new(0.08, 0.02, 0.02, 0.01), epsilon = 1e-15);
    assert_relative_eq!(arm.gravity(&q), Vector2::new(2.94, 0.49), epsilon = 1e-14);
}

#[test]
fn invalid_parameters_are_rejected_by_name() {
    let good = TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 };
    for (p, name) in [
        (TwoLinkParams { m1: -1.0, ..good }, "m1"),
        (TwoLinkParams { m2: 0.0, ..good }, "m2"),
        (TwoLinkParams { l1: f64::NAN, ..good }, "l1"),
        (TwoLinkParams { l2: f64::INFINITY, ..good }, "l2"),
        (TwoLinkParams { g: -9.8, ..good }, "g"),
    ] {
        match TwoLinkArm::new(p) {
            Err(ModelError::InvalidParameter(e)) => assert_eq!(e.name, name),
            other => panic!("expected InvalidParameter for {name}, got {other:?}"),
        }
    }
}

#[test]
fn inverse_kinematics_refuses_unreachable_points() {
    let arm = paper_arm();
    for p in [Vector2::new(0.5, 0.0), Vector2::new(0.0, 0.41)] {
        assert!(matches!(arm.inverse_kinematics(&p, Elbow::Positive), Err(ModelError::Unreachable { .. })));
    }
}

/// `q1` is in `(-pi, pi]` on a ring of targets all round the base, on both
/// branches, where `atan2(y, x)` minus the elbow's angle leaves that range
/// (below the negative x axis), and at `q1 = pi` itself (the arm stretched
/// along the negative x axis).
#[test]
fn inverse_kinematics_gives_q1_in_minus_pi_to_pi() {
    let arm = paper_arm();
    let pi = std::f64::consts::PI;
    let mut targets: Vec<_> = (0..24)
        .map(|k| f64::from(k) * pi / 12.0 + 0.01)
        .map(|phi| Vector2::new(0.3 * phi.cos(), 0.3 * phi.sin()))
        .collect();
    targets.push(Vector2::new(-0.4, 0.0));
    for p in targets {
        for elbow in [Elbow::Positive, Elbow::Negative] {
            let q = arm.inverse_kinematics(&p, elbow).unwrap();
            assert!(q.x > -pi && q.x <= pi, "{p:?} {elbow:?}: q1 = {}", q.x);
            assert!((arm.position(&q) - p).norm() < 1e-12, "{p:?} {elbow:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The skeleton: the base and the shoulder at the origin, the elbow at
    /// `l1` from it at the angle `q1`, the tip at the position, `l2` from
    /// the elbow, all in `z = 0`.
    #[test]
    fn the_skeleton_is_the_base_the_elbow_and_the_tip(q in angles()) {
        let arm = paper_arm();
        let points = arm.skeleton(&q);
        prop_assert_eq!(points.len(), 4);
        prop_assert!(points[0].norm() + points[1].norm() == 0.0);
        let elbow = nalgebra::Vector3::new(0.2 * q.x.cos(), 0.2 * q.x.sin(), 0.0);
        prop_assert!((points[2] - elbow).norm() < 1e-15);
        let tip = arm.position(&q);
        prop_assert!((points[3] - nalgebra::Vector3::new(tip.x, tip.y, 0.0)).norm() < 1e-15);
        prop_assert!(((points[3] - points[2]).norm() - 0.2).abs() < 1e-15);
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(q in angles()) {
        let m = paper_arm().mass_matrix(&q);
        prop_assert!((m[(0, 1)] - m[(1, 0)]).abs() < 1e-16);
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig:?}");
    }

    /// `M' - 2C` is skew symmetric, with `M'` by finite differences along `q'`.
    #[test]
    fn mdot_minus_two_c_is_skew(q in angles(), qd in velocities()) {
        let arm = paper_arm();
        let mdot = dmat(|q| arm.mass_matrix(q), &q, &qd);
        let n = mdot - arm.coriolis_matrix(&q, &qd) * 2.0;
        prop_assert!((n + n.transpose()).abs().max() < 1e-8, "N + N' = {}", n + n.transpose());
    }

    /// `C` equals the Christoffel form built from finite differences of `M`,
    /// `C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) q'_k`,
    /// and `G = dV/dq`: the closed forms agree with the Lagrangian.
    #[test]
    fn coriolis_and_gravity_follow_from_lagrangian(q in angles(), qd in velocities()) {
        let arm = paper_arm();
        let dm: Vec<Matrix2<f64>> = (0..2).map(|k| dmat(|q| arm.mass_matrix(q), &q, &Vector2::ith(k, 1.0))).collect();
        let c = Matrix2::from_fn(|i, j| (0..2).map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k]).sum());
        prop_assert!((c - arm.coriolis_matrix(&q, &qd)).abs().max() < 1e-8);
        let eps = 1e-6;
        let grad = Vector2::from_fn(|k, _| {
            let e = Vector2::ith(k, eps);
            (arm.potential_energy(&(q + e)) - arm.potential_energy(&(q - e))) / (2.0 * eps)
        });
        prop_assert!((grad - arm.gravity(&q)).abs().max() < 1e-8);
    }

    #[test]
    fn forward_dynamics_inverts_inverse_dynamics(q in angles(), qd in velocities(), a in velocities()) {
        let arm = paper_arm();
        let tau = arm.inverse_dynamics(&q, &qd, &a);
        let back = arm.forward_dynamics(&q, &qd, &tau).unwrap();
        prop_assert!((back - a).abs().max() < 1e-9);
    }

    #[test]
    fn jacobian_matches_finite_differences(q in angles(), qd in velocities()) {
        let arm = paper_arm();
        let eps = 1e-6;
        let fd = Matrix2::from_fn(|i, k| {
            let e = Vector2::ith(k, eps);
            (arm.position(&(q + e))[i] - arm.position(&(q - e))[i]) / (2.0 * eps)
        });
        prop_assert!((fd - arm.jacobian(&q)).abs().max() < 1e-9);
        // J' q' = d/dt (J(q(t)) q') at constant q'.
        let jdot = dmat(|q| arm.jacobian(q), &q, &qd);
        prop_assert!((jdot * qd - arm.jacobian_dot_qd(&q, &qd)).abs().max() < 1e-7);
    }

    #[test]
    fn inverse_kinematics_round_trips(r in 0.01..0.39f64, phi in -3.1..3.1f64, positive in any::<bool>()) {
        let arm = paper_arm();
        let p = Vector2::new(r * phi.cos(), r * phi.sin());
        let elbow = if positive { Elbow::Positive } else { Elbow::Negative };
        let q = arm.inverse_kinematics(&p, elbow).unwrap();
        prop_assert!((arm.position(&q) - p).norm() < 1e-12);
        prop_assert!(q.x > -std::f64::consts::PI && q.x <= std::f64::consts::PI, "q1 = {}", q.x);
        prop_assert_eq!(q.y >= 0.0, positive);
        let det = arm.jacobian(&q).determinant();
        prop_assert!((det.abs() - 0.04 * arm.singularity_measure(&q)).abs() < 1e-14);
    }
}
