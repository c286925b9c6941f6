//! The two QP backends against each other, against the KKT conditions, and
//! against the shared reference instances.

use cesmpc_mpc::{ActiveSet, BoxQp, BoxQpSolver, ClarabelQp, QpStatus, ScaledSolve};
use proptest::prelude::*;

mod common;
use common::load_instances;

fn solve(qp: &BoxQp, solver: &mut dyn BoxQpSolver) -> (Vec<f64>, QpStatus) {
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
        let (xa, sa) = solve(&qp, &mut ActiveSet::new(m, 10 * m));
        let (xc, sc) = solve(&qp, &mut ClarabelQp::new());
        prop_assert_eq!(sa, QpStatus::Optimal);
        prop_assert_eq!(sc, QpStatus::Optimal);
        let scale = 1.0 + (0..m).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        prop_assert!(qp.kkt_residual(&xa, 1e-12) <= 1e-9 * scale, "active-set KKT {}", qp.kkt_residual(&xa, 1e-12));
        let (oa, oc) = (qp.objective(&xa), qp.objective(&xc));
        prop_assert!(oa <= oc + 1e-9 * oc.abs().max(1.0), "active set {oa} worse than clarabel {oc}");
        prop_assert!((oa - oc).abs() <= 1e-8 * oa.abs().max(1.0), "objectives {oa} vs {oc}");
        for i in 0..m {
            prop_assert!(xa[i] >= qp.lower[i] && xa[i] <= qp.upper[i]);
            prop_assert!(xc[i] >= qp.lower[i] && xc[i] <= qp.upper[i]);
        }
    }
}

/// A warm start anywhere (inside, outside, on the wrong bounds) reaches the
/// same minimiser.
#[test]
fn active_set_result_does_not_depend_on_the_warm_start() {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 37 % 17) as f64 / 8.5) - 1.0).collect();
    let qp = random_qp(20, &seed);
    let (reference, _) = solve(&qp, &mut ActiveSet::new(20, 200));
    for start in [-100.0, -1.0, 0.0, 0.5, 100.0, f64::NAN] {
        let mut x = vec![start; 20];
        let info = ActiveSet::new(20, 200).solve(&qp, &mut x);
        assert_eq!(info.status, QpStatus::Optimal);
        let d = x.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d < 1e-9, "start {start}: {d}");
    }
}

#[test]
fn clarabel_updated_in_place_equals_a_fresh_solver() {
    let seed: Vec<f64> = (0..31).map(|i| ((i * 11 % 19) as f64 / 9.5) - 1.0).collect();
    let first = random_qp(12, &seed);
    let mut second = random_qp(12, &seed.iter().rev().copied().collect::<Vec<_>>());
    second.upper[3] = 0.25;
    let mut reused = ClarabelQp::new();
    let _ = solve(&first, &mut reused);
    let (x_reused, _) = solve(&second, &mut reused);
    let (x_fresh, _) = solve(&second, &mut ClarabelQp::new());
    let d = x_reused.iter().zip(&x_fresh).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-7, "{d}");
}

/// On the 2 x 1000 shared instances both backends reach the reference
/// objective within 1e-8 relative, never violate a bound, and give the same
/// first move as the reference minimiser (measured worst: objective 5e-12
/// active-set, 1e-10 Clarabel; first move 7e-7 and 8e-6 N m).
fn check_instances(name: &str, first_move_tol: f64) {
    let (mut qp, instances) = load_instances(name);
    let m = qp.dim();
    let mut active = ActiveSet::new(m, 10 * m);
    let mut clarabel = ClarabelQp::new();
    let mut worst = [0.0f64; 4];
    for inst in &instances {
        for i in 0..m {
            qp.f[i] = inst.f[i];
        }
        let reference = qp.objective(&inst.x);
        for (b, solver) in [&mut active as &mut dyn BoxQpSolver, &mut clarabel].into_iter().enumerate() {
            let (x, status) = solve(&qp, solver);
            assert_eq!(status, QpStatus::Optimal, "{name} {}", solver.name());
            let gap = (qp.objective(&x) - reference) / reference.abs().max(1e-300);
            worst[b] = worst[b].max(gap.abs());
            let first = (0..2).map(|i| (x[i] - inst.x[i]).abs()).fold(0.0, f64::max);
            worst[2 + b] = worst[2 + b].max(first);
            for (i, xi) in x.iter().enumerate() {
                assert!(*xi >= qp.lower[i] - 1e-9 && *xi <= qp.upper[i] + 1e-9);
            }
        }
    }
    eprintln!(
        "{name}: objective gap active-set {:e}, clarabel {:e}; first move active-set {:e}, clarabel {:e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    assert!(worst[0] <= 1e-8 && worst[1] <= 1e-8, "objective gaps {worst:?}");
    assert!(worst[2] <= first_move_tol && worst[3] <= first_move_tol, "first moves {worst:?}");
}

#[test]
fn shared_instances_r1e_8() {
    check_instances("z10-r1e-8.json", 5e-5);
}

#[test]
fn shared_instances_r1e_6() {
    check_instances("z10-r1e-6.json", 5e-5);
}
