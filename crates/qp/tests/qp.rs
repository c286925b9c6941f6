//! The three QP backends against each other, against the KKT conditions,
//! and against the shared reference instances.

use cesmpc_qp::kernels::SpdInverse;
use cesmpc_qp::{ActiveSet, BoxQp, BoxQpSolver, ClarabelQp, DualActiveSet, InverseHessian, ScaledSolve, SolveStatus};
use proptest::prelude::*;

mod common;
use common::{load_instances, load_per_instance};

fn solve(qp: &BoxQp, solver: &mut dyn BoxQpSolver) -> (Vec<f64>, SolveStatus) {
    let m = qp.dim();
    let mut scaled = qp.clone();
    let mut x = vec![0.0; m];
    let info = ScaledSolve::new(m).solve(&mut scaled, solver, &mut x);
    (x, info.status)
}

/// A random SPD QP: H = AᵀA + 0.1 I, bounds [-b, b], f large enough that
/// some bounds are active.
fn random_qp(m: usize, seed: &[f64]) -> BoxQp {
    let mut qp = BoxQp::zeros(m);
    let a = |i: usize, j: usize| seed[(i * 7 + j * 13) % seed.len()] * (1.0 + ((i + 2 * j) % 5) as f64);
    for i in 0..m {
        for j in 0..m {
            qp.h[(i, j)] = (0..m).map(|k| a(k, i) * a(k, j)).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
        }
        qp.f[i] = 20.0 * seed[(3 * i + 1) % seed.len()];
        qp.lower[i] = -1.0 - (i % 3) as f64;
        qp.upper[i] = 1.0 + (i % 2) as f64;
    }
    qp
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn backends_agree_and_satisfy_kkt(m in 2usize..25, seed in proptest::collection::vec(-1.0..1.0f64, 31)) {
        let qp = random_qp(m, &seed);
        let (xc, sc) = solve(&qp, &mut ClarabelQp::new(200));
        prop_assert_eq!(sc, SolveStatus::Optimal);
        let oc = qp.objective(&xc);
        let scale = 1.0 + (0..m).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        let exact: [Box<dyn BoxQpSolver>; 2] = [Box::new(ActiveSet::new(m, 10 * m)), Box::new(DualActiveSet::new(m, 10 * m))];
        for mut solver in exact {
            let (xa, sa) = solve(&qp, solver.as_mut());
            let name = solver.name();
            prop_assert_eq!(sa, SolveStatus::Optimal, "{}", name);
            let kkt = qp.kkt_residual(&xa, 1e-12);
            prop_assert!(kkt <= 1e-9 * scale, "{name} KKT {kkt}");
            let oa = qp.objective(&xa);
            prop_assert!(oa <= oc + 1e-9 * oc.abs().max(1.0), "{name} {oa} worse than clarabel {oc}");
            prop_assert!((oa - oc).abs() <= 1e-8 * oa.abs().max(1.0), "{name} objectives {oa} vs {oc}");
            prop_assert!((0..m).all(|i| xa[i] >= qp.lower[i] && xa[i] <= qp.upper[i]), "{name} out of bounds");
        }
        prop_assert!((0..m).all(|i| xc[i] >= qp.lower[i] && xc[i] <= qp.upper[i]), "clarabel out of bounds");
    }
}

/// `H⁻¹` of a dense QP as an operator, counting the columns it serves.
struct DenseInverse {
    s: Vec<f64>,
    columns: usize,
}

impl DenseInverse {
    fn of(qp: &BoxQp) -> Self {
        let m = qp.dim();
        let mut s = vec![0.0; m * m];
        assert!(SpdInverse::new(m).invert(&qp.h, &mut s));
        Self { s, columns: 0 }
    }
}

impl InverseHessian for DenseInverse {
    fn apply(&mut self, x: &[f64], out: &mut [f64]) {
        let m = x.len();
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..m).map(|j| self.s[j * m + i] * x[j]).sum();
        }
    }
    fn column(&mut self, i: usize, out: &mut [f64]) {
        let m = out.len();
        self.columns += 1;
        out.copy_from_slice(&self.s[i * m..(i + 1) * m]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The dual active set on `H⁻¹` as an operator (unscaled, cold or warm
    /// started anywhere) solves the QP as the dense one does (to the KKT
    /// conditions, and to the dense dual's point) and asks for at most one
    /// column per bound it touches: none when no bound binds.
    #[test]
    fn dual_active_set_on_an_operator_agrees_with_the_dense_one(
        m in 2usize..25,
        seed in proptest::collection::vec(-1.0..1.0f64, 31),
        warm in proptest::collection::vec(-3.0..3.0f64, 25),
    ) {
        let qp = random_qp(m, &seed);
        let scale = 1.0 + (0..m).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        let (xd, sd) = solve(&qp, &mut DualActiveSet::new(m, 10 * m));
        prop_assert_eq!(sd, SolveStatus::Optimal);
        let column = |c: &faer::Col<f64>| (0..m).map(|i| c[i]).collect::<Vec<_>>();
        let (f, lower, upper) = (column(&qp.f), column(&qp.lower), column(&qp.upper));
        // The violations weighed as the equilibrated problem sees them.
        let priority: Vec<f64> = (0..m).map(|i| qp.h[(i, i)].sqrt()).collect();
        let mut operator = DenseInverse::of(&qp);
        let mut solver = DualActiveSet::new(m, 10 * m);
        let mut x = warm[..m].to_vec();
        let info = solver.solve_operator(&mut operator, (&f, &priority), &lower, &upper, &mut x);
        prop_assert_eq!(info.status, SolveStatus::Optimal);
        let kkt = qp.kkt_residual(&x, 1e-12);
        prop_assert!(kkt <= 1e-9 * scale, "KKT {kkt}");
        let d = x.iter().zip(&xd).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        prop_assert!(d <= 1e-8 * (1.0 + x.iter().fold(0.0f64, |a, v| a.max(v.abs()))), "{d}");
        prop_assert!(operator.columns <= m, "{} columns", operator.columns);
        // No bound binds: x* itself, and no column.
        let free = vec![f64::INFINITY; m];
        let neg: Vec<f64> = free.iter().map(|v| -v).collect();
        let mut operator = DenseInverse::of(&qp);
        let info = solver.solve_operator(&mut operator, (&f, &priority), &neg, &free, &mut x);
        prop_assert_eq!((info.status, operator.columns), (SolveStatus::Optimal, 0));
        let mut unbounded = qp.clone();
        for i in 0..m {
            (unbounded.lower[i], unbounded.upper[i]) = (neg[i], free[i]);
        }
        prop_assert!(unbounded.kkt_residual(&x, 1e-12) <= 1e-9 * scale);
    }
}

/// A warm start anywhere (inside, outside, on the wrong bounds, on a
/// proposed working set with wrong-signed multipliers) reaches the same
/// minimiser, for both exact backends.
#[test]
fn exact_backends_do_not_depend_on_the_warm_start() {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 37 % 17) as f64 / 8.5) - 1.0).collect();
    let qp = random_qp(20, &seed);
    let (reference, _) = solve(&qp, &mut ActiveSet::new(20, 200));
    let alternating: Vec<f64> = (0..20).map(|i| if i % 2 == 0 { 100.0 } else { -100.0 }).collect();
    for make in [
        || Box::new(ActiveSet::new(20, 200)) as Box<dyn BoxQpSolver>,
        || Box::new(DualActiveSet::new(20, 200)) as Box<dyn BoxQpSolver>,
    ] {
        for start in [
            vec![-100.0; 20],
            vec![-1.0; 20],
            vec![0.0; 20],
            vec![0.5; 20],
            vec![100.0; 20],
            vec![f64::NAN; 20],
            alternating.clone(),
            reference.clone(),
        ] {
            let mut solver = make();
            let mut x = start.clone();
            let info = solver.solve(&qp, &mut x);
            assert_eq!(info.status, SolveStatus::Optimal, "{}", solver.name());
            let d = x.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(d < 1e-9, "{} start {:?}: {d}", solver.name(), &start[..2]);
        }
    }
}

/// The dual method on unbounded and one-sided boxes, and its refusal of an
/// indefinite Hessian (a fallback within the bounds, status `Failed`).
#[test]
fn dual_active_set_handles_infinite_bounds_and_refuses_indefinite_hessians() {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 13 % 23) as f64 / 11.5) - 1.0).collect();
    let mut qp = random_qp(8, &seed);
    for i in 0..8 {
        if i % 2 == 0 {
            qp.lower[i] = f64::NEG_INFINITY;
        } else {
            qp.upper[i] = f64::INFINITY;
        }
    }
    let (xp, _) = solve(&qp, &mut ActiveSet::new(8, 80));
    let (xd, sd) = solve(&qp, &mut DualActiveSet::new(8, 80));
    assert_eq!(sd, SolveStatus::Optimal);
    let d = xp.iter().zip(&xd).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-9, "{d}");
    qp.h[(3, 3)] = -1.0;
    let mut x = vec![0.0; 8];
    let info = DualActiveSet::new(8, 80).solve(&qp, &mut x);
    assert_eq!(info.status, SolveStatus::Failed);
    assert!((0..8).all(|i| x[i] >= qp.lower[i] && x[i] <= qp.upper[i]));
}

/// An iteration cap that is too small ends with `MaxIterations` and a point
/// within the bounds.
#[test]
fn dual_active_set_reports_the_iteration_cap() {
    let (mut qp, instances) = load_instances("z10-r1e-8.json");
    for i in 0..qp.dim() {
        qp.f[i] = instances[0].f[i];
    }
    let (x, status) = solve(&qp, &mut DualActiveSet::new(qp.dim(), 3));
    assert_eq!(status, SolveStatus::MaxIterations);
    assert!((0..qp.dim()).all(|i| x[i] >= qp.lower[i] && x[i] <= qp.upper[i]));
}

/// A budget shared by two solvers bounds their iterations together: what
/// one took, the other cannot; each stops within the box with
/// `MaxIterations` when none is left, and a reset budget solves exactly.
#[test]
fn a_shared_budget_bounds_the_iterations_of_several_solvers() {
    use cesmpc_qp::Budget;
    let seed: Vec<f64> = (0..31).map(|i| ((i * 37 % 17) as f64 / 8.5) - 1.0).collect();
    let qp = random_qp(20, &seed);
    let (reference, _) = solve(&qp, &mut ActiveSet::new(20, 200));
    let needed = |solver: &mut dyn BoxQpSolver| {
        let mut x = vec![0.0; 20];
        solver.solve(&qp, &mut x).iterations
    };
    let (primal_needs, dual_needs) = (needed(&mut ActiveSet::new(20, 200)), needed(&mut DualActiveSet::new(20, 200)));
    assert!(primal_needs >= 3 && dual_needs >= 3, "{primal_needs} {dual_needs}");
    let budget = Budget::limited();
    let mut primal = ActiveSet::new(20, 200);
    let mut dual = DualActiveSet::new(20, 200);
    primal.set_budget(budget.clone());
    dual.set_budget(budget.clone());
    let total = primal_needs + dual_needs - 2;
    budget.reset(total);
    let mut x = vec![0.0; 20];
    let first = primal.solve(&qp, &mut x);
    assert_eq!((first.status, first.iterations), (SolveStatus::Optimal, primal_needs));
    let mut z = vec![0.0; 20];
    let second = dual.solve(&qp, &mut z);
    assert_eq!((second.status, second.iterations), (SolveStatus::MaxIterations, dual_needs - 2));
    assert_eq!(budget.left(), Some(0));
    assert!((0..20).all(|i| z[i] >= qp.lower[i] && z[i] <= qp.upper[i]));
    budget.reset(200);
    let mut z = vec![0.0; 20];
    assert_eq!(dual.solve(&qp, &mut z).status, SolveStatus::Optimal);
    let d = z.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-9, "{d}");
}

#[test]
fn clarabel_updated_in_place_equals_a_fresh_solver() {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 11 % 19) as f64 / 9.5) - 1.0).collect();
    let first = random_qp(12, &seed);
    let mut second = random_qp(12, &seed.iter().rev().copied().collect::<Vec<_>>());
    second.upper[3] = 0.25;
    let mut reused = ClarabelQp::new(200);
    let _ = solve(&first, &mut reused);
    let (x_reused, _) = solve(&second, &mut reused);
    let (x_fresh, _) = solve(&second, &mut ClarabelQp::new(200));
    let d = x_reused.iter().zip(&x_fresh).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-7, "{d}");
}

/// The terminal-cone problem of the dual mode, solved by a solver updated in
/// place after a problem of other data (a `C` with zeros where the second
/// has none; the cone reachable, then relaxed), equals a fresh solve to the
/// interior-point tolerance: objectives `J + ρ ξ` within 1e-9 relative (the
/// gap tolerance is 1e-10), minimisers within `sqrt(2 · 1e-9 |J| / λ_min)`
/// (strong convexity, λ_min(H) >= 0.1 here).
#[test]
fn clarabel_terminal_qp_updated_in_place_equals_a_fresh_solver() {
    use cesmpc_qp::ClarabelTerminalQp;
    use faer::Mat;
    let seed: Vec<f64> = (0..31).map(|i| ((i * 7 % 23) as f64 / 11.5) - 1.0).collect();
    let m = 12;
    let first = random_qp(m, &seed);
    let second = random_qp(m, &seed.iter().rev().copied().collect::<Vec<_>>());
    let c_first = Mat::from_fn(4, m, |r, j| if (r + j) % 3 == 0 { 0.0 } else { seed[(r * 5 + j) % 31] });
    let c_second = Mat::from_fn(4, m, |r, j| 0.5 + seed[(r * 3 + 2 * j) % 31]);
    let cases = [(vec![0.1, -0.2, 0.05, 0.3], "reachable"), (vec![30.0, -20.0, 10.0, 40.0], "relaxed")];
    for (offset, what) in &cases {
        let mut reused = ClarabelTerminalQp::new(200);
        let mut x = vec![0.0; m];
        let _ = reused.solve(&first, c_first.as_ref(), offset, 100.0, &mut x);
        let (info, xi_reused) = reused.solve(&second, c_second.as_ref(), offset, 100.0, &mut x);
        assert_eq!(info.status, SolveStatus::Optimal, "{what}");
        let mut fresh = vec![0.0; m];
        let (_, xi_fresh) = ClarabelTerminalQp::new(200).solve(&second, c_second.as_ref(), offset, 100.0, &mut fresh);
        let (j_reused, j_fresh) =
            (second.objective(&x) + 100.0 * xi_reused, second.objective(&fresh) + 100.0 * xi_fresh);
        let tol = 1e-9 * (1.0 + j_fresh.abs());
        assert!((j_reused - j_fresh).abs() <= tol, "{what}: objectives {j_reused} and {j_fresh}");
        let d = x.iter().zip(&fresh).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d <= (2.0 * tol / 0.1).sqrt(), "{what}: minimisers differ by {d}");
        assert_eq!(xi_fresh > 1e-6, *what == "relaxed", "{what}: ξ = {xi_fresh}");
    }
}

/// On the 2 x 1000 shared instances all backends reach the reference
/// objective within 1e-8 relative, never violate a bound, and give the same
/// first move as the reference minimiser (measured worst: objective 5e-12
/// primal and dual active set, 1e-10 Clarabel; first move 7e-7, 7e-7 and
/// 8e-6 N m).
fn check_instances(name: &str, first_move_tol: f64) {
    let (mut qp, instances) = load_instances(name);
    let m = qp.dim();
    let mut solvers: [Box<dyn BoxQpSolver>; 3] =
        [Box::new(ActiveSet::new(m, 10 * m)), Box::new(DualActiveSet::new(m, 10 * m)), Box::new(ClarabelQp::new(200))];
    let mut gap = [0.0f64; 3];
    let mut first_move = [0.0f64; 3];
    for inst in &instances {
        for i in 0..m {
            qp.f[i] = inst.f[i];
        }
        let reference = qp.objective(&inst.x);
        for (b, solver) in solvers.iter_mut().enumerate() {
            let (x, status) = solve(&qp, solver.as_mut());
            assert_eq!(status, SolveStatus::Optimal, "{name} {}", solver.name());
            let g = (qp.objective(&x) - reference) / reference.abs().max(1e-300);
            gap[b] = gap[b].max(g.abs());
            let first = (0..2).map(|i| (x[i] - inst.x[i]).abs()).fold(0.0, f64::max);
            first_move[b] = first_move[b].max(first);
            for (i, xi) in x.iter().enumerate() {
                assert!(*xi >= qp.lower[i] - 1e-9 && *xi <= qp.upper[i] + 1e-9);
            }
        }
    }
    eprintln!("{name}: objective gap (active-set, dual-active-set, clarabel) {gap:?}; first move {first_move:?}");
    assert!(gap.iter().all(|&g| g <= 1e-8), "objective gaps {gap:?}");
    assert!(first_move.iter().all(|&f| f <= first_move_tol), "first moves {first_move:?}");
}

#[test]
fn shared_instances_r1e_8() {
    check_instances("z10-r1e-8.json", 5e-5);
}

#[test]
fn shared_instances_r1e_6() {
    check_instances("z10-r1e-6.json", 5e-5);
}

/// On the UR5 sets (60 variables, each instance with its own H; 20 of the
/// shared 100 instances are copied into tests/data) every backend reaches
/// the reference objective within 1e-8 relative, never violates a bound,
/// and gives the reference's first move (the six torques of the first step)
/// to 1e-4 N m.
fn check_per_instance(name: &str) {
    let instances = load_per_instance(name);
    let m = instances[0].0.dim();
    let mut solvers: [Box<dyn BoxQpSolver>; 3] =
        [Box::new(ActiveSet::new(m, 10 * m)), Box::new(DualActiveSet::new(m, 10 * m)), Box::new(ClarabelQp::new(200))];
    let (mut gap, mut first_move) = ([0.0f64; 3], [0.0f64; 3]);
    for (qp, reference_x) in &instances {
        let reference = qp.objective(reference_x);
        for (b, solver) in solvers.iter_mut().enumerate() {
            let (x, status) = solve(qp, solver.as_mut());
            assert_eq!(status, SolveStatus::Optimal, "{name} {}", solver.name());
            gap[b] = gap[b].max(((qp.objective(&x) - reference) / reference.abs().max(1e-300)).abs());
            first_move[b] = first_move[b].max((0..6).map(|i| (x[i] - reference_x[i]).abs()).fold(0.0, f64::max));
            for (i, xi) in x.iter().enumerate() {
                assert!(*xi >= qp.lower[i] - 1e-9 && *xi <= qp.upper[i] + 1e-9);
            }
        }
    }
    eprintln!("{name}: objective gap (active-set, dual-active-set, clarabel) {gap:?}; first move {first_move:?}");
    assert!(gap.iter().all(|&g| g <= 1e-8), "objective gaps {gap:?}");
    assert!(first_move.iter().all(|&f| f <= 1e-4), "first moves {first_move:?}");
}

#[test]
fn shared_ur5_instances_r1e_8() {
    check_per_instance("ur5-z10-r1e-8.json");
}

#[test]
fn shared_ur5_instances_r1e_9() {
    check_per_instance("ur5-z10-r1e-9.json");
}

/// The sweeps of `SpdInverse` on the badly conditioned Hessians of the
/// shared instances (cond about 7e5 and 7e3) agree with the inverse by
/// faer's Cholesky solve, and are symmetric, to the forward-error bound of
/// an inversion, cond · ε ≈ 1.6e-10 of the largest entry (seen: 6e-13 and
/// 1e-12 on z10-r1e-8).
#[test]
fn spd_inverse_of_the_shared_hessians() {
    use faer::linalg::solvers::Solve;
    for file in ["z10-r1e-8.json", "z10-r1e-6.json"] {
        let (qp, _) = load_instances(file);
        let m = qp.dim();
        let mut s = vec![0.0; m * m];
        assert!(cesmpc_qp::kernels::SpdInverse::new(m).invert(&qp.h, &mut s));
        let reference = qp.h.llt(faer::Side::Lower).unwrap().solve(faer::Mat::<f64>::identity(m, m));
        let scale = (0..m * m).map(|idx| reference[(idx % m, idx / m)].abs()).fold(0.0, f64::max);
        for i in 0..m {
            for j in 0..m {
                let gap = (s[j * m + i] - reference[(i, j)]).abs();
                assert!(gap <= 1.6e-10 * scale, "{file}: S[{i},{j}] off by {gap:e} of {scale:e}");
                let asymmetry = (s[j * m + i] - s[i * m + j]).abs();
                assert!(asymmetry <= 1.6e-10 * scale, "{file}: S[{i},{j}] asymmetric by {asymmetry:e}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// `SpdInverse` inverts SPD matrices (A S = I to rounding times the
    /// condition number) and refuses indefinite ones; the dual active set
    /// given that inverse solves as it does on its own.
    #[test]
    fn spd_inverse_inverts(m in 1usize..30, seed in proptest::collection::vec(-1.0..1.0f64, 31)) {
        let qp = random_qp(m, &seed);
        let mut s = vec![0.0; m * m];
        let mut inverse = cesmpc_qp::kernels::SpdInverse::new(m);
        prop_assert!(inverse.invert(&qp.h, &mut s));
        let mut worst: f64 = 0.0;
        for i in 0..m {
            for j in 0..m {
                let v: f64 = (0..m).map(|c| qp.h[(i, c)] * s[j * m + c]).sum();
                worst = worst.max((v - if i == j { 1.0 } else { 0.0 }).abs());
            }
        }
        let h_max = (0..m).map(|i| qp.h[(i, i)]).fold(0.0, f64::max);
        prop_assert!(worst <= 1e-13 * h_max / 0.1 * m as f64, "|A S - I| = {worst}");
        // The dual active set given this inverse solves the QP as without it.
        let mut given = vec![0.0; m];
        let info = DualActiveSet::new(m, 10 * m).solve_with_inverse(&qp, |out| out.copy_from_slice(&s), &mut given);
        prop_assert_eq!(info.status, SolveStatus::Optimal);
        let mut own = vec![0.0; m];
        DualActiveSet::new(m, 10 * m).solve(&qp, &mut own);
        prop_assert!(given.iter().zip(&own).all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + b.abs())));
        let mut indefinite = qp.h.clone();
        indefinite[(m / 2, m / 2)] = -1.0;
        prop_assert!(!inverse.invert(&indefinite, &mut s));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The box QP with the soft ellipsoidal constraint: the project's method
    /// (active set and a multiplier search) and Clarabel's cone solver reach
    /// the same objective `1/2 xᵀHx + fᵀx + ρ ξ` (1e-7 relative) with the
    /// bounds kept and `|Cx + c| <= 1 + ξ`, whether the constraint is
    /// inactive, active, or relaxed (offsets from small to large; over 2000
    /// such cases: 7 inactive, 986 active, 1007 relaxed, largest gap 2e-9,
    /// at most 68 inner working-set changes).
    #[test]
    fn terminal_constrained_qp_agrees_with_clarabel(
        m in 2usize..21,
        seed in proptest::collection::vec(-1.0..1.0f64, 31),
        offset_scale in prop_oneof![Just(0.01), Just(0.5), Just(3.0), Just(50.0)],
        rho in prop_oneof![Just(10.0), Just(1e3)],
        f_scale in prop_oneof![Just(0.0), Just(1.0)],
    ) {
        use cesmpc_qp::{ClarabelTerminalQp, TerminalConstrainedQp};
        use faer::Mat;
        let mut qp = random_qp(m, &seed);
        for i in 0..m {
            qp.f[i] *= f_scale;
        }
        let rows = Mat::from_fn(4, m, |r, j| 0.3 + seed[(r * 5 + 3 * j + 1) % 31]);
        let offset: Vec<f64> = (0..4).map(|r| offset_scale * seed[(7 * r + 2) % 31]).collect();
        let mut x_ours = vec![0.0; m];
        let (info, xi_ours) = TerminalConstrainedQp::new(m, 10 * m).solve(&qp, rows.as_ref(), &offset, rho, &mut x_ours);
        prop_assert_eq!(info.status, SolveStatus::Optimal);
        let mut x_ref = vec![0.0; m];
        let (info_ref, xi_ref) = ClarabelTerminalQp::new(200).solve(&qp, rows.as_ref(), &offset, rho, &mut x_ref);
        prop_assert_eq!(info_ref.status, SolveStatus::Optimal);
        let norm = |x: &[f64]| {
            let row = |r: usize| offset[r] + (0..m).map(|j| rows[(r, j)] * x[j]).sum::<f64>();
            (0..4).map(|r| row(r).powi(2)).sum::<f64>().sqrt()
        };
        for (i, x) in x_ours.iter().enumerate() {
            prop_assert!(*x >= qp.lower[i] && *x <= qp.upper[i]);
        }
        prop_assert!(norm(&x_ours) <= 1.0 + xi_ours + 1e-9, "|Cx + c| = {}, ξ = {xi_ours}", norm(&x_ours));
        let (j_ours, j_ref) = (qp.objective(&x_ours) + rho * xi_ours, qp.objective(&x_ref) + rho * xi_ref);
        prop_assert!(
            (j_ours - j_ref).abs() <= 1e-7 * (1.0 + j_ref.abs()),
            "objectives {j_ours} (ours, ξ {xi_ours}) and {j_ref} (Clarabel, ξ {xi_ref})"
        );
    }
}

/// A deadline: work that fits before it is afforded, work that does not is
/// not, and once it has passed the budget is empty (no iteration is taken).
/// Without a deadline every cost is afforded.
#[test]
fn a_deadline_affords_only_the_work_that_fits_and_then_empties_the_budget() {
    use cesmpc_qp::Budget;
    use std::time::Duration;
    let unlimited = Budget::unlimited();
    assert!(unlimited.affords(Duration::from_secs(3600)) && !unlimited.has_deadline());
    let budget = Budget::limited();
    budget.reset(10);
    assert!(!budget.has_deadline() && budget.affords(Duration::from_secs(3600)));
    budget.set_deadline(Duration::from_secs(60));
    assert!(budget.has_deadline());
    assert!(budget.affords(Duration::from_millis(1)) && !budget.affords(Duration::from_secs(120)));
    assert_eq!(budget.left(), Some(10), "affording takes no iteration");
    budget.set_deadline(Duration::ZERO);
    std::thread::sleep(Duration::from_millis(2));
    assert!(!budget.affords(Duration::ZERO) && !budget.take());
    assert_eq!(budget.left(), Some(0), "past the deadline the budget is empty");
    budget.reset(3);
    assert!(!budget.has_deadline() && budget.take(), "a reset clears the deadline");
}

/// The QP of the budget tests on an operator (12 variables, several
/// bounds active at its minimiser) and its `f`, bounds and unit priority
/// as slices.
fn budget_fixture() -> (BoxQp, [Vec<f64>; 4]) {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
    let m = 12;
    let qp = random_qp(m, &seed);
    let column = |c: &faer::Col<f64>| (0..m).map(|i| c[i]).collect::<Vec<_>>();
    let columns = [column(&qp.f), column(&qp.lower), column(&qp.upper), vec![1.0; m]];
    (qp, columns)
}

/// A warm start whose set-up runs out of time (the deadline passes while
/// its bounds' columns are fetched) ends the solve at the projected warm
/// start with no iteration, and is not proposed again: the next solve
/// starts cold (more iterations, the same minimiser), and the one after it
/// warm again (none).
#[test]
fn a_warm_start_that_ran_out_of_time_is_not_proposed_again() {
    use cesmpc_qp::Budget;
    use std::time::Duration;
    /// Serves columns as `DenseInverse`, and ends the budget's deadline at
    /// the first one while `late`.
    struct Late {
        inner: DenseInverse,
        budget: Budget,
        late: bool,
    }
    impl InverseHessian for Late {
        fn apply(&mut self, x: &[f64], out: &mut [f64]) {
            self.inner.apply(x, out);
        }
        fn column(&mut self, i: usize, out: &mut [f64]) {
            if self.late {
                self.budget.set_deadline(Duration::ZERO);
                std::thread::sleep(Duration::from_millis(1));
            }
            self.inner.column(i, out);
        }
    }
    let (qp, [f, lower, upper, priority]) = budget_fixture();
    let m = qp.dim();
    let budget = Budget::limited();
    let mut operator = Late { inner: DenseInverse::of(&qp), budget: budget.clone(), late: false };
    let mut solver = DualActiveSet::new(m, 10 * m);
    solver.set_budget(budget.clone());
    let mut solve = |operator: &mut Late, x: &mut Vec<f64>| {
        budget.reset(1000);
        solver.solve_operator(operator, (&f, &priority), &lower, &upper, x)
    };
    let mut optimum = vec![0.0; m];
    assert_eq!(solve(&mut operator, &mut optimum).status, SolveStatus::Optimal);
    let active = (0..m).filter(|&i| optimum[i] <= lower[i] || optimum[i] >= upper[i]).count();
    assert!(active >= 2, "{active} bounds active");
    operator.late = true;
    let mut x = optimum.clone();
    let info = solve(&mut operator, &mut x);
    assert_eq!((info.status, info.iterations), (SolveStatus::MaxIterations, 0));
    assert_eq!(x, optimum);
    operator.late = false;
    let info = solve(&mut operator, &mut x);
    assert_eq!(info.status, SolveStatus::Optimal);
    assert!(info.iterations >= active, "cold: {} iterations for {active} bounds", info.iterations);
    let gap = x.iter().zip(&optimum).fold(0.0_f64, |a, (u, v)| a.max((u - v).abs()));
    assert!(gap < 1e-9, "{gap:e}");
    let info = solve(&mut operator, &mut x);
    assert_eq!((info.status, info.iterations), (SolveStatus::Optimal, 0));
}

/// Each bound of a warm start proposed takes one of the budget's
/// iterations: from the minimiser (its `k` bounds active), `k` are enough
/// to solve with no iteration, `k - 1` are not.
#[test]
fn a_warm_starts_proposals_take_from_the_budget() {
    use cesmpc_qp::Budget;
    let (qp, [f, lower, upper, priority]) = budget_fixture();
    let m = qp.dim();
    let mut operator = DenseInverse::of(&qp);
    let mut solver = DualActiveSet::new(m, 10 * m);
    let mut optimum = vec![0.0; m];
    assert_eq!(
        solver.solve_operator(&mut operator, (&f, &priority), &lower, &upper, &mut optimum).status,
        SolveStatus::Optimal
    );
    let active = (0..m).filter(|&i| optimum[i] <= lower[i] || optimum[i] >= upper[i]).count();
    assert!(active >= 2, "{active} bounds active");
    let budget = Budget::limited();
    solver.set_budget(budget.clone());
    for (units, status) in [(active, SolveStatus::Optimal), (active - 1, SolveStatus::MaxIterations)] {
        budget.reset(units);
        let mut x = optimum.clone();
        let info = solver.solve_operator(&mut operator, (&f, &priority), &lower, &upper, &mut x);
        assert_eq!((info.status, info.iterations), (status, 0), "{units} units for {active} bounds");
    }
}

/// The KKT residual at known points of a known QP (`H = I`, `f = (-1,
/// 3)`, `-2 <= x1 <= 2`, `0 <= x2 <= 1`; minimiser `(1, 0)`): zero at the
/// minimiser, else the largest of the bound violation and the wrong-signed
/// or free gradient, each case once.
#[test]
fn the_kkt_residual_of_known_points_is_known() {
    let mut qp = BoxQp::zeros(2);
    (qp.h[(0, 0)], qp.h[(1, 1)]) = (1.0, 1.0);
    (qp.f[0], qp.f[1]) = (-1.0, 3.0);
    (qp.lower[0], qp.upper[0], qp.lower[1], qp.upper[1]) = (-2.0, 2.0, 0.0, 1.0);
    let cases = [
        ([1.0, 0.0], 0.0),  // the minimiser: x1 free with g1 = 0, x2 at its lower bound with g2 = 3 >= 0
        ([0.5, 0.0], 0.5),  // x1 free, g1 = -0.5
        ([1.0, 0.5], 3.5),  // x2 free, g2 = 3.5
        ([1.0, -0.1], 0.1), // x2 0.1 below its bound (g2 = 2.9 >= 0 there)
        ([2.0, 1.0], 4.0),  // both at their upper bounds, g = (1, 4) > 0
        ([-2.0, 0.0], 3.0), // x1 at its lower bound with g1 = -3 < 0
    ];
    for (x, expected) in cases {
        let r = qp.kkt_residual(&x, 1e-12);
        assert!((r - expected).abs() <= 1e-12, "at {x:?}: {r}, expected {expected}");
    }
}

/// A solve made of several has the status of its worst part: failed over
/// capped over optimal, whatever the order.
#[test]
fn the_worse_status_is_the_most_severe() {
    use SolveStatus::{Failed, MaxIterations, Optimal};
    let severity = |s: SolveStatus| [Optimal, MaxIterations, Failed].iter().position(|&t| t == s);
    for a in [Optimal, MaxIterations, Failed] {
        for b in [Optimal, MaxIterations, Failed] {
            let expected = if severity(a) >= severity(b) { a } else { b };
            assert_eq!(a.worse(b), expected, "{a:?} and {b:?}");
        }
    }
}

/// Equilibration scales by `1/sqrt(H_ii)` where that diagonal is positive
/// and finite, and leaves the other variables unscaled: `x = D z` maps the
/// scaled problem's data back exactly.
#[test]
fn equilibration_scales_only_positive_finite_diagonals() {
    let mut qp = BoxQp::zeros(3);
    (qp.h[(0, 0)], qp.h[(1, 1)], qp.h[(2, 2)]) = (4.0, 0.0, f64::INFINITY);
    (qp.f[0], qp.f[1], qp.f[2]) = (1.0, 2.0, 3.0);
    (qp.lower[0], qp.upper[0]) = (-1.0, 2.0);
    let mut scale = [0.0; 3];
    qp.equilibrate(&mut scale);
    assert_eq!(scale.map(f64::to_bits), [0.5f64, 1.0, 1.0].map(f64::to_bits));
    assert_eq!((qp.h[(0, 0)], qp.f[0], qp.lower[0], qp.upper[0]), (1.0, 0.5, -2.0, 4.0));
    assert_eq!((qp.f[1], qp.f[2]), (2.0, 3.0));
}

/// A minimiser on a bound whose multiplier is positive but below the
/// primal active set's tolerance (1e-12) is optimal at once: the bound is
/// not freed (freeing it would only block again, step after step).
#[test]
fn a_bound_with_a_tiny_positive_multiplier_stays_active() {
    for (f, lower, upper) in [(1e-13, 0.0, 1.0), (-1e-13, -1.0, 0.0)] {
        let mut qp = BoxQp::zeros(1);
        qp.h[(0, 0)] = 1.0;
        (qp.f[0], qp.lower[0], qp.upper[0]) = (f, lower, upper);
        let mut x = [0.0];
        let info = ActiveSet::new(1, 10).solve(&qp, &mut x);
        assert_eq!((info.status, info.iterations, x[0]), (SolveStatus::Optimal, 1, 0.0), "f = {f}");
    }
}
