//! The guaranteed torque bounds against point evaluations: affine
//! operations enclose every result of their operands, and the bounds of the
//! paper's arm and of random 7-joint chains hold at random states of the
//! region (its boundary and inside), and collapse onto the point value when
//! the region is a point.

use cesmpc_model::{BallAffine, Dynamics, TorqueBounds, TwoLinkArm, TwoLinkParams, Vector};
use nalgebra::Vector2;
use proptest::prelude::*;

use crate::serial_chain::{N, chain, state};

/// A form over a 2-joint region with random coefficients, and symbols in
/// the unit ball: the value the form stands for at those symbols is
/// `linear_at(e, f) + r` for some `|r| <= err`.
fn form() -> impl Strategy<Value = BallAffine<2>> {
    (-5.0..5.0f64, prop::array::uniform2(-1.0..1.0f64), prop::array::uniform2(-1.0..1.0f64), 0.0..0.5f64)
        .prop_map(|(centre, position, velocity, err)| BallAffine::new(centre, position, velocity, err))
}

/// Symbols in the unit ball, on its boundary as often as inside.
fn symbols() -> impl Strategy<Value = ([f64; 2], [f64; 2])> {
    (unit_ball::<2>(), unit_ball::<2>()).prop_map(|(e, f)| (e.into(), f.into()))
}

/// Whether `value` is within the form at the symbols.
fn encloses(x: &BallAffine<2>, (e, f): &([f64; 2], [f64; 2]), value: f64) -> bool {
    (value - x.linear_at(e, f)).abs() <= x.err() + 1e-13 * (1.0 + value.abs())
}

/// The point `centre + margin t` (`|t| <= 1`).
fn inside<const M: usize>(centre: &Vector<M>, margin: f64, t: &Vector<M>) -> Vector<M> {
    centre + t * margin
}

fn check_bound<R: TorqueBounds<M>, const M: usize>(
    model: &R,
    centre: (&Vector<M>, &Vector<M>, &Vector<M>),
    margins: (f64, f64),
    at: (&Vector<M>, &Vector<M>),
) -> Result<(), TestCaseError> {
    let (q, qd, qdd) = centre;
    let bound = model.torque_bound(q, qd, qdd, margins.0, margins.1);
    let (qp, qdp) = (inside(q, margins.0, at.0), inside(qd, margins.1, at.1));
    let tau = model.inverse_dynamics(&qp, &qdp, qdd);
    let m = model.mass_matrix(&qp);
    for j in 0..M {
        // The point evaluation's own rounding: a few ulps of its terms.
        let slack = 1e-12 * (1.0 + bound.torque[j]);
        prop_assert!(tau[j].abs() <= bound.torque[j] + slack, "joint {j}: |{}| > {}", tau[j], bound.torque[j]);
        let row: f64 = m.row(j).iter().map(|x| x.abs()).sum();
        prop_assert!(row <= bound.gain[j] * (1.0 + 1e-12), "joint {j}: row sum {row} > {}", bound.gain[j]);
    }
    Ok(())
}

fn arm() -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap()
}

/// A point of the unit ball: a direction scaled to the boundary, or
/// anywhere inside.
fn unit_ball<const M: usize>() -> impl Strategy<Value = Vector<M>> {
    (prop::collection::vec(prop_oneof![Just(-1.0), Just(1.0), -1.0..1.0f64], M), prop::bool::ANY, 0.0..=1.0f64)
        .prop_map(|(v, boundary, r)| {
            let v = Vector::<M>::from_column_slice(&v);
            let n = v.norm();
            if n > 0.0 { v / n * if boundary { 1.0 } else { r } } else { v }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Each operation's form encloses the operation on the operands'
    /// values, for any values the operand forms stand for (their error
    /// terms at any point of their range).
    #[test]
    fn affine_operations_enclose_every_result(
        x in form(), y in form(), at in symbols(), rx in -1.0..=1.0f64, ry in -1.0..=1.0f64, k in -3.0..3.0f64,
    ) {
        let (a, b) = (x.linear_at(&at.0, &at.1) + rx * x.err(), y.linear_at(&at.0, &at.1) + ry * y.err());
        for (name, form, value) in [("+", x + y, a + b), ("-", x - y, a - b), ("*", x * y, a * b), ("neg", -x, -a),
            ("scale", x.scale(k), a * k), ("cos", x.cos(), a.cos()), ("sin", x.sin(), a.sin())] {
            prop_assert!(encloses(&form, &at, value), "{name}: {value} not in {form:?} ({x:?}, {y:?})");
        }
        prop_assert!(x.magnitude() >= a.abs());
    }

    #[test]
    fn the_paper_arms_bound_holds_over_its_region(
        q in prop::array::uniform2(-3.2..3.2f64), qd in prop::array::uniform2(-3.0..3.0f64),
        qdd in prop::array::uniform2(-20.0..20.0f64), dq in 0.0..0.5f64, dqd in 0.0..2.0f64,
        t in unit_ball::<2>(), s in unit_ball::<2>(),
    ) {
        let (q, qd, qdd) = (Vector2::from(q), Vector2::from(qd), Vector2::from(qdd));
        check_bound(&arm(), (&q, &qd, &qdd), (dq, dqd), (&t, &s))?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn a_chains_bound_holds_over_its_region(
        c in chain(), (q, qd, qdd) in state(), dq in 0.0..0.2f64, dqd in 0.0..1.0f64,
        t in unit_ball::<N>(), s in unit_ball::<N>(),
    ) {
        check_bound(&c, (&q, &qd, &qdd), (dq, dqd), (&t, &s))?;
    }

    /// With no margin the bound is the point value up to the rounding
    /// allowance the arithmetic counted (`TorqueBound::allowance`; twice
    /// that, for the point value's own rounding in another order), and that
    /// allowance is small (below 1e-6 of the torque; measured up to about
    /// 3e-8 N m on 7-joint chains): the affine recursion is the same
    /// recursion, not only a loose cover.
    #[test]
    fn a_chains_bound_of_a_point_is_the_point_value(c in chain(), (q, qd, qdd) in state()) {
        let bound = c.torque_bound(&q, &qd, &qdd, 0.0, 0.0);
        let (tau, m) = (c.inverse_dynamics(&q, &qd, &qdd), c.mass_matrix(&q));
        for j in 0..N {
            let row: f64 = m.row(j).iter().map(|x| x.abs()).sum();
            let allowance = bound.allowance[j];
            prop_assert!((bound.torque[j] - tau[j].abs()).abs() <= 2.0 * allowance, "joint {j}: {} vs {} (allowance {allowance:e})", bound.torque[j], tau[j]);
            prop_assert!(allowance <= 1e-6 * (1.0 + tau[j].abs()), "joint {j}: allowance {allowance:e}");
            prop_assert!((bound.gain[j] - row).abs() <= 1e-8 * (1.0 + row), "joint {j}: {} vs {row}", bound.gain[j]);
        }
    }
}

#[test]
fn the_paper_arms_bound_of_a_point_is_the_point_value() {
    let arm = arm();
    let (q, qd, qdd) = (Vector2::new(0.3, 1.2), Vector2::new(0.5, -0.4), Vector2::new(1.0, -2.0));
    let bound = arm.torque_bound(&q, &qd, &qdd, 0.0, 0.0);
    let tau = arm.inverse_dynamics(&q, &qd, &qdd);
    let m = arm.mass_matrix(&q);
    for j in 0..2 {
        assert!((bound.torque[j] - tau[j].abs()).abs() <= 1e-12, "{bound:?} vs {tau}");
        assert!((bound.gain[j] - m[(j, 0)].abs() - m[(j, 1)].abs()).abs() <= 1e-12, "{bound:?} vs {m}");
    }
}

/// The linear part of a known form at known symbols is its known value.
#[test]
fn the_linear_part_at_known_symbols_is_known() {
    let x = BallAffine::<2>::new(1.5, [2.0, -1.0], [0.5, 4.0], 0.25);
    assert_eq!(x.linear_at(&[0.5, 1.0], &[-1.0, 0.25]).to_bits(), 2.0f64.to_bits());
    assert_eq!(x.err().to_bits(), 0.25f64.to_bits());
}

/// Each part of a product's error bound is reached: at the symbols where
/// the product of two forms deviates most from its linear part, the
/// deviation is within the error and at least the part's exact size
/// (`e₁²` and `f₁²` deviate by 1/2 from their midpoint, `e₁ f₁` by 1, an
/// error of 0.5 times `e₁` by 0.5, `(1 ± 0.5)²` by 1.25), so a product that drops or shrinks a
/// part of its error fails here, where sampled symbols rarely reach; and
/// the error is no larger than the peak (to rounding): the bound is tight.
#[test]
fn a_products_error_covers_each_of_its_parts_where_they_peak() {
    let e1 = BallAffine::<2>::position_of(0, 0.0, 1.0);
    let f1 = BallAffine::<2>::velocity_of(0, 0.0, 1.0);
    let blurred = BallAffine::<2>::new(1.0, [0.0; 2], [0.0; 2], 0.5);
    let (e, f) = ([1.0, 0.0], [1.0, 0.0]);
    // (x, y, the value x y at the peak, the deviation that must be covered)
    let cases = [
        ("e1 e1", e1, e1, 1.0, 0.5),
        ("f1 f1", f1, f1, 1.0, 0.5),
        ("e1 f1", e1, f1, 1.0, 1.0),
        ("f1 e1", f1, e1, 1.0, 1.0),
        ("(1 ± 0.5) e1", blurred, e1, 1.5, 0.5),
        ("e1 (1 ± 0.5)", e1, blurred, 1.5, 0.5),
        ("(1 ± 0.5) f1", blurred, f1, 1.5, 0.5),
        ("f1 (1 ± 0.5)", f1, blurred, 1.5, 0.5),
        ("(1 ± 0.5)²", blurred, blurred, 2.25, 1.25),
    ];
    for (name, x, y, value, deviation) in cases {
        let p = x * y;
        let off = (value - p.linear_at(&e, &f)).abs();
        assert!(off >= deviation - 1e-15, "{name}: the peak deviates by {off}, expected {deviation}");
        assert!(off <= p.err(), "{name}: the peak deviates by {off}, beyond the error {}", p.err());
        assert!(p.err() <= deviation + 1e-12, "{name}: error {} above the peak's {deviation}", p.err());
    }
}
