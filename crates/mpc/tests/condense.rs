//! The condensed QP against a step-by-step rollout of the Taylor model, and
//! the closed-form deadbeat of ERRATA 10.

// A workspace build's Clarabel calls BLAS (see this crate's Cargo.toml).
use cesmpc_blas as _;
use cesmpc_model::{Dynamics, TaylorStep, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::qp::{ActiveSet, BoxQp, BoxQpSolver, ScaledSolve, SolveStatus};
use cesmpc_mpc::{Condenser, Weights};
use nalgebra::{DMatrix, Vector2};
use proptest::prelude::*;

const T: f64 = 0.002;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

type Targets = Vec<(Vector2<f64>, Vector2<f64>)>;

/// The cost (19) by rolling the frozen Taylor model forward step by step.
fn rollout_cost(
    step: &TaylorStep<2>,
    q: Vector2<f64>,
    qd: Vector2<f64>,
    u: &[f64],
    targets: &Targets,
    w: &Weights<2>,
    previous: Vector2<f64>,
) -> f64 {
    let z = targets.len();
    let (mut qi, mut vi) = (q, qd);
    let mut cost = 0.0;
    let mut last = previous;
    for i in 0..z {
        let tau = Vector2::new(u[2 * i], u[2 * i + 1]);
        let change = tau - last;
        cost += 0.5 * change.component_mul(&change).dot(&w.rate);
        last = tau;
        (qi, vi) = step.predict(&qi, &vi, &tau);
        let (eq, ev) = (qi - targets[i].0, vi - targets[i].1);
        cost += match (&w.terminal, i + 1 == z) {
            (Some(p), true) => {
                let e = nalgebra::DVector::from_column_slice(&[eq.x, eq.y, ev.x, ev.y]);
                0.5 * (e.transpose() * p * &e)[(0, 0)]
            }
            _ => 0.5 * (eq.component_mul(&eq).dot(&w.q1) + ev.component_mul(&ev).dot(&w.q2)),
        };
        cost += 0.5 * tau.component_mul(&tau).dot(&w.r);
    }
    cost
}

fn quadratic(qp: &BoxQp, u: &[f64]) -> f64 {
    qp.objective(u)
}

fn build(z: usize, w: &Weights<2>, q: Vector2<f64>, qd: Vector2<f64>, targets: &Targets) -> (TaylorStep<2>, BoxQp) {
    build_after(z, w, q, qd, targets, Vector2::zeros())
}

/// [`build`] with the torque `previous` applied over the last period.
fn build_after(
    z: usize,
    w: &Weights<2>,
    q: Vector2<f64>,
    qd: Vector2<f64>,
    targets: &Targets,
    previous: Vector2<f64>,
) -> (TaylorStep<2>, BoxQp) {
    let step = TaylorStep::at(&arm(), &q, &qd, T).unwrap();
    let condenser = Condenser::new(z, T, w.clone());
    let mut qp = BoxQp::zeros(2 * z);
    condenser.build(&step, &q, &qd, |i| targets[i - 1], &previous, &mut qp);
    (step, qp)
}

fn targets_from(seed: &[f64], z: usize, q: Vector2<f64>) -> Targets {
    (0..z)
        .map(|i| {
            (
                q + Vector2::new(seed[i % seed.len()], seed[(i + 3) % seed.len()]) * 0.01,
                Vector2::new(seed[(i + 1) % seed.len()], -seed[(i + 2) % seed.len()]),
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// `1/2 UᵀHU + fᵀU` equals the rolled-out cost up to the constant J(0),
    /// with and without a terminal weight, with and without the torque-rate
    /// term (from a random previous torque).
    #[test]
    fn condensed_cost_equals_rollout(
        z in 1usize..15, q in (-3.0..3.0f64, 0.3..2.8f64), qd in (-2.0..2.0f64, -2.0..2.0f64),
        w in (0.1..100.0f64, 0.0..1.0f64, 0.0..1e-4f64), seed in proptest::collection::vec(-1.0..1.0f64, 11),
        terminal in any::<bool>(), rate in prop_oneof![Just(0.0), 1e-6..1e-2f64],
    ) {
        let (q, qd) = (Vector2::new(q.0, q.1), Vector2::new(qd.0, qd.1));
        let p = DMatrix::from_fn(4, 4, |i, j| seed[(i + 2 * j) % 11] + seed[(j + 2 * i) % 11] + if i == j { 8.0 } else { 0.0 });
        let weights = Weights { q1: Vector2::new(w.0, 2.0 * w.0), q2: Vector2::new(w.1, 0.5 * w.1), r: Vector2::new(w.2, w.2), rate: Vector2::new(rate, 3.0 * rate), terminal: terminal.then_some(p) };
        let targets = targets_from(&seed, z, q);
        let previous = Vector2::new(2.0 * seed[4], -5.0 * seed[7]);
        let (step, qp) = build_after(z, &weights, q, qd, &targets, previous);
        let u: Vec<f64> = (0..2 * z).map(|i| 3.0 * seed[(5 * i + 1) % 11]).collect();
        let zero = vec![0.0; 2 * z];
        let cost = |u: &[f64]| rollout_cost(&step, q, qd, u, &targets, &weights, previous);
        let rolled = cost(&u) - cost(&zero);
        let condensed = quadratic(&qp, &u);
        prop_assert!((rolled - condensed).abs() <= 1e-9 * rolled.abs().max(1e-12) + 1e-18, "{rolled} vs {condensed}");
        for i in 0..2 * z {
            for j in 0..2 * z {
                prop_assert!((qp.h[(i, j)] - qp.h[(j, i)]).abs() <= 1e-15 * qp.h[(i, i)].abs().max(1e-30));
            }
        }
    }
}

#[test]
fn terminal_weight_equal_to_the_stage_weight_changes_nothing() {
    let (q, qd) = (Vector2::new(0.4, 1.2), Vector2::new(0.3, -0.5));
    let seed = [0.3, -0.2, 0.5, 0.1, -0.7, 0.2, 0.9];
    let targets = targets_from(&seed, 10, q);
    let stage = Weights {
        q1: Vector2::new(10.0, 10.0),
        q2: Vector2::new(0.1, 0.2),
        r: Vector2::new(1e-8, 1e-8),
        rate: Vector2::zeros(),
        terminal: None,
    };
    let p = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[10.0, 10.0, 0.1, 0.2]));
    let terminal = Weights { terminal: Some(p), ..stage.clone() };
    let (_, a) = build(10, &stage, q, qd, &targets);
    let (_, b) = build(10, &terminal, q, qd, &targets);
    let scale = a.h[(0, 0)];
    for i in 0..20 {
        assert!((a.f[i] - b.f[i]).abs() <= 1e-12 * a.f[i].abs().max(1e-30));
        for j in 0..20 {
            assert!((a.h[(i, j)] - b.h[(i, j)]).abs() <= 1e-12 * scale);
        }
    }
}

/// ERRATA 10: with Q2 = 0, R = 0 and no active bound the minimiser is a
/// position deadbeat, tau(h) = M (2 (q_rc(h+1) - q - T q') / T² - f), for any
/// horizon.
#[test]
fn first_move_is_the_deadbeat_closed_form() {
    let arm = arm();
    for (z, q, qd) in [
        (1, Vector2::new(0.4, 1.2), Vector2::new(0.3, -0.5)),
        (10, Vector2::new(-0.7, 0.9), Vector2::new(-0.2, 0.4)),
        (25, Vector2::new(1.5, 2.2), Vector2::new(0.0, 0.1)),
    ] {
        let seed = [0.3, -0.2, 0.5, 0.1, -0.7, 0.2, 0.9];
        let targets = targets_from(&seed, z, q);
        let weights = Weights {
            q1: Vector2::new(10.0, 10.0),
            q2: Vector2::zeros(),
            r: Vector2::zeros(),
            rate: Vector2::zeros(),
            terminal: None,
        };
        let (step, mut qp) = build(z, &weights, q, qd, &targets);
        let m = 2 * z;
        for i in 0..m {
            qp.lower[i] = -1e9;
            qp.upper[i] = 1e9;
        }
        let mut u = vec![0.0; m];
        let mut solver = ActiveSet::new(m, 10 * m);
        let info = ScaledSolve::new(m).solve(&mut qp, &mut solver as &mut dyn BoxQpSolver, &mut u);
        assert_eq!(info.status, SolveStatus::Optimal);
        let expected = arm.mass_matrix(&q) * ((targets[0].0 - q - qd * T) * (2.0 / (T * T)) - step.drift);
        let got = Vector2::new(u[0], u[1]);
        assert!((got - expected).norm() <= 1e-9 * expected.norm(), "Z = {z}: {got} vs {expected}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// `K` of [`Condenser::k_matrix`] against the built Hessian: `H - R̄ =
    /// (I ⊗ M⁻¹) K (I ⊗ M⁻¹)`, and with R = 0 its inverse is `(I ⊗ M) K⁻¹
    /// (I ⊗ M)`, the identity behind the dual active set's set-up-time
    /// inverse.
    #[test]
    fn hessian_is_the_mass_scaled_constant_k(
        z in 1usize..12, q in (-3.0..3.0f64, 0.3..2.8f64), w in (0.1..100.0f64, 0.0..1.0f64, 0.0..1e-4f64),
        terminal in any::<bool>(),
    ) {
        let (q, qd) = (Vector2::new(q.0, q.1), Vector2::new(0.2, -0.1));
        let p = DMatrix::from_fn(4, 4, |i, j| if i == j { 20.0 + i as f64 } else { 1.0 / (1.0 + (i + j) as f64) });
        let weights = Weights { q1: Vector2::new(w.0, 2.0 * w.0), q2: Vector2::new(w.1, 0.5 * w.1), r: Vector2::new(w.2, 3.0 * w.2), rate: Vector2::zeros(), terminal: terminal.then_some(p) };
        let targets = targets_from(&[0.1, -0.3, 0.2], z, q);
        let (step, qp) = build(z, &weights, q, qd, &targets);
        let m = 2 * z;
        let k = Condenser::new(z, T, weights.clone()).k_matrix();
        let k = DMatrix::from_fn(m, m, |i, j| k[(i, j)]);
        let minv = step.mass_inverse;
        let d = DMatrix::from_fn(m, m, |i, j| if i / 2 == j / 2 { minv[(i % 2, j % 2)] } else { 0.0 });
        let dkd = &d * &k * &d;
        let scale = dkd.amax();
        for i in 0..m {
            for j in 0..m {
                let r = if i == j { weights.r[i % 2] } else { 0.0 };
                prop_assert!((qp.h[(i, j)] - r - dkd[(i, j)]).abs() <= 1e-12 * scale, "({i}, {j})");
            }
        }
        let mass = arm().mass_matrix(&q);
        let dm = DMatrix::from_fn(m, m, |i, j| if i / 2 == j / 2 { mass[(i % 2, j % 2)] } else { 0.0 });
        let inverse = &dm * k.clone().cholesky().unwrap().inverse() * &dm;
        let identity = &dkd * inverse;
        prop_assert!((identity - DMatrix::identity(m, m)).amax() <= 1e-7, "H (I⊗M) K⁻¹ (I⊗M) = I");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// With the torque-rate term the QP stays a convex box QP: its Hessian is
    /// positive definite even with Q1 = R = 0 (the rate term alone pins the
    /// sequence to the previous torque), and the exact solver's answer meets
    /// the KKT conditions (gradient zero on free variables, pointing out of
    /// the box on the bounds).
    #[test]
    fn the_rate_term_keeps_a_convex_box_qp_solved_exactly(
        z in 1usize..12, q in (-3.0..3.0f64, 0.3..2.8f64), rate in 1e-6..1e-2f64, q1 in prop_oneof![Just(0.0), 0.1..100.0f64],
        previous in (-12.0..12.0f64, -1.5..1.5f64), seed in proptest::collection::vec(-1.0..1.0f64, 11),
    ) {
        let (q, qd) = (Vector2::new(q.0, q.1), Vector2::new(0.3, -0.2));
        let weights = Weights { rate: Vector2::new(rate, 2.0 * rate), ..Weights::new(Vector2::repeat(q1), Vector2::zeros(), Vector2::zeros()) };
        let targets = targets_from(&seed, z, q);
        let (_, mut qp) = build_after(z, &weights, q, qd, &targets, Vector2::new(previous.0, previous.1));
        let m = 2 * z;
        let dense = DMatrix::from_fn(2 * z, 2 * z, |i, j| qp.h[(i, j)]);
        prop_assert!(dense.cholesky().is_some(), "H not positive definite");
        for i in 0..m {
            qp.upper[i] = [10.0, 1.0][i % 2];
            qp.lower[i] = -qp.upper[i];
        }
        let mut u = vec![0.0; m];
        let mut solver = ActiveSet::new(m, 20 * m);
        let mut equilibrated = qp.clone(); // equilibrated in place by the solve
        let info = ScaledSolve::new(m).solve(&mut equilibrated, &mut solver as &mut dyn BoxQpSolver, &mut u);
        prop_assert_eq!(info.status, SolveStatus::Optimal);
        let scale = (0..m).map(|i| qp.f[i].abs() + (0..m).map(|j| (qp.h[(i, j)] * u[j]).abs()).sum::<f64>()).fold(1e-300, f64::max);
        for i in 0..m {
            let g = qp.f[i] + (0..m).map(|j| qp.h[(i, j)] * u[j]).sum::<f64>();
            let tol = 1e-9 * scale;
            prop_assert!(u[i] >= qp.lower[i] - 1e-12 && u[i] <= qp.upper[i] + 1e-12);
            if u[i] >= qp.upper[i] - 1e-12 {
                prop_assert!(g <= tol, "upper bound {i}: gradient {g}");
            } else if u[i] <= qp.lower[i] + 1e-12 {
                prop_assert!(g >= -tol, "lower bound {i}: gradient {g}");
            } else {
                prop_assert!(g.abs() <= tol, "free {i}: gradient {g}");
            }
        }
    }
}

/// [`Condenser::prepare_hessian`] keeps `K`; the Hessian and `K` are the
/// same, bit for bit, with and without it (without, each call recomputes
/// `K`'s blocks). The terminal weight's off-diagonal block is not
/// symmetric, so that `K_jk` and `K_kj` differ.
#[test]
fn the_kept_k_is_the_recomputed_one() {
    let z = 7;
    let mut p = DMatrix::from_fn(4, 4, |i, j| if i == j { 20.0 + i as f64 } else { 0.0 });
    for (i, j, v) in [(0, 3, 0.5), (1, 2, 0.1), (0, 2, 0.3), (1, 3, -0.2), (0, 1, 0.05)] {
        p[(i, j)] = v;
        p[(j, i)] = v;
    }
    let weights = Weights {
        q1: Vector2::new(10.0, 30.0),
        q2: Vector2::new(0.1, 0.4),
        r: Vector2::new(1e-6, 3e-6),
        rate: Vector2::new(1e-3, 2e-3),
        terminal: Some(p),
    };
    let (q, qd) = (Vector2::new(0.3, 1.1), Vector2::new(0.2, -0.1));
    let step = TaylorStep::at(&arm(), &q, &qd, T).unwrap();
    let lazy = Condenser::new(z, T, weights.clone());
    let mut kept = Condenser::new(z, T, weights);
    kept.prepare_hessian();
    let (mut a, mut b) = (BoxQp::zeros(2 * z), BoxQp::zeros(2 * z));
    lazy.hessian(&step, &mut a);
    kept.hessian(&step, &mut b);
    let (ka, kb) = (lazy.k_matrix(), kept.k_matrix());
    for i in 0..2 * z {
        for j in 0..2 * z {
            assert_eq!(a.h[(i, j)].to_bits(), b.h[(i, j)].to_bits(), "H ({i}, {j})");
            assert_eq!(ka[(i, j)].to_bits(), kb[(i, j)].to_bits(), "K ({i}, {j})");
        }
    }
    // Some block K_jk differs from K_kj (as N x N matrices, entry (0, 1)).
    let asymmetry = (0..z).flat_map(|j| (0..z).map(move |k| (j, k)));
    let asymmetry = asymmetry.map(|(j, k)| (ka[(2 * j, 2 * k + 1)] - ka[(2 * k, 2 * j + 1)]).abs()).fold(0.0, f64::max);
    assert!(asymmetry > 1e-9, "{asymmetry}");
}
