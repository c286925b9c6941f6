//! The serial-chain model of the UR5 and the Panda (fingers locked) from
//! their URDF files: M (compare Pinocchio's CRBA), C q' + G (its nonlinear
//! effects), RNEA, the Coriolis matrix, forward dynamics (its ABA) and the
//! tip kinematics. Compare with `../shared/tools/anchors/run.sh` run in the
//! same minutes.

use std::hint::black_box;
use std::path::PathBuf;

use cesmpc_model::{Dynamics, Kinematics, SerialChain, Vector};
use criterion::{Criterion, criterion_group, criterion_main};

fn model<const N: usize>(file: &str, base: &str, tip: &str) -> SerialChain<N> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(file);
    SerialChain::new(&cesmpc_urdf::read_chain(&path, base, tip).unwrap().description).unwrap()
}

fn group<const N: usize>(c: &mut Criterion, name: &str, m: &SerialChain<N>) {
    let q = Vector::<N>::from_fn(|i, _| 0.1 * (i + 1) as f64);
    let qd = Vector::<N>::repeat(0.2);
    let qdd = Vector::<N>::repeat(0.3);
    let mut g = c.benchmark_group(format!("chain/{name}"));
    g.bench_function("mass_matrix", |b| b.iter(|| m.mass_matrix(black_box(&q))));
    g.bench_function("bias_torque", |b| b.iter(|| m.bias_torque(black_box(&q), black_box(&qd))));
    g.bench_function("rnea", |b| b.iter(|| m.rnea(black_box(&q), black_box(&qd), black_box(&qdd))));
    g.bench_function("coriolis_matrix", |b| b.iter(|| m.coriolis_matrix(black_box(&q), black_box(&qd))));
    let tau = m.rnea(&q, &qd, &qdd);
    g.bench_function("forward_dynamics", |b| {
        b.iter(|| m.forward_dynamics(black_box(&q), black_box(&qd), black_box(&tau)))
    });
    g.bench_function("position_jacobian", |b| b.iter(|| (m.position(black_box(&q)), m.jacobian(black_box(&q)))));
    g.finish();
}

fn benches(c: &mut Criterion) {
    group(c, "ur5", &model::<6>("ur5_robot.urdf", "world", "tool0"));
    group(c, "panda", &model::<7>("panda.urdf", "panda_link0", "panda_hand_tcp"));
}

criterion_group!(chain, benches);
criterion_main!(chain);
