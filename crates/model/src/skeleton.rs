//! The points a drawing of an arm joins by straight links: what a replay
//! of a run draws of the arm at each frame.

use nalgebra::{Isometry3, Vector3};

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

    /// The normal of the plane the arm works in, in the base frame, for a
    /// drawing to look along (from its side: the plane's axes `u × v`);
    /// `None` for an arm in 3-D (the default).
    fn plane_normal(&self) -> Option<Vector3<f64>> {
        None
    }

    /// The primitive solids drawn on the arm's bodies (a URDF file's
    /// boxes, cylinders and spheres); none by default.
    fn shapes(&self) -> &[BodyShape] {
        &[]
    }

    /// The frame of each moving body at `q` in the base frame: joint `j`'s
    /// frame after its motion (its origin is the skeleton's point `j + 1`).
    /// What the [`Skeleton::shapes`] move with; empty for an arm without
    /// shapes (the default).
    fn body_frames(&self, q: &Vector<N>) -> Vec<Isometry3<f64>> {
        let _ = q;
        Vec::new()
    }
}

/// A primitive solid, centred on the origin of its own frame, m (URDF's
/// geometry: a box's edges along x, y and z; a cylinder's axis along z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A box of edges `size` (x, y, z).
    Box {
        /// The edges' lengths, m.
        size: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length, m.
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
}

impl Primitive {
    /// Its dimensions, m: the box's edges, the cylinder's radius and
    /// length, the sphere's radius.
    #[must_use]
    pub fn dimensions(&self) -> Vec<f64> {
        match *self {
            Primitive::Box { size } => size.iter().copied().collect(),
            Primitive::Cylinder { radius, length } => vec![radius, length],
            Primitive::Sphere { radius } => vec![radius],
        }
    }
}

/// A primitive solid rigid with a body of the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyShape {
    /// The body: `None` for the base (what does not move), `Some(j)` for
    /// the body of moving joint `j` (from 0).
    pub body: Option<usize>,
    /// The solid's frame in the body's frame (the base frame, or joint
    /// `j`'s frame after its motion).
    pub pose: Isometry3<f64>,
    /// The solid.
    pub primitive: Primitive,
    /// Where it comes from, for messages (e.g. ``link `forearm` <visual>``).
    pub name: String,
}

/// The paper's arm in its plane: the base, the shoulder (at the base), the
/// elbow `l1 (cos q1, sin q1)` and the tip.
impl Skeleton<2> for TwoLinkArm {
    fn plane_normal(&self) -> Option<Vector3<f64>> {
        Some(Vector3::z())
    }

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

    fn plane_normal(&self) -> Option<Vector3<f64>> {
        Some(self.plane().normal())
    }

    fn shapes(&self) -> &[BodyShape] {
        self.robot().shapes()
    }

    fn body_frames(&self, q: &Vector<N>) -> Vec<Isometry3<f64>> {
        self.robot().body_frames(q)
    }
}
