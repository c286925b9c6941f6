//! The structured inverse of the condensed Hessian against a
//! dense Cholesky factorisation of the same `H` (nalgebra), per control
//! step: `factor` (the step's `M⁻¹`) and one solve. Not run in CI.
//!
//! * `structured/<N>x<Z>`, `dense/<N>x<Z>`: `N` joints, horizon `Z`, scalar
//!   weights (`q1` 10, `r` 1e-8), with a terminal weight (the terminal mode).
//! * `condense/<N>x<Z>`: building the dense `H` and `f` of the condensed QP
//!   (what every step of the dense backends does before any solver runs);
//!   `linear/<N>x<Z>`: `f` alone (what the structured path builds).
//! * `gauss-jordan/<N>x<Z>`: the explicit `H⁻¹` the dense dual active set
//!   computes (`SpdInverse`), without the terminal weight (the single mode).

use std::hint::black_box;

use cesmpc_model::{TaylorStep, Vector};
use cesmpc_mpc::qp::BoxQp;
use cesmpc_mpc::qp::kernels::SpdInverse;
use cesmpc_mpc::{Condenser, StructuredInverse, Weights};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector, SMatrix};

/// One benchmarked problem: a mass matrix, the Taylor step, the structured
/// inverse, the condenser and its QP (built once), for `N` joints and
/// horizon `z`, scalar weights (`q1` 10, `r` 1e-8), with or without a
/// terminal weight.
struct Case<const N: usize> {
    step: TaylorStep<N>,
    structured: StructuredInverse<N>,
    condenser: Condenser<N>,
    qp: BoxQp,
}

impl<const N: usize> Case<N> {
    fn new(z: usize, terminal: bool) -> Self {
        let period = 0.002;
        let a =
            SMatrix::<f64, N, N>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 });
        let mass = a * a.transpose();
        let mut weights = Weights::new(Vector::<N>::repeat(10.0), Vector::<N>::zeros(), Vector::<N>::repeat(1e-8));
        weights.terminal = terminal.then(|| DMatrix::from_fn(2 * N, 2 * N, |i, j| if i == j { 1e3 } else { 1.0 }));
        let step = TaylorStep { period, mass_inverse: mass.try_inverse().unwrap(), drift: Vector::<N>::zeros() };
        let structured = StructuredInverse::<N>::new(z, period, &weights).unwrap();
        let mut condenser = Condenser::new(z, period, weights);
        // As the controller's dense path: K kept.
        condenser.prepare_hessian();
        let mut case = Self { step, structured, condenser, qp: BoxQp::zeros(N * z) };
        case.condense();
        case
    }

    /// Builds the QP's `H` and `f` at rest.
    fn condense(&mut self) {
        let zero = Vector::<N>::zeros();
        self.condenser.build(&self.step, &zero, &zero, |_| (zero, zero), &zero, &mut self.qp);
    }
}

fn case<const N: usize>(c: &mut Criterion, z: usize) {
    let Case { step, mut structured, qp, .. } = Case::<N>::new(z, true);
    let h = DMatrix::from_fn(N * z, N * z, |r, c| qp.h[(r, c)]);
    let x: Vec<f64> = (0..N * z).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut y = vec![0.0; N * z];
    c.bench_function(&format!("structured/{N}x{z}"), |b| {
        b.iter(|| {
            structured.factor(black_box(&step.mass_inverse));
            structured.solve(black_box(&x), &mut y);
        })
    });
    let xv = DVector::from_column_slice(&x);
    c.bench_function(&format!("dense/{N}x{z}"), |b| {
        b.iter(|| black_box(h.clone()).cholesky().map(|l| l.solve(black_box(&xv))))
    });
}

fn inverse<const N: usize>(c: &mut Criterion, z: usize) {
    let mut case = Case::<N>::new(z, false);
    let m = N * z;
    let mut out = vec![0.0; m * m];
    c.bench_function(&format!("condense/{N}x{z}"), |b| b.iter(|| black_box(&mut case).condense()));
    let zero = Vector::<N>::zeros();
    let mut f = vec![0.0; m];
    c.bench_function(&format!("linear/{N}x{z}"), |b| {
        b.iter(|| case.condenser.linear(black_box(&case.step), &zero, &zero, |_| (zero, zero), &zero, &mut f))
    });
    let mut gauss_jordan = SpdInverse::new(m);
    c.bench_function(&format!("gauss-jordan/{N}x{z}"), |b| {
        b.iter(|| gauss_jordan.invert(black_box(&case.qp.h), &mut out))
    });
}

fn benches(c: &mut Criterion) {
    inverse::<2>(c, 10);
    inverse::<6>(c, 10);
    inverse::<7>(c, 40);
    case::<2>(c, 10);
    case::<6>(c, 10);
    case::<7>(c, 10);
    case::<7>(c, 40);
}

criterion_group!(structured, benches);
criterion_main!(structured);
