//! The general serial chain against independent computations: the paper's
//! two-link arm in closed form, finite differences (Christoffel symbols of
//! M, the gradient of V, the Jacobian and J'q' of the position), the
//! recursive Newton–Euler formulation, and the invariants M ≻ 0 and
//! M' - 2C skew symmetric, on random chains of revolute and prismatic
//! joints.

use cesmpc_model::{
    BodyShape, ChainDescription, ChainJoint, Dynamics, InPlane, JointKind, Kinematics, Matrix, Plane, Primitive,
    RigidBody, SerialChain, Skeleton, TwoLinkArm, TwoLinkParams, Vector,
};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector2, Vector3};
use proptest::prelude::*;

fn point_mass(name: &str, origin: Vector3<f64>, mass: f64, com: Vector3<f64>) -> ChainJoint {
    ChainJoint {
        name: name.into(),
        origin: Isometry3::from_parts(Translation3::from(origin), UnitQuaternion::identity()),
        axis: Vector3::z(),
        kind: JointKind::Revolute,
        mass,
        com,
        inertia: Matrix3::zeros(),
    }
}

#[test]
fn the_papers_arm_as_a_chain_gives_the_closed_form() {
    let (m1, m2, l1, l2, g) = (1.0, 0.25, 0.2, 0.2, 9.8);
    let arm = TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2, g }).unwrap();
    let chain = SerialChain::<2>::new(&ChainDescription {
        joints: vec![
            point_mass("j1", Vector3::zeros(), m1, Vector3::new(l1, 0.0, 0.0)),
            point_mass("j2", Vector3::new(l1, 0.0, 0.0), m2, Vector3::new(l2, 0.0, 0.0)),
        ],
        tip: Isometry3::translation(l2, 0.0, 0.0),
        gravity: Vector3::new(0.0, -g, 0.0),
        shapes: Vec::new(),
    })
    .unwrap();
    for (q, qd) in [([0.3, 1.1], [0.7, -1.3]), ([-2.0, 0.4], [2.5, 0.1]), ([1.0, -2.5], [-0.4, 3.0])] {
        let (q, qd) = (Vector2::from(q), Vector2::from(qd));
        assert!((chain.mass_matrix(&q) - arm.mass_matrix(&q)).amax() < 1e-14);
        assert!((chain.coriolis_matrix(&q, &qd) - arm.coriolis_matrix(&q, &qd)).amax() < 1e-14);
        assert!((chain.gravity(&q) - arm.gravity(&q)).amax() < 1e-13);
        let p: Vector2<f64> = arm.position(&q);
        let p3 = Kinematics::<2, 3>::position(&chain, &q);
        assert!((p3 - Vector3::new(p.x, p.y, 0.0)).amax() < 1e-15);
        let j2: nalgebra::Matrix2<f64> = arm.jacobian(&q);
        let j3 = Kinematics::<2, 3>::jacobian(&chain, &q);
        assert!((j3.fixed_rows::<2>(0) - j2).amax() < 1e-15 && j3.row(2).amax() < 1e-15);
    }
}

/// The paper's arm built in the x-z plane (joints about -y, gravity -z) and
/// seen in that plane (`InPlane`, normal -y, first axis x: the plane's
/// (x, y) is the base frame's (x, z)) is the closed-form arm, kinematics
/// included. A plane that is tilted and offset gives the rotated and
/// shifted coordinates, and its points map back to their coordinates.
#[test]
fn the_papers_arm_in_a_vertical_plane_seen_in_that_plane_is_the_closed_form() {
    let (m1, m2, l1, l2, g) = (1.0, 0.25, 0.2, 0.2, 9.8);
    let arm = TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2, g }).unwrap();
    let about_minus_y = |name: &str, origin: Vector3<f64>, mass: f64| ChainJoint {
        axis: -Vector3::y(),
        ..point_mass(name, origin, mass, Vector3::new(l1, 0.0, 0.0))
    };
    let chain = SerialChain::<2>::new(&ChainDescription {
        joints: vec![about_minus_y("j1", Vector3::zeros(), m1), about_minus_y("j2", Vector3::new(l1, 0.0, 0.0), m2)],
        tip: Isometry3::translation(l2, 0.0, 0.0),
        gravity: Vector3::new(0.0, 0.0, -g),
        shapes: Vec::new(),
    })
    .unwrap();
    let plane = Plane::new(Vector3::zeros(), -Vector3::y(), Vector3::x()).unwrap();
    let seen = InPlane::new(chain, plane);
    let angle = 0.4f64;
    let tilted = InPlane::new(
        seen.robot().clone(),
        Plane::new(Vector3::new(0.1, 0.3, -0.2), -Vector3::y(), Vector3::new(angle.cos(), 0.0, angle.sin())).unwrap(),
    );
    let rotation = nalgebra::Rotation2::new(-angle);
    for (q, qd) in [([0.3, 1.1], [0.7, -1.3]), ([-2.0, 0.4], [2.5, 0.1]), ([1.0, -2.5], [-0.4, 3.0])] {
        let (q, qd) = (Vector2::from(q), Vector2::from(qd));
        assert!((seen.mass_matrix(&q) - arm.mass_matrix(&q)).amax() < 1e-14);
        assert!((seen.bias_torque(&q, &qd) - arm.bias_torque(&q, &qd)).amax() < 1e-13);
        let p: Vector2<f64> = arm.position(&q);
        assert!((Kinematics::<2, 2>::position(&seen, &q) - p).amax() < 1e-15);
        let j: nalgebra::Matrix2<f64> = arm.jacobian(&q);
        assert!((Kinematics::<2, 2>::jacobian(&seen, &q) - j).amax() < 1e-15);
        let jd: Vector2<f64> = arm.jacobian_dot_qd(&q, &qd);
        assert!((Kinematics::<2, 2>::jacobian_dot_qd(&seen, &q, &qd) - jd).amax() < 1e-13);
        let shifted = rotation * (p - Vector2::new(0.1, -0.2));
        assert!((Kinematics::<2, 2>::position(&tilted, &q) - shifted).amax() < 1e-15);
        assert!((Kinematics::<2, 2>::jacobian(&tilted, &q) - rotation * j).amax() < 1e-15);
        assert!((tilted.plane().height(&Kinematics::<2, 3>::position(seen.robot(), &q)) - 0.3).abs() < 1e-15);
        assert!((seen.potential_energy(&q) - arm.potential_energy(&q)).abs() < 1e-14);
    }
    // The plane's points and directions: coordinates back, on the plane,
    // lengths kept (u and v orthonormal).
    let plane = tilted.plane();
    for p in [Vector2::new(0.5, -1.0), Vector2::new(-0.25, 2.0)] {
        let point = plane.point(&p);
        assert!((plane.coordinates(&point) - p).amax() < 1e-15, "{p:?}");
        assert!(plane.height(&point).abs() < 1e-15);
        assert!((point - plane.origin() - plane.direction(&p)).amax() < 1e-15);
        assert!((plane.direction(&p).norm() - p.norm()).abs() < 1e-15);
    }
}

pub(crate) const N: usize = 7;

fn unit(v: [f64; 3]) -> Vector3<f64> {
    let v = Vector3::from(v);
    if v.norm() < 0.1 { Vector3::z() } else { v.normalize() }
}

prop_compose! {
    fn joint()(
        xyz in prop::array::uniform3(-0.3..0.3f64),
        rpy in prop::array::uniform3(-3.0..3.0f64),
        axis in prop::array::uniform3(-1.0..1.0f64),
        prismatic in prop::bool::weighted(0.25),
        mass in 0.1..3.0f64,
        com in prop::array::uniform3(-0.2..0.2f64),
        principal in prop::array::uniform3(0.001..0.05f64),
        frame in prop::array::uniform3(-3.0..3.0f64),
    ) -> ChainJoint {
        let r = UnitQuaternion::from_euler_angles(frame[0], frame[1], frame[2]).to_rotation_matrix();
        let inertia = r.matrix() * Matrix3::from_diagonal(&Vector3::from(principal)) * r.matrix().transpose();
        ChainJoint {
            name: "j".into(),
            origin: Isometry3::from_parts(Translation3::from(Vector3::from(xyz)), UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])),
            axis: unit(axis),
            kind: if prismatic { JointKind::Prismatic } else { JointKind::Revolute },
            mass,
            com: Vector3::from(com),
            inertia: (inertia + inertia.transpose()) * 0.5,
        }
    }
}

prop_compose! {
    fn description()(joints in prop::collection::vec(joint(), N), tip in prop::array::uniform3(-0.2..0.2f64)) -> ChainDescription {
        ChainDescription {
            joints,
            tip: Isometry3::translation(tip[0], tip[1], tip[2]),
            gravity: Vector3::new(0.0, 0.0, -9.81),
            shapes: Vec::new(),
        }
    }
}

prop_compose! {
    pub(crate) fn chain()(d in description()) -> SerialChain<N> {
        SerialChain::new(&d).unwrap()
    }
}

pub(crate) fn state() -> impl Strategy<Value = (Vector<N>, Vector<N>, Vector<N>)> {
    let v = |r: f64| prop::array::uniform7(-r..r).prop_map(Vector::<N>::from);
    (v(2.0), v(2.0), v(3.0))
}

/// `∂M/∂q_k` by central differences.
fn dm(chain: &SerialChain<N>, q: &Vector<N>, k: usize) -> Matrix<N> {
    let h = 1e-6;
    let mut e = Vector::<N>::zeros();
    e[k] = h;
    (chain.mass_matrix(&(q + e)) - chain.mass_matrix(&(q - e))) / (2.0 * h)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(c in chain(), (q, _, _) in state()) {
        let m = c.mass_matrix(&q);
        prop_assert!((m - m.transpose()).amax() < 1e-12);
        prop_assert!(m.symmetric_eigenvalues().min() > 0.0);
    }

    /// C is the Christoffel form: C_ij = Σ_k Γ_ijk q'_k with
    /// Γ_ijk = (∂_k M_ij + ∂_j M_ik - ∂_i M_jk) / 2, from finite differences;
    /// hence M' - 2C is skew symmetric.
    #[test]
    fn coriolis_is_the_christoffel_form_and_m_dot_minus_2c_is_skew(c in chain(), (q, qd, _) in state()) {
        let d: Vec<Matrix<N>> = (0..N).map(|k| dm(&c, &q, k)).collect();
        let christoffel = Matrix::<N>::from_fn(|i, j| {
            (0..N).map(|k| 0.5 * (d[k][(i, j)] + d[j][(i, k)] - d[i][(j, k)]) * qd[k]).sum()
        });
        let cm = c.coriolis_matrix(&q, &qd);
        let scale = 1.0 + christoffel.amax();
        prop_assert!((cm - christoffel).amax() < 1e-6 * scale, "{}", (cm - christoffel).amax());
        let m_dot: Matrix<N> = (0..N).map(|k| d[k] * qd[k]).sum();
        let s = m_dot - cm * 2.0;
        prop_assert!((s + s.transpose()).amax() < 1e-6 * scale);
    }

    /// The recursive Newton–Euler formulation equals M q'' + C q' + G.
    /// The skeleton is the base, each joint frame's origin and the tip,
    /// composed here from the description's poses (each joint's origin,
    /// then its rotation about or slide along its axis by `q_i`); its last
    /// point is the position, and the planar view of the chain has the
    /// chain's points.
    #[test]
    fn the_skeleton_is_the_composed_joint_frames(d in description(), (q, _, _) in state()) {
        let chain = SerialChain::<N>::new(&d).unwrap();
        let points = chain.skeleton(&q);
        prop_assert_eq!(points.len(), N + 2);
        prop_assert_eq!(points[0], Vector3::zeros());
        let mut pose = Isometry3::identity();
        for (i, joint) in d.joints.iter().enumerate() {
            let motion = match joint.kind {
                JointKind::Revolute => Isometry3::rotation(joint.axis * q[i]),
                JointKind::Prismatic => Isometry3::from_parts(Translation3::from(joint.axis * q[i]), UnitQuaternion::identity()),
            };
            pose = pose * joint.origin * motion;
            prop_assert!((points[i + 1] - pose.translation.vector).norm() < 1e-12, "joint {}", i);
            // The body's frame, rotation included, is the composed pose.
            let frame = chain.body_frames(&q)[i];
            prop_assert!((frame.to_homogeneous() - pose.to_homogeneous()).amax() < 1e-12, "joint {}", i);
        }
        prop_assert!((points[N + 1] - (pose * d.tip).translation.vector).norm() < 1e-12);
        prop_assert!((points[N + 1] - chain.position(&q)).norm() < 1e-12);
        let plane = Plane::new(Vector3::new(0.1, 0.0, 0.0), Vector3::y(), Vector3::x()).unwrap();
        let frames = chain.body_frames(&q);
        let in_plane = InPlane::new(chain, plane);
        prop_assert_eq!(in_plane.skeleton(&q), points);
        prop_assert_eq!(in_plane.body_frames(&q), frames);
    }

    #[test]
    fn rnea_equals_m_qdd_plus_c_qd_plus_g(c in chain(), (q, qd, qdd) in state()) {
        let lagrange = c.mass_matrix(&q) * qdd + c.coriolis_matrix(&q, &qd) * qd + c.gravity(&q);
        let newton_euler = c.rnea(&q, &qd, &qdd);
        prop_assert!((lagrange - newton_euler).amax() < 1e-10 * (1.0 + lagrange.amax()), "{lagrange} {newton_euler}");
    }

    /// G = dV/dq; J = dp/dq; J'q' = d/dt (J q') at q'' = 0.
    #[test]
    /// A payload is a point mass at its point: with `J` the position
    /// Jacobian of that point, `M` gains `m JᵀJ`, `C q'` gains `m Jᵀ J'q'`
    /// and `G` gains `-m Jᵀ g`. A mass factor scales `M`, `C` and `G`.
    #[test]
    fn a_payload_is_a_point_mass_at_its_point_and_a_mass_factor_scales_the_dynamics(
        d in description(), (q, qd, _) in state(), mass in 0.1..5.0f64,
        offset in prop::array::uniform3(-0.1..0.1f64), rpy in prop::array::uniform3(-3.0..3.0f64), factor in 0.5..2.0f64,
    ) {
        let mut d = d;
        d.tip = Isometry3::from_parts(d.tip.translation, UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]));
        let offset = Vector3::from(offset);
        let base = SerialChain::<N>::new(&d).unwrap();
        let loaded = SerialChain::<N>::new(&d.clone().with_payload(mass, offset).unwrap()).unwrap();
        let point = SerialChain::<N>::new(&ChainDescription { tip: d.tip * Translation3::from(offset), ..d.clone() }).unwrap();
        let j = Kinematics::<N, 3>::jacobian(&point, &q);
        let jdqd = Kinematics::<N, 3>::jacobian_dot_qd(&point, &q, &qd);
        let g = d.gravity;
        let scale = base.mass_matrix(&q).amax() + mass * j.amax().powi(2);
        prop_assert!((loaded.mass_matrix(&q) - base.mass_matrix(&q) - j.transpose() * j * mass).amax() <= 1e-12 * scale);
        let c = |c: &SerialChain<N>| c.coriolis_matrix(&q, &qd) * qd;
        prop_assert!((c(&loaded) - c(&base) - j.transpose() * jdqd * mass).amax() <= 1e-11 * (1.0 + c(&base).amax()));
        prop_assert!((loaded.gravity(&q) - base.gravity(&q) + j.transpose() * g * mass).amax() <= 1e-11 * (1.0 + base.gravity(&q).amax()));
        let scaled = SerialChain::<N>::new(&d.clone().with_mass_factor(factor).unwrap()).unwrap();
        prop_assert!((scaled.mass_matrix(&q) - base.mass_matrix(&q) * factor).amax() <= 1e-12 * scale * factor);
        prop_assert!((c(&scaled) - c(&base) * factor).amax() <= 1e-11 * (1.0 + c(&base).amax()) * factor);
        prop_assert!((scaled.gravity(&q) - base.gravity(&q) * factor).amax() <= 1e-11 * (1.0 + base.gravity(&q).amax()) * factor);
    }

    #[test]
    fn gravity_jacobian_and_jdot_qd_match_finite_differences(c in chain(), (q, qd, _) in state()) {
        let h = 1e-6;
        for k in 0..N {
            let mut e = Vector::<N>::zeros();
            e[k] = h;
            let dv = (c.potential_energy(&(q + e)) - c.potential_energy(&(q - e))) / (2.0 * h);
            prop_assert!((dv - c.gravity(&q)[k]).abs() < 1e-6 * (1.0 + dv.abs()));
            let dp = (c.position(&(q + e)) - c.position(&(q - e))) / (2.0 * h);
            prop_assert!((dp - c.jacobian(&q).column(k)).amax() < 1e-7);
        }
        let jd = (c.jacobian(&(q + qd * h)) - c.jacobian(&(q - qd * h))) / (2.0 * h) * qd;
        prop_assert!((jd - c.jacobian_dot_qd(&q, &qd)).amax() < 1e-6 * (1.0 + jd.amax()));
    }
}

/// Bodies combine by the parallel-axis theorem: two point masses `m1` at
/// `a` and `m2` at `b` are `m1 + m2` at their weighted mean with inertia
/// `μ (|d|² I - d dᵀ)`, `μ = m1 m2 / (m1 + m2)`, `d = a - b`; a body of
/// point masses moved to another frame is its moved points combined; the
/// inertias of massless bodies add.
#[test]
fn rigid_bodies_combine_by_the_parallel_axis_theorem() {
    let (a, b) = (Vector3::new(0.3, -0.1, 0.2), Vector3::new(-0.2, 0.4, 0.1));
    let pair = RigidBody::point(2.0, a).plus(RigidBody::point(3.0, b));
    let d = a - b;
    let closed_form = (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * (2.0 * 3.0 / 5.0);
    assert!((pair.mass - 5.0).abs() < 1e-15);
    assert!((pair.com - (a * 2.0 + b * 3.0) / 5.0).norm() < 1e-15, "{}", pair.com);
    assert!((pair.about_com - closed_form).amax() < 1e-15, "{}", pair.about_com);

    let points = [
        RigidBody::point(1.0, Vector3::new(0.1, 0.0, 0.0)),
        RigidBody::point(0.5, Vector3::new(0.0, 0.3, 0.0)),
        RigidBody::point(2.0, Vector3::new(0.0, -0.1, 0.2)),
        RigidBody::point(0.7, Vector3::new(-0.2, 0.1, -0.3)),
    ];
    let t =
        Isometry3::from_parts(Translation3::new(0.5, -1.0, 0.25), UnitQuaternion::from_euler_angles(0.4, -1.1, 2.0));
    let combine = |bodies: &mut dyn Iterator<Item = RigidBody>| bodies.fold(RigidBody::ZERO, RigidBody::plus);
    let moved_body = combine(&mut points.iter().copied()).moved(&t);
    let moved_points = combine(&mut points.iter().map(|p| p.moved(&t)));
    assert!((moved_body.mass - moved_points.mass).abs() < 1e-15);
    assert!((moved_body.com - moved_points.com).norm() < 1e-15, "{} {}", moved_body.com, moved_points.com);
    let inertia = moved_body.about_com;
    assert!((inertia - moved_points.about_com).amax() < 1e-14, "{inertia} {}", moved_points.about_com);
    assert!(inertia.amax() > 0.1, "an extended body: {inertia}");

    let spinning = |k: f64| RigidBody { about_com: Matrix3::from_diagonal_element(k), ..RigidBody::ZERO };
    let massless = spinning(0.2).plus(spinning(0.3));
    assert!(massless.mass.abs() < 1e-300 && (massless.about_com - Matrix3::from_diagonal_element(0.5)).amax() < 1e-15);
}

#[test]
fn bad_descriptions_are_refused_naming_the_joint() {
    let good = point_mass("elbow", Vector3::zeros(), 1.0, Vector3::x());
    let chain = |j: ChainJoint| {
        SerialChain::<1>::new(&ChainDescription {
            joints: vec![j],
            tip: Isometry3::identity(),
            gravity: Vector3::zeros(),
            shapes: Vec::new(),
        })
    };
    assert!(chain(good.clone()).is_ok());
    let e = chain(ChainJoint { mass: -1.0, ..good.clone() }).unwrap_err().to_string();
    assert!(e.contains("elbow") && e.contains("mass"), "{e}");
    let e = chain(ChainJoint { axis: Vector3::zeros(), ..good.clone() }).unwrap_err().to_string();
    assert!(e.contains("elbow") && e.contains("axis"), "{e}");
    let e = chain(ChainJoint { inertia: Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0)), ..good.clone() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("elbow") && e.contains("inertia"), "{e}");
    let two = SerialChain::<2>::new(&ChainDescription {
        joints: vec![good],
        tip: Isometry3::identity(),
        gravity: Vector3::zeros(),
        shapes: Vec::new(),
    });
    assert!(two.is_err());
}

/// A shape on a body the chain does not have, of a size that is not
/// positive, or at a pose that is not finite is refused, naming it; a good
/// one is kept as given.
#[test]
fn bad_shapes_are_refused_naming_them() {
    let joint = point_mass("elbow", Vector3::zeros(), 1.0, Vector3::x());
    let good = BodyShape {
        body: Some(0),
        pose: Isometry3::translation(0.1, 0.0, 0.0),
        primitive: Primitive::Cylinder { radius: 0.01, length: 0.2 },
        name: "link `upper` <visual>".into(),
    };
    let chain = |shape: BodyShape| {
        SerialChain::<1>::new(&ChainDescription {
            joints: vec![joint.clone()],
            tip: Isometry3::identity(),
            gravity: Vector3::zeros(),
            shapes: vec![shape],
        })
    };
    assert_eq!(chain(good.clone()).unwrap().shapes(), std::slice::from_ref(&good));
    assert!(chain(BodyShape { body: None, ..good.clone() }).is_ok());
    let e = chain(BodyShape { body: Some(1), ..good.clone() }).unwrap_err().to_string();
    assert!(e.contains("link `upper` <visual> body") && e.contains("joint of the chain"), "{e}");
    let flat = BodyShape { primitive: Primitive::Box { size: Vector3::new(0.1, 0.0, 0.1) }, ..good.clone() };
    let e = chain(flat).unwrap_err().to_string();
    assert!(e.contains("link `upper` <visual> size"), "{e}");
    let nowhere = BodyShape { pose: Isometry3::translation(f64::NAN, 0.0, 0.0), ..good.clone() };
    assert!(chain(nowhere).unwrap_err().to_string().contains("<visual> origin"));
    assert!(chain(BodyShape { primitive: Primitive::Sphere { radius: f64::INFINITY }, ..good }).is_err());
}
