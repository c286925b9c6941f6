//! The baselines against independent computations: the one-step cost
//! minimised by a dense solve, the closed-loop error dynamics of CTC in
//! closed form.

use approx::assert_relative_eq;
use cesmpc_baselines::{ComputedTorque, Mpc33, Mpc33Variant};
use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{Controller, JointState, Reference};
use cesmpc_model::{Elbow, Plant, PlantSettings, TaylorStep, TwoLinkArm, TwoLinkParams};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

const T: f64 = 0.002;

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

fn v(a: f64, b: f64) -> Vector2<f64> {
    Vector2::new(a, b)
}

/// `samples` samples of the 10 cm circle about (0.25, 0.05) at 0.2 laps/s
/// after a 0.5 s ramp, by the arm's inverse kinematics (elbow positive).
fn circle_reference(arm: &TwoLinkArm, samples: usize) -> Reference<2, 2> {
    let trajectory = Trajectory {
        path: PlanarPath::Circle { center: v(0.25, 0.05), radius: 0.1, start_angle: 0.0 },
        timing: Timing::Cruise { ramp: 0.5, rate: 0.2 },
    };
    Reference::from_inverse_kinematics(
        &trajectory,
        arm,
        |p| arm.inverse_kinematics(p, Elbow::Positive),
        |q| arm.singularity_measure(q),
        0.1,
        T,
        samples,
    )
    .unwrap()
}

/// Minimises `1/2 [e1'Q1 e1 + T² e2'Q2 e2 + tau'R tau]` at h+1 on the Taylor
/// model by assembling the quadratic from `TaylorStep::predict` and solving
/// its normal equations.
#[allow(clippy::too_many_arguments)]
fn one_step_reference_solution(
    q: Vector2<f64>,
    qd: Vector2<f64>,
    qr: Vector2<f64>,
    qdr: Vector2<f64>,
    qddr: Vector2<f64>,
    q1: Vector2<f64>,
    q2: Vector2<f64>,
    r: Vector2<f64>,
) -> Vector2<f64> {
    let step = TaylorStep::at(&arm(), &q, &qd, T).unwrap();
    let qr_next = qr + qdr * T + qddr * (0.5 * T * T);
    let qdr_next = qdr + qddr * T;
    let err = |tau: Vector2<f64>| {
        let (qn, vn) = step.predict(&q, &qd, &tau);
        (qn - qr_next, vn - qdr_next)
    };
    let (e1_0, e2_0) = err(Vector2::zeros());
    let mut l1 = Matrix2::zeros();
    let mut l2 = Matrix2::zeros();
    for j in 0..2 {
        let (a, b) = err(Vector2::ith(j, 1.0));
        l1.set_column(j, &(a - e1_0));
        l2.set_column(j, &(b - e2_0));
    }
    let (w1, w2) = (Matrix2::from_diagonal(&q1), Matrix2::from_diagonal(&(q2 * (T * T))));
    let h = l1.transpose() * w1 * l1 + l2.transpose() * w2 * l2 + Matrix2::from_diagonal(&r);
    let g = l1.transpose() * w1 * e1_0 + l2.transpose() * w2 * e2_0;
    -h.try_inverse().unwrap() * g
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn one_step_variant_is_the_exact_one_step_minimiser(
        q in (-3.0..3.0f64, 0.3..2.8f64), qd in (-2.0..2.0f64, -2.0..2.0f64),
        dq in (-0.05..0.05f64, -0.05..0.05f64), dqd in (-0.5..0.5f64, -0.5..0.5f64),
        qddr in (-5.0..5.0f64, -5.0..5.0f64),
        q1 in (0.1..100.0f64, 0.1..100.0f64), q2 in (0.0..1.0f64, 0.0..1.0f64), r in (0.0..1e-6f64, 0.0..1e-6f64),
    ) {
        let (q, qd) = (v(q.0, q.1), v(qd.0, qd.1));
        let (qr, qdr, qddr) = (q + v(dq.0, dq.1), qd + v(dqd.0, dqd.1), v(qddr.0, qddr.1));
        let (q1, q2, r) = (v(q1.0, q1.1), v(q2.0, q2.1), v(r.0, r.1));
        let law = Mpc33::new(arm(), Mpc33Variant::OneStepMinimiser, q1, q2, r, T).unwrap();
        let tau = law.torque(&q, &qd, &qr, &qdr, &qddr).unwrap();
        let expected = one_step_reference_solution(q, qd, qr, qdr, qddr, q1, q2, r);
        prop_assert!((tau - expected).norm() <= 1e-7 * (1.0 + expected.norm()), "{tau} vs {expected}");
        // The printed variant differs whenever there is a position error.
        let printed = Mpc33::new(arm(), Mpc33Variant::AsPrinted, q1, q2, r, T).unwrap();
        prop_assert!((printed.torque(&q, &qd, &qr, &qdr, &qddr).unwrap() - expected).norm() > 1e-6);
    }
}

/// With Q2 = R = 0 on the Taylor model: as printed, e1(h+1) = -e1(h) (a
/// sustained oscillation); the one-step minimiser gives e1(h+1) = 0.
#[test]
fn printed_law_flips_the_position_error_and_minimiser_is_deadbeat() {
    let (q, qd) = (v(0.4, 1.1), v(0.3, -0.2));
    let (qr, qdr, qddr) = (v(0.43, 1.07), v(0.25, -0.1), v(1.0, -2.0));
    let zero = Vector2::zeros();
    let step = TaylorStep::at(&arm(), &q, &qd, T).unwrap();
    let qr_next = qr + qdr * T + qddr * (0.5 * T * T);
    let e1 = q - qr;
    for (variant, expected) in [(Mpc33Variant::AsPrinted, -e1), (Mpc33Variant::OneStepMinimiser, zero)] {
        let law = Mpc33::new(arm(), variant, v(10.0, 10.0), zero, zero, T).unwrap();
        let tau = law.torque(&q, &qd, &qr, &qdr, &qddr).unwrap();
        let (qn, _) = step.predict(&q, &qd, &tau);
        assert_relative_eq!(qn - qr_next, expected, epsilon = 1e-12);
    }
}

#[test]
fn invalid_weights_are_rejected() {
    let zero = Vector2::zeros();
    let bad = [
        Mpc33::new(arm(), Mpc33Variant::AsPrinted, zero, zero, zero, T).err(),
        Mpc33::new(arm(), Mpc33Variant::AsPrinted, v(-1.0, 1.0), zero, zero, T).err(),
        Mpc33::new(arm(), Mpc33Variant::AsPrinted, v(1.0, 1.0), zero, zero, 0.0).err(),
    ];
    let names: Vec<String> = bad.into_iter().map(|e| e.expect("refused").name).collect();
    assert_eq!(names, ["q1[0]", "q1[0]", "period"]);
    assert!(ComputedTorque::new(arm(), v(300.0, f64::NAN), v(20.0, 20.0)).is_err());
}

/// On the nominal plant without saturation, CTC makes each joint error obey
/// e'' + Kd e' + Kp e = 0. With Kp = 300, Kd = 20 the closed-form solution
/// from e(0) = e0, e'(0) = 0 is compared along the run; sample-and-hold at
/// T = 2 ms perturbs it by well under 3 % of e0 (measured: about 1 %).
#[test]
fn ctc_error_follows_the_closed_form_second_order_response() {
    let arm = arm();
    let reference = circle_reference(&arm, 500);
    let offset = v(0.03, -0.03);
    let settings = PlantSettings::new(T, 10, v(1e3, 1e3));
    let mut plant = Plant::new(arm, settings, reference.at(0).q + offset, Vector2::zeros()).unwrap();
    let mut ctc = ComputedTorque::new(arm, v(300.0, 300.0), v(20.0, 20.0)).unwrap();
    let mut rows = Vec::new();
    for k in 0..500 {
        let (q, qd) = plant.state();
        let tau = <ComputedTorque<_, 2> as Controller<2, 2>>::step(
            &mut ctc,
            k,
            &JointState { q, qd },
            &reference.window(k, 1),
        )
        .unwrap()
        .torque;
        plant.step(&tau).unwrap();
        rows.push((k as f64 * T, q));
    }
    let (kp, kd): (f64, f64) = (300.0, 20.0);
    let (zeta_w, wd) = (kd / 2.0, (kp - kd * kd / 4.0).sqrt());
    let closed_form = |t: f64| (-zeta_w * t).exp() * ((wd * t).cos() + zeta_w / wd * (wd * t).sin());
    let mut worst: f64 = 0.0;
    for (k, (t, q)) in rows.iter().enumerate() {
        let e = reference.at(k).q - q;
        let expected = -offset * closed_form(*t);
        worst = worst.max((e - expected).abs().max() / 0.03);
    }
    assert!(worst < 0.03, "largest deviation {worst} of e0");
}

/// CTC with limits: the commanded acceleration is the closed form of the
/// one-step clamps where a limit binds, the law itself where none does.
#[test]
fn ctc_with_limits_clamps_the_acceleration_one_period_ahead() {
    use cesmpc_model::{Dynamics, JointLimits};
    let arm = arm();
    let limits = JointLimits {
        lower: v(-1.0, -2.0),
        upper: v(1.0, 2.0),
        velocity: v(2.0, 3.0),
        ..JointLimits::torque_only(v(10.0, 1.0))
    };
    let gains = (v(300.0, 300.0), v(20.0, 20.0));
    let mut plain = ComputedTorque::new(arm, gains.0, gains.1).unwrap();
    let mut limited = ComputedTorque::new(arm, gains.0, gains.1).unwrap().with_limits(limits, T).unwrap();
    let sample = |q: Vector2<f64>, qd: Vector2<f64>, qdd: Vector2<f64>| cesmpc_control::ReferenceSample {
        q,
        qd,
        qdd,
        position: Vector2::zeros(),
        tangent: Vector2::x(),
    };
    let torque = |ctc: &mut ComputedTorque<TwoLinkArm, 2>, state: JointState<2>, r| {
        let reference = Reference::from_samples(T, vec![r]).unwrap();
        <ComputedTorque<_, 2> as Controller<2, 2>>::step(ctc, 0, &state, &reference.window(0, 1)).unwrap().torque
    };
    // Far from every limit: the same torque, bit for bit.
    let state = JointState { q: v(0.1, 0.2), qd: v(0.3, -0.2) };
    let r = sample(v(0.12, 0.18), v(0.3, -0.1), v(1.0, -1.0));
    assert_eq!(torque(&mut plain, state, r), torque(&mut limited, state, r));
    // Joint 1 at 1.9 rad/s asked to speed up: at 2 rad/s one period on.
    // Joint 2 0.0001 rad below its upper limit at rest, asked to go on: there
    // one period on (v = 2 (upper - q) / T²).
    let state = JointState { q: v(0.0, 2.0 - 1e-4), qd: v(1.9, 0.0) };
    let r = sample(v(0.5, 2.5), v(3.0, 1.0), v(0.0, 0.0));
    let expected = v((2.0 - 1.9) / T, 2.0 * 1e-4 / (T * T));
    assert_relative_eq!(
        torque(&mut limited, state, r),
        arm.inverse_dynamics(&state.q, &state.qd, &expected),
        max_relative = 1e-12
    );
    // A joint beyond its speed limit is braked back to it.
    let state = JointState { q: v(0.0, 0.0), qd: v(-2.5, 0.0) };
    let r = sample(v(-0.5, 0.0), v(-3.0, 0.0), v(0.0, 0.0));
    let tau = torque(&mut limited, state, r);
    let v1 = (-2.0 + 2.5) / T;
    let v2 = 300.0 * 0.0 + 20.0 * 0.0;
    assert_relative_eq!(tau, arm.inverse_dynamics(&state.q, &state.qd, &v(v1, v2)), max_relative = 1e-12);
    let bad = JointLimits { velocity: v(0.0, 1.0), ..limits };
    assert!(ComputedTorque::new(arm, gains.0, gains.1).unwrap().with_limits(bad, T).is_err());
    assert!(ComputedTorque::new(arm, gains.0, gains.1).unwrap().with_limits(limits, 0.0).is_err());
}

/// The weights' check at the edge of the law's definition: a joint with
/// `q1/4 + q2 > 0` or `r > 0` is defined (`q1 = 4` alone, `q2 = 1` alone,
/// `r` alone), one with all three zero is not.
#[test]
fn the_mpc33_weights_are_checked_joint_by_joint() {
    use cesmpc_baselines::validate_mpc33_weights;
    let zero = Vector2::zeros();
    assert!(validate_mpc33_weights(&v(4.0, 4.0), &zero, &zero, T).is_ok());
    assert!(validate_mpc33_weights(&zero, &v(1.0, 1.0), &zero, T).is_ok());
    assert!(validate_mpc33_weights(&zero, &zero, &v(1e-8, 1e-8), T).is_ok());
    let refused = validate_mpc33_weights(&v(4.0, 0.0), &v(1.0, 0.0), &zero, T).expect_err("joint 2 undefined");
    assert_eq!(refused.name, "q1[1]");
}

/// Each baseline is named as its tables show it, and CTC cancels a
/// disturbance estimate as it cancels the modelled dynamics: the torque
/// moves by exactly `-τ_d`; a non-finite estimate is refused.
#[test]
fn the_baselines_are_named_and_ctc_cancels_the_disturbance() {
    let zero = Vector2::zeros();
    let mut ctc = ComputedTorque::new(arm(), v(300.0, 300.0), v(20.0, 20.0)).unwrap();
    assert_eq!(Controller::<2, 2>::name(&ctc), "ctc");
    for (variant, name) in
        [(Mpc33Variant::AsPrinted, "mpc33-printed"), (Mpc33Variant::OneStepMinimiser, "mpc33-one-step")]
    {
        let mpc = Mpc33::new(arm(), variant, v(1.0, 1.0), zero, zero, T).unwrap();
        assert_eq!(Controller::<2, 2>::name(&mpc), name);
    }
    let arm = arm();
    let reference = circle_reference(&arm, 3);
    let state = JointState { q: reference.at(0).q + v(0.01, -0.02), qd: v(0.1, 0.0) };
    let window = reference.window(0, 1);
    let without = ctc.step(0, &state, &window).unwrap().torque;
    let d = v(0.7, -0.2);
    Controller::<2, 2>::set_disturbance(&mut ctc, &d).unwrap();
    let with = ctc.step(0, &state, &window).unwrap().torque;
    assert!((with - (without - d)).amax() < 1e-12, "{with} against {}", without - d);
    assert!(Controller::<2, 2>::set_disturbance(&mut ctc, &v(f64::NAN, 0.0)).is_err());
}
