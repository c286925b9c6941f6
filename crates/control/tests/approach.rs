//! The approach from a resting posture to the path: a quintic in each joint,
//! as short as the limits allow, continuous into the path, refused where it
//! cannot be kept within them.

use approx::assert_relative_eq;
use cesmpc_contour::Timing;
use cesmpc_control::{ApproachSettings, Reference, ReferenceError};
use cesmpc_model::{JointLimits, Kinematics, TwoLinkArm};
use nalgebra::Vector2;
use proptest::prelude::*;

use crate::reference::{arm, circle_reference};

const PERIOD: f64 = 0.002;

/// The paper's circle from rest (the smoothstep ramp: q_r' = q_r'' = 0 at
/// the start), 500 samples.
fn path_reference(arm: &TwoLinkArm) -> Reference<2, 2> {
    circle_reference(arm, Timing::Cruise { ramp: 0.5, rate: 0.2 }, PERIOD, 500)
}

/// A circle from the middle of a fast ramp on: its first sample moving and
/// accelerating.
fn moving_reference(arm: &TwoLinkArm) -> Reference<2, 2> {
    let ramping = circle_reference(arm, Timing::Cruise { ramp: 0.1, rate: 0.5 }, PERIOD, 100);
    Reference::from_samples(PERIOD, ramping.samples()[25..].to_vec()).unwrap()
}

fn limits() -> JointLimits<2> {
    JointLimits {
        lower: Vector2::new(-3.0, -3.0),
        upper: Vector2::new(3.0, 3.0),
        velocity: Vector2::new(2.0, 4.0),
        ..JointLimits::torque_only(Vector2::new(10.0, 10.0))
    }
}

/// The rest-to-rest quintic's duration in closed form: the larger of
/// `15/8 |Δq| / (f v)` and `sqrt(10/√3 |Δq| / a)` over the joints.
fn closed_form_duration(h: Vector2<f64>, limits: &JointLimits<2>, s: &ApproachSettings) -> f64 {
    (0..2)
        .map(|j| {
            (15.0 / 8.0 * h[j].abs() / (s.speed_fraction * limits.velocity[j]))
                .max((10.0 / 3f64.sqrt() * h[j].abs() / s.acceleration).sqrt())
        })
        .fold(0.0, f64::max)
}

#[test]
fn approach_starts_at_rest_and_joins_the_path_within_its_bounds() {
    let arm = arm();
    let reference = path_reference(&arm);
    let first = reference.samples()[0];
    let start = first.q + Vector2::new(0.8, -1.1);
    let settings = ApproachSettings::default();
    let with = reference.with_approach(&start, &limits(), &settings, &arm).unwrap();
    let k_a = with.approach_steps();
    let s = with.samples();
    // As long as the closed form says (rounded up to a period), no longer.
    let duration = closed_form_duration(first.q - start, &limits(), &settings);
    assert_eq!(k_a, (duration / PERIOD).ceil() as usize, "T_a = {duration} s");
    assert_eq!(&s[k_a..], reference.samples(), "the path follows, unchanged");
    assert_eq!(s.len(), reference.len() + k_a);
    assert_eq!((s[0].q, s[0].qd, s[0].qdd), (start, Vector2::zeros(), Vector2::zeros()));
    // q' and q'' are the derivatives of q and q' (central differences),
    // across the junction too.
    for k in 1..k_a + 5 {
        let qd_fd = (s[k + 1].q - s[k - 1].q) / (2.0 * PERIOD);
        let qdd_fd = (s[k + 1].qd - s[k - 1].qd) / (2.0 * PERIOD);
        assert_relative_eq!(qd_fd, s[k].qd, epsilon = 1e-4);
        assert_relative_eq!(qdd_fd, s[k].qdd, epsilon = 2e-2);
    }
    let peak_speed = |j: usize| s[..k_a].iter().map(|x| x.qd[j].abs()).fold(0.0, f64::max);
    let peak_acceleration = |j: usize| s[..k_a].iter().map(|x| x.qdd[j].abs()).fold(0.0, f64::max);
    for j in 0..2 {
        assert!(peak_speed(j) <= settings.speed_fraction * limits().velocity[j] + 1e-12);
        assert!(peak_acceleration(j) <= settings.acceleration + 1e-12);
    }
    // Joint 1's speed sets the duration (15/8 * 0.8 / 1 = 1.5 s): it reaches
    // its bound; joint 2 (sqrt(10/√3 * 1.1 / 3) = 1.46 s) comes close to its.
    assert_relative_eq!(peak_speed(0), settings.speed_fraction * limits().velocity[0], max_relative = 1e-4);
    assert!(peak_acceleration(1) > 0.9 * settings.acceleration, "{}", peak_acceleration(1));
    for x in &s[..k_a] {
        assert_relative_eq!(x.position, arm.position(&x.q), epsilon = 1e-15);
        assert_eq!(x.tangent, first.tangent);
    }
}

#[test]
fn a_slow_limit_sets_the_duration_and_an_approach_is_replaced_not_added() {
    let arm = arm();
    let reference = path_reference(&arm);
    let start = reference.samples()[0].q + Vector2::new(0.4, 0.1);
    let slow = JointLimits { velocity: Vector2::new(0.2, 4.0), ..limits() };
    let settings = ApproachSettings { speed_fraction: 0.8, acceleration: 10.0 };
    let with = reference.with_approach(&start, &slow, &settings, &arm).unwrap();
    // 15/8 * 0.4 / 0.16 = 4.6875 s: speed-bound.
    assert_eq!(with.approach_steps(), (4.6875 / PERIOD).ceil() as usize);
    let peak = with.samples()[..with.approach_steps()].iter().map(|x| x.qd[0].abs()).fold(0.0, f64::max);
    // The peak of the quintic, slowed by rounding T_a up to whole periods.
    let rounded = with.approach_steps() as f64 * PERIOD;
    assert_relative_eq!(peak, 0.16 * 4.6875 / rounded, max_relative = 1e-7);
    // Again from the same start: the same reference; from the path's own
    // first sample: the path alone.
    assert_eq!(with.with_approach(&start, &slow, &settings, &arm).unwrap(), with);
    let none = with.with_approach(&reference.samples()[0].q, &slow, &settings, &arm).unwrap();
    assert_eq!((none.approach_steps(), none.samples()), (0, reference.samples()));
}

#[test]
fn bad_starts_and_settings_are_refused() {
    let arm = arm();
    let reference = path_reference(&arm);
    let ok = ApproachSettings::default();
    let q0 = reference.samples()[0].q;
    let outside = Vector2::new(q0[0], 3.5);
    match reference.with_approach(&outside, &limits(), &ok, &arm) {
        Err(ReferenceError::JointLimit { joint: 1, value, .. }) => assert_eq!(value.to_bits(), 3.5f64.to_bits()),
        other => panic!("expected JointLimit, got {other:?}"),
    }
    let nan = Vector2::new(f64::NAN, 0.0);
    assert!(matches!(reference.with_approach(&nan, &limits(), &ok, &arm), Err(ReferenceError::InvalidParameter(_))));
    for bad in [
        ApproachSettings { speed_fraction: 0.0, ..ok },
        ApproachSettings { speed_fraction: 1.5, ..ok },
        ApproachSettings { speed_fraction: f64::NAN, ..ok },
        ApproachSettings { acceleration: 0.0, ..ok },
        ApproachSettings { acceleration: f64::INFINITY, ..ok },
    ] {
        match reference.with_approach(&q0, &limits(), &bad, &arm) {
            Err(ReferenceError::InvalidParameter(e)) => assert!(e.name.starts_with("approach."), "{e:?}"),
            other => panic!("{bad:?}: expected InvalidParameter, got {other:?}"),
        }
    }
    let inverted = JointLimits { lower: Vector2::new(1.0, -3.0), upper: Vector2::new(0.0, 3.0), ..limits() };
    assert!(matches!(reference.with_approach(&q0, &inverted, &ok, &arm), Err(ReferenceError::InvalidParameter(_))));
}

/// A path whose first sample moves faster than the approach may: the approach
/// ends at that speed, and never exceeds it or the fraction of the limit.
#[test]
fn an_approach_to_a_moving_start_ends_at_its_speed() {
    let arm = arm();
    let reference = moving_reference(&arm);
    assert!(reference.samples()[0].qd.norm() > 0.1 && reference.samples()[0].qdd.norm() > 1.0);
    let first = reference.samples()[0];
    let start = first.q + Vector2::new(-0.3, 0.2);
    let settings = ApproachSettings::default();
    let with = reference.with_approach(&start, &limits(), &settings, &arm).unwrap();
    let s = with.samples();
    let k_a = with.approach_steps();
    for j in 0..2 {
        let bound = (settings.speed_fraction * limits().velocity[j]).max(first.qd[j].abs());
        assert!(s[..k_a].iter().all(|x| x.qd[j].abs() <= bound * (1.0 + 1e-9)));
    }
    // The last approach interval ends at the path's (q, q', q''): the
    // trapezoid rule over it (the jerk jumps at the junction, so central
    // differences across it would not tell).
    let (a, b) = (s[k_a - 1], s[k_a]);
    let dq = (a.qd + b.qd) * (0.5 * PERIOD) - (b.qdd - a.qdd) * (PERIOD * PERIOD / 12.0);
    assert_relative_eq!(b.q - a.q, dq, epsilon = 1e-9);
    assert_relative_eq!(b.qd - a.qd, (a.qdd + b.qdd) * (0.5 * PERIOD), epsilon = 1e-6);
}

/// Where no duration keeps the approach within a limit, it is refused
/// naming that limit, and the durations tried (200 lengthenings, to 17 000
/// times the first) cost little: each stops at its first sample beyond
/// the limit. A joint starts above the path's first sample, which moves
/// up and accelerates: the quintic comes down past it and turns, and
/// leaves the range just below and 1 rad above that sample further the
/// longer it takes (its excursions grow with `q_r' T_a` and
/// `q_r'' T_a²`).
#[test]
fn an_approach_that_no_duration_keeps_within_a_limit_is_refused_quickly() {
    let arm = arm();
    let reference = moving_reference(&arm);
    let first = reference.samples()[0];
    let j = if first.qd[0] > 0.0 { 0 } else { 1 };
    assert!(first.qd[j] > 0.1, "{}", first.qd);
    let mut tight = limits();
    tight.lower[j] = first.q[j] - 1e-4;
    tight.upper[j] = first.q[j] + 1.0;
    let mut start = first.q;
    start[j] += 0.2;
    let clock = std::time::Instant::now();
    let refused = reference.with_approach(&start, &tight, &ApproachSettings::default(), &arm);
    let elapsed = clock.elapsed().as_secs_f64();
    match refused {
        Err(ReferenceError::JointLimit { joint, value, lower, upper, .. }) => {
            assert!(joint == j && !(lower..=upper).contains(&value), "joint {joint}: {value} in [{lower}, {upper}]");
        }
        other => panic!("expected the lower limit of joint {j}, got {other:?}"),
    }
    assert!(elapsed < 1.0, "{elapsed} s");
}

/// Where the acceleration bound sets the duration (a joint moving 0.8 rad
/// at 0.5 rad/s², its speed limits far), it is the rest-to-rest quintic's:
/// `sqrt(10/√3 |Δq| / a)`, 3.04 s, rounded up to a period.
#[test]
fn the_acceleration_bound_sets_the_duration_where_it_binds() {
    let arm = arm();
    let reference = path_reference(&arm);
    let first = reference.samples()[0];
    let start = first.q + Vector2::new(0.8, 0.1);
    let fast = JointLimits { velocity: Vector2::new(50.0, 50.0), ..limits() };
    let settings = ApproachSettings { speed_fraction: 0.8, acceleration: 0.5 };
    let with = reference.with_approach(&start, &fast, &settings, &arm).unwrap();
    let duration = closed_form_duration(first.q - start, &fast, &settings);
    assert_relative_eq!(duration, (10.0 / 3f64.sqrt() * 0.8 / 0.5f64).sqrt(), max_relative = 1e-15);
    assert_eq!(with.approach_steps(), (duration / PERIOD).ceil() as usize, "T_a = {duration} s");
}

/// The quintic from `(q0, 0, 0)` to `(q1, v1, a1)` over `t1`, from its six
/// boundary conditions solved as a linear system (a second formulation of
/// the closed form): `(q, q', q'')` at `t`.
fn quintic_by_solve(q0: f64, (q1, v1, a1): (f64, f64, f64), t1: f64, t: f64) -> (f64, f64, f64) {
    let m = nalgebra::Matrix3::new(
        t1.powi(3),
        t1.powi(4),
        t1.powi(5),
        3.0 * t1.powi(2),
        4.0 * t1.powi(3),
        5.0 * t1.powi(4),
        6.0 * t1,
        12.0 * t1.powi(2),
        20.0 * t1.powi(3),
    );
    let c = m.lu().solve(&nalgebra::Vector3::new(q1 - q0, v1, a1)).unwrap();
    (
        q0 + c[0] * t.powi(3) + c[1] * t.powi(4) + c[2] * t.powi(5),
        3.0 * c[0] * t.powi(2) + 4.0 * c[1] * t.powi(3) + 5.0 * c[2] * t.powi(4),
        6.0 * c[0] * t + 12.0 * c[1] * t.powi(2) + 20.0 * c[2] * t.powi(3),
    )
}

/// To a moving start close by the rest-to-rest bound is too short for the
/// acceleration (85 periods, 0.01 rad away) or the speed (71 periods,
/// 0.03 rad ahead of a path moving at 0.36 and 0.16 rad/s, with no
/// acceleration bound to speak of) it must reach: the approach
/// lengthens the duration by 5 % at a time (`k ← ⌈1.05 k⌉ + 1` periods)
/// and takes the first that keeps every sample within the position range,
/// the speed bound `max(f v, |q_r'|)` and the acceleration bound
/// `max(a, |q_r''|)`: the same as a search over that sequence with the
/// quintic solved from its boundary conditions.
#[test]
fn the_approach_takes_the_first_lengthened_duration_within_its_bounds() {
    let arm = arm();
    let reference = moving_reference(&arm);
    let first = reference.samples()[0];
    let cases = [
        (Vector2::new(0.01, -0.01), ApproachSettings { speed_fraction: 0.5, acceleration: 2.0 }),
        (Vector2::new(0.03, 0.03), ApproachSettings { speed_fraction: 0.2, acceleration: 1e3 }),
    ];
    for (offset, settings) in cases {
        let start = first.q + offset;
        let lim = limits();
        let within = |steps: usize| {
            let t1 = steps as f64 * PERIOD;
            (0..steps).all(|k| {
                (0..2).all(|j| {
                    let (q, qd, qdd) =
                        quintic_by_solve(start[j], (first.q[j], first.qd[j], first.qdd[j]), t1, k as f64 * PERIOD);
                    let speed = (settings.speed_fraction * lim.velocity[j]).max(first.qd[j].abs());
                    let acceleration = settings.acceleration.max(first.qdd[j].abs());
                    lim.position_within(j, q)
                        && qd.abs() <= speed * (1.0 + 1e-9)
                        && qdd.abs() <= acceleration * (1.0 + 1e-9)
                })
            })
        };
        let bound = closed_form_duration(first.q - start, &lim, &settings);
        let shortest = ((bound / PERIOD) * (1.0 - 1e-12)).ceil() as usize;
        let mut expected = shortest;
        while !within(expected) {
            expected = (expected as f64 * 1.05).ceil() as usize + 1;
        }
        assert!(expected > shortest, "the case needs a lengthening ({shortest} periods fit)");
        let with = reference.with_approach(&start, &lim, &settings, &arm).unwrap();
        assert_eq!(with.approach_steps(), expected, "the rest-to-rest bound is {shortest} periods");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// From any start within the limits: at rest at the start, within every
    /// bound, and at the path's first sample one period after the last
    /// approach sample.
    #[test]
    fn any_start_within_the_limits_has_an_approach_within_its_bounds(
        d0 in -2.0f64..2.0, d1 in -2.0f64..2.0, f in 0.05f64..1.0, a in 0.5f64..20.0,
    ) {
        let arm = arm();
        let reference = path_reference(&arm);
        let first = reference.samples()[0];
        let lim = limits();
        let start = (first.q + Vector2::new(d0, d1)).zip_zip_map(&lim.lower, &lim.upper, |q, l, u| q.clamp(l, u));
        let settings = ApproachSettings { speed_fraction: f, acceleration: a };
        let with = reference.with_approach(&start, &lim, &settings, &arm).unwrap();
        let s = with.samples();
        let k_a = with.approach_steps();
        prop_assert_eq!(s[0].q, start);
        prop_assert_eq!(&s[k_a..], reference.samples());
        for x in &s[..k_a] {
            prop_assert!(lim.contains(&x.q, &x.qd));
            for j in 0..2 {
                prop_assert!(x.qd[j].abs() <= f * lim.velocity[j] * (1.0 + 1e-9));
                prop_assert!(x.qdd[j].abs() <= a * (1.0 + 1e-9));
            }
        }
        if k_a > 0 {
            // The quintic one period on from its last sample is the path's first.
            let last = s[k_a - 1];
            let predicted = last.q + last.qd * PERIOD + last.qdd * (0.5 * PERIOD * PERIOD);
            prop_assert!((predicted - first.q).abs().max() < 1e-6 * (1.0 + a));
        }
    }
}
