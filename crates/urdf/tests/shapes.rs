//! The primitive solids of a chain's links, for drawings: each in the frame
//! of the body it is rigid with, composed by hand here; visuals before
//! collisions, meshes left out; bad dimensions refused with their line.

use cesmpc_model::{BodyShape, Primitive};
use cesmpc_urdf::load_chain;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A base with a fixed mount, two revolute joints, a finger off the path
/// and a fixed tip; solids of every kind on most links.
const ARM: &str = r#"<robot name="shapes">
  <link name="base"><visual><geometry><box size="0.3 0.2 0.1"/></geometry></visual></link>
  <link name="mount">
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <link name="upper">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
    <visual><geometry><mesh filename="upper.stl"/></geometry></visual>
    <collision><geometry><box size="1 1 1"/></geometry></collision>
  </link>
  <link name="upper_cap"><visual><origin xyz="0 0 0.01"/><geometry><sphere radius="0.025"/></geometry></visual></link>
  <link name="finger"><visual><origin xyz="0.01 0 0"/><geometry><box size="0.01 0.02 0.03"/></geometry></visual></link>
  <link name="lower">
    <inertial><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="tip"><visual><geometry><sphere radius="0.01"/></geometry></visual></link>
  <joint name="mount_joint" type="fixed"><parent link="base"/><child link="mount"/><origin xyz="0 0 0.1"/></joint>
  <joint name="shoulder" type="revolute">
    <parent link="mount"/><child link="upper"/><origin xyz="0 0 0.05" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="2" lower="-1" upper="1"/>
  </joint>
  <joint name="cap" type="fixed"><parent link="upper"/><child link="upper_cap"/><origin xyz="0.2 0 0" rpy="0 0 0.5"/></joint>
  <joint name="grip" type="revolute">
    <parent link="upper_cap"/><child link="finger"/><origin xyz="0 0.03 0"/><axis xyz="1 0 0"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_cap"/><child link="lower"/><origin xyz="0.05 0 0"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="2" lower="-2" upper="2"/>
  </joint>
  <joint name="tool" type="fixed"><parent link="lower"/><child link="tip"/><origin xyz="0.15 0 0"/></joint>
</robot>"#;

fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

fn turned(roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

#[test]
fn each_solid_is_in_the_frame_of_its_body() {
    let chain = load_chain(ARM, "shapes.urdf", "base", "tip").unwrap();
    assert_eq!(chain.joint_names, ["shoulder", "elbow"]);
    let shape = |body, pose, primitive, name: &str| BodyShape { body, pose, primitive, name: name.into() };
    let cap = at(0.2, 0.0, 0.0) * turned(0.0, 0.0, 0.5);
    let expected = [
        // The base and the mount do not move: the base frame.
        shape(
            None,
            Isometry3::identity(),
            Primitive::Box { size: Vector3::new(0.3, 0.2, 0.1) },
            "link `base` <visual>",
        ),
        // The mount has no visual: its collision sphere, through the fixed joint.
        shape(None, at(0.0, 0.0, 0.15), Primitive::Sphere { radius: 0.04 }, "link `mount` <collision>"),
        // The upper arm's cylinder (its mesh and its collision box left out).
        shape(
            Some(0),
            at(0.1, 0.0, 0.0) * turned(0.0, std::f64::consts::FRAC_PI_2, 0.0),
            Primitive::Cylinder { radius: 0.02, length: 0.2 },
            "link `upper` <visual>",
        ),
        // The cap, rigid with the upper arm through a fixed joint, and the
        // finger hanging from it off the path (locked at 0).
        shape(Some(0), cap * at(0.0, 0.0, 0.01), Primitive::Sphere { radius: 0.025 }, "link `upper_cap` <visual>"),
        shape(
            Some(0),
            cap * at(0.0, 0.03, 0.0) * at(0.01, 0.0, 0.0),
            Primitive::Box { size: Vector3::new(0.01, 0.02, 0.03) },
            "link `finger` <visual>",
        ),
        // The tip's sphere is the lower arm's body's, through the tool joint.
        shape(Some(1), at(0.15, 0.0, 0.0), Primitive::Sphere { radius: 0.01 }, "link `tip` <visual>"),
    ];
    let shapes = &chain.description.shapes;
    assert_eq!(shapes.len(), expected.len(), "{shapes:#?}");
    for (got, want) in shapes.iter().zip(&expected) {
        assert_eq!((got.body, got.primitive, &got.name), (want.body, want.primitive, &want.name));
        let error = (got.pose.to_homogeneous() - want.pose.to_homogeneous()).amax();
        assert!(error < 1e-12, "{}: {error:e}", want.name);
    }
    // The chain keeps them, and the dynamics do not see them.
    let chain_model = cesmpc_model::SerialChain::<2>::new(&chain.description).unwrap();
    assert_eq!(cesmpc_model::Skeleton::shapes(&chain_model), shapes.as_slice());
    let bare = cesmpc_model::SerialChain::<2>::new(&cesmpc_model::ChainDescription {
        shapes: Vec::new(),
        ..chain.description.clone()
    })
    .unwrap();
    let q = cesmpc_model::Vector::<2>::new(0.4, -0.7);
    let mass = |c: &cesmpc_model::SerialChain<2>| cesmpc_model::Dynamics::mass_matrix(c, &q);
    assert_eq!(mass(&chain_model), mass(&bare));
}

#[test]
fn bad_solids_are_refused_with_their_line() {
    let refused = |from: &str, to: &str, needles: &[&str]| {
        let text = ARM.replace(from, to);
        assert_ne!(text, ARM, "{from}");
        let e = load_chain(&text, "bad.urdf", "base", "tip").unwrap_err();
        let m = cesmpc_model::ErrorChain(&e).to_string();
        for n in needles {
            assert!(m.contains(n), "missing `{n}` in: {m}");
        }
    };
    refused(
        r#"<sphere radius="0.04"/>"#,
        r#"<sphere radius="-0.04"/>"#,
        &["line 4", "<sphere> has a dimension of -0.04"],
    );
    refused(r#"radius="0.02" length="0.2""#, r#"radius="0.02" length="0""#, &["line 8", "<cylinder>", "> 0"]);
    refused(r#"<box size="0.3 0.2 0.1"/>"#, r#"<box size="0.3 0.2"/>"#, &["line 2", "<box size>", "3 numbers"]);
    refused(r#"<box size="1 1 1"/>"#, r#"<box/>"#, &["line 10", "<box> has no attribute `size`"]);
    refused(
        r#"<geometry><mesh filename="upper.stl"/></geometry>"#,
        "<geometry/>",
        &["line 9", "<geometry> has no shape"],
    );
    refused(
        r#"<visual><geometry><sphere radius="0.01"/>"#,
        r#"<visual><geometry><sphere radius="inf"/>"#,
        &["line 17", "<sphere> has a dimension of inf"],
    );
    refused(
        r#"<origin xyz="0 0 0.05"/><geometry><sphere"#,
        r#"<origin xyz="0 0 1e9"/><geometry><sphere"#,
        &["link `mount` <collision>", "<origin xyz>"],
    );
}
