//! The acceleration bound derived from the torque limits.

use cesmpc_lmi::{
    LmiError, OperatingRegion, TerminalDesign, TerminalMethod, terminal_ingredients, v_max_from_torque_limits,
};
use cesmpc_model::Dynamics;
use nalgebra::{DMatrix, Vector2};

use crate::paper::{arm, circle_samples};
use proptest::prelude::*;

fn region(position_margin: f64, velocity_margin: f64) -> OperatingRegion<2> {
    OperatingRegion { samples: circle_samples(0.01, 551), position_margin, velocity_margin, safety: 0.9 }
}

/// On the paper's arm joint 2 binds: its limit is 1 N m, the gravity torque
/// on it up to 0.49 N m and the second row of M sums to at most 0.03 kg m²,
/// so v_max is about 15 rad/s² before the safety factor.
#[test]
fn paper_arm_bound_is_set_by_joint_two() {
    let v = v_max_from_torque_limits(&arm(), &region(0.1, 0.5), &Vector2::new(10.0, 1.0)).unwrap();
    assert!((v.x - v.y).abs() < 1e-12);
    assert!(v.x > 5.0 && v.x < 20.0, "{v}");
    let refused = v_max_from_torque_limits(&arm(), &region(0.1, 0.5), &Vector2::new(10.0, 0.3));
    let Err(e @ LmiError::NoMargin { joint: 1, .. }) = refused else { panic!("expected no margin, got {refused:?}") };
    let msg = e.to_string();
    let (start, end) = ("no acceleration margin: joint 2: the reference torque ", " N m reaches the limit 0.3 N m");
    assert!(msg.starts_with(start) && msg.ends_with(end), "{msg}");
}

/// The largest Euclidean norm of `(δ_i, δ_j)` over `{δᵀ S⁻¹ δ <= 1}`: the
/// square root of the larger eigenvalue of that 2 x 2 block of `S`, in
/// closed form.
fn extent(s: &DMatrix<f64>, i: usize, j: usize) -> f64 {
    let (a, b, d) = (s[(i, i)], s[(i, j)], s[(j, j)]);
    (0.5 * (a + d) + (0.25 * (a - d).powi(2) + b * b).sqrt()).sqrt()
}

/// The local law's largest input over the designed set is within the
/// acceleration bound proved over the set's own extent, by the
/// maximum-volume SDP and the LQR, for designs whose set from the first
/// guess of the extent (0.05 rad, 1 rad/s) reaches beyond it in position
/// and speed (weights 10 and 1e-3), in position only (0.1 and 1: that set
/// takes inputs of 19.17 rad/s² where 18.80 are proved), in speed only
/// (1000 and 1e-3, torque limits 100 and 10 N m), or in neither (1000
/// and 1): the bound holds wherever the local law acts.
#[test]
fn the_local_laws_inputs_are_within_the_bound_proved_over_the_sets_extent() {
    let samples = circle_samples(0.002, 200);
    let designs =
        [(10.0, 1e-3, [10.0, 1.0]), (0.1, 1.0, [10.0, 1.0]), (1000.0, 1e-3, [100.0, 10.0]), (1000.0, 1.0, [10.0, 1.0])];
    for (q1, q2, torque_limit) in designs {
        for method in [TerminalMethod::MaxVolume, TerminalMethod::Lqr { r: 1e-4 }] {
            let design = TerminalDesign {
                period: 0.002,
                q1: Vector2::repeat(q1),
                q2: Vector2::repeat(q2),
                torque_limit: Vector2::from(torque_limit),
                reference: &samples,
                method,
            };
            let set = terminal_ingredients(&arm(), &design).unwrap();
            let (position, velocity) = (extent(&set.s, 0, 1), extent(&set.s, 2, 3));
            let region = OperatingRegion {
                samples: samples.clone(),
                position_margin: position,
                velocity_margin: velocity,
                safety: 0.9,
            };
            let proved = v_max_from_torque_limits(&arm(), &region, &design.torque_limit).unwrap();
            let inputs = &set.diagnostics.max_input;
            let context = format!(
                "q1 {q1}, q2 {q2}, limits {torque_limit:?}, {method:?}: extent {position} rad, {velocity} rad/s"
            );
            assert!(
                (0..2).all(|j| inputs[j] <= proved[j] * (1.0 + 1e-9)),
                "{context}: inputs {inputs:?}, bound {proved}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any state of the region's box around a reference sample, with any
    /// |v_k| <= v_max, gives a local-law torque within the limits.
    #[test]
    fn local_law_torque_stays_within_limits(
        k in 0usize..551, dq in (-0.1..0.1f64, -0.1..0.1f64), dqd in (-0.5..0.5f64, -0.5..0.5f64),
        v in (-1.0..1.0f64, -1.0..1.0f64),
    ) {
        let arm = arm();
        let region = region(0.1, 0.5);
        let limits = Vector2::new(10.0, 1.0);
        let v_max = v_max_from_torque_limits(&arm, &region, &limits).unwrap();
        let (q, qd, qdd) = region.samples[k];
        let (q, qd) = (q + Vector2::new(dq.0, dq.1), qd + Vector2::new(dqd.0, dqd.1));
        let accel = qdd + Vector2::new(v.0 * v_max.x, v.1 * v_max.y);
        let tau = arm.inverse_dynamics(&q, &qd, &accel);
        prop_assert!(tau.x.abs() <= limits.x && tau.y.abs() <= limits.y, "{tau}");
    }
}

/// The bound of every sample on its own: `min_j (limit_j - torque_j) /
/// gain_j` of the model's torque bound over the sample's region.
fn brute_force(arm: &cesmpc_model::TwoLinkArm, region: &OperatingRegion<2>, limits: &Vector2<f64>) -> f64 {
    use cesmpc_model::TorqueBounds;
    let mut alpha = f64::INFINITY;
    for (q, qd, qdd) in &region.samples {
        let b = arm.torque_bound(q, qd, qdd, region.position_margin, region.velocity_margin);
        for j in 0..2 {
            alpha = alpha.min((limits[j] - b.torque[j]) / b.gain[j]);
        }
    }
    alpha
}

/// `count` samples at rest that creep towards more gravity torque.
fn creeping(count: u32) -> Vec<(Vector2<f64>, Vector2<f64>, Vector2<f64>)> {
    (0..count).map(|k| (Vector2::new(0.3 - 0.0002 * f64::from(k), 0.5), Vector2::zeros(), Vector2::zeros())).collect()
}

/// The blocks skip work, never a sample: the bound equals the minimum over
/// every sample bound alone (up to the rounding down of each quotient),
/// times the safety factor. Checked on the circle, and on a reference that
/// creeps towards more gravity torque so that the binding sample is in the
/// last block, under limits 0.02 N m above its torque that leave under
/// 1 rad/s² in the first block too (a block bound that is not a lower
/// bound, or a pruning that stops after the first block, then gives too
/// large a v_max).
#[test]
fn the_bound_is_the_minimum_over_every_sample() {
    use cesmpc_model::TorqueBounds;
    let arm = arm();
    let at_rest = |samples| OperatingRegion { samples, position_margin: 0.0, velocity_margin: 0.0, safety: 0.9 };
    let creep = at_rest(creeping(100));
    let (q, qd, qdd) = creep.samples[99];
    let tight = arm.torque_bound(&q, &qd, &qdd, 0.0, 0.0).torque + Vector2::repeat(0.02);
    assert!(brute_force(&arm, &at_rest(creeping(cesmpc_lmi::BLOCK as u32)), &tight) < 1.0);
    for (region, limits) in [(region(0.1, 0.5), Vector2::new(10.0, 1.0)), (creep, tight)] {
        let v = v_max_from_torque_limits(&arm, &region, &limits).unwrap();
        let expected = brute_force(&arm, &region, &limits) * region.safety;
        assert!((v.x - expected).abs() <= 1e-12 * expected, "{} vs {expected}", v.x);
    }
}

/// A block's coarse bound covers every sample of the block, not only the
/// region around its middle one: one heavy sample (the arm horizontal,
/// q1 = 0) at the start of the sixth block among light ones (q1 = 1.2)
/// binds, while the first block (q1 = 0.6) gives the lowest bound of the
/// others; then one sample heavy by its acceleration alone (25 rad/s²). A
/// block bound from a region grown by less than the block's spread of
/// positions or accelerations would leave the sixth block unrefined and
/// give the first's.
#[test]
fn a_binding_sample_away_from_its_blocks_middle_is_found() {
    use cesmpc_model::TorqueBounds;
    let arm = arm();
    let sample = |q1: f64, qdd: f64| (Vector2::new(q1, 0.3), Vector2::zeros(), Vector2::new(qdd, 0.0));
    let first_block = |k: usize| if k < cesmpc_lmi::BLOCK { 0.6 } else { 1.2 };
    let heavy = 5 * cesmpc_lmi::BLOCK;
    // Heavy by its position (the spread of q in its block), then by its
    // acceleration alone (the spread of q'').
    for heavy_sample in [sample(0.0, 0.5), sample(1.2, 25.0)] {
        let mut samples: Vec<_> =
            (0..64).map(|k| sample(first_block(k), if k % 2 == 0 { 0.5 } else { -0.5 })).collect();
        samples[heavy] = heavy_sample;
        let (q, qd, qdd) = heavy_sample;
        let limits = arm.torque_bound(&q, &qd, &qdd, 0.02, 0.1).torque + Vector2::repeat(0.05);
        for (position_margin, velocity_margin) in [(0.0, 0.0), (0.02, 0.1)] {
            let region = OperatingRegion { samples: samples.clone(), position_margin, velocity_margin, safety: 1.0 };
            let v = v_max_from_torque_limits(&arm, &region, &limits).unwrap();
            let expected = brute_force(&arm, &region, &limits);
            assert!((v.x - expected).abs() <= 1e-12 * expected, "{} vs {expected}", v.x);
        }
    }
}

/// A region that cannot be used is refused naming the field: a margin that
/// is negative or not finite, a safety factor outside (0, 1], no samples.
#[test]
fn bad_regions_are_refused_naming_the_field() {
    let limits = Vector2::new(10.0, 1.0);
    let refused = |edit: &dyn Fn(&mut OperatingRegion<2>)| {
        let mut region = region(0.1, 0.5);
        edit(&mut region);
        match v_max_from_torque_limits(&arm(), &region, &limits) {
            Err(LmiError::InvalidParameter(e)) => e.name,
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(refused(&|r| r.position_margin = -0.1), "position_margin");
    assert_eq!(refused(&|r| r.velocity_margin = f64::NAN), "velocity_margin");
    for safety in [0.0, 1.5, f64::NAN] {
        assert_eq!(refused(&|r| r.safety = safety), "safety", "{safety}");
    }
    assert_eq!(refused(&|r| r.samples.clear()), "samples");
    let mut region = region(0.1, 0.5);
    region.safety = 1.0;
    assert!(v_max_from_torque_limits(&arm(), &region, &limits).is_ok(), "a safety of 1 is allowed");
}
