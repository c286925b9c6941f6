//! The shared UR5 QP sets solved on the Hessian's structure,
//! criterion. Not run in CI.
//!
//! * `qp-structured/<set>`: per instance, cycling through the 20 instances
//!   of `crates/qp/tests/data/ur5-*.json`, everything a step needs from the
//!   state: the UR5's `M(q)` and its inverse, `f` (the set's, over its
//!   scale), `H⁻¹`'s structure for that `M⁻¹`, and the cold-start dual
//!   active set on the operator. The same instances' dense solves are
//!   `cargo bench -p cesmpc-qp --bench solve -- qp/ur5`.

use std::hint::black_box;

use cesmpc_blas as _;
use cesmpc_model::{Dynamics, Vector};
use cesmpc_mpc::{StructuredQp, Weights};
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/ur5_sets.rs"]
#[allow(dead_code, reason = "the benchmark reads the states and the linear terms only")]
mod ur5_sets;
use ur5_sets::{load, ur5};

fn bench_sets(c: &mut Criterion) {
    let model = ur5();
    for (name, r) in [("ur5-z10-r1e-8", 1e-8), ("ur5-z10-r1e-9", 1e-9)] {
        let (_, ub, instances) = load(&format!("{name}.json"));
        let limit = Vector::<6>::from_column_slice(&ub[..6]);
        let weights = Weights::new(Vector::<6>::repeat(10.0), Vector::<6>::zeros(), Vector::<6>::repeat(r));
        let mut solver = StructuredQp::<6>::new(10, 0.002, &weights, 600).unwrap();
        let states: Vec<Vector<6>> = instances.iter().map(|i| Vector::<6>::from_column_slice(&i.q)).collect();
        let mut x = vec![0.0; 60];
        let mut k = 0;
        c.bench_function(&format!("qp-structured/{name}"), |b| {
            b.iter(|| {
                let instance = &instances[k];
                let mass = model.mass_matrix(black_box(&states[k]));
                let mass_inverse = mass.cholesky().map(|c| c.inverse()).unwrap();
                for (f, given) in solver.linear_term().iter_mut().zip(&instance.f) {
                    *f = given / instance.scale;
                }
                solver.prepare(&limit, &mass_inverse);
                x.fill(0.0);
                let info = solver.solve(&mut x);
                k = (k + 1) % instances.len();
                black_box(info)
            })
        });
    }
}

criterion_group!(sets, bench_sets);
criterion_main!(sets);
