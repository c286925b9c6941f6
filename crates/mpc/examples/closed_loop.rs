//! CES-MPC embedded in a 500 Hz loop, the way an application uses it: no
//! simulator. The loop owns its plant stand-in (the RK4 model of the
//! paper's arm; on a robot, the drive interface), and a planner of its own
//! streams the reference one sample per period into a ring buffer that the
//! controller reads as its window. Prints the contour-error RMS and the
//! step-time percentiles.
//!
//! ```sh
//! cargo run --release -p cesmpc-mpc --example closed_loop -- [auto|active-set|dual-active-set|clarabel] [R]
//! ```

// A workspace build's Clarabel calls BLAS (see this crate's Cargo.toml).
use cesmpc_blas as _;
use std::time::Instant;

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{Controller, JointState, ReferenceBuffer, ReferenceSample};
use cesmpc_model::{Elbow, Kinematics, Plant, PlantSettings, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{Backend, MpcProblem, PredictiveController, SolverSettings, Weights};
use nalgebra::Vector2;

const PERIOD: f64 = 0.002;
const STEPS: usize = 2750;
const CENTER: Vector2<f64> = Vector2::new(0.25, 0.05);
const RADIUS: f64 = 0.1;

/// The application's own planner: the desired point and tangent of a circle
/// at `t = k T` (one lap per 5 s after a 0.5 s smooth start), mapped to the
/// joint reference by inverse kinematics, `q_r' = J⁻¹ d'`,
/// `q_r'' = J⁻¹ (d'' - J' q_r')`.
struct Planner {
    arm: TwoLinkArm,
    trajectory: Trajectory<PlanarPath>,
}

impl Planner {
    fn sample(&self, k: usize) -> Result<ReferenceSample<2, 2>, Box<dyn std::error::Error>> {
        let task = self.trajectory.sample::<2>(k as f64 * PERIOD);
        let q = self.arm.inverse_kinematics(&task.position, Elbow::Positive)?;
        let j_inv = self.arm.jacobian(&q).try_inverse().ok_or("singular Jacobian")?;
        let qd = j_inv * task.velocity;
        let qdd = j_inv * (task.acceleration - self.arm.jacobian_dot_qd(&q, &qd));
        Ok(ReferenceSample { q, qd, qdd, position: task.position, tangent: task.tangent })
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let backend = match args.first().map(String::as_str) {
        None | Some("auto") => Backend::Auto,
        Some("active-set") => Backend::ActiveSet,
        Some("dual-active-set") => Backend::DualActiveSet,
        Some("clarabel") => Backend::Clarabel,
        Some(other) => {
            return Err(format!("unknown backend `{other}` (auto, active-set, dual-active-set, clarabel)").into());
        }
    };
    let r: f64 = args.get(1).map_or(Ok(1e-8), |s| s.parse()).map_err(|e| format!("R: {e}"))?;

    // README: begin
    // The controller: the paper's arm as its model, the paper's weights,
    // torque limits and period; everything else at its default (Z = 10,
    // λ = 1). Built and validated once; a step allocates nothing.
    let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
    let limits = Vector2::new(10.0, 1.0);
    let weights = Weights::new(Vector2::repeat(10.0), Vector2::zeros(), Vector2::repeat(r)); // Q1, Q2, R
    let problem = MpcProblem::new(PERIOD, limits, weights);
    let solver = SolverSettings { backend, ..SolverSettings::default() };
    let mut controller = PredictiveController::new("ces-mpc", arm, problem, solver)?;

    // The reference stream: the buffer holds the window of Z + 1 samples.
    let planner = Planner {
        arm,
        trajectory: Trajectory {
            path: PlanarPath::Circle { center: CENTER, radius: RADIUS, start_angle: 0.0 },
            timing: Timing::Cruise { ramp: 0.5, rate: 0.2 },
        },
    };
    let window_len = controller.window_len();
    let mut buffer = ReferenceBuffer::new(window_len)?;
    for k in 0..window_len - 1 {
        buffer.push(planner.sample(k)?)?;
    }

    // The plant stand-in, started 0.03 rad off the reference.
    let start = planner.sample(0)?;
    let plant_settings = PlantSettings::new(PERIOD, 10, limits);
    let mut plant = Plant::new(arm, plant_settings, start.q + Vector2::new(0.03, -0.03), start.qd)?;

    let mut times = Vec::with_capacity(STEPS);
    let mut squared_error = 0.0;
    for k in 0..STEPS {
        buffer.push(planner.sample(k + window_len - 1)?)?; // the oldest sample drops out
        let (q, qd) = plant.state();
        let t0 = Instant::now();
        let step = controller.step(k, &JointState { q, qd }, &buffer.window()?)?;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        plant.step(&step.torque)?;
        // Distance to the circle, exact for this path.
        let p = plant.robot().position(&plant.state().0);
        squared_error += ((p - CENTER).norm() - RADIUS).powi(2);
    }
    // README: end
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!("backend {backend:?}, R = {r:e}, {STEPS} steps of {PERIOD} s");
    println!("contour error RMS {:.4} mm", (squared_error / STEPS as f64).sqrt() * 1e3);
    println!("step time p50 {:.2} us, p99 {:.1} us, max {:.0} us", pct(0.5), pct(0.99), pct(1.0));
    Ok(())
}
