//! The points a drawing of an arm joins by straight links: what a replay
//! of a run draws of the arm at each frame.

use nalgebra::Vector3;

use crate::{InPlane, Kinematics, TwoLinkArm, Vector};

/// The points that a drawing of an arm joins by straight links, in the
/// base frame, m: the base origin, the origin of each joint's frame in
/// chain order (after the joint's motion), and the end effector (the point
/// [`crate::Kinematics::position`] gives). `N + 2` points; a planar arm
/// lies in `z = 0`. The links are rigid: the distance between two
/// consecutive points after the first does not depend on `q`.
pub trait Skeleton<const N: usize> {
    /// The `N + 2` points at `q`.
    fn skeleton(&self, q: &Vector<N>) -> Vec<Vector3<f64>>;
}

/// The paper's arm in its plane: the base, the shoulder (at the base), the
/// elbow `l1 (cos q1, sin q1)` and the tip.
impl Skeleton<2> for TwoLinkArm {
    fn skeleton(&self, q: &Vector<2>) -> Vec<Vector3<f64>> {
        let l1 = self.params().l1;
        let (s1, c1) = q.x.sin_cos();
        let tip = self.position(q);
        vec![Vector3::zeros(), Vector3::zeros(), Vector3::new(l1 * c1, l1 * s1, 0.0), Vector3::new(tip.x, tip.y, 0.0)]
    }
}

/// The robot's own points: seeing its tip in a plane does not move the
/// arm.
impl<R: Skeleton<N>, const N: usize> Skeleton<N> for InPlane<R> {
    fn skeleton(&self, q: &Vector<N>) -> Vec<Vector3<f64>> {
        self.robot().skeleton(q)
    }
}
