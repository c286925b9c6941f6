//! The dual active set over soft rows against the KKT conditions of the QP
//! in `(x, s)`, computed here from the problem data alone, and against the
//! box solvers where the rows are loose.

use cesmpc_qp::{
    BoxQp, BoxQpSolver, Budget, DualActiveSet, RowConstraint, RowDualActiveSet, RowPenalty, RowQp, SolveStatus,
};
use proptest::prelude::*;

/// A random instance: `H = AᵀA + 0.1 I`, a box `[-b, b]`, `k` rows in
/// `groups` groups with bounds that bind for some of them (some one-sided,
/// some infinite).
fn random_row_qp(m: usize, k: usize, groups: usize, seed: &[f64], penalty: RowPenalty) -> RowQp {
    let s = |i: usize| seed[i % seed.len()];
    let group = (0..k).map(|i| i % groups).collect();
    let mut qp = RowQp::zeros(m, group, groups, penalty);
    let a = |i: usize, j: usize| s(i * 7 + j * 13) * (1.0 + ((i + 2 * j) % 5) as f64);
    for i in 0..m {
        for j in 0..m {
            qp.h[(i, j)] = (0..m).map(|l| a(l, i) * a(l, j)).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
        }
        qp.f[i] = 20.0 * s(3 * i + 1);
        qp.lower[i] = -1.0 - (i % 3) as f64;
        qp.upper[i] = 1.0 + (i % 2) as f64;
    }
    for r in 0..k {
        for j in 0..m {
            qp.rows_t[(j, r)] = s(5 * r + 11 * j + 3);
        }
        let width = 0.2 + s(r + 17).abs();
        qp.row_lower[r] = if r % 4 == 1 { f64::NEG_INFINITY } else { -width };
        qp.row_upper[r] = if r % 4 == 2 { f64::INFINITY } else { width };
    }
    qp
}

/// The largest violation of the KKT conditions of the QP in `(x, s)` at
/// the solver's point and multipliers: stationarity in `x` and in `s`,
/// primal feasibility, dual feasibility and complementarity (members hold
/// with equality), each relative to the data's scale.
fn kkt_violation(qp: &RowQp, x: &[f64], solver: &RowDualActiveSet) -> f64 {
    let (m, k) = (qp.dim(), qp.row_count());
    let s = solver.slacks();
    let row = |i: usize| (0..m).map(|j| qp.rows_t[(j, i)] * x[j]).sum::<f64>();
    let mut grad_x: Vec<f64> = (0..m).map(|i| (0..m).map(|j| qp.h[(i, j)] * x[j]).sum::<f64>() + qp.f[i]).collect();
    let mut grad_s: Vec<f64> = s.iter().map(|sg| qp.penalty.linear + qp.penalty.quadratic * sg).collect();
    let scale = 1.0 + grad_x.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
    let mut worst = 0.0_f64;
    for (c, lambda) in solver.working_set() {
        worst = worst.max(-lambda / scale);
        let slack_of = |i: usize| s[qp.group[i]];
        let residual = match c {
            RowConstraint::Upper(j) => {
                grad_x[j] += lambda;
                x[j] - qp.upper[j]
            }
            RowConstraint::Lower(j) => {
                grad_x[j] -= lambda;
                qp.lower[j] - x[j]
            }
            RowConstraint::RowUpper(i) => {
                (0..m).for_each(|j| grad_x[j] += lambda * qp.rows_t[(j, i)]);
                grad_s[qp.group[i]] -= lambda;
                row(i) - slack_of(i) - qp.row_upper[i]
            }
            RowConstraint::RowLower(i) => {
                (0..m).for_each(|j| grad_x[j] -= lambda * qp.rows_t[(j, i)]);
                grad_s[qp.group[i]] -= lambda;
                qp.row_lower[i] - row(i) - slack_of(i)
            }
            RowConstraint::Slack(g) => {
                grad_s[g] -= lambda;
                -s[g]
            }
        };
        worst = worst.max(residual.abs() / scale);
    }
    for v in grad_x.iter().chain(&grad_s) {
        worst = worst.max(v.abs() / scale);
    }
    for (j, &xj) in x.iter().enumerate().take(m) {
        worst = worst.max(qp.lower[j] - xj).max(xj - qp.upper[j]);
    }
    for i in 0..k {
        let sg = s[qp.group[i]];
        worst = worst.max((row(i) - sg - qp.row_upper[i]) / scale).max((qp.row_lower[i] - row(i) - sg) / scale);
    }
    for &sg in s {
        worst = worst.max(-sg);
    }
    worst
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(if cfg!(debug_assertions) { 16 } else { 64 }))]

    #[test]
    fn the_solution_satisfies_the_kkt_conditions(
        m in 2usize..16,
        k in 0usize..30,
        groups in 1usize..4,
        linear in prop_oneof![Just(0.0), 0.1..10.0f64, Just(1e4)],
        seed in proptest::collection::vec(-1.0..1.0f64, 37),
        triangular in any::<bool>(),
    ) {
        let penalty = RowPenalty { linear, quadratic: 1.0 };
        let mut qp = random_row_qp(m, k, groups, &seed, penalty);
        if triangular {
            // Rows with zero tails of every length, as a condensed MPC's are.
            for r in 0..k {
                for j in (r % m + 1)..m {
                    qp.rows_t[(j, r)] = 0.0;
                }
            }
        }
        let mut solver = RowDualActiveSet::new(m, k, groups, 50 * (m + k + groups));
        let mut x = vec![0.0; m];
        let info = solver.solve(&qp, &mut x);
        prop_assert_eq!(info.status, SolveStatus::Optimal);
        let violation = kkt_violation(&qp, &x, &solver);
        prop_assert!(violation < 1e-9, "KKT violated by {violation:e}");
        // Warm started from the solution, or from any point: the same point.
        for start in [x.clone(), seed.iter().take(m).map(|v| 3.0 * v).collect()] {
            let mut y = start;
            prop_assert_eq!(solver.solve(&qp, &mut y).status, SolveStatus::Optimal);
            prop_assert!(kkt_violation(&qp, &y, &solver) < 1e-9);
            let gap = x.iter().zip(&y).fold(0.0_f64, |a, (u, v)| a.max((u - v).abs()));
            prop_assert!(gap < 1e-7 * (1.0 + x.iter().fold(0.0_f64, |a, v| a.max(v.abs()))), "{gap:e}");
        }
    }

    /// Exactness: rows that the box's centre meets strictly are met exactly
    /// (zero slack) under a large linear penalty, however hard the cost
    /// pulls away from them.
    #[test]
    fn a_large_penalty_is_exact_where_the_rows_can_be_met(
        m in 2usize..12,
        k in 1usize..20,
        seed in proptest::collection::vec(-1.0..1.0f64, 37),
    ) {
        let penalty = RowPenalty { linear: 1e6, quadratic: 1e-3 };
        let mut qp = random_row_qp(m, k, 2, &seed, penalty);
        for j in 0..m {
            qp.lower[j] = -1.0;
            qp.upper[j] = 1.0;
        }
        let mut solver = RowDualActiveSet::new(m, k, 2, 50 * (m + k + 2));
        let mut x = vec![0.0; m];
        prop_assert_eq!(solver.solve(&qp, &mut x).status, SolveStatus::Optimal);
        prop_assert!(solver.slacks().iter().all(|&s| s.abs() < 1e-9), "slacks {:?}", solver.slacks());
        prop_assert!(kkt_violation(&qp, &x, &solver) < 1e-9);
    }
}

/// `H⁻¹` supplied from outside: the exact one (from faer's Cholesky
/// factor, not the solver's inversion) gives the solver's own solution, a
/// perturbed one a point that misses the KKT conditions (the supplied
/// inverse is the one used), and none a failure.
#[test]
fn a_supplied_inverse_is_the_one_used() {
    let seed: Vec<f64> = (0..37).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
    let (m, k) = (10, 14);
    let qp = random_row_qp(m, k, 3, &seed, RowPenalty { linear: 1e3, quadratic: 1.0 });
    use faer::linalg::solvers::Solve;
    let inverse = qp.h.llt(faer::Side::Lower).unwrap().solve(faer::Mat::<f64>::identity(m, m));
    let supply = |factor: f64| {
        let inverse = &inverse;
        move |s: &mut [f64], _: &Budget| {
            for j in 0..m {
                for i in 0..m {
                    s[j * m + i] = inverse[(i, j)] * if i == j { factor } else { 1.0 };
                }
            }
            true
        }
    };
    let mut solver = RowDualActiveSet::new(m, k, 3, 1000);
    let mut x = vec![0.0; m];
    assert_eq!(solver.solve(&qp, &mut x).status, SolveStatus::Optimal);
    let mut y = vec![0.0; m];
    assert_eq!(solver.solve_with_inverse(&qp, supply(1.0), &mut y).status, SolveStatus::Optimal);
    assert!(kkt_violation(&qp, &y, &solver) < 1e-9);
    let gap = x.iter().zip(&y).fold(0.0_f64, |a, (u, v)| a.max((u - v).abs()));
    assert!(gap < 1e-9, "{gap:e}");
    let mut z = vec![0.0; m];
    solver.solve_with_inverse(&qp, supply(1.1), &mut z);
    assert!(kkt_violation(&qp, &z, &solver) > 1e-4);
    assert_eq!(solver.solve_with_inverse(&qp, |_, _| false, &mut z).status, SolveStatus::Failed);
}

/// An inversion stopped at the deadline ends the solve as out of budget,
/// not failed, at the warm start projected onto the box; the dense
/// inversion asks before each sweep and stops at the first yes.
#[test]
fn an_inversion_stops_at_the_deadline() {
    let seed: Vec<f64> = (0..37).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
    let (m, k) = (10, 14);
    let qp = random_row_qp(m, k, 3, &seed, RowPenalty { linear: 1e3, quadratic: 1.0 });
    let mut solver = RowDualActiveSet::new(m, k, 3, 1000);
    let budget = Budget::limited();
    solver.set_budget(budget.clone());
    budget.reset(1000);
    let warm: Vec<f64> = (0..m).map(|j| if j % 2 == 0 { 1e3 } else { 0.01 * j as f64 }).collect();
    let mut x = warm.clone();
    let late = |_: &mut [f64], budget: &Budget| {
        budget.set_deadline(std::time::Duration::ZERO);
        std::thread::sleep(std::time::Duration::from_millis(1));
        false
    };
    let info = solver.solve_with_inverse(&qp, late, &mut x);
    assert_eq!(info.status, SolveStatus::MaxIterations);
    let projected: Vec<f64> = (0..m).map(|j| warm[j].clamp(qp.lower[j], qp.upper[j])).collect();
    assert_eq!(x, projected);
    let asked = std::cell::Cell::new(0);
    let mut s = vec![0.0; m * m];
    let stop = || {
        asked.set(asked.get() + 1);
        asked.get() == 4
    };
    assert!(!cesmpc_qp::kernels::SpdInverse::new(m).invert_until(&qp.h, &mut s, stop));
    assert_eq!(asked.get(), 4);
    assert!(cesmpc_qp::kernels::SpdInverse::new(m).invert_until(&qp.h, &mut s, || false));
}

/// With rows that never bind the problem is the box QP: the same point as
/// the dual active set on the box alone.
#[test]
fn loose_rows_leave_the_box_solution() {
    let seed: Vec<f64> = (0..37).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
    let m = 12;
    let mut qp = random_row_qp(m, 8, 2, &seed, RowPenalty { linear: 10.0, quadratic: 1.0 });
    for i in 0..8 {
        qp.row_lower[i] = -1e3;
        qp.row_upper[i] = 1e3;
    }
    let mut x = vec![0.0; m];
    assert_eq!(RowDualActiveSet::new(m, 8, 2, 500).solve(&qp, &mut x).status, SolveStatus::Optimal);
    let mut boxed = BoxQp::zeros(m);
    boxed.h = qp.h.clone();
    boxed.f = qp.f.clone();
    boxed.lower = qp.lower.clone();
    boxed.upper = qp.upper.clone();
    let mut y = vec![0.0; m];
    assert_eq!(DualActiveSet::new(m, 500).solve(&boxed, &mut y).status, SolveStatus::Optimal);
    let gap = x.iter().zip(&y).fold(0.0_f64, |a, (u, v)| a.max((u - v).abs()));
    assert!(gap < 1e-10, "{gap:e}");
    // From the box solution the working set is already optimal: no change.
    let mut solver = RowDualActiveSet::new(m, 8, 2, 500);
    let info = solver.solve(&qp, &mut y);
    assert_eq!((info.status, info.iterations), (SolveStatus::Optimal, 0));
}

/// One variable, one row: `min 1/2 (x - 2)²` with `x <= 1` as a soft row
/// and `s` costing `ρ s + s²/2`. Closed forms: `ρ >= 1` gives `x = 1`
/// (exact); `ρ < 1` gives `x - 2 + λ = 0`, `ρ + s = λ`, `x = 1 + s`, so
/// `s = (1 - ρ) / 2`.
#[test]
fn the_closed_form_of_one_soft_row() {
    for (rho, expected) in [(3.0, 1.0), (1.0, 1.0), (0.5, 1.25), (0.0, 1.5)] {
        let mut qp = RowQp::zeros(1, vec![0], 1, RowPenalty { linear: rho, quadratic: 1.0 });
        qp.h[(0, 0)] = 1.0;
        qp.f[0] = -2.0;
        qp.rows_t[(0, 0)] = 1.0;
        qp.row_upper[0] = 1.0;
        let mut solver = RowDualActiveSet::new(1, 1, 1, 20);
        let mut x = [0.0];
        assert_eq!(solver.solve(&qp, &mut x).status, SolveStatus::Optimal);
        assert!((x[0] - expected).abs() < 1e-12, "rho {rho}: x = {}", x[0]);
        assert!((solver.slacks()[0] - (expected - 1.0)).abs() < 1e-12);
    }
}

/// Malformed data fail with the projection of 0 onto the box, never a panic.
#[test]
fn bad_data_fail_cleanly() {
    let penalty = RowPenalty { linear: 1.0, quadratic: 1.0 };
    let mut qp = RowQp::zeros(2, vec![0, 0], 1, penalty);
    qp.h[(0, 0)] = 1.0;
    qp.h[(1, 1)] = 1.0;
    qp.lower[0] = 0.5;
    qp.upper[0] = 2.0;
    qp.rows_t[(0, 0)] = f64::NAN;
    let mut x = [7.0, 7.0];
    let mut solver = RowDualActiveSet::new(2, 2, 1, 20);
    assert_eq!(solver.solve(&qp, &mut x).status, SolveStatus::Failed);
    assert!(x.iter().zip([0.5_f64, 0.0]).all(|(a, b)| a.to_bits() == b.to_bits()), "{x:?}");
    qp.rows_t[(0, 0)] = 1.0;
    qp.penalty.quadratic = 0.0;
    assert_eq!(solver.solve(&qp, &mut x).status, SolveStatus::Failed);
    let mut wrong = RowDualActiveSet::new(3, 2, 1, 20);
    assert_eq!(wrong.solve(&qp, &mut [0.0; 3]).status, SolveStatus::Failed);
}
