//! Solve times of the shared condensed-QP instances (criterion). Not run
//! in CI.
//!
//! * `qp/<file>/<backend>`: one cold-start solve of a shared instance,
//!   cycling through the 1000 instances (equilibration, factorisation and
//!   solve); `dual-active-set-inverse-once`: the same H for all instances
//!   equilibrated and inverted once, per instance only the solve. The UR5
//!   files (`qp/ur5-*`) have one H per instance: each solve equilibrates
//!   and factorises its own.

use std::hint::black_box;

use cesmpc_qp::kernels::SpdInverse;
use cesmpc_qp::{ActiveSet, BoxQp, BoxQpSolver, ClarabelQp, DualActiveSet, ScaledSolve};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{load_instances, load_per_instance};

/// One cold-start solve per iteration with each backend (equilibration,
/// factorisation and solve), cycling through `problems`.
fn bench_cold_starts(group: &mut BenchmarkGroup<'_, WallTime>, problems: &[BoxQp]) {
    let m = problems[0].dim();
    let mut solvers: [(&str, Box<dyn BoxQpSolver>); 3] = [
        ("active-set", Box::new(ActiveSet::new(m, 10 * m))),
        ("dual-active-set", Box::new(DualActiveSet::new(m, 10 * m))),
        ("clarabel", Box::new(ClarabelQp::new(200))),
    ];
    for (name, solver) in solvers.iter_mut() {
        let (mut scaled, mut x) = (ScaledSolve::new(m), vec![0.0; m]);
        let mut work = problems[0].clone();
        let mut k = 0;
        group.bench_function(*name, |b| {
            b.iter(|| {
                work.clone_from(&problems[k]);
                x.fill(0.0);
                let info = scaled.solve(&mut work, solver.as_mut(), &mut x);
                k = (k + 1) % problems.len();
                black_box(info)
            })
        });
    }
}

fn bench_instances(c: &mut Criterion) {
    for file in ["z10-r1e-8", "z10-r1e-6"] {
        let (base, instances) = load_instances(&format!("{file}.json"));
        let m = base.dim();
        let problems: Vec<BoxQp> = instances
            .iter()
            .map(|inst| {
                let mut qp = base.clone();
                for i in 0..m {
                    qp.f[i] = inst.f[i];
                }
                qp
            })
            .collect();
        let mut group = c.benchmark_group(format!("qp/{file}"));
        bench_cold_starts(&mut group, &problems);
        // The same H for all instances: the dual active set with H⁻¹ of the
        // equilibrated H computed once, per instance only f changes.
        let mut scaled_base = base.clone();
        let mut scale = vec![0.0; m];
        scaled_base.equilibrate(&mut scale);
        let mut inverse = vec![0.0; m * m];
        assert!(SpdInverse::new(m).invert(&scaled_base.h, &mut inverse));
        let mut dual = DualActiveSet::new(m, 10 * m);
        let (mut z, mut x) = (vec![0.0; m], vec![0.0; m]);
        let mut k = 0;
        group.bench_function("dual-active-set-inverse-once", |b| {
            b.iter(|| {
                for (i, d) in scale.iter().enumerate() {
                    scaled_base.f[i] = problems[k].f[i] * d;
                }
                z.fill(0.0);
                let info = dual.solve_with_inverse(&scaled_base, |s| s.copy_from_slice(&inverse), &mut z);
                for (i, (xi, d)) in x.iter_mut().zip(&scale).enumerate() {
                    *xi = (z[i] * d).clamp(base.lower[i], base.upper[i]);
                }
                k = (k + 1) % problems.len();
                black_box((info, x[0]))
            })
        });
        group.finish();
    }
}

/// The UR5 sets (`tests/data/ur5-*.json`, 20 of the shared 100 instances,
/// each with its own H): one cold-start solve per iteration, cycling
/// through the instances, including equilibration and factorisation of that
/// instance's H, as a control step pays.
fn bench_per_instance(c: &mut Criterion) {
    for file in ["ur5-z10-r1e-8", "ur5-z10-r1e-9"] {
        let problems: Vec<BoxQp> = load_per_instance(&format!("{file}.json")).into_iter().map(|(qp, _)| qp).collect();
        let mut group = c.benchmark_group(format!("qp/{file}"));
        bench_cold_starts(&mut group, &problems);
        group.finish();
    }
}

criterion_group!(benches, bench_instances, bench_per_instance);
criterion_main!(benches);
