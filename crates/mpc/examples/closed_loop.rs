//! A CES-MPC controller in a 500 Hz loop on the paper's arm and circle, the
//! way an application embeds it: build once, then one `step` per sample.
//! Prints the contour-error RMS and the step-time percentiles.
//!
//! ```sh
//! cargo run --release -p cesmpc-mpc --example closed_loop -- [active-set|dual-active-set|clarabel] [R]
//! ```

use std::time::Instant;

use cesmpc_model::{Elbow, Kinematics, Plant, PlantSettings, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{Backend, MpcSettings, PredictiveController, Weights};
use cesmpc_sim::{Controller, JointState, PlanarPath, Reference, Timing, Trajectory};
use nalgebra::Vector2;

const PERIOD: f64 = 0.002;
const STEPS: usize = 2750;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let backend = match args.first().map(String::as_str) {
        None | Some("active-set") => Backend::ActiveSet,
        Some("dual-active-set") => Backend::DualActiveSet,
        Some("clarabel") => Backend::Clarabel,
        Some(other) => return Err(format!("unknown backend `{other}` (active-set, dual-active-set, clarabel)").into()),
    };
    let r: f64 = args.get(1).map_or(Ok(1e-8), |s| s.parse()).map_err(|e| format!("R: {e}"))?;

    let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
    let trajectory = Trajectory {
        path: PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 },
        timing: Timing::Cruise { ramp: 0.5, rate: 0.2 },
    };
    let reference = Reference::from_inverse_kinematics(
        &trajectory,
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        PERIOD,
        STEPS + 20,
    )?;
    let settings = MpcSettings {
        horizon: 10,
        lambda: 1.0,
        weights: Weights { q1: Vector2::new(10.0, 10.0), q2: Vector2::zeros(), r: Vector2::new(r, r), terminal: None },
        torque_limit: Vector2::new(10.0, 1.0),
        period: PERIOD,
        damping: 1e-6,
        backend,
        max_iterations: 200,
        dual_mode: None,
    };
    let mut controller = PredictiveController::new("ces-mpc", arm, settings)?;
    let plant_settings = PlantSettings {
        period: PERIOD,
        substeps: 10,
        torque_limit: Vector2::new(10.0, 1.0),
        friction: None,
        noise: None,
    };
    let start = reference.at(0).joint;
    let mut plant = Plant::new(arm, plant_settings, start.q + Vector2::new(0.03, -0.03), start.qd)?;

    let mut diagnostics = vec![0.0; controller.diagnostic_names().len()];
    let mut times = Vec::with_capacity(STEPS);
    let mut squared_error = 0.0;
    for k in 0..STEPS {
        let (q, qd) = plant.state();
        let t0 = Instant::now();
        let tau = controller.step(k, &JointState { q, qd }, &reference, &mut diagnostics)?;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        plant.step(&tau)?;
        // Distance to the circle, exact for this path.
        let p = plant.robot().position(&plant.state().0);
        squared_error += ((p - Vector2::new(0.25, 0.05)).norm() - 0.1).powi(2);
    }
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!("backend {backend:?}, R = {r:e}, {STEPS} steps of {PERIOD} s");
    println!("contour error RMS {:.4} mm", (squared_error / STEPS as f64).sqrt() * 1e3);
    println!("step time p50 {:.2} us, p99 {:.1} us, max {:.0} us", pct(0.5), pct(0.99), pct(1.0));
    Ok(())
}
