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
//! * `limits/<scenario>-<controller>/<rows|none>`: one step of a shipped
//!   scenario's controller with the limit rows (as shipped: the URDF's
//!   position and speed limits) and without them (`[limits]` all `inf`), on
//!   the readings of its own closed-loop run, in order: the UR5's terminal
//!   mode (`ur5-circle`), its deployable configuration (`ur5-real`, with
//!   the estimator, on the encoder readings with differenced speeds), the
//!   Panda's single mode at Z = 40 (`panda-circle`); and the UR5's terminal
//!   mode from a 0.3 rad start, where the rows bind in the transient.

use std::hint::black_box;

use cesmpc_control::JointState;
use cesmpc_scenario::spec::{CesMpcSpec, ControllerSpec, PerJoint, ScenarioSpec};
use cesmpc_scenario::{Robot, RobotSetup, Scenario, Setup, SetupVisitor};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};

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

/// Benchmarks one step of the setup's only controller on the readings of
/// its own closed-loop run (the measured positions, and their differences
/// as speeds where the scenario has no speed sensor; the true state
/// otherwise), in order, from a fresh controller at each pass.
struct StepOnOwnRun<'a, 'g> {
    group: &'a mut BenchmarkGroup<'g, WallTime>,
    name: String,
    readings: bool,
}

impl SetupVisitor for StepOnOwnRun<'_, '_> {
    type Output = ();

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) {
        let mut controller = setup.controllers().unwrap().remove(0);
        let run = setup.run(controller.as_mut()).unwrap();
        let period = setup.reference.period();
        let states: Vec<JointState<N>> = if self.readings {
            let rows = &run.log.rows;
            (0..rows.len())
                .map(|k| {
                    let q = rows[k].q_measured;
                    let before = rows[k.saturating_sub(1)].q_measured;
                    JointState { q, qd: (q - before) / period }
                })
                .collect()
        } else {
            run.log.rows.iter().map(|r| JointState { q: r.q, qd: r.qd }).collect()
        };
        let fresh = || setup.controllers().unwrap().remove(0);
        let mut controller = fresh();
        let len = controller.window_len();
        let mut k = 0;
        // Only the steps are timed; at the end of the run a fresh controller
        // starts it again (a wrap-around from the last reading to the first
        // would be a jump no closed loop makes).
        self.group.bench_function(&self.name, |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    if k == 0 {
                        controller = fresh();
                    }
                    let clock = std::time::Instant::now();
                    let step = controller.step(k, &states[k], &setup.reference.window(k, len)).unwrap();
                    total += clock.elapsed();
                    black_box(step);
                    k = (k + 1) % states.len();
                }
                total
            })
        });
    }
}

fn bench_limits(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut group = c.benchmark_group("limits");
    let cases = [
        ("ur5-circle", "ces-mpc-terminal", None, 0.02, false),
        ("ur5-circle", "ces-mpc-terminal", None, 0.3, false),
        ("ur5-real", "ces-mpc-deployable", None, 0.02, true),
        ("panda-circle", "ces-mpc", Some(40), 0.02, false),
    ];
    for (file, name, horizon, start, readings) in cases {
        for rows in [true, false] {
            let edit = |spec: &mut ScenarioSpec| {
                spec.controller.0.retain(|(n, _)| n == name);
                spec.run.initial_error = PerJoint(vec![start]);
                if let (Some(z), ControllerSpec::CesMpc(CesMpcSpec { horizon, .. })) =
                    (horizon, &mut spec.controller.0[0].1)
                {
                    *horizon = z;
                }
                if !rows {
                    let limits = &mut spec.limits;
                    limits.position_lower = Some(PerJoint(vec![f64::NEG_INFINITY]));
                    limits.position_upper = Some(PerJoint(vec![f64::INFINITY]));
                    limits.velocity = Some(PerJoint(vec![f64::INFINITY]));
                }
            };
            let scenario = Scenario::load(&dir.join(format!("{file}.toml"))).unwrap().edited(edit).unwrap();
            let z = horizon.map_or(String::new(), |z| format!("-Z{z}"));
            let from = if start > 0.1 { format!("-from-{start}rad") } else { String::new() };
            let label = format!("{file}-{name}{z}{from}/{}", if rows { "rows" } else { "none" });
            scenario.build().unwrap().visit(StepOnOwnRun { group: &mut group, name: label, readings });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_controller_steps, bench_scenario, bench_limits);
criterion_main!(benches);
