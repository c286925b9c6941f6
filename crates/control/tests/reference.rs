//! The precomputed joint reference: consistent with the path in time,
//! refused where the arm cannot follow it, and lent out as windows.

use approx::assert_relative_eq;
use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{IkSettings, Reference, ReferenceError};
use cesmpc_model::{Elbow, Kinematics, TwoLinkArm, TwoLinkParams};
use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

pub(crate) fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

pub(crate) fn circle() -> PlanarPath {
    PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.3 }
}

/// `count` samples of period `period` on [`circle`] with `timing`, by the
/// elbow-up inverse kinematics with a singularity margin of 0.1.
pub(crate) fn circle_reference(arm: &TwoLinkArm, timing: Timing, period: f64, count: usize) -> Reference<2, 2> {
    Reference::from_inverse_kinematics(
        &Trajectory { path: circle(), timing },
        arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        period,
        count,
    )
    .unwrap()
}

/// The joint reference differentiates correctly in time: q_r' and q_r'' agree
/// with finite differences of q_r, and the arm at q_r is on the path.
#[test]
fn joint_reference_matches_finite_differences_in_time() {
    let arm = arm();
    let period = 1e-4;
    let reference = circle_reference(&arm, Timing::Cruise { ramp: 0.5, rate: 0.2 }, period, 30_000);
    let s = reference.samples();
    for k in (1..s.len() - 1).step_by(997) {
        let qd_fd = (s[k + 1].q - s[k - 1].q) / (2.0 * period);
        let qdd_fd = (s[k + 1].qd - s[k - 1].qd) / (2.0 * period);
        assert_relative_eq!(qd_fd, s[k].qd, epsilon = 1e-6);
        assert_relative_eq!(qdd_fd, s[k].qdd, epsilon = 1e-4);
        assert_relative_eq!(arm.position(&s[k].q), s[k].position, epsilon = 1e-12);
    }
    // Continuous: no 2π jumps over more than one lap.
    for w in s.windows(2) {
        assert!((w[1].q - w[0].q).abs().max() < 0.01);
    }
}

#[test]
fn unreachable_and_singular_paths_are_refused() {
    let arm = arm();
    let build = |path: PlanarPath, margin: f64| {
        Reference::from_inverse_kinematics(
            &Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } },
            &arm,
            |p| arm.inverse_kinematics(p, Elbow::Positive),
            |q| arm.singularity_measure(q),
            margin,
            0.002,
            2750,
        )
    };
    let too_far = PlanarPath::Circle { center: Vector2::new(0.3, 0.05), radius: 0.15, start_angle: 0.0 };
    assert!(matches!(build(too_far, 0.1), Err(ReferenceError::Unreachable { .. })));
    // Reaches |p| = 0.395 m: reachable, but cos q2 = 0.9503, |sin q2| = 0.3113.
    let near_edge = PlanarPath::Circle { center: Vector2::new(0.295, 0.0), radius: 0.1, start_angle: 0.0 };
    match build(near_edge, 0.35).err() {
        Some(ReferenceError::NearSingularity { measure, .. }) => assert_relative_eq!(measure, 0.3113, epsilon = 1e-4),
        other => panic!("expected NearSingularity, got {other:?}"),
    }
    assert!(build(near_edge, 0.1).is_ok());
    // Through the exact singularity (|p| = l1 + l2 at the start) with a zero
    // margin: the Jacobian is singular there, and the error says so.
    let through = PlanarPath::Circle { center: Vector2::new(0.3, 0.0), radius: 0.1, start_angle: 0.0 };
    assert!(matches!(build(through, 0.0), Err(ReferenceError::SingularJacobian { .. })), "{:?}", build(through, 0.0));
}

/// A window of `len` samples of the precomputed reference is the samples
/// `k .. k + len` (as `Reference::at`, which holds the reference's last
/// sample), and beyond its length it holds its own last sample.
#[test]
fn windows_of_a_precomputed_reference_agree_with_at() {
    let arm = arm();
    let reference = circle_reference(&arm, Timing::Cruise { ramp: 0.5, rate: 0.2 }, 0.002, 50);
    for k in [0, 10, 45, 49, 50, 80] {
        for len in [1, 11] {
            let window = reference.window(k, len);
            assert!(window.len() >= 1 && window.len() <= len);
            assert!(window.holds_last() && window.require(len).is_ok(), "a run stops at its end point");
            for i in 0..len + 3 {
                assert_eq!(window.sample(i), reference.at(k + i.min(len - 1)), "k {k}, len {len}, i {i}");
            }
        }
    }
}

/// A planar arm of three unit-mass-free links (N = 3, D = 2): redundant by
/// one joint, its null space one-dimensional.
struct ThreeLinks([f64; 3]);

impl Kinematics<3, 2> for ThreeLinks {
    fn position(&self, q: &Vector3<f64>) -> Vector2<f64> {
        let mut angle = 0.0;
        let mut p = Vector2::zeros();
        for (l, qi) in self.0.iter().zip(q.iter()) {
            angle += qi;
            p += Vector2::new(angle.cos(), angle.sin()) * *l;
        }
        p
    }
    fn jacobian(&self, q: &Vector3<f64>) -> Matrix2x3<f64> {
        let angles = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        Matrix2x3::from_fn(|r, c| {
            (c..3).map(|i| if r == 0 { -self.0[i] * angles[i].sin() } else { self.0[i] * angles[i].cos() }).sum()
        })
    }
    fn jacobian_dot_qd(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector2<f64> {
        // d/dt of J q' = sum_i l_i w_i² (-cos, -sin)(angle_i), w_i the absolute rate of link i.
        let (angles, rates) = ([q[0], q[0] + q[1], q[0] + q[1] + q[2]], [qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]]);
        (0..3).map(|i| -Vector2::new(angles[i].cos(), angles[i].sin()) * (self.0[i] * rates[i] * rates[i])).sum()
    }
}

/// The posture term does what it claims: with the rest posture away from
/// the start, the distance to it within the null space of `J` shrinks (by
/// `exp(-k t)` on a slow path), and without the term it does not; the task
/// point is on the path at every sample and `q'`, `q''` are the time
/// derivatives of `q` and `q'`.
#[test]
fn the_posture_term_pulls_the_null_space_motion_toward_the_rest_posture() {
    let arm = ThreeLinks([0.3, 0.25, 0.15]);
    let start = Vector3::new(0.3, 0.9, 0.6);
    let path =
        PlanarPath::Circle { center: arm.position(&start) - Vector2::new(0.02, 0.0), radius: 0.02, start_angle: 0.0 };
    let trajectory = Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.1 } };
    let null_distance = |q: &Vector3<f64>, rest: &Vector3<f64>| {
        let j = arm.jacobian(q);
        let null = Matrix3::identity() - j.transpose() * (j * j.transpose()).try_inverse().unwrap() * j;
        (null * (q - rest)).norm()
    };
    let (period, count) = (0.002, 1001);
    let run = |gain: f64| {
        let mut settings = IkSettings::new(start);
        settings.rest = start + Vector3::new(0.0, -0.3, 0.3);
        settings.posture_gain = gain;
        let reference = Reference::from_task_space(&trajectory, &arm, &settings, period, count).unwrap();
        (reference, settings.rest)
    };
    let (reference, rest) = run(2.0);
    let samples = reference.samples();
    let (first, last) = (null_distance(&samples[0].q, &rest), null_distance(&samples[count - 1].q, &rest));
    assert!(first > 0.1, "the rest is away from the start in the null space: {first}");
    // 2 s at k = 2/s: exp(-4) = 0.018 on a path at rest; the path's motion adds a little.
    assert!(last < 0.05 * first, "with the posture term: {first} -> {last}");
    let (free, rest) = run(0.0);
    let drift = null_distance(&free.samples()[count - 1].q, &rest);
    assert!(drift > 0.5 * first, "without it: {first} -> {drift}");
    for (k, s) in samples.iter().enumerate() {
        let task = trajectory.sample::<2>(k as f64 * period);
        assert!((arm.position(&s.q) - task.position).norm() < 1e-9, "sample {k} is off the path");
    }
    for k in 1..count - 1 {
        let (before, here, after) = (&samples[k - 1], &samples[k], &samples[k + 1]);
        let qd = (after.q - before.q) / (2.0 * period);
        let qdd = (after.qd - before.qd) / (2.0 * period);
        assert_relative_eq!(qd, here.qd, epsilon = 1e-4, max_relative = 1e-3);
        assert_relative_eq!(qdd, here.qdd, epsilon = 1e-3, max_relative = 1e-2);
    }
}

/// The task-space reference is refused where the arm cannot follow: a
/// circle beyond its reach (no iteration converges), one that passes
/// within 5 mm of the stretched arm (the smallest singular value of `J`
/// below the margin), and settings with no samples or no iterations.
#[test]
fn task_space_references_are_refused_where_the_arm_cannot_follow() {
    let arm = arm();
    let settings = IkSettings::new(Vector2::new(0.3, 1.2));
    let build = |center: [f64; 2], radius: f64, settings: &IkSettings<2>, count: usize| {
        let path = PlanarPath::Circle { center: Vector2::from(center), radius, start_angle: 0.0 };
        Reference::from_task_space(
            &Trajectory { path, timing: Timing::Cruise { ramp: 0.1, rate: 0.5 } },
            &arm,
            settings,
            0.002,
            count,
        )
    };
    assert!(build([0.25, 0.05], 0.1, &settings, 500).is_ok());
    let far = build([0.5, 0.0], 0.05, &settings, 500);
    assert!(matches!(far, Err(ReferenceError::NoConvergence { .. })), "{far:?}");
    let stretched = build([0.3, 0.0], 0.095, &IkSettings { singularity_margin: 0.05, ..settings }, 2000);
    assert!(matches!(stretched, Err(ReferenceError::NearSingularity { .. })), "{stretched:?}");
    assert!(matches!(build([0.25, 0.05], 0.1, &settings, 0), Err(ReferenceError::InvalidParameter(_))));
    let no_iterations = IkSettings { max_iterations: 0, ..settings };
    assert!(matches!(build([0.25, 0.05], 0.1, &no_iterations, 500), Err(ReferenceError::InvalidParameter(_))));
    // The elbow's angle on that circle, then limits on either side of it.
    let free = build([0.25, 0.05], 0.1, &settings, 500).unwrap();
    let elbow = free
        .samples()
        .iter()
        .map(|s| s.q[1])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q), hi.max(q)));
    for (limit, below) in [((elbow.0 - 0.01, elbow.1 - 0.01), false), ((elbow.0 + 0.01, elbow.1 + 0.01), true)] {
        let limited = IkSettings { joint_limits: [(f64::NEG_INFINITY, f64::INFINITY), limit], ..settings };
        match build([0.25, 0.05], 0.1, &limited, 500) {
            Err(ReferenceError::JointLimit { joint: 1, value, lower, upper, .. }) => {
                assert!(if below { value < lower } else { value > upper }, "{value} in [{lower}, {upper}]");
            }
            other => panic!("expected joint 2's limit {limit:?}, got {other:?}"),
        }
    }
    assert!(!free.is_empty() && free.len() == 500);
}

/// On a circle around the base the shoulder turns a whole lap: each
/// sample's angles are taken within π of the previous one's, so the
/// reference is continuous and the shoulder gains 2π (the inverse
/// kinematics alone gives it in `(-π, π]`, with a jump of 2π).
#[test]
fn a_path_around_the_base_is_unwrapped_into_a_continuous_reference() {
    let arm = arm();
    let path = PlanarPath::Circle { center: Vector2::zeros(), radius: 0.3, start_angle: 0.0 };
    // One lap per 5 s after a 0.5 s ramp: 6 s covers it.
    let reference = Reference::from_inverse_kinematics(
        &Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } },
        &arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        0.002,
        3000,
    )
    .unwrap();
    let s = reference.samples();
    for w in s.windows(2) {
        assert!((w[1].q - w[0].q).amax() < 0.01, "a jump from {} to {}", w[0].q, w[1].q);
    }
    let turned = s[s.len() - 1].q[0] - s[0].q[0];
    assert!(turned > std::f64::consts::PI, "the shoulder turned {turned} rad");
}
