//! Fixtures shared by the tests and the benchmarks of this crate.
#![allow(dead_code, reason = "each test binary uses a subset")]

use cesmpc_lmi::{OperatingRegion, TerminalSetProblem, synthesize, v_max_from_torque_limits};
use cesmpc_model::{Elbow, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{Backend, BoxQp, DualMode, MpcSettings, Weights};
use cesmpc_sim::{PlanarPath, Reference, Timing, Trajectory};
use nalgebra::Vector2;
use serde::Deserialize;

/// Sampling period of the paper, s.
pub const T: f64 = 0.002;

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

#[derive(Deserialize)]
struct File {
    #[serde(rename = "H")]
    h: Vec<Vec<f64>>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    instances: Vec<Instance>,
}

/// One shared instance: linear term and reference minimiser.
#[derive(Deserialize)]
pub struct Instance {
    /// Linear term.
    pub f: Vec<f64>,
    /// Reference minimiser.
    pub x: Vec<f64>,
}

/// A shared instance file from `tests/data`: the QP with `f = 0` and the
/// instances.
pub fn load_instances(name: &str) -> (BoxQp, Vec<Instance>) {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let data: File = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let m = data.lb.len();
    let mut qp = BoxQp::zeros(m);
    for i in 0..m {
        for j in 0..m {
            qp.h[(i, j)] = data.h[i][j];
        }
        qp.lower[i] = data.lb[i];
        qp.upper[i] = data.ub[i];
    }
    (qp, data.instances)
}

/// The terminal set for the paper's weights (Q1 = 10, Q2 = 0) and limits
/// (10, 1 N m), v_max derived over the first 2.2 s of the circle with margins
/// 0.1 rad and 2 rad/s.
pub fn paper_dual_mode() -> DualMode {
    let reference = circle_reference(1100);
    let region = OperatingRegion {
        samples: reference.samples().iter().map(|s| (s.joint.q, s.joint.qd, s.joint.qdd)).collect(),
        position_margin: 0.1,
        velocity_margin: 2.0,
        safety: 0.9,
    };
    let v_max = v_max_from_torque_limits(&arm(), &region, &Vector2::new(10.0, 1.0)).unwrap();
    let problem =
        TerminalSetProblem::double_integrator(T, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], v_max.as_slice()).unwrap();
    let set = synthesize(&problem).unwrap();
    DualMode { p: set.p, h: set.h, penalty: 1e4 }
}

/// Controller settings with the paper's Z = 10, Q1 = 10, Q2 = 0, limits and
/// T, coupling `lambda` and torque weight `r` (single mode).
pub fn paper_settings(lambda: f64, r: f64, backend: Backend) -> MpcSettings<2> {
    MpcSettings {
        horizon: 10,
        lambda,
        weights: Weights { q1: Vector2::new(10.0, 10.0), q2: Vector2::zeros(), r: Vector2::new(r, r), terminal: None },
        torque_limit: Vector2::new(10.0, 1.0),
        period: T,
        damping: 1e-4,
        backend,
        max_iterations: 200,
        dual_mode: None,
    }
}
