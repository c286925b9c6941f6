//! Exports the constrained QPs that the MPC with the position and speed
//! rows solves, in the `bench/qp` JSON format (`C`, `lg`, `ug`), and times
//! the project's row solver on them by its own clock (cold start, set-up
//! included, as the anchors are timed).
//!
//! ```sh
//! cargo run --release -p cesmpc-urdf --example export_limit_qps -- panda /tmp/limit-qps/panda-z10-limits.json
//! cargo run --release -p cesmpc-urdf --example export_limit_qps -- ur5 /tmp/limit-qps/ur5-z10-limits.json
//! ```
//!
//! The arm (the UR5 or the Panda, URDF torque, position and speed limits,
//! the limits kept with the scenarios' default margins) runs the single
//! mode CES-MPC (λ = 1, Z = 10, Q1 = 10, R = 1e-8) on a circle from seeded
//! random starts 0.3-0.8 rad away from the path's start; every step that
//! needs the rows gives one instance, until `INSTANCES`. An instance is the
//! QP in torques (N m): `H`, `f`, the torque box `lb`, `ub`, the rows `C`
//! with `lg`, `ug` (a missing limit as `null`), and `x`, the project's
//! minimiser; only instances whose minimiser keeps every row (no slack:
//! the hard-constrained QP is feasible and this is its solution) are kept.

use std::path::PathBuf;
use std::time::Instant;

use cesmpc_blas as _;
use cesmpc_contour::{SpatialPath, Timing, Trajectory};
use cesmpc_control::{Controller, IkSettings, JointState, Reference};
use cesmpc_model::{JointLimits, Kinematics, Plant, PlantSettings, SerialChain, Vector};
use cesmpc_mpc::qp::{RowDualActiveSet, RowQp};
use cesmpc_mpc::{MpcProblem, PredictiveController, SolverSettings, Weights};
use nalgebra::Vector3;
use serde_json::{Value, json};

const T: f64 = 0.002;
const HORIZON: usize = 10;
/// Instances per set.
const INSTANCES: usize = 20;
/// Closed-loop steps per start.
const STEPS: usize = 300;
/// Timed solves per instance (the median is kept).
const REPEATS: usize = 5;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(arm), Some(out)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: export_limit_qps (ur5 | panda) OUT.json");
        std::process::exit(2);
    };
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    match arm.as_str() {
        "ur5" => export::<6>(&data.join("ur5_robot.urdf"), ("world", "tool0"), [0.0, -1.2, 1.6, -0.4, 1.57, 0.0], out),
        "panda" => export::<7>(
            &data.join("panda.urdf"),
            ("panda_link0", "panda_hand_tcp"),
            [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8],
            out,
        ),
        other => {
            eprintln!("unknown arm {other}: ur5 or panda");
            std::process::exit(2);
        }
    }
}

/// Uniform in `[-1, 1)` (SplitMix64).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    2.0 * (z >> 11) as f64 / (1u64 << 53) as f64 - 1.0
}

fn export<const N: usize>(urdf: &std::path::Path, (base, tip): (&str, &str), rest: [f64; N], out: &str) {
    let chain = cesmpc_urdf::read_chain(urdf, base, tip).unwrap();
    let model = SerialChain::<N>::new(&chain.description).unwrap();
    let torque = Vector::<N>::from_column_slice(&chain.torque_limits);
    let arm_limits = JointLimits {
        lower: Vector::from_fn(|j, _| chain.position_limits[j].0),
        upper: Vector::from_fn(|j, _| chain.position_limits[j].1),
        velocity: Vector::from_column_slice(&chain.velocity_limits),
        ..JointLimits::torque_only(torque)
    };
    let kept = arm_limits.tightened(0.01, 0.05).unwrap();
    let rest = Vector::<N>::from(rest);
    let start = Kinematics::<N, 3>::position(&model, &rest);
    let path = SpatialPath::circle(start - Vector3::z() * 0.08, Vector3::x(), 0.08, Vector3::z()).unwrap();
    let trajectory = Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.4 } };
    let mut ik = IkSettings::new(rest);
    ik.joint_limits = std::array::from_fn(|j| chain.position_limits[j]);
    let reference = Reference::from_task_space(&trajectory, &model, &ik, T, STEPS + HORIZON + 1).unwrap();
    let weights = Weights::new(Vector::repeat(10.0), Vector::zeros(), Vector::repeat(1e-8));
    let problem = MpcProblem { horizon: HORIZON, state_limits: Some(kept), ..MpcProblem::new(T, torque, weights) };
    let plant_settings = PlantSettings::new(T, 4, torque);
    let mut instances: Vec<Value> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    let mut iterations = 0;
    let mut seed = 38u64;
    'starts: for _ in 0..200 {
        let direction = Vector::<N>::from_fn(|_, _| uniform(&mut seed)).normalize();
        let q0 = reference.at(0).q + direction * (0.55 + 0.25 * uniform(&mut seed));
        if !kept.contains(&q0, &Vector::zeros()) {
            continue;
        }
        let mut plant = Plant::new(model.clone(), plant_settings, q0, Vector::zeros()).unwrap();
        let mut controller =
            PredictiveController::new("ces-mpc", model.clone(), problem.clone(), SolverSettings::default()).unwrap();
        let len = <PredictiveController<_, N> as Controller<N, 3>>::window_len(&controller);
        for k in 0..STEPS {
            let (q, qd) = plant.state();
            let step = controller.step(k, &JointState { q, qd }, &reference.window(k, len)).unwrap();
            if let Some(qp) = controller.last_row_qp() {
                let (mut solver, mut x) =
                    (RowDualActiveSet::new(qp.dim(), qp.row_count(), qp.groups, 100_000), vec![0.0; qp.dim()]);
                let mut solve_times: Vec<f64> = (0..REPEATS)
                    .map(|_| {
                        x.iter_mut().for_each(|v| *v = 0.0);
                        let clock = Instant::now();
                        let info = solver.solve(qp, &mut x);
                        iterations = iterations.max(info.iterations);
                        clock.elapsed().as_secs_f64()
                    })
                    .collect();
                if solver.slacks().iter().all(|s| *s == 0.0) {
                    solve_times.sort_by(f64::total_cmp);
                    times.push(solve_times[REPEATS / 2]);
                    instances.push(instance(qp, &x, &torque));
                    if instances.len() == INSTANCES {
                        break 'starts;
                    }
                }
            }
            plant.step(&step.torque).unwrap();
        }
    }
    let n = N * HORIZON;
    let lb: Vec<f64> = (0..n).map(|i| -torque[i % N]).collect();
    let ub: Vec<f64> = (0..n).map(|i| torque[i % N]).collect();
    let set = json!({
        "n": n,
        "lb": lb,
        "ub": ub,
        "source": format!(
            "crates/urdf/examples/export_limit_qps.rs: {} instances of the single-mode CES-MPC (Z = {HORIZON}, Q1 = 10, R = 1e-8) with the position and speed rows of the URDF's limits (margins 0.01 rad, 5 %), in torques (N m), x the project's minimiser",
            instances.len()
        ),
        "instances": instances,
    });
    if let Some(folder) = std::path::Path::new(out).parent() {
        std::fs::create_dir_all(folder).unwrap();
    }
    std::fs::write(out, serde_json::to_string(&set).unwrap()).unwrap();
    times.sort_by(f64::total_cmp);
    let at = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize] * 1e6;
    println!(
        "{}",
        json!({
            "file": out,
            "n": n,
            "ng": 2 * n,
            "instances": times.len(),
            "solver": "RowDualActiveSet (cold, set-up included)",
            "total_median_us": (at(0.5) * 100.0).round() / 100.0,
            "total_p99_us": (at(0.99) * 100.0).round() / 100.0,
            "total_max_us": (at(1.0) * 100.0).round() / 100.0,
            "max_iters": iterations,
        })
    );
}

/// The instance of the row QP `qp` (equilibrated variables `z`, `τ = D z`)
/// in torques: `D` from the torque box (`D_i = τ_max / u_i`), `H_τ = D⁻¹ H
/// D⁻¹`, `f_τ = D⁻¹ f`, `C_τ = C D⁻¹`; `x = D z`.
fn instance<const N: usize>(qp: &RowQp, z: &[f64], torque: &Vector<N>) -> Value {
    let n = qp.dim();
    let d: Vec<f64> = (0..n).map(|i| torque[i % N] / qp.upper[i]).collect();
    let h: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| qp.h[(i, j)] / (d[i] * d[j])).collect()).collect();
    let f: Vec<f64> = (0..n).map(|i| qp.f[i] / d[i]).collect();
    let c: Vec<Vec<f64>> = (0..qp.row_count()).map(|r| (0..n).map(|j| qp.rows_t[(j, r)] / d[j]).collect()).collect();
    let bound = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    let lg: Vec<Value> = (0..qp.row_count()).map(|r| bound(qp.row_lower[r])).collect();
    let ug: Vec<Value> = (0..qp.row_count()).map(|r| bound(qp.row_upper[r])).collect();
    let x: Vec<f64> = (0..n).map(|i| d[i] * z[i]).collect();
    json!({ "H": h, "f": f, "C": c, "lg": lg, "ug": ug, "x": x, "scale": 1.0 })
}
