//! Every controller of the default scenario, and the whole scenario
//! (criterion). Not run in CI.
//!
//! * `controller-step/<name>`: one control step of each controller of
//!   `scenarios/paper-circle.toml` (CTC, both MPC-[33] readings, MPC and
//!   CES-MPC single and dual mode, R = 0 and 1e-8), on the states of that
//!   controller's own closed-loop run, visited in order so that warm starts
//!   are as in closed loop.
//! * `scenario/paper-circle`: the whole default scenario as `cargo xtask run`
//!   computes it (parse, build with the terminal-set SDP, simulate every
//!   controller, metrics), without writing CSV logs and figures.

use std::hint::black_box;

use cesmpc_control::JointState;
use cesmpc_scenario::{RobotSetup, Scenario};
use criterion::{Criterion, criterion_group, criterion_main};

const DEFAULT: &str = include_str!("../../../scenarios/paper-circle.toml");

fn default_scenario() -> Scenario {
    Scenario::from_toml(DEFAULT, "paper-circle.toml").expect("the default scenario is valid")
}

fn bench_controller_steps(c: &mut Criterion) {
    let RobotSetup::TwoLink(setup) = default_scenario().build().unwrap() else { panic!("two-link") };
    let mut group = c.benchmark_group("controller-step");
    for mut controller in setup.controllers().unwrap() {
        let run = setup.run(controller.as_mut()).unwrap();
        let states: Vec<JointState<2>> = run.log.rows.iter().map(|r| JointState { q: r.q, qd: r.qd }).collect();
        let len = controller.window_len();
        let mut k = 0;
        group.bench_function(&run.name, |b| {
            b.iter(|| {
                let step = controller.step(k, &states[k], &setup.reference.window(k, len)).unwrap();
                k = (k + 1) % states.len();
                black_box(step)
            })
        });
    }
    group.finish();
}

fn bench_scenario(c: &mut Criterion) {
    let mut group = c.benchmark_group("scenario");
    group.sample_size(10);
    group.bench_function("paper-circle", |b| {
        b.iter(|| black_box(default_scenario().build().unwrap().run_all_metrics().unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_controller_steps, bench_scenario);
criterion_main!(benches);
