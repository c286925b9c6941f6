//! The stability inequality of the terminal ingredients, on the nominal
//! prediction model, for the MPC that uses them at every step (the terminal
//! mode's optimisation problem).
//!
//! The model is a pair of unit-mass double integrators (M = I, no Coriolis,
//! no gravity): there the Taylor prediction of eq. (4)-(5) is exact, so the
//! MPC's model and the "plant" coincide. With a reference at rest, λ = 0,
//! R = 0 and `v_max` = the torque limits (the local law `τ = Hδ` then meets
//! them on Ω), the textbook argument (Chen & Allgöwer; Mayne et al.) gives,
//! for every state where the terminal constraint can be met,
//!
//! - decrease: `V(x+) <= V(x) - ℓ(x+)`, `ℓ(x) = ½ δᵀ diag(Q1, Q2) δ`, with `V`
//!   the optimal cost (stage costs at `h+1 .. h+Z-1`, terminal `½ δᵀPδ` at `h+Z`);
//! - recursive feasibility: the terminal constraint can be met again at `x+`;
//! - invariance: the local law keeps Ω and the torque limits.
//!
//! `V` is evaluated here by rolling the optimal torque sequence out on the
//! model, independently of the QP's own objective (which is checked to
//! differ from it by a constant).

use cesmpc_lmi::{TerminalSet, TerminalSetProblem, synthesize};
use cesmpc_model::{Dynamics, Matrix, TaylorStep, Vector};
use cesmpc_mpc::qp::{BoxQp, SolveStatus, TerminalConstrainedQp};
use cesmpc_mpc::{Condenser, Weights};
use nalgebra::{DMatrix, DVector, Vector2};
use proptest::prelude::*;

const T: f64 = 0.002;
const Z: usize = 5;
const LIMITS: [f64; 2] = [10.0, 1.0];
const Q1: f64 = 10.0;
const Q2: f64 = 1e-3;

/// Two unit masses on a line each: `τ = q''`.
struct DoubleIntegrator;

impl Dynamics<2> for DoubleIntegrator {
    fn mass_matrix(&self, _q: &Vector<2>) -> Matrix<2> {
        Matrix::<2>::identity()
    }
    fn coriolis_matrix(&self, _q: &Vector<2>, _qd: &Vector<2>) -> Matrix<2> {
        Matrix::<2>::zeros()
    }
    fn gravity(&self, _q: &Vector<2>) -> Vector<2> {
        Vector::<2>::zeros()
    }
    fn potential_energy(&self, _q: &Vector<2>) -> f64 {
        0.0
    }
}

/// The certified ingredients for the weights and limits (synthesised once).
fn ingredients() -> &'static TerminalSet {
    static SET: std::sync::OnceLock<TerminalSet> = std::sync::OnceLock::new();
    SET.get_or_init(|| {
        let problem = TerminalSetProblem::double_integrator(T, &[Q1, Q1], &[Q2, Q2], &[0.0, 0.0], &LIMITS).unwrap();
        synthesize(&problem).unwrap()
    })
}

/// The MPC problem at state `δ = (q, q')` (reference at rest at 0): the
/// optimal torques, the relaxation, and the cost `V` by rollout.
struct Solution {
    u: Vec<f64>,
    xi: f64,
    cost: f64,
}

/// `x(h+i)`, `i = 1..=Z`, of the exact model from `x` under `u`.
fn rollout(x: &[f64; 4], u: &[f64]) -> Vec<[f64; 4]> {
    let mut s = *x;
    (0..Z)
        .map(|i| {
            for j in 0..2 {
                let a = u[2 * i + j];
                s[j] += T * s[2 + j] + 0.5 * T * T * a;
                s[2 + j] += T * a;
            }
            s
        })
        .collect()
}

/// `½ δᵀ diag(Q1, Q2) δ`.
fn stage(s: &[f64; 4]) -> f64 {
    0.5 * (Q1 * (s[0] * s[0] + s[1] * s[1]) + Q2 * (s[2] * s[2] + s[3] * s[3]))
}

fn terminal(p: &DMatrix<f64>, s: &[f64; 4]) -> f64 {
    let d = DVector::from_column_slice(s);
    0.5 * (d.transpose() * p * &d)[(0, 0)]
}

/// The optimal cost of `u` from `x`, by rollout: stages `h+1 .. h+Z-1`, the
/// terminal cost at `h+Z` (`P`, or the stage weight without terminal cost),
/// and the torque-rate term `½ rate Σ |τ_k - τ_{k-1}|²` from the torque
/// `previous` applied over the last period.
fn cost_with_rate(x: &[f64; 4], u: &[f64], p: Option<&DMatrix<f64>>, rate: f64, previous: [f64; 2]) -> f64 {
    let states = rollout(x, u);
    let last = &states[Z - 1];
    let mut before = previous;
    let mut changes = 0.0;
    for k in 0..Z {
        for j in 0..2 {
            changes += 0.5 * rate * (u[2 * k + j] - before[j]).powi(2);
            before[j] = u[2 * k + j];
        }
    }
    states[..Z - 1].iter().map(stage).sum::<f64>() + p.map_or_else(|| stage(last), |p| terminal(p, last)) + changes
}

/// Solves the MPC at `x` with the terminal cost `p` and, if `constrained`, the
/// terminal constraint `½`-free `δ(h+Z)ᵀ P δ(h+Z) <= 1` (soft, exact penalty).
fn solve(x: &[f64; 4], set: &TerminalSet, terminal_cost: bool, constrained: bool) -> Solution {
    solve_with_rate(x, set, terminal_cost, constrained, 0.0, [0.0; 2])
}

/// [`solve`] with the torque-rate weight `rate` on both joints, after the
/// torque `previous`.
fn solve_with_rate(
    x: &[f64; 4],
    set: &TerminalSet,
    terminal_cost: bool,
    constrained: bool,
    rate: f64,
    previous: [f64; 2],
) -> Solution {
    let weights = Weights {
        q1: Vector2::repeat(Q1),
        q2: Vector2::repeat(Q2),
        r: Vector2::zeros(),
        rate: Vector2::repeat(rate),
        terminal: terminal_cost.then(|| set.p.clone()),
    };
    let condenser = Condenser::new(Z, T, weights);
    let (q, qd) = (Vector2::new(x[0], x[1]), Vector2::new(x[2], x[3]));
    let step = TaylorStep::at(&DoubleIntegrator, &q, &qd, T).unwrap();
    let mut qp = BoxQp::zeros(2 * Z);
    for i in 0..2 * Z {
        qp.upper[i] = LIMITS[i % 2];
        qp.lower[i] = -LIMITS[i % 2];
    }
    let zero = (Vector2::zeros(), Vector2::zeros());
    condenser.build(&step, &q, &qd, |_| zero, &Vector2::from(previous), &mut qp);
    let (mut g, mut r) = (DMatrix::zeros(4, 2 * Z), DVector::zeros(4));
    condenser.terminal_map(&step, &q, &qd, &zero, &mut g, &mut r);
    let lt = set.p.clone().cholesky().unwrap().l().transpose();
    let (rows, offset) = (&lt * &g, &lt * &r);
    let rows = faer::MatRef::from_column_major_slice(rows.as_slice(), rows.nrows(), rows.ncols());
    let mut u = vec![0.0; 2 * Z];
    let mut solver = TerminalConstrainedQp::new(2 * Z, 200);
    let xi = if constrained {
        let (info, xi) = solver.solve(&qp, rows, offset.as_slice(), 1e8, &mut u);
        assert_eq!(info.status, SolveStatus::Optimal);
        xi
    } else {
        // No constraint rows: the box QP alone.
        let none = faer::MatRef::from_column_major_slice(&[], 0, 2 * Z);
        let (info, _) = solver.solve(&qp, none, &[], 1e8, &mut u);
        assert_eq!(info.status, SolveStatus::Optimal);
        0.0
    };
    let p = terminal_cost.then_some(&set.p);
    let cost_value = cost_with_rate(x, &u, p, rate, previous);
    // The QP's objective and the rollout cost differ by a constant (the
    // free response's cost): checked against a second torque sequence.
    let other: Vec<f64> = u.iter().map(|v| 0.5 * v).collect();
    let shift = cost_value - qp.objective(&u);
    let shift_other = cost_with_rate(x, &other, p, rate, previous) - qp.objective(&other);
    assert!((shift - shift_other).abs() <= 1e-9 * (1.0 + shift.abs()), "cost model: {shift} vs {shift_other}");
    Solution { u, xi, cost: cost_value }
}

/// The next state under the first torque of `u`.
fn next(x: &[f64; 4], u: &[f64]) -> [f64; 4] {
    rollout(x, u)[0]
}

/// A state in Ω scaled by `level` (`δᵀPδ = level`) along `direction`.
fn state(set: &TerminalSet, direction: [f64; 4], level: f64) -> Option<[f64; 4]> {
    let d = DVector::from_column_slice(&direction);
    let v = (d.transpose() * &set.p * &d)[(0, 0)];
    (v > 1e-12).then(|| {
        let s = (level / v).sqrt();
        [d[0] * s, d[1] * s, d[2] * s, d[3] * s]
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Decrease and recursive feasibility at random states where the terminal
    /// constraint can be met (up to 4 times Ω's level, i.e. outside Ω too).
    #[test]
    fn the_optimal_cost_decreases_and_the_terminal_constraint_stays_feasible(
        direction in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
        level in 0.01..4.0f64,
    ) {
        let set = ingredients();
        let Some(x) = state(set, direction, level) else { return Ok(()) };
        let now = solve(&x, set, true, true);
        prop_assume!(now.xi == 0.0);
        let x_next = next(&x, &now.u);
        let then = solve(&x_next, set, true, true);
        prop_assert!(then.xi == 0.0, "recursive feasibility lost: ξ = {}", then.xi);
        let bound = now.cost - stage(&x_next);
        prop_assert!(
            then.cost <= bound + 1e-9 * (1.0 + now.cost),
            "V(x+) = {} > V(x) - ℓ(x+) = {bound} (V(x) = {})", then.cost, now.cost
        );
    }

    /// With the torque-rate weight (beyond the paper) the terminal
    /// constraint stays recursively feasible: the argument (the shifted
    /// sequence with the local law appended meets the constraint at `x+`)
    /// does not involve the cost. The decrease of `V` is not claimed: the
    /// appended local-law torque adds a rate term that `P` does not bound
    /// (docs/paper-notes.md, "Torque-rate weight").
    #[test]
    fn the_terminal_constraint_stays_feasible_with_a_torque_rate_weight(
        direction in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
        level in 0.01..4.0f64, rate in 1e-6..1e-1f64, previous in [-10.0..10.0f64, -1.0..1.0f64],
    ) {
        let set = ingredients();
        let Some(x) = state(set, direction, level) else { return Ok(()) };
        let now = solve_with_rate(&x, set, true, true, rate, previous);
        prop_assume!(now.xi == 0.0);
        let x_next = next(&x, &now.u);
        let then = solve_with_rate(&x_next, set, true, true, rate, [now.u[0], now.u[1]]);
        prop_assert!(then.xi == 0.0, "recursive feasibility lost: ξ = {}", then.xi);
    }

    /// Ω is positively invariant under the local law `τ = Hδ` (reference at
    /// rest, M = I), and the torque stays within the limits on it.
    #[test]
    fn the_local_law_keeps_omega_and_the_limits(
        direction in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
        level in 0.0..1.0f64,
    ) {
        let set = ingredients();
        let Some(mut x) = state(set, direction, level) else { return Ok(()) };
        for _ in 0..200 {
            let d = DVector::from_column_slice(&x);
            let v_now = (d.transpose() * &set.p * &d)[(0, 0)];
            let tau = &set.h * &d;
            prop_assert!(tau[0].abs() <= LIMITS[0] * (1.0 + 1e-9) && tau[1].abs() <= LIMITS[1] * (1.0 + 1e-9));
            x = next(&x, &[tau[0], tau[1]].repeat(Z));
            let d = DVector::from_column_slice(&x);
            let v_next = (d.transpose() * &set.p * &d)[(0, 0)];
            prop_assert!(v_next <= v_now * (1.0 + 1e-12) + 1e-15, "V rose from {v_now} to {v_next}");
        }
    }
}

/// Violations of the decrease over a fixed grid of states in the feasible
/// region of the constrained problem (directions, and levels of `δᵀPδ` up to
/// `max_level`), for the MPC with or without the terminal cost and
/// constraint: `(states checked, violations)`.
fn violations(terminal_cost: bool, constrained: bool, max_level: f64) -> (usize, usize) {
    let set = ingredients();
    let (mut checked, mut violated) = (0, 0);
    for a in 0..12 {
        for b in 0..6 {
            let (ta, tb) = (a as f64 * std::f64::consts::PI / 6.0, b as f64 * std::f64::consts::PI / 6.0);
            let direction =
                [ta.cos() * tb.cos(), ta.sin() * tb.cos(), tb.sin() * ta.cos(), tb.sin() * (2.0 * ta).sin()];
            for l in 1..=8 {
                let level = max_level * l as f64 / 8.0;
                let Some(x) = state(set, direction, level) else { continue };
                if solve(&x, set, true, true).xi > 0.0 {
                    continue;
                }
                let now = solve(&x, set, terminal_cost, constrained);
                let x_next = next(&x, &now.u);
                let then = solve(&x_next, set, terminal_cost, constrained);
                checked += 1;
                if then.cost > now.cost - stage(&x_next) + 1e-9 * (1.0 + now.cost) {
                    violated += 1;
                }
            }
        }
    }
    (checked, violated)
}

/// On a grid of 560 states (levels up to 4 of Ω's), the decrease holds at
/// every one where the terminal constraint can be met (measured: 140 such
/// states), and without the terminal cost (the stage weight in the last
/// block) it fails at every one of them: the property test above fails
/// without the terminal cost.
///
/// Without the terminal constraint (cost kept) the decrease still holds at
/// all 140 (and the property test passes): at every sampled state where the
/// constraint can be met, the optimum without it already meets it, the
/// terminal cost alone keeping the prediction in Ω (measured also with
/// Z = 20 and 40 and joint-2 limits of 10 N m: 182, 256, 490 states, the
/// constraint never changing the optimum), as Limon et al. (2006) describe
/// for MPC with a terminal cost. The constraint is what the guarantee
/// rests on; these states do not need it.
#[test]
fn the_decrease_needs_the_terminal_cost() {
    let (checked, violated) = violations(true, true, 4.0);
    assert!(checked >= 100 && violated == 0, "with the terminal cost: {violated} of {checked}");
    let (checked, violated) = violations(false, true, 4.0);
    assert!(violated == checked, "without the terminal cost: {violated} of {checked}");
    let (checked, violated) = violations(true, false, 4.0);
    assert!(checked >= 100 && violated == 0, "without the terminal constraint: {violated} of {checked}");
}
