//! The terminal set inside the state limits: the shrunk `Ω` lies inside the
//! position and speed limits around every reference sample (its support
//! along each coordinate, and points on its boundary), the local law keeps
//! it invariant, its certificate holds by an independent check, and it is
//! the largest level set that fits; loose limits leave the set unchanged.

use cesmpc_lmi::{
    CERTIFICATE_TOLERANCE, LmiError, TerminalDesign, TerminalMethod, TerminalSet, TerminalSetProblem,
    terminal_ingredients, terminal_ingredients_within,
};
use cesmpc_model::{JointLimits, Vector};
use nalgebra::{DMatrix, DVector, Vector2};
use proptest::prelude::*;

use crate::paper::{arm, circle_samples};

const T: f64 = 0.002;

type Samples = Vec<(Vector<2>, Vector<2>, Vector<2>)>;

/// The default circle's first 2.2 s.
fn samples() -> Samples {
    circle_samples(T, 1100)
}

fn design(samples: &Samples) -> TerminalDesign<'_, 2> {
    TerminalDesign {
        period: T,
        q1: Vector2::repeat(10.0),
        q2: Vector2::zeros(),
        torque_limit: Vector2::new(10.0, 1.0),
        reference: samples,
        method: TerminalMethod::MaxVolume,
    }
}

/// Limits `lower`/`upper` around the reference's range by the given
/// distances, speed limits above its largest speeds by the given room.
fn limits_around(samples: &Samples, below: [f64; 2], above: [f64; 2], faster: [f64; 2]) -> JointLimits<2> {
    let fold = |f: &dyn Fn(&(Vector<2>, Vector<2>, Vector<2>)) -> f64, init: f64, g: fn(f64, f64) -> f64| {
        samples.iter().map(f).fold(init, g)
    };
    JointLimits {
        lower: Vector2::new(
            fold(&|s| s.0[0], f64::INFINITY, f64::min) - below[0],
            fold(&|s| s.0[1], f64::INFINITY, f64::min) - below[1],
        ),
        upper: Vector2::new(
            fold(&|s| s.0[0], f64::NEG_INFINITY, f64::max) + above[0],
            fold(&|s| s.0[1], f64::NEG_INFINITY, f64::max) + above[1],
        ),
        velocity: Vector2::new(
            fold(&|s| s.1[0].abs(), 0.0, f64::max) + faster[0],
            fold(&|s| s.1[1].abs(), 0.0, f64::max) + faster[1],
        ),
        ..JointLimits::torque_only(Vector2::new(10.0, 1.0))
    }
}

/// The double integrator's `A`, `B`, `Q`, `R` (its `v_max` plays no part in
/// the decrease inequality).
fn plant() -> TerminalSetProblem {
    TerminalSetProblem::double_integrator(T, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[1.0, 1.0]).unwrap()
}

/// Checks the set against the limits around every sample, its invariance
/// under the local law and its certificate; returns the largest ratio of
/// a coordinate's support to its room (1 when a coordinate is tight).
fn check(set: &TerminalSet, limits: &JointLimits<2>, samples: &Samples, seed: u64) -> f64 {
    let s = set.p.clone().try_inverse().unwrap();
    // Room of each coordinate, computed here.
    let mut room = [f64::INFINITY; 4];
    for (q, qd, _) in samples {
        for j in 0..2 {
            room[j] = room[j].min((q[j] - limits.lower[j]).min(limits.upper[j] - q[j]));
            room[2 + j] = room[2 + j].min(limits.velocity[j] - qd[j].abs());
        }
    }
    let ratio = (0..4).map(|i| s[(i, i)].sqrt() / room[i]).fold(0.0, f64::max);
    assert!(ratio <= 1.0 + 1e-9, "support beyond the room: {ratio}");
    // Points on the boundary of Ω: δ = L u, S = L Lᵀ, |u| = 1.
    let l = s.clone().cholesky().unwrap().l();
    let problem = plant();
    let closed = &problem.a + &problem.b * &set.h;
    let mut state = seed | 1;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..200 {
        let u = DVector::from_fn(4, |_, _| uniform()).normalize();
        let delta = &l * u;
        let after = &closed * &delta;
        assert!((after.transpose() * &set.p * &after)[(0, 0)] <= 1.0 + 1e-9, "the local law leaves Ω");
        for (q, qd, _) in samples.iter().step_by(50) {
            let (q, qd) = (q + Vector2::new(delta[0], delta[1]), qd + Vector2::new(delta[2], delta[3]));
            assert!(limits.contains(&q, &qd), "a point of Ω leaves the limits: {q:?}, {qd:?}");
        }
    }
    // The decrease inequality, by an independent check.
    let d = closed.transpose() * &set.p * &closed - &set.p + &problem.q + set.h.transpose() * &problem.r * &set.h;
    let d: DMatrix<f64> = (&d + d.transpose()) * 0.5;
    let worst = d.symmetric_eigen().eigenvalues.max() / set.p.clone().symmetric_eigen().eigenvalues.max();
    assert!(worst <= CERTIFICATE_TOLERANCE, "decrease inequality: {worst:e}");
    ratio
}

#[test]
fn loose_limits_leave_the_set_unchanged_and_a_reference_beyond_one_is_refused() {
    let samples = samples();
    let full = terminal_ingredients(&arm(), &design(&samples)).unwrap();
    let loose = limits_around(&samples, [1.0, 1.0], [1.0, 1.0], [5.0, 5.0]);
    let within = terminal_ingredients_within(&arm(), &design(&samples), &loose).unwrap();
    assert_eq!((&within.p, &within.h, &within.s), (&full.p, &full.h, &full.s));
    assert!(check(&within, &loose, &samples, 1) < 1.0);
    let slow = limits_around(&samples, [1.0, 1.0], [1.0, 1.0], [5.0, -0.01]);
    match terminal_ingredients_within(&arm(), &design(&samples), &slow) {
        Err(LmiError::OutsideLimits { joint: 1, quantity: "speed", .. }) => {}
        other => panic!("expected OutsideLimits, got {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    /// Tight limits: the shrunk set is inside them, invariant, certified,
    /// and as large as they allow (some coordinate at its room).
    #[test]
    fn the_terminal_set_lies_inside_the_state_limits(
        below in prop::array::uniform2(0.002f64..0.2),
        above in prop::array::uniform2(0.002f64..0.2),
        faster in prop::array::uniform2(0.02f64..2.0),
        seed in any::<u64>(),
    ) {
        let samples = samples();
        let limits = limits_around(&samples, below, above, faster);
        let set = terminal_ingredients_within(&arm(), &design(&samples), &limits).unwrap();
        let ratio = check(&set, &limits, &samples, seed);
        let full = terminal_ingredients(&arm(), &design(&samples)).unwrap();
        if (&set.p, &set.h) == (&full.p, &full.h) {
            prop_assert!(ratio <= 1.0);
        } else {
            prop_assert!(ratio > 1.0 - 1e-6, "shrunk further than needed: {}", ratio);
        }
    }
}
