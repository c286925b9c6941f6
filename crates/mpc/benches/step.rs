//! Controller step times (criterion). Not run in CI. The solves of the
//! shared QP instances (`qp/<file>/<backend>`) are cesmpc-qp's `solve`
//! benchmark.
//!
//! * `step/<backend>`, `step-r0/<backend>`: one CES-MPC control step (QP
//!   build + solve, Z = 10, n = 2) on the states of a closed-loop run of the
//!   default scenario (paper's arm and circle, R = 1e-8 and the paper's
//!   R = 0), visited in order so that warm starts are as in closed loop.
//! * `dual/<case>`: the dual mode inside Ω and outside (active set with the
//!   multiplier search, and Clarabel's cone).
//! * `terminal/<mode>-<R>`: the terminal mode beside the single mode on the
//!   same closed-loop states.
//! * `deployable/<controller>`: on the noisy readings (5e-5 rad, 5e-3
//!   rad/s) of a closed loop with friction and a 20 % heavier tip, the
//!   terminal mode (R = 1e-8) reading them raw, and the deployable
//!   configuration (torque-rate weight 2e-2, behind the estimator with one
//!   sample of actuation delay) on the same readings.

use std::hint::black_box;

use cesmpc_control::{Controller, JointState, Mode, Reference};
use cesmpc_model::{Plant, PlantSettings, TwoLinkArm};
use cesmpc_mpc::{Backend, PredictiveController};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{T, arm, circle_reference, closed_loop, paper_dual_mode, paper_problem, solver};

fn controller(r: f64, backend: Backend) -> PredictiveController<TwoLinkArm, 2> {
    PredictiveController::new("ces-mpc", arm(), paper_problem(1.0, r), solver(backend)).unwrap()
}

/// The states of a closed-loop run of the default scenario (2750 steps), in
/// order, so that a benchmark sees the warm starts of closed loop.
fn closed_loop_states(reference: &Reference<2, 2>, r: f64) -> Vec<JointState<2>> {
    let settings = PlantSettings::new(T, 10, Vector2::new(10.0, 1.0));
    let mut plant =
        Plant::new(arm(), settings, reference.at(0).q + Vector2::new(0.03, -0.03), Vector2::zeros()).unwrap();
    let (rows, _) = closed_loop(&mut plant, &mut controller(r, Backend::ActiveSet), reference, 2750);
    rows.iter().map(|r| JointState { q: r.q, qd: r.qd }).collect()
}

/// Benchmarks one step per iteration, visiting `states` in order.
fn bench_sequence(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    mut ctrl: impl Controller<2, 2>,
    states: &[JointState<2>],
    reference: &Reference<2, 2>,
) {
    let mut k = 0;
    let len = ctrl.window_len();
    group.bench_function(name, |b| {
        b.iter(|| {
            let step = ctrl.step(k, &states[k], &reference.window(k, len)).unwrap();
            k = (k + 1) % states.len();
            black_box(step)
        })
    });
}

fn bench_step(c: &mut Criterion) {
    let reference = circle_reference(2761);
    for (group_name, r) in [("step", 1e-8), ("step-r0", 0.0)] {
        let states = closed_loop_states(&reference, r);
        let mut group = c.benchmark_group(group_name);
        let backends = [
            ("active-set", Backend::ActiveSet),
            ("dual-active-set", Backend::DualActiveSet),
            ("clarabel", Backend::Clarabel),
        ];
        for (name, backend) in backends {
            bench_sequence(&mut group, name, controller(r, backend), &states, &reference);
        }
        group.finish();
    }
}

/// The dual-mode step: inside Ω (the local law) and outside (the MPC with
/// the terminal constraint, by the active set and the multiplier search, and
/// by Clarabel's cone).
fn bench_dual(c: &mut Criterion) {
    let reference = circle_reference(2761);
    let problem = cesmpc_mpc::MpcProblem { dual_mode: Some(paper_dual_mode()), ..paper_problem(1.0, 1e-8) };
    let mut group = c.benchmark_group("dual");
    let cases = [
        ("local-law", 0.005, Backend::ActiveSet),
        ("mpc-cone", 0.15, Backend::ActiveSet),
        ("mpc-cone-clarabel", 0.15, Backend::Clarabel),
    ];
    for (name, error, backend) in cases {
        let mut ctrl = PredictiveController::new("ces-mpc", arm(), problem.clone(), solver(backend)).unwrap();
        let k = 1000;
        let s = reference.at(k);
        let state = JointState { q: s.q + Vector2::new(error, -error), qd: s.qd };
        let window = reference.window(k, ctrl.window_len());
        let mode = ctrl.step(k, &state, &window).unwrap().report.dual_mode.unwrap().mode;
        assert!((mode == Mode::LocalLaw) == (name == "local-law"), "{name}: mode {mode:?}");
        group.bench_function(name, |b| b.iter(|| black_box(ctrl.step(k, &state, &window).unwrap())));
    }
    group.finish();
}

/// The terminal mode (terminal cost and constraint every step) beside the
/// single mode, on the states of the single mode's closed-loop run, in the
/// same group so that their ratio is a same-minute measurement.
fn bench_terminal(c: &mut Criterion) {
    let reference = circle_reference(2761);
    let mut group = c.benchmark_group("terminal");
    for (label, r) in [("r1e-8", 1e-8), ("r0", 0.0)] {
        let states = closed_loop_states(&reference, r);
        let single = PredictiveController::new("ces-mpc", arm(), paper_problem(1.0, r), solver(Backend::Auto)).unwrap();
        bench_sequence(&mut group, &format!("single-{label}"), single, &states, &reference);
        let dual = cesmpc_mpc::DualMode { policy: cesmpc_mpc::TerminalPolicy::EveryStep, ..paper_dual_mode() };
        let problem = cesmpc_mpc::MpcProblem { dual_mode: Some(dual), ..paper_problem(1.0, r) };
        let terminal = PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::Auto)).unwrap();
        bench_sequence(&mut group, &format!("terminal-{label}"), terminal, &states, &reference);
    }
    group.finish();
}

/// One single-mode step against the horizon Z, on the states of the same
/// closed-loop run (R = 1e-8, active set).
fn bench_horizon(c: &mut Criterion) {
    let reference = circle_reference(2761 + 80);
    let states = closed_loop_states(&reference, 1e-8);
    let mut group = c.benchmark_group("horizon");
    for z in [5usize, 10, 20, 40, 80] {
        let problem = cesmpc_mpc::MpcProblem { horizon: z, ..paper_problem(1.0, 1e-8) };
        let settings = cesmpc_mpc::SolverSettings { max_iterations: Some(20 * z), ..solver(Backend::ActiveSet) };
        let ctrl = PredictiveController::new("ces-mpc", arm(), problem, settings).unwrap();
        bench_sequence(&mut group, &format!("Z={z}"), ctrl, &states, &reference);
    }
    group.finish();
}

/// Readings of a closed loop of the deployable controller on a plant with
/// friction, a 20 % heavier tip and measurement noise.
fn noisy_readings(reference: &Reference<2, 2>, steps: usize) -> Vec<JointState<2>> {
    let heavier = TwoLinkArm::new(cesmpc_model::TwoLinkParams { m1: 1.05, m2: 0.3, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap();
    let settings = PlantSettings {
        friction: Some(cesmpc_model::Friction {
            viscous: Vector2::new(0.05, 0.01),
            coulomb: Vector2::new(0.1, 0.02),
            smoothing_velocity: 0.01,
        }),
        noise: Some(cesmpc_model::MeasurementNoise { position_std: 5e-5, velocity_std: 5e-3, seed: 7 }),
        ..PlantSettings::new(T, 10, Vector2::new(10.0, 1.0))
    };
    let mut plant =
        Plant::new(heavier, settings, reference.at(0).q + Vector2::new(0.05, -0.05), Vector2::zeros()).unwrap();
    let mut controller = deployable();
    let len = controller.window_len();
    (0..steps)
        .map(|k| {
            let (q, qd) = plant.measure();
            let reading = JointState { q, qd };
            let step = controller.step(k, &reading, &reference.window(k, len)).unwrap();
            plant.step(&step.torque).unwrap();
            reading
        })
        .collect()
}

/// The terminal mode with the torque-rate weight 2e-2 behind the estimator
/// (noise levels of the readings, one sample of actuation delay).
fn deployable() -> cesmpc_control::Estimated<PredictiveController<TwoLinkArm, 2>, TwoLinkArm, 2> {
    let dual = cesmpc_mpc::DualMode { policy: cesmpc_mpc::TerminalPolicy::EveryStep, ..paper_dual_mode() };
    let mut problem = cesmpc_mpc::MpcProblem { dual_mode: Some(dual), ..paper_problem(1.0, 1e-8) };
    problem.weights.rate = Vector2::repeat(2e-2);
    let inner = PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::Auto)).unwrap();
    let settings = cesmpc_control::EstimatorSettings {
        velocity_std: Some(Vector2::repeat(5e-3)),
        actuation_delay: 1,
        ..cesmpc_control::EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(5e-5))
    };
    cesmpc_control::Estimated::new(inner, arm(), settings).unwrap()
}

fn bench_deployable(c: &mut Criterion) {
    let reference = circle_reference(2761);
    let readings = noisy_readings(&reference, 2750);
    let mut group = c.benchmark_group("deployable");
    let dual = cesmpc_mpc::DualMode { policy: cesmpc_mpc::TerminalPolicy::EveryStep, ..paper_dual_mode() };
    let problem = cesmpc_mpc::MpcProblem { dual_mode: Some(dual), ..paper_problem(1.0, 1e-8) };
    let raw = PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::Auto)).unwrap();
    bench_sequence(&mut group, "terminal-raw", raw, &readings, &reference);
    bench_sequence(&mut group, "terminal-rate-estimated", deployable(), &readings, &reference);
    group.finish();
}

criterion_group!(benches, bench_step, bench_dual, bench_terminal, bench_horizon, bench_deployable);
criterion_main!(benches);
