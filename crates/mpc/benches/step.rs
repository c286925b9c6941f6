//! Controller step and QP solve times (criterion). Not run in CI.
//!
//! * `step/<backend>`: one CES-MPC control step (QP build + solve, Z = 10,
//!   n = 2) on the states of a closed-loop run of the default scenario
//!   (paper's arm and circle, R = 1e-8), visited in order so that warm
//!   starts are as in closed loop.
//! * `qp/<file>/<backend>`: one cold-start solve of a shared instance,
//!   cycling through the 1000 instances.

use std::hint::black_box;

use cesmpc_model::{Elbow, Plant, PlantSettings, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{
    ActiveSet, Backend, BoxQp, BoxQpSolver, ClarabelQp, MpcSettings, PredictiveController, ScaledSolve, Weights,
};
use cesmpc_sim::{Controller, JointState, PlanarPath, Reference, Timing, Trajectory, simulate};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use serde::Deserialize;

const T: f64 = 0.002;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn reference() -> Reference<2, 2> {
    let arm = arm();
    let trajectory = Trajectory {
        path: PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 },
        timing: Timing::Cruise { ramp: 0.5, rate: 0.2 },
    };
    Reference::from_inverse_kinematics(
        &trajectory,
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        T,
        2761,
    )
    .unwrap()
}

fn controller(backend: Backend) -> PredictiveController<TwoLinkArm, 2> {
    let settings = MpcSettings {
        horizon: 10,
        lambda: 1.0,
        weights: Weights {
            q1: Vector2::new(10.0, 10.0),
            q2: Vector2::zeros(),
            r: Vector2::new(1e-8, 1e-8),
            terminal: None,
        },
        torque_limit: Vector2::new(10.0, 1.0),
        period: T,
        damping: 1e-4,
        backend,
        max_iterations: 200,
    };
    PredictiveController::new("ces-mpc", arm(), settings).unwrap()
}

fn bench_step(c: &mut Criterion) {
    let reference = reference();
    let settings =
        PlantSettings { period: T, substeps: 10, torque_limit: Vector2::new(10.0, 1.0), friction: None, noise: None };
    let mut plant =
        Plant::new(arm(), settings, reference.at(0).joint.q + Vector2::new(0.03, -0.03), Vector2::zeros()).unwrap();
    let log = simulate(&mut plant, &mut controller(Backend::ActiveSet), &reference, 2750);
    let states: Vec<JointState<2>> = log.rows.iter().map(|r| JointState { q: r.q, qd: r.qd }).collect();
    let mut group = c.benchmark_group("step");
    for (name, backend) in [("active-set", Backend::ActiveSet), ("clarabel", Backend::Clarabel)] {
        let mut ctrl = controller(backend);
        let mut diag = [0.0; 5];
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let tau = ctrl.step(k, &states[k], &reference, &mut diag).unwrap();
                k = (k + 1) % states.len();
                black_box(tau)
            })
        });
    }
    group.finish();
}

#[derive(Deserialize)]
struct Instances {
    #[serde(rename = "H")]
    h: Vec<Vec<f64>>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    instances: Vec<Instance>,
}

#[derive(Deserialize)]
struct Instance {
    f: Vec<f64>,
}

fn bench_instances(c: &mut Criterion) {
    for file in ["z10-r1e-8", "z10-r1e-6"] {
        let path = format!("{}/tests/data/{file}.json", env!("CARGO_MANIFEST_DIR"));
        let data: Instances = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let m = data.lb.len();
        let mut base = BoxQp::zeros(m);
        for i in 0..m {
            for j in 0..m {
                base.h[(i, j)] = data.h[i][j];
            }
            base.lower[i] = data.lb[i];
            base.upper[i] = data.ub[i];
        }
        let problems: Vec<BoxQp> = data
            .instances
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
        let mut solvers: [(&str, Box<dyn BoxQpSolver>); 2] =
            [("active-set", Box::new(ActiveSet::new(m, 10 * m))), ("clarabel", Box::new(ClarabelQp::new()))];
        for (name, solver) in solvers.iter_mut() {
            let (mut scaled, mut x) = (ScaledSolve::new(m), vec![0.0; m]);
            let mut work = base.clone();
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
        group.finish();
    }
}

criterion_group!(benches, bench_step, bench_instances);
criterion_main!(benches);
