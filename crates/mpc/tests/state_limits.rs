//! The joint position and speed limits kept by the predictive controller:
//! in closed loop from a start far from the reference, against the same
//! controller without them, and the limit rows' predictions against a
//! closed form.

use cesmpc_model::{JointLimits, TwoLinkArm};
use cesmpc_mpc::{Backend, MpcProblem, PredictiveController, TerminalPolicy};
use nalgebra::Vector2;

use cesmpc_control::{Controller, JointState};

use crate::common::{
    Row, T, TORQUE, arm, circle_reference, closed_loop, paper_dual_mode, paper_plant, paper_problem, solver,
    start_limits,
};

/// `steps` closed-loop steps of the controller of `problem` from the
/// circle's start with `offset`, on a plant with 10 substeps (RK4).
fn run(problem: MpcProblem<2>, backend: Backend, offset: Vector2<f64>, steps: usize) -> Vec<Row> {
    let reference = circle_reference(steps + 20);
    let mut plant = paper_plant(reference.at(0).q + offset);
    let mut controller = PredictiveController::new("c", arm(), problem, solver(backend)).unwrap();
    let (rows, completed) = closed_loop(&mut plant, &mut controller, &reference, steps);
    assert!(completed);
    rows
}

/// Largest `|q'_j| / v_j` and position use over a run.
fn worst_use(rows: &[Row], limits: &JointLimits<2>) -> (f64, f64) {
    rows.iter().fold((0.0, 0.0), |(v, p), row| {
        let speed = (0..2).map(|j| limits.velocity_use(j, row.qd[j])).fold(v, f64::max);
        let position = (0..2).map(|j| limits.position_use(j, row.q[j])).fold(p, f64::max);
        (speed, position)
    })
}

/// From a start 0.3 rad off the path (0.055 rad inside the first joint's
/// lower limit), every mode without the limits exceeds the speed limit and
/// with them keeps both limits (the controllers keep limits 0.005 rad and
/// 2 % inside the arm's); the same runs on the dense and the structured
/// paths.
#[test]
fn every_mode_keeps_the_limits_from_a_far_start() {
    let arm_limits = start_limits();
    let kept = arm_limits.tightened(0.005, 0.02).unwrap();
    let offset = Vector2::new(-0.3, 0.3);
    let dual = |policy| Some(cesmpc_mpc::DualMode { policy, ..paper_dual_mode() });
    for (name, dual_mode) in
        [("single", None), ("terminal", dual(TerminalPolicy::EveryStep)), ("dual", dual(TerminalPolicy::Switching))]
    {
        for backend in [Backend::Auto, Backend::ActiveSet] {
            let free = MpcProblem { dual_mode: dual_mode.clone(), ..paper_problem(1.0, 1e-8) };
            let (speed, _) = worst_use(&run(free.clone(), backend, offset, 600), &arm_limits);
            assert!(speed > 1.2, "{name} {backend:?}: without limits the start needs {speed} of the speed limit");
            let limited = MpcProblem { state_limits: Some(kept), ..free };
            let rows = run(limited, backend, offset, 600);
            let (speed, position) = worst_use(&rows, &arm_limits);
            assert!(speed <= 1.0 && position <= 1.0, "{name} {backend:?}: speed use {speed}, position use {position}");
            // And the arm reaches the path all the same.
            let last = rows.last().unwrap();
            let reference = circle_reference(620);
            let gap = (last.q - reference.at(599).q).norm();
            assert!(gap < 1e-3, "{name} {backend:?}: {gap:e} rad from the reference at the end");
        }
    }
}

/// Where the rows bind, the structured path (the Hessian's inverse from
/// its Kronecker structure, taken in the single mode) and the dense one
/// (the inverse by inversion) solve the same strictly convex QP: on the
/// states of one closed loop, the same torques to rounding (1.6e-9 N m
/// here; an inverse 0.1 % off is 4e-4 N m apart).
#[test]
fn the_structured_and_dense_row_solves_agree() {
    let kept = start_limits().tightened(0.005, 0.02).unwrap();
    let problem = MpcProblem { state_limits: Some(kept), ..paper_problem(1.0, 1e-4) };
    let mut with_rows = 0;
    on_both_paths(problem, |k, [structured, _], [a, b]| {
        with_rows += usize::from(structured.last_row_qp().is_some());
        let gap = (a - b).abs().max();
        assert!(gap < 1e-7, "{gap:e} N m apart at step {k}");
    });
    assert!(with_rows >= 3, "the rows bind in {with_rows} steps");
}

/// Steps the structured (`Auto`) and the dense (`ActiveSet`) controllers of
/// `problem` on the states of the structured one's closed loop from 0.3 rad
/// off the circle (40 steps): `each(step, [structured, dense], [torque of
/// each])`.
fn on_both_paths(
    problem: MpcProblem<2>,
    mut each: impl FnMut(usize, [&PredictiveController<TwoLinkArm, 2>; 2], [Vector2<f64>; 2]),
) {
    let reference = circle_reference(80);
    let states = run(problem.clone(), Backend::Auto, Vector2::new(-0.3, 0.3), 40);
    let controller = |backend| PredictiveController::new("c", arm(), problem.clone(), solver(backend)).unwrap();
    let (mut structured, mut dense) = (controller(Backend::Auto), controller(Backend::ActiveSet));
    let len = structured.window_len();
    for (k, row) in states.iter().enumerate() {
        let state = JointState { q: row.q, qd: row.qd };
        let a = structured.step(k, &state, &reference.window(k, len)).unwrap().torque;
        let b = dense.step(k, &state, &reference.window(k, len)).unwrap().torque;
        each(k, [&structured, &dense], [a, b]);
    }
}

/// In the terminal mode the row solve searches the terminal constraint's
/// multiplier `μ`, at each `μ` on `H + μ CᵀC`: the structured path takes
/// its inverse as the Hessian with the terminal weight scaled by `1 + μ`,
/// the dense path inverts it. From the far start the terminal constraint
/// cannot be met for 38 steps (`ξ` from 3.4 down), `μ` is large, and the
/// dense inversion of the ill-conditioned matrix loses accuracy: measured,
/// the structured answer's objective is below the dense one's at every such
/// step (by 2e-4 to 17 % of it), in 3-30 times fewer dual iterations, and
/// the first torques differ by up to 5.5e-3 N m. With `σ = 1` at every `μ`
/// instead (the penalty left out of the inverse) the structured objective
/// is the higher one from step 15.
#[test]
fn the_structured_terminal_row_solve_is_never_worse_than_the_dense() {
    let kept = start_limits().tightened(0.005, 0.02).unwrap();
    let dual_mode = Some(cesmpc_mpc::DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() });
    let problem = MpcProblem { state_limits: Some(kept), dual_mode, ..paper_problem(1.0, 1e-4) };
    let mut compared = 0;
    on_both_paths(problem, |k, [structured, dense], [a, b]| {
        let (Some(s), Some(d)) = (structured.last_row_objective(), dense.last_row_objective()) else { return };
        assert!(s.is_finite() && s <= d + 1e-12 * d.abs(), "step {k}: structured {s:e} above dense {d:e}");
        let gap = (a - b).abs().max();
        assert!(gap < 1e-2, "{gap:e} N m apart at step {k}");
        compared += 1;
    });
    assert!(compared >= 30, "the rows bind in {compared} steps");
}

/// Largest `|τ(k) - τ(k-1)| / T` of the commands (from the gravity torque
/// at the start) and `|q'(k+1) - q'(k)| / T` of the arm, per joint.
fn worst_rates(rows: &[Row]) -> ([f64; 2], [f64; 2]) {
    use cesmpc_model::Dynamics;
    let mut before = arm().gravity(&rows[0].q);
    let (mut rate, mut acceleration) = ([0.0_f64; 2], [0.0_f64; 2]);
    for (k, row) in rows.iter().enumerate() {
        for j in 0..2 {
            rate[j] = rate[j].max((row.command[j] - before[j]).abs() / T);
            if let Some(next) = rows.get(k + 1) {
                acceleration[j] = acceleration[j].max((next.qd[j] - row.qd[j]).abs() / T);
            }
        }
        before = row.command;
    }
    (rate, acceleration)
}

/// Acceleration and torque-rate limits: from the far start the controller
/// with the position and speed limits alone changes its torques by up to
/// 4900 and 700 N m/s (single mode; 6800 and 790 terminal) and accelerates
/// the arm at up to 290 and 510 rad/s²; with a torque-rate limit of 300 and
/// 30 N m/s and an acceleration limit of 60 rad/s² on both joints, every
/// command keeps the rate (the commands are the controller's: to the
/// solver's tolerance in the single mode, 3e-9 measured; within 1 % in the
/// terminal mode, 0.56 % measured, whose first steps cannot meet the
/// terminal constraint and trade it against the soft rows at a hundredth of
/// their price), the arm's acceleration
/// stays within 2 % of the limit (the Taylor model's acceleration is
/// constant over a period, the arm's is not; 0.35 % measured), and the arm
/// still reaches the path.
#[test]
fn acceleration_and_torque_rate_limits_are_kept() {
    let kept = start_limits().tightened(0.005, 0.02).unwrap();
    let offset = Vector2::new(-0.3, 0.3);
    let dual = |policy| Some(cesmpc_mpc::DualMode { policy, ..paper_dual_mode() });
    let rated = JointLimits { acceleration: Vector2::new(60.0, 60.0), torque_rate: Vector2::new(300.0, 30.0), ..kept };
    for (name, dual_mode, rate_tolerance) in
        [("single", None, 1e-6), ("terminal", dual(TerminalPolicy::EveryStep), 1e-2)]
    {
        let problem =
            |l| MpcProblem { dual_mode: dual_mode.clone(), state_limits: Some(l), ..paper_problem(1.0, 1e-8) };
        let (rate, acceleration) = worst_rates(&run(problem(kept), Backend::Auto, offset, 600));
        assert!(rate[0] > 600.0 && acceleration[0] > 90.0, "{name}: without the limits {rate:?}, {acceleration:?}");
        let rows = run(problem(rated), Backend::Auto, offset, 600);
        let (rate, acceleration) = worst_rates(&rows);
        for j in 0..2 {
            assert!(rate[j] <= rated.torque_rate[j] * (1.0 + rate_tolerance), "{name}: rate {rate:?}");
            assert!(acceleration[j] <= rated.acceleration[j] * 1.02, "{name}: acceleration {acceleration:?}");
        }
        let (speed, position) = worst_use(&rows, &start_limits());
        assert!(speed <= 1.0 && position <= 1.0, "{name}: speed use {speed}, position use {position}");
        let gap = (rows.last().unwrap().q - circle_reference(620).at(599).q).norm();
        assert!(gap < 1e-3, "{name}: {gap:e} rad from the reference at the end");
    }
}

/// Where the limits never bind, a controller with them is the controller
/// without them, bit for bit (the QP without the rows is a relaxation whose
/// solution keeps them).
#[test]
fn loose_limits_change_nothing() {
    let loose = JointLimits { velocity: Vector2::new(50.0, 50.0), ..JointLimits::torque_only(Vector2::from(TORQUE)) };
    let offset = Vector2::new(0.03, -0.03);
    for backend in [Backend::Auto, Backend::ActiveSet] {
        let free = run(paper_problem(1.0, 1e-8), backend, offset, 300);
        let limited = run(MpcProblem { state_limits: Some(loose), ..paper_problem(1.0, 1e-8) }, backend, offset, 300);
        for (a, b) in free.iter().zip(&limited) {
            assert_eq!(a.command, b.command, "{backend:?} at {} s", a.t);
        }
    }
}

/// Limits whose torques differ from the problem's, or that are inverted,
/// are refused by name.
#[test]
fn bad_limits_are_refused() {
    let with = |limits| MpcProblem { state_limits: Some(limits), ..paper_problem(1.0, 1e-8) };
    let mut other = start_limits();
    other.torque[0] = 5.0;
    assert_eq!(with(other).validate().unwrap_err().name, "state_limits.torque");
    let mut inverted = start_limits();
    inverted.lower[1] = 4.0;
    assert_eq!(with(inverted).validate().unwrap_err().name, "position_lower[1]");
}
