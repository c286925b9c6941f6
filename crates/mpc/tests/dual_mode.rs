//! The dual-mode controller on the nonlinear plant: the local law keeps the
//! state in the terminal set, the MPC with the terminal cone steers into it,
//! and an unreachable terminal set is relaxed, not infeasible.

use cesmpc_model::{Plant, PlantSettings};
use cesmpc_mpc::{Backend, DualMode, MpcSettings, PredictiveController};
use cesmpc_sim::{Outcome, RunLog, simulate};
use nalgebra::Vector2;

mod common;
use common::{T, arm, circle_reference, paper_dual_mode, paper_settings};

const LIMITS: [f64; 2] = [10.0, 1.0];

fn run(lambda: f64, offset: Vector2<f64>, velocity: Vector2<f64>, steps: usize) -> (RunLog<2, 2>, DualMode) {
    let reference = circle_reference(steps + 20);
    let dual = paper_dual_mode();
    let settings = MpcSettings { dual_mode: Some(dual.clone()), ..paper_settings(lambda, 0.0, Backend::ActiveSet) };
    let mut c = PredictiveController::new("ces-mpc", arm(), settings).unwrap();
    let plant_settings =
        PlantSettings { period: T, substeps: 10, torque_limit: Vector2::from(LIMITS), friction: None, noise: None };
    let start = reference.at(0).joint;
    let mut plant = Plant::new(arm(), plant_settings, start.q + offset, start.qd + velocity).unwrap();
    (simulate(&mut plant, &mut c, &reference, steps), dual)
}

fn column(log: &RunLog<2, 2>, name: &str) -> Vec<f64> {
    let c = log.diagnostic_names.iter().position(|n| n.starts_with(name)).unwrap();
    (0..log.rows.len()).map(|k| log.diagnostics_of(k)[c]).collect()
}

/// Started inside Ω (V0 = 0.25 .. 0.95 in several directions of δ = e for
/// λ = 0; for λ = 1, where δ = ((e1 + λε)/(1+λ), e2) is an oblique image of
/// the error, half the error, checked to start inside), the local law on the
/// nonlinear RK4 plant keeps δᵀPδ <= 1 for 2 s, never leaves the local mode
/// and stays within the torque limits. Tolerance: none (V <= 1 exactly).
#[test]
fn local_law_keeps_the_nonlinear_plant_inside_the_terminal_set() {
    let dual = paper_dual_mode();
    let p = &dual.p;
    for (dir, level) in [
        ((1.0, 0.0, 0.0, 0.0), 0.5),
        ((0.0, 1.0, 0.0, 0.0), 0.95),
        ((1.0, -1.0, 0.0, 0.0), 0.8),
        ((0.3, 0.2, 1.0, -1.0), 0.25),
    ] {
        let d = nalgebra::DVector::from_column_slice(&[dir.0, dir.1, dir.2, dir.3]);
        let scale = (level / (d.transpose() * p * &d)[(0, 0)]).sqrt();
        let d = d * scale;
        for (lambda, shrink) in [(0.0, 1.0), (1.0, 0.5)] {
            let (log, _) = run(lambda, Vector2::new(d[0], d[1]) * shrink, Vector2::new(d[2], d[3]) * shrink, 1000);
            assert_eq!(log.outcome, Outcome::Completed);
            let modes = column(&log, "mode");
            let values = column(&log, "terminal_value");
            if let Some(k) = modes.iter().position(|&m| m < 0.5) {
                panic!(
                    "dir {dir:?} level {level} lambda {lambda}: left the local mode at step {k}, V = {:?}",
                    &values[k.saturating_sub(2)..(k + 2).min(values.len())]
                );
            }
            let worst = values.iter().copied().fold(0.0, f64::max);
            assert!(worst <= 1.0, "V reached {worst}");
            if shrink >= 1.0 {
                assert!((values[0] - level).abs() < 1e-6, "{} vs {level}", values[0]);
            }
            assert!(values[0] <= 1.0, "must start inside: {}", values[0]);
            for r in &log.rows {
                assert!(r.tau.x.abs() <= LIMITS[0] && r.tau.y.abs() <= LIMITS[1]);
                assert!((r.tau - r.tau_command).norm() < 1e-12, "the plant had to clip");
            }
        }
    }
}

/// From a 0.15 rad initial error the controller starts in the MPC with the
/// terminal cone, reaches Ω, then stays in the local law. Only the first
/// step cannot quite reach Ω within Z T = 20 ms (relaxation 4.5e-3, measured);
/// afterwards the hard constraint holds (relaxation < 1e-9).
#[test]
fn mpc_steers_into_the_terminal_set_and_switches() {
    let (log, _) = run(1.0, Vector2::new(0.15, -0.15), Vector2::zeros(), 300);
    assert_eq!(log.outcome, Outcome::Completed);
    let modes = column(&log, "mode");
    let first_local = modes.iter().position(|&m| m > 0.5).expect("reaches the terminal set");
    assert!(first_local > 0 && first_local < 100, "{first_local}");
    assert!(modes[first_local..].iter().all(|&m| m > 0.5), "stays in the local law");
    let relax = column(&log, "terminal_relaxation");
    assert!(relax[0] < 1e-2, "{}", relax[0]);
    assert!(relax[1..first_local].iter().all(|&x| x < 1e-9), "{:?}", &relax[..first_local]);
    let status = column(&log, "qp_status");
    assert!(status.iter().all(|&s| s < 0.5));
}

/// A 0.8 rad error cannot reach Ω within Z T = 20 ms under the limits: the
/// soft constraint is relaxed (counted), the torque stays within limits and
/// the run completes.
#[test]
fn unreachable_terminal_set_is_relaxed_not_infeasible() {
    let (log, _) = run(1.0, Vector2::new(0.8, -0.8), Vector2::zeros(), 300);
    assert_eq!(log.outcome, Outcome::Completed);
    let modes = column(&log, "mode");
    let relax = column(&log, "terminal_relaxation");
    let relaxed = (0..modes.len()).filter(|&k| modes[k] < 0.5 && relax[k] > 1e-6).count();
    assert!(relaxed > 0, "expected relaxed steps");
    for r in &log.rows {
        assert!(r.tau.x.abs() <= LIMITS[0] && r.tau.y.abs() <= LIMITS[1]);
    }
}
