//! The predictive controller in closed loop: the deadbeat closed form with
//! the contour correction, limits always respected, both backends agree.

use cesmpc_contour::Synchronisation;
use cesmpc_control::{Controller, JointState, QpStatus};
use cesmpc_model::{Dynamics, Kinematics, Plant, PlantSettings, TaylorStep};
use cesmpc_mpc::{Backend, MpcProblem, PredictiveController, SolverSettings, Weights};
use nalgebra::Vector2;
use proptest::prelude::*;

use crate::common;
use common::{Row, T, arm, circle_reference as reference, closed_loop as run_loop, paper_problem, solver};

fn controller(lambda: f64, r: f64, backend: Backend) -> PredictiveController<cesmpc_model::TwoLinkArm, 2> {
    PredictiveController::new("ces-mpc", arm(), paper_problem(lambda, r), solver(backend)).unwrap()
}

fn always_optimal(rows: &[Row]) -> bool {
    rows.iter().all(|r| r.report.qp.is_some_and(|qp| qp.status == QpStatus::Optimal))
}

/// With Q2 = R = 0 and no active bound the first move is the deadbeat onto
/// the corrected reference q_rc(h+1) = q_r(h+1) + λ/(1+λ)(e1 - ε) (eq. 13).
#[test]
fn first_move_is_the_deadbeat_onto_the_corrected_reference() {
    let arm = arm();
    let r = reference(2000);
    let k = 1000;
    for lambda in [0.0, 1.0, 4.0] {
        let mut c = controller(lambda, 0.0, Backend::ActiveSet);
        let s = r.at(k);
        // Errors small enough that no move of the horizon reaches a limit.
        let q = s.q + Vector2::new(2e-6, -1e-6);
        let qd = s.qd + Vector2::new(1e-5, 2e-5);
        let result = c.step(k, &JointState { q, qd }, &r.window(k, c.window_len())).unwrap();
        let tau = result.torque;
        let sync = Synchronisation::new(&(q - s.q), &arm.jacobian(&q), &s.tangent, 1e-4).unwrap();
        let target = r.at(k + 1).q + sync.reference_offset(lambda);
        let step = TaylorStep::at(&arm, &q, &qd, T).unwrap();
        let expected = arm.mass_matrix(&q) * ((target - q - qd * T) * (2.0 / (T * T)) - step.drift);
        assert!((tau - expected).norm() <= 1e-9 * expected.norm(), "lambda {lambda}: {tau} vs {expected}");
        assert!(expected.x.abs() < 10.0 && expected.y.abs() < 1.0, "no bound may be active in this test");
        let qp = result.report.qp.unwrap();
        assert_eq!(qp.status, QpStatus::Optimal);
        assert_eq!(qp.active_bounds, 0);
        assert!((result.report.sync_error.unwrap() - sync.epsilon.norm()).abs() < 1e-15);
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
        let mut c = controller(1.0, 1e-8, backend);
        let q = r.at(k).q + Vector2::new(dq.0, dq.1);
        let window = r.window(k, c.window_len());
        let tau = c.step(k, &JointState { q, qd: Vector2::new(qd.0, qd.1) }, &window).unwrap().torque;
        prop_assert!(tau.x.is_finite() && tau.y.is_finite());
        prop_assert!(tau.x.abs() <= 10.0 && tau.y.abs() <= 1.0, "{tau}");
    }
}

/// 500 closed-loop steps of CES-MPC (torque weight `r`) on the default
/// scenario's start, 0.03 rad off the reference.
fn closed_loop(r: f64, backend: Backend) -> Vec<Row> {
    let reference = reference(520);
    let plant_settings = PlantSettings::new(T, 10, Vector2::new(10.0, 1.0));
    let start = reference.at(0).q + Vector2::new(0.03, -0.03);
    let mut plant = Plant::new(arm(), plant_settings, start, Vector2::zeros()).unwrap();
    let (rows, completed) = run_loop(&mut plant, &mut controller(1.0, r, backend), &reference, 500);
    assert!(completed);
    rows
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
    for backend in [Backend::DualActiveSet, Backend::Clarabel] {
        let b = run(backend);
        let mut worst_tau: f64 = 0.0;
        let mut worst_p: f64 = 0.0;
        for (x, y) in a.iter().zip(&b) {
            worst_tau = worst_tau.max((x.tau - y.tau).abs().max());
            worst_p = worst_p.max((x.position - y.position).norm());
        }
        assert!(worst_tau < 1e-2 && worst_p < 1e-6, "{backend:?}: torque {worst_tau} N m, position {worst_p} m");
        if backend == Backend::DualActiveSet {
            assert!(always_optimal(&b), "dual active set always optimal");
        }
    }
    assert!(always_optimal(&a), "active-set always optimal");
}

#[test]
fn invalid_settings_are_rejected() {
    let good = || paper_problem(1.0, 0.0);
    let mut names = Vec::new();
    for p in [
        MpcProblem { horizon: 0, ..good() },
        MpcProblem { lambda: -1.0, ..good() },
        MpcProblem { period: f64::NAN, ..good() },
        MpcProblem { torque_limit: Vector2::new(10.0, 0.0), ..good() },
        MpcProblem { damping: f64::INFINITY, ..good() },
        MpcProblem {
            weights: Weights {
                q1: Vector2::zeros(),
                q2: Vector2::zeros(),
                r: Vector2::zeros(),
                rate: Vector2::zeros(),
                terminal: None,
            },
            ..good()
        },
        MpcProblem { weights: Weights { terminal: Some(nalgebra::DMatrix::zeros(3, 3)), ..good().weights }, ..good() },
        MpcProblem { weights: Weights { terminal: Some(nalgebra::DMatrix::zeros(4, 5)), ..good().weights }, ..good() },
        MpcProblem {
            weights: Weights { terminal: Some(nalgebra::DMatrix::from_element(4, 4, f64::NAN)), ..good().weights },
            ..good()
        },
    ] {
        names.push(PredictiveController::new("x", arm(), p, SolverSettings::default()).err().expect("refused").name);
    }
    assert_eq!(
        names,
        ["horizon", "lambda", "period", "torque_limit[1]", "damping", "q1[0]", "terminal", "terminal", "terminal"]
    );
    // A position weight, a torque weight or a rate weight alone is a weight
    // on a joint.
    let zero = Weights { q1: Vector2::zeros(), r: Vector2::zeros(), rate: Vector2::zeros(), ..good().weights };
    let one = Vector2::new(1.0, 1.0);
    for alone in
        [Weights { q1: one, ..zero.clone() }, Weights { r: one, ..zero.clone() }, Weights { rate: one, ..zero }]
    {
        let problem = MpcProblem { weights: alone.clone(), ..good() };
        let built = PredictiveController::new("x", arm(), problem, SolverSettings::default());
        assert!(built.is_ok(), "{alone:?}: {:?}", built.err());
    }
    let capped = SolverSettings { max_iterations: Some(0), ..SolverSettings::default() };
    assert!(PredictiveController::new("x", arm(), good(), capped).is_err());
    for (backend, budget, refused) in [
        (Backend::Auto, 0, true),
        (Backend::Clarabel, 5, true),
        (Backend::Auto, 1, false),
        (Backend::ActiveSet, 1, false),
    ] {
        let settings = SolverSettings { backend, budget: Some(budget), ..SolverSettings::default() };
        let built = PredictiveController::new("x", arm(), good(), settings);
        assert_eq!(built.err().map(|e| e.name), refused.then(|| "budget".to_owned()), "{backend:?} {budget}");
    }
    // The settings refuse a budget for Clarabel themselves, before a
    // controller's solver would.
    let bounded_clarabel = SolverSettings { backend: Backend::Clarabel, budget: Some(5), ..SolverSettings::default() };
    assert_eq!(bounded_clarabel.validate().unwrap_err().name, "budget");
    // A deadline bounds the active-set backends, not Clarabel.
    for (backend, refused) in [(Backend::Clarabel, true), (Backend::ActiveSet, false)] {
        let deadline = Some(std::time::Duration::from_micros(500));
        let settings = SolverSettings { backend, deadline, ..SolverSettings::default() };
        let built = PredictiveController::new("x", arm(), good(), settings);
        assert_eq!(built.err().map(|e| e.name), refused.then(|| "deadline".to_owned()), "{backend:?}");
    }
    assert!(PredictiveController::new("x", arm(), good(), SolverSettings::default()).is_ok());
}

/// The iteration cap means the same for every backend: with a cap of one
/// iteration, a step that needs more (far from the reference, bounds
/// active) reports `MaxIterations`, still within the limits.
#[test]
fn the_iteration_cap_holds_for_every_backend() {
    let r = reference(100);
    for backend in [Backend::ActiveSet, Backend::DualActiveSet, Backend::Clarabel] {
        let settings = SolverSettings { backend, max_iterations: Some(1), budget: None, deadline: None };
        let mut c = PredictiveController::new("x", arm(), paper_problem(1.0, 1e-8), settings).unwrap();
        let q = r.at(0).q + Vector2::new(0.3, -0.3);
        let step = c.step(0, &JointState { q, qd: Vector2::zeros() }, &r.window(0, c.window_len())).unwrap();
        let qp = step.report.qp.unwrap();
        assert_eq!(qp.status, QpStatus::MaxIterations, "{backend:?}");
        assert!(qp.iterations <= 1, "{backend:?}: {} iterations", qp.iterations);
        assert!(step.torque.x.abs() <= 10.0 && step.torque.y.abs() <= 1.0);
    }
}

/// A non-finite measured state is an error, not a silent NaN torque.
#[test]
fn a_non_finite_state_is_an_error() {
    let r = reference(100);
    let mut c = controller(1.0, 1e-8, Backend::Auto);
    let state = JointState { q: Vector2::new(f64::NAN, 0.0), qd: Vector2::zeros() };
    let e = c.step(0, &state, &r.window(0, c.window_len())).unwrap_err();
    assert!(e.to_string().contains("state.q[0]"), "{e}");
}

/// With the paper's R = 0 the dual active set takes `H⁻¹ = (I ⊗ M) K⁻¹
/// (I ⊗ M)` from a set-up-time `K⁻¹` instead of inverting `H`: in closed loop
/// it traces the primal active set's path (the QP is the same; measured:
/// 7e-14 m in position, 5e-9 N m in torque over 500 steps).
#[test]
fn structured_dual_active_set_traces_the_primal_path_with_r_zero() {
    let (a, b) = (closed_loop(0.0, Backend::ActiveSet), closed_loop(0.0, Backend::DualActiveSet));
    let worst_p = a.iter().zip(&b).map(|(x, y)| (x.position - y.position).norm()).fold(0.0, f64::max);
    let worst_tau = a.iter().zip(&b).map(|(x, y)| (x.tau - y.tau).abs().max()).fold(0.0, f64::max);
    eprintln!("R = 0: position {worst_p:e} m, torque {worst_tau:e} N m");
    assert!(worst_p < 1e-9 && worst_tau < 1e-6, "position {worst_p} m, torque {worst_tau} N m");
    assert!(always_optimal(&b), "always optimal");
}

/// With R = 1e-8 the dual active set takes `H⁻¹` written from the
/// Hessian's Kronecker structure (`StructuredInverse`) instead of
/// inverting `H`: in closed loop it traces the primal active set's path.
#[test]
fn kronecker_dual_active_set_traces_the_primal_path_with_r() {
    let (a, b) = (closed_loop(1e-8, Backend::ActiveSet), closed_loop(1e-8, Backend::DualActiveSet));
    let worst_p = a.iter().zip(&b).map(|(x, y)| (x.position - y.position).norm()).fold(0.0, f64::max);
    let worst_tau = a.iter().zip(&b).map(|(x, y)| (x.tau - y.tau).abs().max()).fold(0.0, f64::max);
    eprintln!("R = 1e-8: position {worst_p:e} m, torque {worst_tau:e} N m");
    assert!(worst_p < 1e-9 && worst_tau < 1e-6, "position {worst_p} m, torque {worst_tau} N m");
    assert!(always_optimal(&b), "always optimal");
}

/// A window shorter than `Z + 1` samples is refused, naming the policy;
/// with the hold policy asked for, the step equals the step with the last
/// sample repeated by hand.
#[test]
fn a_short_window_is_an_error_unless_the_hold_is_asked_for() {
    use cesmpc_control::ReferenceWindow;
    let r = reference(100);
    let k = 97;
    let (mut short, mut padded) = (controller(1.0, 1e-8, Backend::Auto), controller(1.0, 1e-8, Backend::Auto));
    let len = short.window_len();
    let samples = &r.samples()[k..];
    assert!(samples.len() < len, "the test needs a short window");
    let state = JointState { q: r.at(k).q + Vector2::new(0.01, -0.01), qd: r.at(k).qd };
    let window = ReferenceWindow::new(samples).unwrap();
    let e = short.step(k, &state, &window).unwrap_err();
    assert!(e.to_string().contains(&format!("reads {len} samples")), "{e}");
    let held = short.step(k, &state, &window.holding_last()).unwrap();
    let by_hand: Vec<_> = (0..len).map(|i| *r.at(k + i)).collect();
    let full = padded.step(k, &state, &ReferenceWindow::new(&by_hand).unwrap()).unwrap();
    assert_eq!(held.torque, full.torque);
}

/// A lowered torque limit holds from the next step: from 0.3 rad off the
/// circle the paper's limits (10, 1 N m) give torques beyond half of them,
/// and with half of them set every torque keeps the new limits and some
/// reach them; a limit that is not positive is refused and leaves the
/// limits as they were.
#[test]
fn a_lowered_torque_limit_holds_from_the_next_step() {
    let r = reference(100);
    let mut c = controller(1.0, 1e-4, Backend::Auto);
    let state = JointState { q: r.at(0).q + Vector2::new(-0.3, 0.3), qd: Vector2::zeros() };
    let len = c.window_len();
    let half = Vector2::new(5.0, 0.5);
    let full = c.step(0, &state, &r.window(0, len)).unwrap().torque;
    assert!(full.x.abs() > half.x || full.y.abs() > half.y, "{full}");
    let e = c.set_torque_limit(&Vector2::new(-1.0, 1.0)).unwrap_err();
    assert!(e.to_string().contains("torque_limit[0]"), "{e}");
    assert_eq!(c.problem().torque_limit, Vector2::new(10.0, 1.0));
    c.set_torque_limit(&half).unwrap();
    assert_eq!(c.problem().torque_limit, half);
    let lowered = c.step(1, &state, &r.window(1, len)).unwrap().torque;
    assert!(lowered.x.abs() <= half.x && lowered.y.abs() <= half.y, "{lowered}");
    assert!((0..2).any(|j| lowered[j].abs() >= half[j] * (1.0 - 1e-9)), "{lowered}: no torque at the new limits");
}

/// The report's active bounds are the planned torques at their limits
/// (within 1e-9 of them, the equilibrated solve's rounding): from 0.3 rad
/// off the circle the certified plan of an optimal single-mode step has
/// some, counted here from the plan itself.
#[test]
fn the_active_bounds_are_the_planned_torques_at_their_limits() {
    let r = reference(100);
    for backend in [Backend::Auto, Backend::ActiveSet] {
        let mut c = controller(1.0, 1e-4, backend);
        let state = JointState { q: r.at(0).q + Vector2::new(-0.3, 0.3), qd: Vector2::zeros() };
        let qp = c.step(0, &state, &r.window(0, c.window_len())).unwrap().report.qp.unwrap();
        assert_eq!(qp.status, QpStatus::Optimal);
        let (plan, _) = c.certified_plan().expect("an optimal step without rows certifies its plan");
        let limit = [10.0, 1.0];
        let at_limits = plan.iter().enumerate().filter(|(i, u)| (u.abs() - limit[i % 2]).abs() <= 1e-9 * limit[i % 2]);
        let counted = at_limits.count();
        assert!(counted > 0, "{backend:?}: no bound active");
        assert_eq!(qp.active_bounds, counted, "{backend:?}");
    }
}
