//! Fixtures shared by the tests and the benchmarks of this crate.
#![allow(dead_code, reason = "each test binary uses a subset")]

// A workspace build's Clarabel calls BLAS (see Cargo.toml).
use cesmpc_blas as _;
use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{Controller, JointState, Reference, StepReport};
use cesmpc_model::{Elbow, JointLimits, Kinematics, Plant, PlantSettings, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, SolverSettings, TerminalPolicy, Weights};
use nalgebra::{DMatrix, Vector2};

/// Sampling period of the paper, s.
pub const T: f64 = 0.002;

/// The paper's torque limits, N m.
pub const TORQUE: [f64; 2] = [10.0, 1.0];

/// The arm's limits of the state-limit tests: speed limits that the
/// paper's circle (about 1 rad/s at most) keeps but a start `0.3 rad` off
/// it does not, and position limits around the start.
pub fn start_limits() -> JointLimits<2> {
    JointLimits {
        lower: Vector2::new(-0.7, -3.0),
        upper: Vector2::new(3.0, 3.0),
        velocity: Vector2::new(2.0, 3.0),
        ..JointLimits::torque_only(Vector2::from(TORQUE))
    }
}

/// The limits the state-limit tests' controllers keep: [`start_limits`]
/// 0.005 rad and 2 % inside.
pub fn kept_limits() -> JointLimits<2> {
    start_limits().tightened(0.005, 0.02).unwrap()
}

/// [`kept_limits`] with an acceleration limit of 60 rad/s² on both joints
/// and torque-rate limits of 300 and 30 N m/s.
pub fn rated_limits() -> JointLimits<2> {
    JointLimits { acceleration: Vector2::new(60.0, 60.0), torque_rate: Vector2::new(300.0, 30.0), ..kept_limits() }
}

/// The paper's arm as a plant with 10 substeps (RK4) and the paper's torque
/// limits, at rest at `q0`.
pub fn paper_plant(q0: Vector2<f64>) -> Plant<TwoLinkArm, 2> {
    let settings = PlantSettings::new(T, 10, Vector2::from(TORQUE));
    Plant::new(arm(), settings, q0, Vector2::zeros()).unwrap()
}

/// The paper's arm.
pub fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

/// The default scenario's circle (one lap per 5 s after a 0.5 s ramp),
/// sampled at T.
pub fn circle_reference(count: usize) -> Reference<2, 2> {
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
        count,
    )
    .unwrap()
}

/// A JSON file of `tests/data`.
fn read_data<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The terminal set for the paper's weights (Q1 = 10, Q2 = 0) and limits
/// (10, 1 N m), v_max derived over the first 2.2 s of the circle with margins
/// 0.1 rad and 2 rad/s: synthesised by `cesmpc-lmi` and stored in
/// `tests/data/paper_dual_mode.json` (its test `fixture` checks that the file
/// is what the synthesis gives), so that this crate needs no SDP solver.
pub fn paper_dual_mode() -> DualMode {
    let data: serde_json::Value = read_data("paper_dual_mode.json");
    let matrix = |key: &str| {
        let rows: Vec<Vec<f64>> = serde_json::from_value(data[key].clone()).unwrap();
        DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    };
    DualMode { p: matrix("P"), h: matrix("H"), penalty: 1e4, policy: TerminalPolicy::Switching }
}

/// The paper's Z = 10, Q1 = 10, Q2 = 0, limits and T, coupling `lambda` and
/// torque weight `r` (single mode).
pub fn paper_problem(lambda: f64, r: f64) -> MpcProblem<2> {
    MpcProblem {
        lambda,
        ..MpcProblem::new(
            T,
            Vector2::new(10.0, 1.0),
            Weights {
                q1: Vector2::new(10.0, 10.0),
                q2: Vector2::zeros(),
                r: Vector2::new(r, r),
                rate: Vector2::zeros(),
                terminal: None,
            },
        )
    }
}

/// `backend` with a cap of 200 iterations.
pub fn solver(backend: Backend) -> SolverSettings {
    SolverSettings { backend, max_iterations: Some(200), budget: None, deadline: None }
}

/// One step of a closed loop.
pub struct Row {
    /// Time, s.
    pub t: f64,
    /// Joint positions, rad.
    pub q: Vector2<f64>,
    /// Joint velocities, rad/s.
    pub qd: Vector2<f64>,
    /// Commanded torque, N m.
    pub command: Vector2<f64>,
    /// Applied torque, N m.
    pub tau: Vector2<f64>,
    /// End-effector position, m.
    pub position: Vector2<f64>,
    /// The controller's report.
    pub report: StepReport,
}

/// `steps` periods of `controller` on `plant` following `reference`, the
/// way a user's loop drives it (no simulator); stops at the first error.
pub fn closed_loop<C: Controller<2, 2>>(
    plant: &mut Plant<TwoLinkArm, 2>,
    controller: &mut C,
    reference: &Reference<2, 2>,
    steps: usize,
) -> (Vec<Row>, bool) {
    let mut rows = Vec::with_capacity(steps);
    for k in 0..steps {
        let (q, qd) = plant.state();
        let Ok(step) = controller.step(k, &JointState { q, qd }, &reference.window(k, controller.window_len())) else {
            return (rows, false);
        };
        let Ok(tau) = plant.step(&step.torque) else { return (rows, false) };
        let position = plant.robot().position(&q);
        rows.push(Row { t: k as f64 * T, q, qd, command: step.torque, tau, position, report: step.report });
    }
    (rows, true)
}
