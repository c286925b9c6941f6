//! The UR5 from its URDF in closed loop on a circle in space: the condensed
//! MPC and CES-MPC (single mode, Z = 10: 60 torque variables) and CTC,
//! with the URDF's torque limits, on the RK4 plant with an initial error.
//! Every run completes, every torque is within the limits, and every
//! controller holds the path after the first second.

use cesmpc_blas as _;
use std::path::PathBuf;

use cesmpc_baselines::ComputedTorque;
use cesmpc_contour::{ContourDistance, SpatialPath, Timing, Trajectory};
use cesmpc_control::{Controller, IkSettings, Reference};
use cesmpc_model::{Plant, PlantSettings, SerialChain, Vector};
use cesmpc_mpc::{MpcProblem, PredictiveController, SolverSettings, Weights};
use cesmpc_sim::{Outcome, simulate};
use nalgebra::Vector3;

const T: f64 = 0.002;
const STEPS: usize = 1500;

struct Ur5 {
    model: SerialChain<6>,
    limits: Vector<6>,
    path: SpatialPath,
    reference: Reference<6, 3>,
}

fn ur5() -> Ur5 {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/ur5_robot.urdf");
    let chain = cesmpc_urdf::read_chain(&file, "world", "tool0").unwrap();
    let model = SerialChain::<6>::new(&chain.description).unwrap();
    let guess = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let start = cesmpc_model::Kinematics::<6, 3>::position(&model, &guess);
    let path = SpatialPath::circle(start - Vector3::z() * 0.1, Vector3::x(), 0.1, Vector3::z()).unwrap();
    let trajectory = Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.5 } };
    let reference = Reference::from_task_space(&trajectory, &model, &IkSettings::new(guess), T, STEPS + 20).unwrap();
    Ur5 { model, limits: Vector::<6>::from_column_slice(&chain.torque_limits), path, reference }
}

/// Runs `controller` from an initial error of 0.02 rad on every joint and
/// returns the settled (after 1 s) maximum contour error, m.
fn run(u: &Ur5, controller: &mut dyn Controller<6, 3>) -> f64 {
    let settings = PlantSettings::new(T, 4, u.limits);
    let start = u.reference.at(0);
    let mut plant = Plant::new(u.model.clone(), settings, start.q + Vector::<6>::repeat(0.02), start.qd).unwrap();
    let log = simulate(&mut plant, controller, &u.reference, STEPS);
    assert_eq!(log.outcome, Outcome::Completed, "{}", controller.name());
    let distance = ContourDistance::new(&u.path, 4096);
    for row in &log.rows {
        assert!(row.tau_command.zip_map(&u.limits, |t, l| t.abs() <= l * (1.0 + 1e-12)).iter().all(|&ok| ok));
    }
    let mut times: Vec<f64> = log.rows.iter().map(|r| r.step_time).collect();
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| times[((times.len() - 1) as f64 * p) as usize] * 1e6;
    println!(
        "{}: step p50 {:.1} us, p99 {:.1} us (timed inside the test run, not a benchmark)",
        controller.name(),
        pct(0.5),
        pct(0.99)
    );
    log.rows.iter().filter(|r| r.t >= 1.0).map(|r| distance.distance(&r.position)).fold(0.0, f64::max)
}

fn predictive(u: &Ur5, name: &str, lambda: f64) -> PredictiveController<SerialChain<6>, 6> {
    let weights = Weights {
        q1: Vector::repeat(10.0),
        q2: Vector::zeros(),
        r: Vector::repeat(1e-8),
        rate: Vector::zeros(),
        terminal: None,
    };
    let problem = MpcProblem { lambda, ..MpcProblem::new(T, u.limits, weights) };
    PredictiveController::new(name, u.model.clone(), problem, SolverSettings::default()).unwrap()
}

#[test]
fn ctc_mpc_and_ces_mpc_hold_a_circle_in_space_on_the_ur5() {
    let u = ur5();
    let mut ctc = ComputedTorque::new(u.model.clone(), Vector::repeat(300.0), Vector::repeat(20.0)).unwrap();
    let ctc_max = run(&u, &mut ctc);
    let mpc_max = run(&u, &mut predictive(&u, "mpc", 0.0));
    let ces_max = run(&u, &mut predictive(&u, "ces-mpc", 1.0));
    println!(
        "settled max contour error: CTC {:.4} mm, MPC {:.4} mm, CES-MPC {:.4} mm",
        ctc_max * 1e3,
        mpc_max * 1e3,
        ces_max * 1e3
    );
    for (name, e) in [("CTC", ctc_max), ("MPC", mpc_max), ("CES-MPC", ces_max)] {
        assert!(e < 1e-3, "{name}: settled max contour error {e} m");
    }
    // The coupling term acts (λ = 1 changes the result); whether it helps
    // here is a finding for the docs, not an assertion.
    assert!((ces_max - mpc_max).abs() > 1e-9, "CES-MPC {ces_max} vs MPC {mpc_max}");
}
