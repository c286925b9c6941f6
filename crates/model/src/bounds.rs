//! Guaranteed bounds of the torque over a region of states: what the
//! acceleration bound `v_max` of the terminal set is proved with.

use crate::affine::BallAffine;
use crate::{Dynamics, InPlane, TwoLinkArm, TwoLinkParams, Vector};

/// Bounds that hold over a whole region of states, not at sampled points:
/// for every state `(q, q')` with `|q - q_c| <= position_margin` and
/// `|q' - q'_c| <= velocity_margin` around a centre `(q_c, q'_c)`
/// (Euclidean norms over the joints: the region that holds a terminal set
/// of those half-widths),
///
/// - `torque[j] >= |(M(q) q'' + C(q, q') q' + G(q))_j|` for the given `q''`,
/// - `gain[j] >= Σ_k |M_jk(q)|`.
///
/// Units: N m (N for prismatic joints), and N m per rad/s² for the gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueBound<const N: usize> {
    /// Bound of the magnitude of the torque at `q''`, per joint.
    pub torque: Vector<N>,
    /// Bound of each row's absolute sum of the mass matrix.
    pub gain: Vector<N>,
    /// The part of `torque` that covers the arithmetic's error terms and
    /// rounding: at zero margins `torque` lies within `allowance` above the
    /// exact `|τ|`, so a bound that is the point value "up to rounding" can
    /// be checked against the rounding the arithmetic itself counted.
    pub allowance: Vector<N>,
}

/// Models that can bound their torque over a region of states (by affine
/// arithmetic, rounding covered), so that an acceleration bound built
/// on it holds over the continuum, not only at the points a sampler visits.
pub trait TorqueBounds<const N: usize>: Dynamics<N> {
    /// The [`TorqueBound`] over every state `(p, v)` with
    /// `|p - q| <= position_margin` and `|v - qd| <= velocity_margin` (rad
    /// or m, rad/s or m/s, both >= 0) at the acceleration `qdd`.
    fn torque_bound(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
        position_margin: f64,
        velocity_margin: f64,
    ) -> TorqueBound<N>;
}

impl TorqueBounds<2> for TwoLinkArm {
    /// The closed form of [`TwoLinkArm`]'s dynamics in affine arithmetic:
    /// `M11 = l2² m2 + 2 l1 l2 m2 c2 + l1² (m1 + m2)`,
    /// `M12 = l2² m2 + l1 l2 m2 c2`, `M22 = l2² m2`,
    /// `C q' = h (-q2'(2 q1' + q2'), q1'²)` with `h = l1 l2 m2 s2`, and
    /// `G = (l2 m2 g c12 + (m1 + m2) l1 g c1, l2 m2 g c12)`.
    fn torque_bound(
        &self,
        q: &Vector<2>,
        qd: &Vector<2>,
        qdd: &Vector<2>,
        position_margin: f64,
        velocity_margin: f64,
    ) -> TorqueBound<2> {
        let TwoLinkParams { m1, m2, l1, l2, g } = *self.params();
        let exact = BallAffine::<2>::exact;
        let (q1, q2) =
            (BallAffine::position_of(0, q.x, position_margin), BallAffine::position_of(1, q.y, position_margin));
        let (w1, w2) =
            (BallAffine::velocity_of(0, qd.x, velocity_margin), BallAffine::velocity_of(1, qd.y, velocity_margin));
        let (c2, s2) = (q2.cos(), q2.sin());
        let m22 = exact(l2).scale(l2).scale(m2);
        let coupling = exact(l1).scale(l2).scale(m2);
        let m12 = m22 + coupling * c2;
        let m11 = m22 + (coupling * c2).scale(2.0) + exact(l1).scale(l1) * (exact(m1) + exact(m2));
        let h = coupling * s2;
        let g12 = exact(l2).scale(m2).scale(g) * (q1 + q2).cos();
        let g1 = (exact(m1) + exact(m2)) * exact(l1).scale(g) * q1.cos();
        let tau1 = m11.scale(qdd.x) + m12.scale(qdd.y) - h * w2 * (w1.scale(2.0) + w2) + g12 + g1;
        let tau2 = m12.scale(qdd.x) + m22.scale(qdd.y) + h * w1 * w1 + g12;
        TorqueBound {
            torque: Vector::<2>::new(tau1.magnitude(), tau2.magnitude()),
            allowance: Vector::<2>::new(tau1.allowance(), tau2.allowance()),
            gain: Vector::<2>::new(
                (m11.magnitude() + m12.magnitude()).next_up(),
                (m12.magnitude() + m22.magnitude()).next_up(),
            ),
        }
    }
}

impl<R: TorqueBounds<N>, const N: usize> TorqueBounds<N> for InPlane<R> {
    fn torque_bound(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
        position_margin: f64,
        velocity_margin: f64,
    ) -> TorqueBound<N> {
        self.robot().torque_bound(q, qd, qdd, position_margin, velocity_margin)
    }
}
