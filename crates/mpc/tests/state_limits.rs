//! The joint position and speed limits kept by the predictive controller:
//! in closed loop from a start far from the reference, against the same
//! controller without them, and the limit rows' predictions against a
//! closed form.

use cesmpc_model::{Dynamics, JointLimits, TaylorStep, TwoLinkArm};
use cesmpc_mpc::{Backend, MpcProblem, PredictiveController, TerminalPolicy};
use cesmpc_qp::{RowDualActiveSet, RowQp, SolveStatus};
use nalgebra::Vector2;

use cesmpc_control::{Controller, JointState};

use crate::common::{
    Row, T, TORQUE, arm, circle_reference, closed_loop, kept_limits, paper_dual_mode, paper_plant, paper_problem,
    rated_limits, solver, start_limits,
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
    let kept = kept_limits();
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
    let kept = kept_limits();
    let problem = MpcProblem { state_limits: Some(kept), ..paper_problem(1.0, 1e-4) };
    let mut with_rows = 0;
    on_both_paths(problem, |k, [structured, _], [a, b]| {
        with_rows += usize::from(structured.last_row_qp().is_some());
        let gap = (a - b).abs().max();
        assert!(gap < 1e-7, "{gap:e} N m apart at step {k}");
    });
    assert!(with_rows >= 3, "the rows bind in {with_rows} steps");
}

/// The objective a row solve reports is its QP's objective at its answer,
/// and that QP's minimum: in single mode, on the states of one closed loop
/// and on both paths, the definition (`½ zᵀHz + fᵀz` plus each group's
/// `ρ s + σ/2 s²` at its largest violation), computed here at the
/// certified plan in the exported QP's variables (`z = τ / D`, the box
/// `±τ_max / D`), is the reported value to rounding; and the exported QP
/// solved again from zero by a fresh dual active set has the same
/// objective, to what rows met to the solver's tolerance (`1e-10 (1 +
/// |b|)`) cost at `ρ` (about 4e4 here: measured gaps up to 1.1e-6).
#[test]
fn the_row_objective_is_the_row_qps_minimum() {
    let kept = kept_limits();
    let problem = MpcProblem { state_limits: Some(kept), ..paper_problem(1.0, 1e-4) };
    let (mut minima, mut answers) = (0, 0);
    on_both_paths(problem, |k, controllers, _| {
        for c in controllers {
            let Some(qp) = c.last_row_qp() else {
                assert!(c.last_row_objective().is_none(), "step {k}: an objective without a row solve");
                continue;
            };
            assert_penalty_is_relative(qp);
            let reported = c.last_row_objective().unwrap();
            if let Some((plan, 0)) = c.certified_plan() {
                let z: Vec<f64> = (0..qp.dim()).map(|j| plan[j] * qp.upper[j] / TORQUE[j % 2]).collect();
                let at = row_objective(qp, &z);
                assert!((at - reported).abs() <= 1e-12 * (1.0 + at.abs()), "step {k}: {reported} against {at}");
                answers += 1;
            }
            let mut solver = RowDualActiveSet::new(qp.dim(), qp.row_count(), qp.groups, 500);
            let mut x = vec![0.0; qp.dim()];
            assert_eq!(solver.solve(qp, &mut x).status, SolveStatus::Optimal, "step {k}");
            let minimum = row_objective(qp, &x);
            let bound = (0..qp.row_count())
                .flat_map(|i| [qp.row_lower[i], qp.row_upper[i]])
                .filter(|b| b.is_finite())
                .fold(0.0_f64, |a, b| a.max(b.abs()));
            let rounding = 1e-9 * (1.0 + minimum.abs()) + 2.0 * qp.penalty.linear * 1e-10 * (1.0 + bound);
            assert!((minimum - reported).abs() <= rounding, "step {k}: {reported} against {minimum}");
            minima += 1;
        }
    });
    assert!(minima >= 6 && answers >= 6, "the rows bind in {minima} solves, {answers} with a certified plan");
}

/// Where the rows cannot be met (a start at 1.2 times a speed limit that
/// an acceleration limit of 20 rad/s² cannot brake within the horizon),
/// the slacks are positive and their quadratic cost counts: the objective
/// reported is again the minimum of the exported QP solved afresh.
#[test]
fn the_row_objective_counts_the_slacks_where_the_rows_cannot_be_met() {
    let kept = kept_limits();
    let braking = JointLimits { acceleration: Vector2::new(20.0, 20.0), ..kept };
    let problem = MpcProblem { state_limits: Some(braking), ..paper_problem(1.0, 1e-4) };
    let reference = circle_reference(40);
    let mut slacks = 0.0_f64;
    for backend in [Backend::Auto, Backend::ActiveSet] {
        let mut c = PredictiveController::new("c", arm(), problem.clone(), solver(backend)).unwrap();
        let state = JointState { q: reference.at(0).q, qd: Vector2::new(1.2 * kept.velocity.x, 0.0) };
        c.step(0, &state, &reference.window(0, c.window_len())).unwrap();
        let qp = c.last_row_qp().expect("the rows bind");
        assert_penalty_is_relative(qp);
        let mut solver = RowDualActiveSet::new(qp.dim(), qp.row_count(), qp.groups, 500);
        let mut x = vec![0.0; qp.dim()];
        assert_eq!(solver.solve(qp, &mut x).status, SolveStatus::Optimal);
        slacks = slacks.max(solver.slacks().iter().fold(0.0, |a: f64, s| a.max(*s)));
        let (minimum, reported) = (row_objective(qp, &x), c.last_row_objective().unwrap());
        assert!(
            (minimum - reported).abs() <= 1e-9 * (1.0 + minimum.abs()),
            "{backend:?}: {reported} against {minimum}"
        );
    }
    assert!(slacks > 1e-3, "the largest slack is {slacks:e}");
}

/// The rows' exact-penalty weight is relative to the equilibrated QP (`ρ =
/// LIMIT_PENALTY (1 + |f|∞)` in the single mode), their slack curvature 1.
fn assert_penalty_is_relative(qp: &RowQp) {
    let f_max = (0..qp.dim()).map(|j| qp.f[j].abs()).fold(0.0, f64::max);
    let rho = cesmpc_mpc::LIMIT_PENALTY * (1.0 + f_max);
    assert!((qp.penalty.linear - rho).abs() <= 1e-12 * rho, "ρ = {} against {rho}", qp.penalty.linear);
    assert_eq!(qp.penalty.quadratic.to_bits(), 1.0_f64.to_bits());
}

/// `½ xᵀHx + fᵀx + Σ_g (ρ s_g + σ/2 s_g²)` of a [`RowQp`] at `x`, with
/// `s_g` the largest violation of group `g`'s rows.
fn row_objective(qp: &RowQp, x: &[f64]) -> f64 {
    let m = qp.dim();
    let quadratic: f64 =
        (0..m).map(|i| x[i] * (0.5 * (0..m).map(|j| qp.h[(i, j)] * x[j]).sum::<f64>() + qp.f[i])).sum();
    let mut slack = vec![0.0_f64; qp.groups];
    for i in 0..qp.row_count() {
        let c: f64 = (0..m).map(|j| qp.rows_t[(j, i)] * x[j]).sum();
        let violation = (qp.row_lower[i] - c).max(c - qp.row_upper[i]).max(0.0);
        slack[qp.group[i]] = slack[qp.group[i]].max(violation);
    }
    let penalty = qp.penalty;
    quadratic + slack.iter().map(|s| penalty.linear * s + 0.5 * penalty.quadratic * s * s).sum::<f64>()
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
    let kept = kept_limits();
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
    let kept = kept_limits();
    let offset = Vector2::new(-0.3, 0.3);
    let dual = |policy| Some(cesmpc_mpc::DualMode { policy, ..paper_dual_mode() });
    let rated = rated_limits();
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

/// The limit rows are the Taylor model's predictions (eq. 4-5, frozen at
/// the step's state): for a torque sequence (any: the rows are linear in
/// it), each row's place in its band, `(c z - l) / (u - l)`, is the
/// prediction's place in the limit's band, computed here step by step:
/// positions `q_{i+1} = q_i + T q'_i + T²/2 a_i` and speeds `q'_{i+1} =
/// q'_i + T a_i` with `a_i = f + M⁻¹ τ_i`, the accelerations `a_i`, and the
/// torque rates `τ_i - τ_{i-1}` from the last applied torque (the gravity
/// torque before the first step). The rows come kind by kind (positions,
/// speeds, accelerations, rates), each step by step, joint by joint.
#[test]
fn the_limit_rows_are_the_taylor_predictions() {
    let rated = rated_limits();
    let problem = MpcProblem { state_limits: Some(rated), ..paper_problem(1.0, 1e-4) };
    let (horizon, model) = (problem.horizon, arm());
    let reference = circle_reference(60);
    let mut controller = PredictiveController::new("c", arm(), problem, solver(Backend::Auto)).unwrap();
    let mut plant = paper_plant(reference.at(0).q + Vector2::new(-0.3, 0.3));
    let mut previous = model.gravity(&plant.state().0);
    let torques: Vec<Vector2<f64>> =
        (0..horizon).map(|i| Vector2::new(7.0 * (0.7 * i as f64).sin(), 0.8 * (1.3 * i as f64).cos())).collect();
    let mut checked = 0;
    for k in 0..20 {
        let (q, qd) = plant.state();
        let step = controller.step(k, &JointState { q, qd }, &reference.window(k, controller.window_len())).unwrap();
        if let Some(qp) = controller.last_row_qp() {
            let mut predicted: [Vec<Vector2<f64>>; 4] = Default::default();
            let prediction = taylor_prediction((q, qd), torques.iter().copied());
            for (i, (tau, (position, speed, a))) in torques.iter().zip(prediction).enumerate() {
                let before = if i == 0 { previous } else { torques[i - 1] };
                for (kind, value) in [position, speed, a, tau - before].into_iter().enumerate() {
                    predicted[kind].push(value);
                }
            }
            let bands = [
                (rated.lower, rated.upper),
                (-rated.velocity, rated.velocity),
                (-rated.acceleration, rated.acceleration),
                (-rated.torque_rate * T, rated.torque_rate * T),
            ];
            let z: Vec<f64> = (0..qp.dim()).map(|j| torques[j / 2][j % 2] * qp.upper[j] / TORQUE[j % 2]).collect();
            assert_eq!(qp.row_count(), 4 * 2 * horizon);
            for row in 0..qp.row_count() {
                let norm = (0..qp.dim()).map(|j| qp.rows_t[(j, row)].powi(2)).sum::<f64>().sqrt();
                assert!((norm - 1.0).abs() <= 1e-12, "step {k}, row {row}: norm {norm}");
            }
            for (kind, (lower, upper)) in bands.iter().enumerate() {
                for (i, value) in predicted[kind].iter().enumerate() {
                    for r in 0..2 {
                        let row = kind * 2 * horizon + i * 2 + r;
                        let cz: f64 = (0..qp.dim()).map(|j| qp.rows_t[(j, row)] * z[j]).sum();
                        let in_row = (cz - qp.row_lower[row]) / (qp.row_upper[row] - qp.row_lower[row]);
                        let in_band = (value[r] - lower[r]) / (upper[r] - lower[r]);
                        assert!(
                            (in_row - in_band).abs() <= 1e-9 * (1.0 + in_band.abs()),
                            "step {k}, kind {kind}, prediction {i}, joint {r}: {in_row} against {in_band}"
                        );
                    }
                }
            }
            checked += 1;
        }
        previous = step.torque;
        plant.step(&step.torque).unwrap();
    }
    assert!(checked >= 3, "the rows bind in {checked} steps");
}

/// A terminal-mode plan certified where the limit rows bind ends inside
/// `Ω`: its last predicted state (the Taylor model frozen at the step's
/// state, as the prediction) deviates from the reference's last sample of
/// the window (no synchronisation offset: `λ = 0`) by a `δ` with `δᵀPδ <=
/// 1` (to 1e-6).
#[test]
fn a_certified_terminal_plan_with_rows_ends_in_the_terminal_set() {
    let kept = kept_limits();
    let dual_mode = cesmpc_mpc::DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() };
    let p = dual_mode.p.clone();
    let problem = MpcProblem { state_limits: Some(kept), dual_mode: Some(dual_mode), ..paper_problem(0.0, 1e-4) };
    let horizon = problem.horizon;
    let reference = circle_reference(200);
    let mut controller = PredictiveController::new("c", arm(), problem, solver(Backend::Auto)).unwrap();
    let mut plant = paper_plant(reference.at(0).q + Vector2::new(-0.3, 0.3));
    let mut checked = 0;
    for k in 0..120 {
        let (q, qd) = plant.state();
        let step = controller.step(k, &JointState { q, qd }, &reference.window(k, controller.window_len())).unwrap();
        if let (Some(_), Some((plan, 0))) = (controller.last_row_qp(), controller.certified_plan()) {
            let torques = plan.chunks_exact(2).map(|t| Vector2::new(t[0], t[1]));
            let (position, speed, _) = *taylor_prediction((q, qd), torques).last().unwrap();
            let last = reference.at(k + horizon);
            let delta = nalgebra::DVector::from_column_slice(&[
                position.x - last.q.x,
                position.y - last.q.y,
                speed.x - last.qd.x,
                speed.y - last.qd.y,
            ]);
            let value = (delta.transpose() * &p * &delta)[(0, 0)];
            assert!(value <= 1.0 + 1e-6, "step {k}: the plan ends at δᵀPδ = {value}");
            checked += 1;
        }
        plant.step(&step.torque).unwrap();
    }
    assert!(checked >= 3, "certified plans with binding rows in {checked} steps");
}

/// The solve with the rows runs exactly where the relaxation's solution
/// (the QP without the rows, the same minimiser as a controller without
/// state limits at the same state) leaves the limits in its prediction
/// (the Taylor model frozen at the state, computed here step by step, each
/// excess relative to `1 + |limit|`): on the closed loop from 0.3 rad off
/// the circle (and from the opposite side) with position, speed,
/// acceleration and torque-rate limits, and with torque-rate limits alone,
/// each with two readings 0.3 rad off (one to each side) on the path.
/// Steps within 1e-6 of a limit are not judged.
#[test]
fn the_rows_are_solved_where_the_relaxation_leaves_the_limits() {
    let rated = rated_limits();
    // Torque rates alone (300 and 30 N m/s) from an offset of the first
    // joint alone: only they decide.
    let rates_only =
        JointLimits { torque_rate: Vector2::new(300.0, 30.0), ..JointLimits::torque_only(Vector2::from(TORQUE)) };
    for (limits, offset) in [(rated, Vector2::new(-0.3, 0.3)), (rates_only, Vector2::new(0.3, 0.0))] {
        for sign in [1.0, -1.0] {
            rows_where_the_relaxation_leaves(limits, offset * sign);
        }
    }
}

/// [`the_rows_are_solved_where_the_relaxation_leaves_the_limits`] for
/// `rated`, from `offset` off the circle.
fn rows_where_the_relaxation_leaves(rated: JointLimits<2>, offset: Vector2<f64>) {
    let free = paper_problem(1.0, 1e-4);
    let limited = MpcProblem { state_limits: Some(rated), ..free.clone() };
    let (horizon, model) = (free.horizon, arm());
    let reference = circle_reference(140);
    let new = |p: MpcProblem<2>| PredictiveController::new("c", arm(), p, solver(Backend::Auto)).unwrap();
    let (mut with_limits, mut without) = (new(limited), new(free));
    let mut plant = paper_plant(reference.at(0).q + offset);
    let mut previous = model.gravity(&plant.state().0);
    let (mut solved, mut skipped) = (0, 0);
    for k in 0..120 {
        let (q, qd) = plant.state();
        // Two readings off, one to each side: the steps after them jump
        // back, the first torque's rate beyond one side of its limit only.
        let q = match k {
            60 => q + offset,
            90 => q - offset,
            _ => q,
        };
        let (state, window) = (JointState { q, qd }, reference.window(k, with_limits.window_len()));
        without.step(k, &state, &window).unwrap();
        let (relaxation, _) = without.certified_plan().expect("an optimal step without rows");
        let mut before = previous;
        let mut worst = f64::NEG_INFINITY;
        let mut beyond = |v: f64, lower: f64, upper: f64| {
            worst = worst.max((v - upper) / (1.0 + upper.abs())).max((lower - v) / (1.0 + lower.abs()));
        };
        let torques: Vec<_> = relaxation.chunks_exact(2).take(horizon).map(|t| Vector2::new(t[0], t[1])).collect();
        for (&tau, (position, speed, a)) in torques.iter().zip(taylor_prediction((q, qd), torques.iter().copied())) {
            for r in 0..2 {
                beyond(position[r], rated.lower[r], rated.upper[r]);
                beyond(speed[r], -rated.velocity[r], rated.velocity[r]);
                beyond(a[r], -rated.acceleration[r], rated.acceleration[r]);
                beyond(tau[r] - before[r], -rated.torque_rate[r] * T, rated.torque_rate[r] * T);
            }
            before = tau;
        }
        let step = with_limits.step(k, &state, &window).unwrap();
        let rows = with_limits.last_row_qp().is_some();
        if worst.abs() <= 1e-6 {
            skipped += 1;
        } else {
            assert_eq!(rows, worst > 0.0, "{rated:?}, step {k}: the relaxation's worst excess is {worst:e}");
            solved += usize::from(rows);
        }
        previous = step.torque;
        plant.step(&step.torque).unwrap();
    }
    assert!(solved >= 10 && skipped <= 20, "{rated:?}: {solved} steps with the rows, {skipped} not judged");
}

/// The dual mode takes its local law inside `Ω` only where the law's next
/// state keeps the limits: on the circle's samples (`δ = 0`, so the law's
/// acceleration is the reference's), with a position limit, a speed limit
/// and an acceleration limit each below the circle's peak, the step is the
/// local law exactly where `q + T q' + T²/2 q''_r` and `q' + T q''_r` are
/// within the limits, `q''_r` within its limit and the law's torque
/// `M q''_r + C q' + G` within the torque limits.
#[test]
fn the_local_law_is_taken_only_where_its_next_state_keeps_the_limits() {
    let reference = circle_reference(500);
    let samples: Vec<_> = (0..480).map(|k| *reference.at(k)).collect();
    let peak = |f: &dyn Fn(&cesmpc_control::ReferenceSample<2, 2>) -> f64| samples.iter().map(f).fold(0.0, f64::max);
    let limits = JointLimits {
        upper: Vector2::new(peak(&|s| s.q.x) - 0.02, 3.0),
        velocity: Vector2::new(0.8 * peak(&|s| s.qd.x.abs()), 3.0),
        acceleration: Vector2::new(0.8 * peak(&|s| s.qdd.x.abs()), f64::INFINITY),
        ..start_limits()
    };
    let dual_mode = Some(cesmpc_mpc::DualMode { policy: TerminalPolicy::Switching, ..paper_dual_mode() });
    let problem = MpcProblem { state_limits: Some(limits), dual_mode, ..paper_problem(1.0, 1e-4) };
    let mut c = PredictiveController::new("c", arm(), problem, solver(Backend::Auto)).unwrap();
    let model = arm();
    let (mut local, mut refused) = (0, 0);
    for (k, sample) in samples.iter().enumerate() {
        let (q, qd, a) = (sample.q, sample.qd, sample.qdd);
        let step = c.step(k, &JointState { q, qd }, &reference.window(k, c.window_len())).unwrap();
        let tau = model.inverse_dynamics(&q, &qd, &a);
        let kept = limits.contains(&(q + qd * T + a * (0.5 * T * T)), &(qd + a * T))
            && (0..2).all(|r| a[r].abs() <= limits.acceleration[r] && tau[r].abs() <= TORQUE[r]);
        let mode = step.report.dual_mode.unwrap().mode;
        assert_eq!(mode == cesmpc_control::Mode::LocalLaw, kept, "sample {k}: {mode:?}, {q} {qd} {a}");
        local += usize::from(kept);
        refused += usize::from(!kept);
    }
    assert!(local >= 50 && refused >= 50, "{local} local-law steps, {refused} refused");
}

/// The Taylor model frozen at `(q, q')` (eq. 4-5, the prediction's): after
/// each torque of `torques` in turn, the position `q_{i+1} = q_i + T q'_i +
/// T²/2 a_i`, the speed `q'_{i+1} = q'_i + T a_i` and the acceleration
/// `a_i = f + M⁻¹ τ_i`, computed step by step.
fn taylor_prediction(
    (q, qd): (Vector2<f64>, Vector2<f64>),
    torques: impl IntoIterator<Item = Vector2<f64>>,
) -> Vec<(Vector2<f64>, Vector2<f64>, Vector2<f64>)> {
    let taylor = TaylorStep::at(&arm(), &q, &qd, T).unwrap();
    let (mut position, mut speed) = (q, qd);
    torques
        .into_iter()
        .map(|tau| {
            let a = taylor.drift + taylor.mass_inverse * tau;
            position += speed * T + a * (0.5 * T * T);
            speed += a * T;
            (position, speed, a)
        })
        .collect()
}
