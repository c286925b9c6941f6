//! The structured inverse of the condensed Hessian against the
//! dense Hessian the condenser builds: `H (H⁻¹ x) = x`, `H (H⁻¹ e_i) = e_i`,
//! the scaled terminal weight, `diag(H)` and the terminal map, for random
//! masses, weights, horizons and terminal weights; `None` where the
//! structure does not apply.

use cesmpc_model::{Matrix, TaylorStep, Vector};
use cesmpc_mpc::qp::BoxQp;
use cesmpc_mpc::{Condenser, StructuredInverse, Weights};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;

/// A random SPD matrix from a square root and a shift.
fn spd<const N: usize>(root: &[f64], shift: f64) -> SMatrix<f64, N, N> {
    let a = SMatrix::<f64, N, N>::from_fn(|i, j| root[(i * N + j) % root.len()]);
    a * a.transpose() + SMatrix::<f64, N, N>::identity() * shift
}

/// The dense Hessian of the condensed QP for `weights` at `mass`.
fn dense_hessian<const N: usize>(step: &TaylorStep<N>, z: usize, weights: Weights<N>) -> DMatrix<f64> {
    let condenser = Condenser::new(z, step.period, weights);
    let mut qp = BoxQp::zeros(N * z);
    condenser.hessian(step, &mut qp);
    DMatrix::from_fn(N * z, N * z, |r, c| qp.h[(r, c)])
}

/// `|H y - x| / |x|` (max norms).
fn residual(h: &DMatrix<f64>, y: &[f64], x: &[f64]) -> f64 {
    let xv = nalgebra::DVector::from_column_slice(x);
    (h * nalgebra::DVector::from_column_slice(y) - &xv).amax() / xv.amax()
}

/// The largest `|H y - x|` relative to `|x|` over the structured `y = H⁻¹
/// x`, its columns `H⁻¹ e_i` and (with a terminal weight) `H⁻¹` of the
/// terminal weight scaled by 2.5, each against the dense `H` of the
/// condenser; and the dense solve's own residual for comparison. Also
/// checks `diag(H)`, the terminal radius and the terminal gradient against
/// the dense forms.
fn residuals<const N: usize>(mass: &Matrix<N>, z: usize, weights: Weights<N>, x: &[f64]) -> Option<(f64, f64)> {
    let period = 0.002;
    let mut structured = StructuredInverse::<N>::new(z, period, &weights)?;
    let step = TaylorStep { period, mass_inverse: mass.try_inverse().unwrap(), drift: Vector::<N>::zeros() };
    let h = dense_hessian(&step, z, weights.clone());
    let m = N * z;
    // Factored at another mass first: the eigen-decomposition starts from
    // that step's eigenvectors, and the columns asked for there (whose
    // per-step products are kept) must not leak into this step's.
    let other = Matrix::<N>::from_fn(|i, j| if i == j { 2.0 + i as f64 } else { 0.3 / (1.0 + (i + j) as f64) });
    assert!(structured.factor(&other.try_inverse().unwrap()));
    let mut y = vec![0.0; m];
    for i in 0..m {
        structured.column(i, &mut y);
    }
    assert!(structured.factor(&step.mass_inverse));
    structured.solve(x, &mut y);
    let mut worst = residual(&h, &y, x);
    for i in 0..m {
        let e: Vec<f64> = (0..m).map(|j| if i == j { 1.0 } else { 0.0 }).collect();
        structured.column(i, &mut y);
        worst = worst.max(residual(&h, &y, &e));
    }
    let mut diagonal = vec![0.0; m];
    structured.diagonal(&mut diagonal);
    for (i, d) in diagonal.iter().enumerate() {
        assert!((d - h[(i, i)]).abs() <= 1e-12 * h[(i, i)], "diag {i}: {d} against {}", h[(i, i)]);
    }
    if let Some(p) = weights.terminal.clone() {
        // The terminal map against the condenser's dense G and r.
        let condenser = Condenser::new(z, period, weights.clone());
        let (q, qd) = (Vector::<N>::from_fn(|i, _| 0.1 * i as f64), Vector::<N>::repeat(0.3));
        let target = (Vector::<N>::repeat(0.05), Vector::<N>::zeros());
        let (mut g, mut r) = (DMatrix::zeros(2 * N, m), nalgebra::DVector::zeros(2 * N));
        condenser.terminal_map(&step, &q, &qd, &target, &mut g, &mut r);
        let u = nalgebra::DVector::from_column_slice(x);
        let delta = &g * &u + &r;
        let radius = (delta.transpose() * &p * &delta)[(0, 0)].sqrt();
        let structured_radius = structured.terminal_radius(x, r.as_slice()).unwrap();
        assert!((radius - structured_radius).abs() <= 1e-12 * radius.max(1e-300), "{radius} {structured_radius}");
        let gradient = g.transpose() * &p * &r;
        let mut structured_gradient = vec![0.0; m];
        structured.terminal_gradient(r.as_slice(), &mut structured_gradient);
        let gap = (gradient - nalgebra::DVector::from_column_slice(&structured_gradient)).amax();
        assert!(gap <= 1e-12 * (1.0 + structured_gradient.iter().fold(0.0f64, |a, v| a.max(v.abs()))), "{gap}");
        // H with the terminal weight scaled: the terminal penalty's Hessian.
        let mut scaled = weights.clone();
        scaled.terminal = Some(p * 2.5);
        let h_scaled = dense_hessian(&step, z, scaled);
        assert!(structured.scale_terminal(2.5));
        structured.solve(x, &mut y);
        worst = worst.max(residual(&h_scaled, &y, x));
    }
    let xv = nalgebra::DVector::from_column_slice(x);
    let dense = h.clone().cholesky().unwrap().solve(&xv);
    let dense_residual = (&h * &dense - &xv).amax() / xv.amax();
    Some((worst, dense_residual))
}

fn weights<const N: usize>(q1: f64, q2: f64, r: f64, s: f64, terminal: Option<DMatrix<f64>>) -> Weights<N> {
    let mut w = Weights::new(Vector::<N>::repeat(q1), Vector::<N>::repeat(q2), Vector::<N>::repeat(r));
    w.rate = Vector::<N>::repeat(s);
    w.terminal = terminal;
    w
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// `H (H⁻¹ x) = x` and `H (H⁻¹ e_i) = e_i` to the dense solve's
    /// accuracy (within 1e3 times its residual, and 1e-8 relative), for the
    /// 2-DoF and a 6-joint mass, with and without torque-rate and terminal
    /// weights.
    #[test]
    fn the_structured_inverse_inverts_the_condensed_hessian(
        root in prop::collection::vec(-1.0..1.0f64, 49),
        shift in 0.01..2.0f64,
        z in 1usize..14,
        (q1, q2) in (0.0..100.0f64, 0.0..1.0f64),
        r in prop_oneof![Just(0.0), 1e-8..1e-2f64],
        s in prop_oneof![Just(0.0), 1e-6..1e-1f64],
        terminal in any::<bool>(),
        mut x in prop::collection::vec(-1.0..1.0f64, 6 * 14),
    ) {
        x[0] = 1.0; // |x| = 1
        prop_assume!(r > 0.0 || s > 0.0);
        for n in [2usize, 6] {
            let p_root: Vec<f64> = root.iter().rev().copied().collect();
            let result = if n == 2 {
                let p = terminal.then(|| DMatrix::from_column_slice(4, 4, spd::<4>(&p_root, 0.5).as_slice()) * 1e3);
                residuals::<2>(&spd::<2>(&root, shift), z, weights(q1, q2, r, s, p), &x[..2 * z])
            } else {
                let p = terminal.then(|| DMatrix::from_column_slice(12, 12, spd::<12>(&p_root, 0.5).as_slice()) * 1e3);
                residuals::<6>(&spd::<6>(&root, shift), z, weights(q1, q2, r, s, p), &x[..6 * z])
            };
            let (residual, dense) = result.expect("the structure applies");
            prop_assert!(residual <= (1e3 * dense).max(1e-8), "n {}: residual {:e}, dense {:e}", n, residual, dense);
        }
    }
}

#[test]
fn the_structure_is_refused_where_it_does_not_apply() {
    let uneven =
        Weights::new(SVector::<f64, 2>::new(10.0, 20.0), SVector::<f64, 2>::zeros(), SVector::<f64, 2>::repeat(1e-8));
    assert!(StructuredInverse::<2>::new(10, 0.002, &uneven).is_none(), "weights that differ by joint");
    assert!(StructuredInverse::<2>::new(10, 0.002, &weights::<2>(10.0, 0.0, 0.0, 0.0, None)).is_none(), "R = S = 0");
    let indefinite = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, -1.0, 1.0, 1.0]));
    assert!(StructuredInverse::<2>::new(10, 0.002, &weights::<2>(10.0, 0.0, 1e-8, 0.0, Some(indefinite))).is_none());
    let mut ok = StructuredInverse::<2>::new(10, 0.002, &weights::<2>(10.0, 0.0, 1e-8, 0.0, None)).unwrap();
    assert!(!ok.factor(&SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0)), "an indefinite M⁻¹");
}

/// The condensed QP of `weights` at `mass` (dense, from the condenser), with
/// the bounds `|U| <= limit` and the linear term `-H x_target`: its
/// unconstrained minimiser is `x_target`, so bounds bind where it leaves the box.
fn dense_qp<const N: usize>(mass: &Matrix<N>, z: usize, weights: &Weights<N>, limit: f64, target: &[f64]) -> BoxQp {
    let step = TaylorStep { period: 0.002, mass_inverse: mass.try_inverse().unwrap(), drift: Vector::<N>::zeros() };
    let h = dense_hessian(&step, z, weights.clone());
    let mut qp = BoxQp::zeros(N * z);
    for i in 0..N * z {
        for j in 0..N * z {
            qp.h[(i, j)] = h[(i, j)];
        }
        qp.f[i] = -(0..N * z).map(|j| h[(i, j)] * target[j]).sum::<f64>();
        (qp.lower[i], qp.upper[i]) = (-limit, limit);
    }
    qp
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The structured QP (the dual active set on the operator, cold and
    /// warm started) solves random instances of this structure: the KKT
    /// conditions of the dense QP hold and the objective is the primal
    /// active set's (on the equilibrated dense QP) within 1e-9 relative;
    /// with a terminal weight, the soft terminal constraint's problem gives
    /// the dense multiplier search's objective `1/2 xᵀHx + fᵀx + ρ ξ` within
    /// 1e-8 relative.
    #[test]
    fn the_structured_qp_solves_random_condensed_qps(
        root in prop::collection::vec(-1.0..1.0f64, 36),
        shift in 0.05..2.0f64,
        z in 1usize..12,
        q1 in 1.0..100.0f64,
        r in 1e-6..1e-2f64,
        s in prop_oneof![Just(0.0), 1e-6..1e-2f64],
        terminal in any::<bool>(),
        target in prop::collection::vec(-3.0..3.0f64, 6 * 12),
        offset in prop::collection::vec(-0.2..0.2f64, 12),
    ) {
        use cesmpc_mpc::StructuredQp;
        use cesmpc_mpc::qp::{ActiveSet, ScaledSolve, SolveStatus, TerminalConstrainedQp};
        let mass = spd::<6>(&root, shift);
        let p = DMatrix::from_column_slice(12, 12, spd::<12>(&root, 0.5).as_slice()) * 1e3;
        let weights = weights::<6>(q1, 0.0, r, s, terminal.then(|| p.clone()));
        let (m, limit) = (6 * z, 1.0);
        let qp = dense_qp(&mass, z, &weights, limit, &target[..6 * z]);
        let mut solver = StructuredQp::<6>::new(z, 0.002, &weights, 40 * m).unwrap();
        for (f, dense) in solver.linear_term().iter_mut().zip(0..m) {
            *f = qp.f[dense];
        }
        prop_assert!(solver.prepare(&Vector::<6>::repeat(limit), &mass.try_inverse().unwrap()));
        let scale = 1.0 + (0..m).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        let mut reference = vec![0.0; m];
        let mut dense = qp.clone();
        ScaledSolve::new(m).solve(&mut dense, &mut ActiveSet::new(m, 40 * m), &mut reference);
        for warm in [vec![0.0; m], target[..m].to_vec()] {
            let mut u = warm;
            let info = solver.solve(&mut u);
            prop_assert_eq!(info.status, SolveStatus::Optimal);
            let kkt = qp.kkt_residual(&u, 1e-9);
            prop_assert!(kkt <= 1e-9 * scale, "KKT {:e}", kkt);
            let (j, j_ref) = (qp.objective(&u), qp.objective(&reference));
            prop_assert!((j - j_ref).abs() <= 1e-9 * j_ref.abs().max(1.0), "objective {} against {}", j, j_ref);
        }
        if terminal {
            // |Lᵀ(G U + r)| <= 1 + ξ against the dense multiplier search.
            let l = p.clone().cholesky().unwrap().l();
            let step = TaylorStep { period: 0.002, mass_inverse: mass.try_inverse().unwrap(), drift: Vector::<6>::zeros() };
            let condenser = Condenser::new(z, 0.002, weights.clone());
            let (mut g, mut unused) = (DMatrix::zeros(12, m), nalgebra::DVector::zeros(12));
            condenser.terminal_map(&step, &Vector::<6>::zeros(), &Vector::<6>::zeros(), &(Vector::<6>::zeros(), Vector::<6>::zeros()), &mut g, &mut unused);
            let r_z = nalgebra::DVector::from_column_slice(&offset);
            let rows = l.transpose() * &g;
            let c = l.transpose() * &r_z;
            let penalty = 1e4;
            let mut u = vec![0.0; m];
            let (info, xi) = solver.solve_terminal(r_z.as_slice(), penalty, &mut u);
            prop_assert_eq!(info.status, SolveStatus::Optimal);
            let f_max = (0..m).map(|i| qp.f[i].abs() / qp.h[(i, i)].sqrt()).fold(0.0, f64::max);
            let rho = penalty * (1.0 + f_max);
            let mut x = vec![0.0; m];
            let rows_faer = faer::Mat::from_fn(12, m, |i, j| rows[(i, j)]);
            let (dense_info, dense_xi) = TerminalConstrainedQp::new(m, 40 * m).solve(&qp, rows_faer.as_ref(), c.as_slice(), rho, &mut x);
            prop_assert_eq!(dense_info.status, SolveStatus::Optimal);
            let (j, j_ref) = (qp.objective(&u) + rho * xi, qp.objective(&x) + rho * dense_xi);
            prop_assert!((j - j_ref).abs() <= 1e-8 * j_ref.abs().max(1.0), "terminal objective {} against {}", j, j_ref);
        }
    }
}
