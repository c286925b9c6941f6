//! The predictive controller in closed loop: the deadbeat closed form with
//! the contour correction, limits always respected, both backends agree.

use cesmpc_contour::Synchronisation;
use cesmpc_model::{Dynamics, Kinematics, Plant, PlantSettings, TaylorStep};
use cesmpc_mpc::{Backend, MpcSettings, PredictiveController, Weights};
use cesmpc_sim::{Controller, JointState, Outcome, RunLog, simulate};
use nalgebra::Vector2;
use proptest::prelude::*;

mod common;
use common::{T, arm, circle_reference as reference, paper_settings as settings};

/// With Q2 = R = 0 and no active bound the first move is the deadbeat onto
/// the corrected reference q_rc(h+1) = q_r(h+1) + λ/(1+λ)(e1 - ε) (eq. 13).
#[test]
fn first_move_is_the_deadbeat_onto_the_corrected_reference() {
    let arm = arm();
    let r = reference(2000);
    let k = 1000;
    for lambda in [0.0, 1.0, 4.0] {
        let mut c = PredictiveController::new("ces-mpc", arm, settings(lambda, 0.0, Backend::ActiveSet)).unwrap();
        let s = r.at(k);
        // Errors small enough that no move of the horizon reaches a limit.
        let q = s.joint.q + Vector2::new(2e-6, -1e-6);
        let qd = s.joint.qd + Vector2::new(1e-5, 2e-5);
        let mut diag = [0.0; 5];
        let tau = c.step(k, &JointState { q, qd }, &r, &mut diag).unwrap();
        let sync = Synchronisation::new(&(q - s.joint.q), &arm.jacobian(&q), &s.task.tangent, 1e-4).unwrap();
        let target = r.at(k + 1).joint.q + sync.reference_offset(lambda);
        let step = TaylorStep::at(&arm, &q, &qd, T).unwrap();
        let expected = arm.mass_matrix(&q) * ((target - q - qd * T) * (2.0 / (T * T)) - step.drift);
        assert!((tau - expected).norm() <= 1e-9 * expected.norm(), "lambda {lambda}: {tau} vs {expected}");
        assert!(expected.x.abs() < 10.0 && expected.y.abs() < 1.0, "no bound may be active in this test");
        assert!(diag[0].abs() < 0.5, "status {} (0 = optimal)", diag[0]);
        assert!(diag[2].abs() < 0.5, "{} active bounds", diag[2]);
        assert!((diag[4] - sync.epsilon.norm()).abs() < 1e-15);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Far from the reference (any state, any velocity) the torque is finite
    /// and within the limits, for both backends.
    #[test]
    fn torque_is_finite_and_within_limits(
        dq in (-1.0..1.0f64, -1.0..1.0f64), qd in (-20.0..20.0f64, -20.0..20.0f64), k in 0usize..1000,
        backend in prop_oneof![Just(Backend::ActiveSet), Just(Backend::DualActiveSet), Just(Backend::Clarabel)],
    ) {
        let r = reference(1100);
        let mut c = PredictiveController::new("ces-mpc", arm(), settings(1.0, 1e-8, backend)).unwrap();
        let q = r.at(k).joint.q + Vector2::new(dq.0, dq.1);
        let mut diag = [0.0; 5];
        let tau = c.step(k, &JointState { q, qd: Vector2::new(qd.0, qd.1) }, &r, &mut diag).unwrap();
        prop_assert!(tau.x.is_finite() && tau.y.is_finite());
        prop_assert!(tau.x.abs() <= 10.0 && tau.y.abs() <= 1.0, "{tau}");
    }
}

/// 500 closed-loop steps of CES-MPC (torque weight `r`) on the default
/// scenario's start, 0.03 rad off the reference.
fn closed_loop(r: f64, backend: Backend) -> RunLog<2, 2> {
    let reference = reference(520);
    let plant_settings =
        PlantSettings { period: T, substeps: 10, torque_limit: Vector2::new(10.0, 1.0), friction: None, noise: None };
    let start = reference.at(0).joint.q + Vector2::new(0.03, -0.03);
    let mut plant = Plant::new(arm(), plant_settings, start, Vector2::zeros()).unwrap();
    let mut c = PredictiveController::new("ces-mpc", arm(), settings(1.0, r, backend)).unwrap();
    simulate(&mut plant, &mut c, &reference, 500)
}

/// In closed loop on the default scenario's first second, the three backends
/// trace the same path (to 1 µm; measured 0.05 µm). The applied torques
/// differ by up to 4e-3 N m (measured): with R = 1e-8 the QP is badly
/// conditioned and the solvers' answers differ along weak directions at the
/// same objective (ERRATA 10).
#[test]
fn backends_agree_in_closed_loop() {
    let run = |backend| closed_loop(1e-8, backend);
    let a = run(Backend::ActiveSet);
    assert_eq!(a.outcome, Outcome::Completed);
    for backend in [Backend::DualActiveSet, Backend::Clarabel] {
        let b = run(backend);
        assert_eq!(b.outcome, Outcome::Completed);
        let mut worst_tau: f64 = 0.0;
        let mut worst_p: f64 = 0.0;
        for (x, y) in a.rows.iter().zip(&b.rows) {
            worst_tau = worst_tau.max((x.tau - y.tau).abs().max());
            worst_p = worst_p.max((x.position - y.position).norm());
        }
        assert!(worst_tau < 1e-2 && worst_p < 1e-6, "{backend:?}: torque {worst_tau} N m, position {worst_p} m");
        let statuses: Vec<f64> = (0..b.rows.len()).map(|k| b.diagnostics_of(k)[0]).collect();
        if backend == Backend::DualActiveSet {
            assert!(statuses.iter().all(|&s| s.abs() < 0.5), "dual active set always optimal");
        }
    }
    let statuses: Vec<f64> = (0..a.rows.len()).map(|k| a.diagnostics_of(k)[0]).collect();
    assert!(statuses.iter().all(|&s| s.abs() < 0.5), "active-set always optimal");
}

#[test]
fn invalid_settings_are_rejected() {
    for s in [
        MpcSettings { horizon: 0, ..settings(1.0, 0.0, Backend::ActiveSet) },
        MpcSettings { lambda: -1.0, ..settings(1.0, 0.0, Backend::ActiveSet) },
        MpcSettings { period: f64::NAN, ..settings(1.0, 0.0, Backend::ActiveSet) },
        MpcSettings { torque_limit: Vector2::new(10.0, 0.0), ..settings(1.0, 0.0, Backend::ActiveSet) },
        MpcSettings {
            weights: Weights { q1: Vector2::zeros(), q2: Vector2::zeros(), r: Vector2::zeros(), terminal: None },
            ..settings(1.0, 0.0, Backend::ActiveSet)
        },
        MpcSettings {
            weights: Weights {
                terminal: Some(nalgebra::DMatrix::zeros(3, 3)),
                ..settings(1.0, 0.0, Backend::ActiveSet).weights
            },
            ..settings(1.0, 0.0, Backend::ActiveSet)
        },
    ] {
        assert!(PredictiveController::new("x", arm(), s).is_err());
    }
}

/// With the paper's R = 0 the dual active set takes `H⁻¹ = (I ⊗ M) K⁻¹
/// (I ⊗ M)` from a set-up-time `K⁻¹` instead of inverting `H`: in closed loop
/// it traces the primal active set's path (the QP is the same; measured:
/// 7e-14 m in position, 5e-9 N m in torque over 500 steps).
#[test]
fn structured_dual_active_set_traces_the_primal_path_with_r_zero() {
    let (a, b) = (closed_loop(0.0, Backend::ActiveSet), closed_loop(0.0, Backend::DualActiveSet));
    assert_eq!(b.outcome, Outcome::Completed);
    let worst_p = a.rows.iter().zip(&b.rows).map(|(x, y)| (x.position - y.position).norm()).fold(0.0, f64::max);
    let worst_tau = a.rows.iter().zip(&b.rows).map(|(x, y)| (x.tau - y.tau).abs().max()).fold(0.0, f64::max);
    eprintln!("R = 0: position {worst_p:e} m, torque {worst_tau:e} N m");
    assert!(worst_p < 1e-9 && worst_tau < 1e-6, "position {worst_p} m, torque {worst_tau} N m");
    assert!((0..b.rows.len()).all(|k| b.diagnostics_of(k)[0].abs() < 0.5), "always optimal");
}
