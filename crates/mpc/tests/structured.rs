//! The structured inverse of the condensed Hessian (issue 23) against the
//! dense Hessian the condenser builds: `H (H⁻¹ x) = x` and the written
//! (equilibrated) inverse times `H` is the identity, for random masses,
//! weights, horizons and terminal weights; `None` where the structure does
//! not apply.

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

/// The largest `|H y - x|` relative to `|x|`, with `y` the structured `H⁻¹ x`,
/// and the dense solve's own residual for comparison.
fn residuals<const N: usize>(mass: &Matrix<N>, z: usize, weights: Weights<N>, x: &[f64]) -> Option<(f64, f64)> {
    let period = 0.002;
    let mut structured = StructuredInverse::<N>::new(z, period, &weights)?;
    let step = TaylorStep { period, mass_inverse: mass.try_inverse().unwrap(), drift: Vector::<N>::zeros() };
    let condenser = Condenser::new(z, period, weights);
    let mut qp = BoxQp::zeros(N * z);
    let (q, qd) = (Vector::<N>::zeros(), Vector::<N>::zeros());
    condenser.build(&step, &q, &qd, |_| (q, qd), &Vector::<N>::zeros(), &mut qp);
    let h = DMatrix::from_fn(N * z, N * z, |r, c| qp.h[(r, c)]);
    assert!(structured.factor(&step.mass_inverse));
    let mut y = vec![0.0; N * z];
    structured.solve(x, &mut y);
    let xv = nalgebra::DVector::from_column_slice(x);
    let residual = (&h * nalgebra::DVector::from_column_slice(&y) - &xv).amax() / xv.amax();
    // The written inverse, equilibrated by a scale, against the same H.
    let scale: Vec<f64> = (0..N * z).map(|i| 1.0 + 0.1 * (i % 3) as f64).collect();
    let mut written = vec![0.0; N * z * N * z];
    structured.write_inverse(&scale, &mut written);
    let s = DMatrix::from_column_slice(N * z, N * z, &written);
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&scale));
    let identity = &s * (&d * &h * &d);
    let inverse_residual = (identity - DMatrix::identity(N * z, N * z)).amax();
    let dense_inverse_residual =
        (h.clone().cholesky().unwrap().inverse() * &h - DMatrix::identity(N * z, N * z)).amax();
    assert!(
        inverse_residual <= (1e3 * dense_inverse_residual).max(1e-8),
        "written inverse: {inverse_residual:e}, dense {dense_inverse_residual:e}"
    );
    assert!(
        (0..N * z).all(|i| (0..N * z).all(|j| written[i * N * z + j].to_bits() == written[j * N * z + i].to_bits()))
    );
    let dense = h.clone().cholesky().unwrap().solve(&xv);
    let dense_residual = (&h * &dense - &xv).amax() / xv.amax();
    Some((residual, dense_residual))
}

fn weights<const N: usize>(q1: f64, q2: f64, r: f64, s: f64, terminal: Option<DMatrix<f64>>) -> Weights<N> {
    let mut w = Weights::new(Vector::<N>::repeat(q1), Vector::<N>::repeat(q2), Vector::<N>::repeat(r));
    w.rate = Vector::<N>::repeat(s);
    w.terminal = terminal;
    w
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// `H (H⁻¹ x) = x` to the dense solve's accuracy (within 1e3 times its
    /// residual, and 1e-8 relative), for the 2-DoF and a 6-joint mass,
    /// with and without torque-rate and terminal weights.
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
