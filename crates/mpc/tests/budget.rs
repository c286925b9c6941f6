//! The per-step iteration budget: when the solves of a step run out of it,
//! the torque is a certified answer (the local law inside the terminal
//! set, the last certified plan shifted, the local law clamped to the
//! limits outside it, or in single mode the iterate made feasible), and
//! each is checked here against an independent computation of it.

use cesmpc_control::{Controller, JointState, Mode, QpStatus};
use cesmpc_model::{Dynamics, JointLimits};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, SolverSettings, TerminalPolicy};
use nalgebra::Vector2;
use std::time::Duration;

use crate::common::{T, TORQUE, arm, circle_reference, kept_limits, paper_dual_mode, paper_plant, paper_problem};

/// The first of three steps whose readings are 0.1 rad off.
const GLITCH: usize = 150;

fn problem(policy: TerminalPolicy) -> MpcProblem<2> {
    MpcProblem {
        state_limits: Some(kept_limits()),
        dual_mode: Some(DualMode { policy, ..paper_dual_mode() }),
        ..paper_problem(1.0, 1e-4)
    }
}

/// Counts of each status over a run.
#[derive(Debug, Default)]
struct Counts {
    optimal: usize,
    clamped: usize,
    local: usize,
    shifted: usize,
}

/// Runs the terminal mode with a budget of `budget` iterations per step
/// from 0.3 rad off the circle for `steps` steps on the plant, with three
/// readings 0.1 rad off from step [`GLITCH`], and checks
/// every step against an independent computation of its answer:
/// - a shifted plan's torque is the entry, at the steps since, of the plan
///   recorded at the last optimal step whose plan was certified;
/// - a local law's torque is that of a switching dual mode without a
///   budget at the same state and reference, which takes its local law
///   there;
/// - a clamped local law keeps the torque limits and takes the next state
///   (the Taylor model's, frozen at the state) within the position and
///   speed limits, unless a torque is at its limit.
fn run_with_budget(budget: usize, steps: usize) -> Counts {
    let reference = circle_reference(steps + 20);
    let offset = Vector2::new(-0.3, 0.3);
    let mut plant = paper_plant(reference.at(0).q + offset);
    let budgeted = SolverSettings { budget: Some(budget), ..SolverSettings::default() };
    let mut controller = PredictiveController::new("c", arm(), problem(TerminalPolicy::EveryStep), budgeted).unwrap();
    let mut switching =
        PredictiveController::new("s", arm(), problem(TerminalPolicy::Switching), SolverSettings::default()).unwrap();
    let limits = kept_limits();
    let model = arm();
    let mut counts = Counts::default();
    let mut recorded: Option<(Vec<f64>, usize)> = None;
    let len = controller.window_len();
    for k in 0..steps {
        let (q, qd) = plant.state();
        // Three glitched readings 0.1 rad off, once the arm is on the path.
        let q = if (GLITCH..GLITCH + 3).contains(&k) { q + Vector2::new(0.1, -0.1) } else { q };
        let state = JointState { q, qd };
        let window = reference.window(k, len);
        let step = controller.step(k, &state, &window).unwrap();
        let tau = step.torque;
        assert!(tau.x.abs() <= TORQUE[0] && tau.y.abs() <= TORQUE[1], "step {k}: {tau}");
        let qp = step.report.qp.expect("the terminal mode solves a QP at every step");
        recorded = recorded.map(|(plan, age)| (plan, age + 1));
        match qp.status {
            QpStatus::Optimal => {
                counts.optimal += 1;
                recorded = controller.certified_plan().map(|(plan, age)| {
                    assert_eq!(age, 0, "step {k}");
                    assert_eq!((plan[0], plan[1]), (tau.x, tau.y), "step {k}: the plan's first torque is applied");
                    (plan.to_vec(), 0)
                });
            }
            QpStatus::ShiftedPlan => {
                counts.shifted += 1;
                let (plan, age) = recorded.as_ref().expect("a shifted plan needs a certified one");
                assert_eq!((tau.x, tau.y), (plan[2 * age], plan[2 * age + 1]), "step {k}: entry {age} of the plan");
            }
            QpStatus::LocalLaw => {
                counts.local += 1;
                recorded = None;
                let twin = switching.step(k, &state, &window).unwrap();
                assert_eq!(twin.report.dual_mode.map(|d| d.mode), Some(Mode::LocalLaw), "step {k}: inside Ω");
                assert!((twin.torque - tau).abs().max() <= 1e-12, "step {k}: {tau} against {}", twin.torque);
            }
            QpStatus::ClampedLaw => {
                counts.clamped += 1;
                recorded = None;
                let a = model.mass_matrix(&q).try_inverse().unwrap()
                    * (tau - model.coriolis_matrix(&q, &qd) * qd - model.gravity(&q));
                let (q_next, qd_next) = (q + qd * T + a * (0.5 * T * T), qd + a * T);
                let saturated = (0..2).any(|j| tau[j].abs() >= TORQUE[j] * (1.0 - 1e-12));
                let slack = JointLimits { velocity: limits.velocity * (1.0 + 1e-9), ..limits };
                assert!(
                    saturated || slack.contains(&q_next, &qd_next),
                    "step {k}: the clamped law's next state {q_next} {qd_next} leaves the limits"
                );
            }
            QpStatus::MaxIterations => panic!("step {k}: the terminal mode has a law, not an iterate"),
            QpStatus::Failed => panic!("step {k}: failed"),
        }
        plant.step(&tau).unwrap();
    }
    counts
}

/// A budget of one iteration runs out at every step: in the transient from
/// 0.3 rad off the circle (the clamped local law) and on the path (the
/// local law inside the terminal set, also at the glitched readings). One
/// of 20 leaves the steps on the path optimal, so that the glitched
/// readings take the shifted plan. Every kind of certified answer appears,
/// and each is the one it says. Measured: 124 clamped-law and 37 local-law
/// steps with one iteration; 3 shifted-plan steps with 20.
#[test]
fn a_spent_budget_gives_the_certified_answers() {
    let tight = run_with_budget(1, 400);
    assert!(tight.clamped > 0 && tight.local > 0, "{tight:?}");
    let loose = run_with_budget(20, 400);
    assert!(loose.shifted >= 3 && loose.optimal > 0, "{loose:?}");
}

/// The primal active set (the dense path) honours the budget too.
#[test]
fn the_budget_bounds_the_dense_path() {
    let reference = circle_reference(40);
    let settings = SolverSettings { backend: Backend::ActiveSet, budget: Some(1), ..SolverSettings::default() };
    let mut c = PredictiveController::new("c", arm(), problem(TerminalPolicy::EveryStep), settings).unwrap();
    let q = reference.at(0).q + Vector2::new(-0.3, 0.3);
    let step = c.step(0, &JointState { q, qd: Vector2::zeros() }, &reference.window(0, c.window_len())).unwrap();
    let qp = step.report.qp.unwrap();
    assert_eq!(qp.status, QpStatus::ClampedLaw);
    assert!(qp.iterations <= 1, "{}", qp.iterations);
}

/// Out of iterations with no certified answer (the single mode, the first
/// step), the iterate is made feasible: from states at 99 % of a kept speed
/// limit, moving towards a reference 0.3 rad ahead, the first iterate of
/// the dual method (the unconstrained minimiser clipped to the torque box)
/// accelerates further, and the step's torque instead keeps the next
/// state's speed (Taylor model) within the limits, or, where the torque
/// limits cannot, brakes with all of the joint's torque.
#[test]
fn the_iterate_is_made_feasible() {
    let reference = circle_reference(40);
    let limits = kept_limits();
    let model = arm();
    let settings = SolverSettings { budget: Some(1), ..SolverSettings::default() };
    let single = MpcProblem { state_limits: Some(limits), ..paper_problem(1.0, 1e-4) };
    for (j, sign) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)] {
        let mut c = PredictiveController::new("c", arm(), single.clone(), settings).unwrap();
        let mut qd = Vector2::zeros();
        qd[j] = sign * 0.99 * limits.velocity[j];
        let mut ahead = Vector2::zeros();
        ahead[j] = -sign * 0.3;
        let q = reference.at(0).q + ahead;
        let step = c.step(0, &JointState { q, qd }, &reference.window(0, c.window_len())).unwrap();
        assert_eq!(step.report.qp.unwrap().status, QpStatus::MaxIterations, "joint {j}, {sign}");
        let tau = step.torque;
        let a = model.mass_matrix(&q).try_inverse().unwrap()
            * (tau - model.coriolis_matrix(&q, &qd) * qd - model.gravity(&q));
        let next = qd + a * T;
        let kept = next[j].abs() <= limits.velocity[j] * (1.0 + 1e-9);
        // The torque limits win: the wrist at 2.9 rad/s cannot be braked
        // within one period by 1 N m, and then brakes with all of it.
        let braking_fully = (tau[j] + sign * TORQUE[j]).abs() <= 1e-12;
        assert!(kept || (j == 1 && braking_fully), "joint {j}, {sign}: {next} after {tau}");
        assert!(tau.x.abs() <= TORQUE[0] && tau.y.abs() <= TORQUE[1]);
    }
}

/// A controller prepared at the start ([`Controller::prepare`]) gives the
/// first step the torque an unprepared one gives (the QP's minimiser is
/// unique), from its prepared warm start, which is that answer, in no
/// iteration (the unprepared step takes 55), and with a
/// budget of as many units as the unprepared step's iterations (which
/// the proposals of a warm start's bounds and rows take from too) still
/// solves that step to optimality where the unprepared one runs out;
/// preparing applies nothing (no plan certified, no torque held).
#[test]
fn a_prepared_first_step_is_the_unprepared_one_from_its_answer() {
    let reference = circle_reference(40);
    let start = reference.at(0).q + Vector2::new(-0.3, 0.3);
    let state = JointState { q: start, qd: Vector2::zeros() };
    let single = MpcProblem { state_limits: Some(kept_limits()), ..paper_problem(1.0, 1e-4) };
    let new = |settings: SolverSettings| PredictiveController::new("c", arm(), single.clone(), settings).unwrap();
    let mut cold = new(SolverSettings::default());
    let mut prepared = new(SolverSettings::default());
    let len = cold.window_len();
    let window = reference.window(0, len);
    prepared.prepare(&state, &window).unwrap();
    assert!(prepared.certified_plan().is_none());
    let (a, b) = (cold.step(0, &state, &window).unwrap(), prepared.step(0, &state, &window).unwrap());
    assert!((a.torque - b.torque).amax() <= 1e-9 * (1.0 + a.torque.amax()), "{} against {}", a.torque, b.torque);
    let iterations = |step: &cesmpc_control::Step<2>| step.report.qp.unwrap().iterations;
    assert!(iterations(&a) > 0 && iterations(&b) == 0, "{} against {} iterations", iterations(&b), iterations(&a));
    let as_many = SolverSettings { budget: Some(iterations(&a)), ..SolverSettings::default() };
    let (mut cold, mut prepared) = (new(as_many), new(as_many));
    prepared.prepare(&state, &window).unwrap();
    let status = |step: cesmpc_control::Step<2>| step.report.qp.unwrap().status;
    assert_eq!(status(cold.step(0, &state, &window).unwrap()), QpStatus::MaxIterations);
    assert_eq!(status(prepared.step(0, &state, &window).unwrap()), QpStatus::Optimal);
}

/// A plan is played out to its end and no further: in single mode with a
/// budget of two iterations, the steps on the path are optimal and certify
/// their plans; fifteen readings 0.3 rad off run the budget out, and the
/// next `Z - 1 = 9` steps take the last certified plan's entries one by
/// one, the tenth (no entry left) the iterate made feasible.
#[test]
fn a_certified_plan_is_played_out_to_its_end() {
    let steps = 200;
    let reference = circle_reference(steps + 20);
    let mut plant = paper_plant(reference.at(0).q + Vector2::new(0.01, -0.01));
    let single = MpcProblem { state_limits: Some(kept_limits()), ..paper_problem(1.0, 1e-4) };
    let horizon = single.horizon;
    let settings = SolverSettings { budget: Some(2), ..SolverSettings::default() };
    let mut c = PredictiveController::new("c", arm(), single, settings).unwrap();
    let glitch = 150..165;
    let mut plan: Option<Vec<f64>> = None;
    let mut statuses = Vec::new();
    for k in 0..steps {
        let (q, qd) = plant.state();
        let q = if glitch.contains(&k) { q + Vector2::new(0.3, -0.3) } else { q };
        let step = c.step(k, &JointState { q, qd }, &reference.window(k, c.window_len())).unwrap();
        let (tau, status) = (step.torque, step.report.qp.unwrap().status);
        assert!(tau.x.abs() <= TORQUE[0] && tau.y.abs() <= TORQUE[1], "step {k}: {tau}");
        if k >= glitch.start {
            statuses.push(status);
        }
        match status {
            QpStatus::Optimal => plan = c.certified_plan().map(|(p, _)| p.to_vec()),
            QpStatus::ShiftedPlan => {
                let age = k + 1 - glitch.start;
                let plan = plan.as_ref().expect("a shifted plan needs a certified one");
                assert_eq!((tau.x, tau.y), (plan[2 * age], plan[2 * age + 1]), "step {k}: entry {age} of the plan");
                assert_eq!(c.certified_plan().map(|(_, a)| a), Some(age));
            }
            _ => assert!(k >= glitch.start, "step {k}: {status:?} before the glitch"),
        }
        plant.step(&tau).unwrap();
    }
    let shifted = statuses.iter().take_while(|s| **s == QpStatus::ShiftedPlan).count();
    assert_eq!(shifted, horizon - 1, "{statuses:?}");
    assert_eq!(statuses[shifted], QpStatus::MaxIterations, "{statuses:?}");
}

/// A step's iterations count both of its solves: where the rows bind, the
/// first step's solve without them is the one a controller without state
/// limits makes (the same QP from the same start), and the step reports
/// more iterations than it (the solve with the rows takes at least one).
/// Measured: 55, 45 and 14 against 18, 14 and 8.
#[test]
fn a_steps_iterations_count_both_solves() {
    let reference = circle_reference(40);
    let single = MpcProblem { state_limits: Some(kept_limits()), ..paper_problem(1.0, 1e-4) };
    for offset in [0.3, 0.1, 0.05] {
        let state = JointState { q: reference.at(0).q + Vector2::new(-offset, offset), qd: Vector2::zeros() };
        let new = |p: MpcProblem<2>| PredictiveController::new("c", arm(), p, SolverSettings::default()).unwrap();
        let (mut limited, mut free) = (new(single.clone()), new(paper_problem(1.0, 1e-4)));
        let window = reference.window(0, limited.window_len());
        let iterations = |c: &mut PredictiveController<_, 2>| c.step(0, &state, &window).unwrap().report.qp.unwrap();
        let (with_rows, without) = (iterations(&mut limited), iterations(&mut free));
        assert!(limited.last_row_qp().is_some(), "{offset}: the rows bind");
        assert!(with_rows.iterations > without.iterations, "{offset}: {with_rows:?} against {without:?}");
    }
}

/// A deadline that never binds changes nothing: from 0.3 rad off the circle
/// with the limit rows binding, 40 steps with a deadline of one second (the
/// set-up of the rows' solve timed at each) give the torques without one,
/// bit for bit, in both modes and on both paths.
#[test]
fn a_deadline_that_never_binds_changes_nothing() {
    let reference = circle_reference(60);
    let dual = Some(DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() });
    let single = MpcProblem { state_limits: Some(kept_limits()), ..paper_problem(1.0, 1e-4) };
    for problem in [single.clone(), MpcProblem { dual_mode: dual, ..single }] {
        for backend in [Backend::Auto, Backend::ActiveSet] {
            let settings = |deadline| SolverSettings { backend, deadline, ..SolverSettings::default() };
            let new = |s| PredictiveController::new("c", arm(), problem.clone(), s).unwrap();
            let (mut timed, mut untimed) = (new(settings(Some(Duration::from_secs(1)))), new(settings(None)));
            let mut plant = paper_plant(reference.at(0).q + Vector2::new(-0.3, 0.3));
            let mut with_rows = 0;
            for k in 0..40 {
                let (q, qd) = plant.state();
                let (state, window) = (JointState { q, qd }, reference.window(k, timed.window_len()));
                let a = timed.step(k, &state, &window).unwrap();
                let b = untimed.step(k, &state, &window).unwrap();
                with_rows += usize::from(timed.last_row_qp().is_some());
                let bits = |t: Vector2<f64>| [t.x.to_bits(), t.y.to_bits()];
                assert_eq!(bits(a.torque), bits(b.torque), "{backend:?} step {k}");
                plant.step(&a.torque).unwrap();
            }
            assert!(with_rows >= 3, "{backend:?}: the rows bind in {with_rows} steps");
        }
    }
}
