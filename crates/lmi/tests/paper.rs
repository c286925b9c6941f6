//! The paper's arm and circle, shared by the tests of this binary.

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::Reference;
use cesmpc_model::{Elbow, TwoLinkArm, TwoLinkParams, Vector};
use nalgebra::Vector2;

/// The paper's arm (section 4).
pub(crate) fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

/// `(q_r, q_r', q_r'')` of the default circle (one lap per 5 s after a
/// 0.5 s ramp), `count` samples `period` apart.
pub(crate) fn circle_samples(period: f64, count: usize) -> Vec<(Vector<2>, Vector<2>, Vector<2>)> {
    let arm = arm();
    let reference = Reference::from_inverse_kinematics(
        &Trajectory {
            path: PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 },
            timing: Timing::Cruise { ramp: 0.5, rate: 0.2 },
        },
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        period,
        count,
    )
    .unwrap();
    reference.samples().iter().map(|s| (s.q, s.qd, s.qdd)).collect()
}
