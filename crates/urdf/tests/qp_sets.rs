//! The structured dual active set of `cesmpc-mpc` on the shared
//! UR5 QP sets (20 of the 100 instances of each, copied into
//! `crates/qp/tests/data`): each instance's Hessian is the structure's at
//! its own state (the UR5's `M(q)` from the URDF, weights `q1` 10 and `r`
//! 1e-8 or 1e-9, Z = 10, T = 2 ms; the set's `H` and `f` are that QP's
//! times the instance's `scale`), and the structured solve from `q` and `f`
//! alone reaches the reference objective within 1e-8 relative and its first
//! move within 1e-4 N m, within the bounds.

use cesmpc_model::{TaylorStep, Vector};
use cesmpc_mpc::qp::{BoxQp, SolveStatus};
use cesmpc_mpc::{Condenser, StructuredQp, Weights};

use crate::ur5_sets::{Ur5Instance, load, ur5};

fn check(name: &str, r: f64) {
    let (lb, ub, instances) = load(name);
    let model = ur5();
    let limit = Vector::<6>::from_column_slice(&ub[..6]);
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    assert!((0..60).all(|i| same(lb[i], -ub[i]) && same(ub[i], limit[i % 6])), "symmetric limits per joint");
    let weights = Weights::new(Vector::<6>::repeat(10.0), Vector::<6>::zeros(), Vector::<6>::repeat(r));
    let condenser = Condenser::new(10, 0.002, weights.clone());
    let mut solver = StructuredQp::<6>::new(10, 0.002, &weights, 600).unwrap();
    let (mut gap, mut first_move, mut structure) = (0.0f64, 0.0f64, 0.0f64);
    for instance in &instances {
        let Ur5Instance { q, qd, scale, h, f, x: x_ref } = instance;
        let scale = *scale;
        let q = Vector::<6>::from_column_slice(q);
        let qd = Vector::<6>::from_column_slice(qd);
        let step = TaylorStep::at(&model, &q, &qd, 0.002).unwrap();
        // The instance's H over its scale is the condenser's at this M(q)
        // (the set's H and f are the QP's times `scale`).
        let mut dense = BoxQp::zeros(60);
        condenser.hessian(&step, &mut dense);
        for (i, row) in h.iter().enumerate() {
            for (j, h) in row.iter().enumerate() {
                let exact = dense.h[(i, j)];
                structure = structure.max((h / scale - exact).abs() / dense.h[(i, i)].abs());
            }
        }
        // The given QP (scaled) for the objective.
        let mut given = BoxQp::zeros(60);
        for (i, row) in h.iter().enumerate() {
            for (j, hij) in row.iter().enumerate() {
                given.h[(i, j)] = *hij;
            }
            (given.f[i], given.lower[i], given.upper[i]) = (f[i], lb[i], ub[i]);
        }
        for (f, given) in solver.linear_term().iter_mut().zip(f) {
            *f = given / scale;
        }
        assert!(solver.prepare(&limit, &step.mass_inverse));
        let mut x = vec![0.0; 60];
        let info = solver.solve(&mut x);
        assert_eq!(info.status, SolveStatus::Optimal, "{name}");
        let reference = given.objective(x_ref);
        gap = gap.max(((given.objective(&x) - reference) / reference.abs()).abs());
        first_move = first_move.max((0..6).map(|i| (x[i] - x_ref[i]).abs()).fold(0.0, f64::max));
        assert!((0..60).all(|i| x[i] >= lb[i] && x[i] <= ub[i]), "{name}: out of bounds");
    }
    eprintln!("{name}: structure {structure:e}, objective gap {gap:e}, first move {first_move:e} N m");
    assert!(structure <= 1e-9, "{name}: the instance's H is not the structure's: {structure:e}");
    assert!(gap <= 1e-8 && first_move <= 1e-4, "{name}: objective gap {gap:e}, first move {first_move:e}");
}

#[test]
fn structured_solver_on_the_ur5_sets_r1e_8() {
    check("ur5-z10-r1e-8.json", 1e-8);
}

#[test]
fn structured_solver_on_the_ur5_sets_r1e_9() {
    check("ur5-z10-r1e-9.json", 1e-9);
}
