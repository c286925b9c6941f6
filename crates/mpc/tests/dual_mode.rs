//! The dual-mode controller on the nonlinear plant: the local law keeps the
//! state in the terminal set, the MPC with the terminal cone steers into it,
//! and an unreachable terminal set is relaxed, not infeasible.

use cesmpc_control::{Mode, StepReport};
use cesmpc_model::{Plant, PlantSettings};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, TerminalPolicy};
use nalgebra::Vector2;

use crate::common;
use common::{Row, T, arm, circle_reference, closed_loop, paper_dual_mode, paper_problem, solver};

const LIMITS: [f64; 2] = [10.0, 1.0];
/// Torque weight of the terminal-mode comparison (the recommended 1e-8).
const R_TEST: f64 = 1e-8;

struct Log {
    rows: Vec<Row>,
    completed: bool,
}

fn run(lambda: f64, offset: Vector2<f64>, velocity: Vector2<f64>, steps: usize) -> (Log, DualMode) {
    let reference = circle_reference(steps + 20);
    let dual = paper_dual_mode();
    let problem = MpcProblem { dual_mode: Some(dual.clone()), ..paper_problem(lambda, 0.0) };
    let mut c = PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::ActiveSet)).unwrap();
    let plant_settings = PlantSettings::new(T, 10, Vector2::from(LIMITS));
    let start = reference.at(0);
    let mut plant = Plant::new(arm(), plant_settings, start.q + offset, start.qd + velocity).unwrap();
    let (rows, completed) = closed_loop(&mut plant, &mut c, &reference, steps);
    (Log { rows, completed }, dual)
}

/// One value of every step report.
fn series(log: &Log, value: impl Fn(&StepReport) -> f64) -> Vec<f64> {
    log.rows.iter().map(|r| value(&r.report)).collect()
}

/// 1 in the local law, 0 in the MPC.
fn mode(r: &StepReport) -> f64 {
    if r.dual_mode.unwrap().mode == Mode::LocalLaw { 1.0 } else { 0.0 }
}

fn terminal_value(r: &StepReport) -> f64 {
    r.dual_mode.unwrap().terminal_value
}

fn relaxation(r: &StepReport) -> f64 {
    r.dual_mode.unwrap().relaxation
}

/// Started inside Ω (V0 = 0.25 .. 0.95 in several directions of δ = e for
/// λ = 0; for λ = 1, where δ = ((e1 + λε)/(1+λ), e2) is an oblique image of
/// the error, half the error, checked to start inside), the local law on the
/// nonlinear RK4 plant keeps δᵀPδ <= 1 for 2 s, never leaves the local mode
/// and stays within the torque limits. Tolerance: none (V <= 1 exactly).
#[test]
fn local_law_keeps_the_nonlinear_plant_inside_the_terminal_set() {
    let dual = paper_dual_mode();
    let p = &dual.p;
    for (dir, level) in [
        ((1.0, 0.0, 0.0, 0.0), 0.5),
        ((0.0, 1.0, 0.0, 0.0), 0.95),
        ((1.0, -1.0, 0.0, 0.0), 0.8),
        ((0.3, 0.2, 1.0, -1.0), 0.25),
    ] {
        let d = nalgebra::DVector::from_column_slice(&[dir.0, dir.1, dir.2, dir.3]);
        let scale = (level / (d.transpose() * p * &d)[(0, 0)]).sqrt();
        let d = d * scale;
        for (lambda, shrink) in [(0.0, 1.0), (1.0, 0.5)] {
            let (log, _) = run(lambda, Vector2::new(d[0], d[1]) * shrink, Vector2::new(d[2], d[3]) * shrink, 1000);
            assert!(log.completed);
            let modes = series(&log, mode);
            let values = series(&log, terminal_value);
            if let Some(k) = modes.iter().position(|&m| m < 0.5) {
                panic!(
                    "dir {dir:?} level {level} lambda {lambda}: left the local mode at step {k}, V = {:?}",
                    &values[k.saturating_sub(2)..(k + 2).min(values.len())]
                );
            }
            let worst = values.iter().copied().fold(0.0, f64::max);
            assert!(worst <= 1.0, "V reached {worst}");
            if shrink >= 1.0 {
                assert!((values[0] - level).abs() < 1e-6, "{} vs {level}", values[0]);
            }
            assert!(values[0] <= 1.0, "must start inside: {}", values[0]);
            for r in &log.rows {
                assert!(r.tau.x.abs() <= LIMITS[0] && r.tau.y.abs() <= LIMITS[1]);
                assert!((r.tau - r.command).norm() < 1e-12, "the plant had to clip");
            }
        }
    }
}

/// From a 0.15 rad initial error the controller starts in the MPC with the
/// terminal cone, reaches Ω, then stays in the local law. Only the first
/// step cannot quite reach Ω within Z T = 20 ms (relaxation 4.5e-3, measured);
/// afterwards the hard constraint holds (relaxation < 1e-9).
#[test]
fn mpc_steers_into_the_terminal_set_and_switches() {
    let (log, _) = run(1.0, Vector2::new(0.15, -0.15), Vector2::zeros(), 300);
    assert!(log.completed);
    let modes = series(&log, mode);
    let first_local = modes.iter().position(|&m| m > 0.5).expect("reaches the terminal set");
    assert!(first_local > 0 && first_local < 100, "{first_local}");
    assert!(modes[first_local..].iter().all(|&m| m > 0.5), "stays in the local law");
    let relax = series(&log, relaxation);
    assert!(relax[0] < 1e-2, "{}", relax[0]);
    assert!(relax[1..first_local].iter().all(|&x| x < 1e-9), "{:?}", &relax[..first_local]);
    assert!(log.rows.iter().all(|r| r.report.qp.is_none_or(|qp| qp.status == cesmpc_control::QpStatus::Optimal)));
}

/// A 0.8 rad error cannot reach Ω within Z T = 20 ms under the limits: the
/// soft constraint is relaxed (counted), the torque stays within limits and
/// the run completes.
#[test]
fn unreachable_terminal_set_is_relaxed_not_infeasible() {
    let (log, _) = run(1.0, Vector2::new(0.8, -0.8), Vector2::zeros(), 300);
    assert!(log.completed);
    let modes = series(&log, mode);
    let relax = series(&log, relaxation);
    let relaxed = (0..modes.len()).filter(|&k| modes[k] < 0.5 && relax[k] > 1e-6).count();
    assert!(relaxed > 0, "expected relaxed steps");
    for r in &log.rows {
        assert!(r.tau.x.abs() <= LIMITS[0] && r.tau.y.abs() <= LIMITS[1]);
    }
}

/// The terminal mode (terminal cost and constraint at every step) on the
/// nonlinear plant from a 0.15 rad error (the constraint active, and relaxed
/// at the first step), R = 1e-8: the project's multiplier search after the
/// single mode's solver (the primal active set, and Auto: the dual active
/// set on the Hessian's structure) and Clarabel's second-order cone trace
/// the same path to 1e-4 m (measured 2.6e-5 m). Step by step on the same states the two agree to 1e-9 N m
/// while the bounds of the first steps are active, then differ by up to
/// 7e-2 N m: with R = 1e-8 the QP is badly conditioned and the interior
/// point's answer moves along its weak directions at the same objective
/// (the objectives agree, `tests/qp.rs`); the active-set answer is exact.
/// The dual active set on the Hessian's structure follows the
/// primal path to 1e-9 m and 1e-6 N m. Every step stays in the MPC,
/// optimal, within the limits.
#[test]
fn terminal_mode_backends_trace_the_same_path() {
    let run = |backend: Backend| {
        let reference = circle_reference(320);
        let dual = DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() };
        let problem = MpcProblem { dual_mode: Some(dual), ..paper_problem(1.0, R_TEST) };
        let mut c = PredictiveController::new("ces-mpc", arm(), problem, solver(backend)).unwrap();
        let plant_settings = PlantSettings::new(T, 10, Vector2::from(LIMITS));
        let start = reference.at(0);
        let mut plant = Plant::new(arm(), plant_settings, start.q + Vector2::new(0.15, -0.15), start.qd).unwrap();
        let (rows, completed) = closed_loop(&mut plant, &mut c, &reference, 300);
        assert!(completed, "{backend:?}");
        rows
    };
    let distance =
        |a: &[Row], b: &[Row]| a.iter().zip(b).map(|(a, b)| (a.position - b.position).norm()).fold(0.0, f64::max);
    let clarabel = run(Backend::Clarabel);
    let (auto, active_set, operator) = (run(Backend::Auto), run(Backend::ActiveSet), run(Backend::DualActiveSet));
    // Auto is the dual active set on the Hessian's structure (with the
    // terminal weight scaled by 1 + μ in the multiplier search): the same
    // solver, the same path.
    assert!(distance(&auto, &operator) < 1e-12, "Auto and DualActiveSet: {} m", distance(&auto, &operator));
    // It solves the same QPs as the primal method exactly: its path and
    // torques.
    let torque = operator.iter().zip(&active_set).map(|(a, b)| (a.tau - b.tau).abs().max()).fold(0.0, f64::max);
    let relaxation = |r: &Row| r.report.dual_mode.unwrap().relaxation;
    let xi = operator.iter().zip(&active_set).map(|(a, b)| (relaxation(a) - relaxation(b)).abs()).fold(0.0, f64::max);
    eprintln!(
        "structured: position {:e} m, torque {torque:e} N m, relaxation {xi:e}",
        distance(&operator, &active_set)
    );
    assert!(distance(&operator, &active_set) < 1e-9 && torque < 1e-6 && xi < 1e-6, "structured: torque {torque}");
    for rows in [auto, active_set, operator] {
        let worst = distance(&rows, &clarabel);
        assert!(worst < 1e-4, "positions differ from Clarabel's by {worst} m");
        for r in &rows {
            assert_eq!(r.report.dual_mode.unwrap().mode, Mode::Mpc);
            assert!(r.report.qp.is_some_and(|qp| qp.status == cesmpc_control::QpStatus::Optimal));
            assert!(r.tau.x.abs() <= LIMITS[0] && r.tau.y.abs() <= LIMITS[1]);
        }
        assert!(rows[0].report.dual_mode.unwrap().relaxation > 1e-3, "relaxed at the first step");
    }
}

/// With a dual mode the terminal weight is the terminal set's `P` (eq. 21):
/// a different one set by hand is refused, not silently replaced, and `P`
/// itself (as [`PredictiveController::problem`] gives it back) is accepted.
#[test]
fn a_terminal_weight_other_than_the_dual_modes_p_is_refused() {
    let dual = paper_dual_mode();
    let with = |terminal: Option<nalgebra::DMatrix<f64>>| {
        let base = paper_problem(1.0, R_TEST);
        let weights = cesmpc_mpc::Weights { terminal, ..base.weights.clone() };
        let problem = MpcProblem { dual_mode: Some(dual.clone()), weights, ..base };
        PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::ActiveSet))
    };
    let e = with(Some(2.0 * &dual.p)).err().expect("refused");
    assert_eq!(e.name, "terminal", "{e}");
    let built = with(None).unwrap();
    assert_eq!(built.problem().weights.terminal.as_ref(), Some(&dual.p));
    assert!(with(built.problem().weights.terminal.clone()).is_ok());
}

/// The terminal relaxation's penalty is relative to the equilibrated QP on
/// every path (`ρ = penalty (1 + |f|∞)` of the equilibrated QP, which the
/// structured solver writes as `max_i |f_i| / sqrt(H_ii)`): with a penalty
/// of 0.01, low enough that `ξ` trades against the cost, the first step
/// from 0.15 rad off the circle gives the same `ξ` on the primal active set
/// as on the Hessian's structure (to 1e-8; measured 4e-12), and the same
/// torque, and a `ξ` larger than at the default penalty of 1e4 by more than
/// 5e-5 (measured: 0.0061898 against 0.0061291; a penalty of 1 gives
/// 0.0061359).
#[test]
fn the_terminal_penalty_is_the_same_on_every_path() {
    let reference = circle_reference(40);
    let first_step = |backend, penalty| {
        let dual = DualMode { policy: TerminalPolicy::EveryStep, penalty, ..paper_dual_mode() };
        let problem = MpcProblem { dual_mode: Some(dual), ..paper_problem(1.0, R_TEST) };
        let mut c = PredictiveController::new("c", arm(), problem, solver(backend)).unwrap();
        let start = reference.at(0);
        let state = cesmpc_control::JointState { q: start.q + Vector2::new(0.15, -0.15), qd: start.qd };
        let step = cesmpc_control::Controller::step(&mut c, 0, &state, &reference.window(0, 11)).unwrap();
        (step.torque, step.report.dual_mode.unwrap().relaxation)
    };
    let (dense, xi_dense) = first_step(Backend::ActiveSet, 0.01);
    let (structured, xi_structured) = first_step(Backend::Auto, 0.01);
    let (_, xi_default) = first_step(Backend::ActiveSet, 1e4);
    assert!(xi_dense > xi_default + 5e-5, "ξ {xi_dense} at a penalty of 0.01, {xi_default} at 1e4");
    assert!((xi_dense - xi_structured).abs() <= 1e-8, "ξ {xi_dense} against {xi_structured}");
    assert!((dense - structured).amax() <= 1e-6, "{dense} against {structured}");
}
