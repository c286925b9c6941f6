//! Joint references for the UR5 (six joints, three task coordinates) and the
//! Panda (seven) along a circle in space, by damped least squares with a
//! posture term: exact on the path, `J q' = d'` and `J q'' + J' q' = d''`,
//! consistent with their own finite differences; clear errors out of reach
//! and at joint limits.

use std::path::PathBuf;

use cesmpc_contour::{SpatialPath, Timing, Trajectory};
use cesmpc_control::{IkSettings, Reference, ReferenceError};
use cesmpc_model::{Kinematics, SerialChain, Vector};
use nalgebra::Vector3;

const T: f64 = 0.002;

fn chain<const N: usize>(file: &str, base: &str, tip: &str) -> SerialChain<N> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(file);
    SerialChain::new(&cesmpc_urdf::read_chain(&path, base, tip).unwrap().description).unwrap()
}

fn circle(center: [f64; 3]) -> Trajectory<SpatialPath> {
    let path = SpatialPath::circle(Vector3::from(center), Vector3::x(), 0.1, Vector3::z()).unwrap();
    Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.25 } }
}

fn check<const N: usize>(model: &SerialChain<N>, trajectory: &Trajectory<SpatialPath>, reference: &Reference<N, 3>) {
    let s = reference.samples();
    for k in 1..s.len() - 1 {
        let r = &s[k];
        let j = model.jacobian(&r.q);
        let task = trajectory.sample::<3>(k as f64 * T);
        assert!((model.position(&r.q) - r.position).norm() < 1e-10, "sample {k}: position");
        assert!((j * r.qd - task.velocity).norm() < 1e-12, "sample {k}: J q' = d'");
        let accel = j * r.qdd + model.jacobian_dot_qd(&r.q, &r.qd);
        assert!((accel - task.acceleration).norm() < 1e-10, "sample {k}: J q'' + J' q' = d''");
        // The samples agree with their own derivatives to O(T²).
        let qd_fd = (s[k + 1].q - s[k - 1].q) / (2.0 * T);
        assert!((qd_fd - r.qd).amax() < 1e-3 * (1.0 + r.qd.amax()), "sample {k}: q' {qd_fd} vs {}", r.qd);
        let qdd_fd = (s[k + 1].qd - s[k - 1].qd) / (2.0 * T);
        assert!((qdd_fd - r.qdd).amax() < 1e-2 * (1.0 + r.qdd.amax()), "sample {k}: q'' {qdd_fd} vs {}", r.qdd);
    }
}

#[test]
fn ur5_follows_a_circle_in_space() {
    let model = chain::<6>("ur5_robot.urdf", "world", "tool0");
    let guess = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let start = model.position(&guess);
    let trajectory = circle([start.x, start.y, start.z - 0.1]);
    let reference = Reference::from_task_space(&trajectory, &model, &IkSettings::new(guess), T, 1500).unwrap();
    check(&model, &trajectory, &reference);
}

#[test]
fn the_redundant_panda_follows_it_and_keeps_its_posture() {
    let model = chain::<7>("panda.urdf", "panda_link0", "panda_hand_tcp");
    let rest = Vector::<7>::from([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]);
    let start = model.position(&rest);
    let trajectory = circle([start.x, start.y, start.z - 0.1]);
    let reference = Reference::from_task_space(&trajectory, &model, &IkSettings::new(rest), T, 2500).unwrap();
    check(&model, &trajectory, &reference);
    // Over a lap and a half the posture stays near the rest configuration
    // (the null space is spent on it, it does not drift).
    let drift = reference.samples().iter().map(|s| (s.q - rest).amax()).fold(0.0, f64::max);
    assert!(drift < 0.6, "posture drift {drift} rad");
}

#[test]
fn unreachable_paths_and_joint_limits_are_errors_with_the_time() {
    let model = chain::<6>("ur5_robot.urdf", "world", "tool0");
    let guess = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let far = circle([2.0, 0.0, 0.5]);
    match Reference::from_task_space(&far, &model, &IkSettings::new(guess), T, 10) {
        Err(e @ ReferenceError::NoConvergence { t, .. }) => {
            assert!(t.abs() < 1e-12, "{e}");
            assert!(e.to_string().contains("does not reach"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let start = model.position(&guess);
    let mut settings = IkSettings::new(guess);
    settings.joint_limits[0] = (-0.05, 0.05);
    match Reference::from_task_space(&circle([start.x, start.y, start.z - 0.1]), &model, &settings, T, 1500) {
        Err(e @ ReferenceError::JointLimit { joint: 0, t, .. }) => {
            assert!(t > 0.0 && e.to_string().contains("joint 1"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}
