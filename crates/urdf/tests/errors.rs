//! The paper's two-link arm written as a URDF gives the closed form; bad
//! files are refused naming the element.

use cesmpc_model::{Dynamics, Kinematics, SerialChain, TwoLinkArm, TwoLinkParams};
use cesmpc_urdf::{ParseError, UrdfError, load_chain};
use nalgebra::{Vector2, Vector3};

/// The paper's arm in the x-z plane (gravity along -z), joints about -y so
/// that the URDF's (x, z) is the paper's (x, y); point masses at the tips.
const ARM: &str = r#"<?xml version="1.0"?>
<robot name="two-link">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.25"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="0 -1 0"/>
    <limit lower="-3.0" upper="2.5" effort="10" velocity="5"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0.2 0 0"/><axis xyz="0 -1 0"/>
    <limit effort="1" velocity="5"/>
  </joint>
  <joint name="tool" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="0.2 0 0"/>
  </joint>
</robot>
"#;

#[test]
fn the_papers_arm_as_a_urdf_gives_the_closed_form() {
    let mut chain = load_chain(ARM, "arm.urdf", "base", "tip").unwrap();
    assert_eq!(chain.joint_names, ["shoulder", "elbow"]);
    assert_eq!(chain.torque_limits, [10.0, 1.0]);
    assert_eq!(chain.position_limits[0], (-3.0, 2.5));
    assert!(chain.position_limits[1].0.is_infinite() && chain.position_limits[1].1.is_infinite());
    assert_eq!(chain.velocity_limits, [5.0, 5.0]);
    chain.description.gravity = Vector3::new(0.0, 0.0, -9.8);
    let model = SerialChain::<2>::new(&chain.description).unwrap();
    let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap();
    for (q, qd) in [([0.3, 1.1], [0.7, -1.3]), ([-2.0, 0.4], [2.5, 0.1])] {
        let (q, qd) = (Vector2::from(q), Vector2::from(qd));
        assert!((model.mass_matrix(&q) - arm.mass_matrix(&q)).amax() < 1e-14);
        assert!((model.coriolis_matrix(&q, &qd) - arm.coriolis_matrix(&q, &qd)).amax() < 1e-14);
        assert!((model.gravity(&q) - arm.gravity(&q)).amax() < 1e-13);
        let p: Vector2<f64> = arm.position(&q);
        assert!((model.position(&q) - Vector3::new(p.x, 0.0, p.y)).amax() < 1e-15);
    }
}

fn refused(text: &str, base: &str, tip: &str, needles: &[&str]) {
    let e = load_chain(text, "bad.urdf", base, tip).unwrap_err();
    let m = cesmpc_model::ErrorChain(&e).to_string();
    assert!(m.contains("bad.urdf"), "{m}");
    for n in needles {
        assert!(m.contains(n), "missing `{n}` in: {m}");
    }
}

#[test]
fn bad_files_are_refused_naming_the_element() {
    refused(ARM, "base", "hand", &["link `hand`", "not in the file"]);
    refused(ARM, "tip", "base", &["link `base`", "not below link `tip`"]);
    refused(
        &ARM.replace(r#"type="continuous""#, r#"type="floating""#),
        "base",
        "tip",
        &["joint `elbow`", "Floating", "not supported"],
    );
    refused(
        &ARM.replace(r#"<mass value="0.25"/>"#, r#"<mass value="-0.25"/>"#),
        "base",
        "tip",
        &["link `link2` <inertial>", "-0.25"],
    );
    refused(
        &ARM.replace(r#"<mass value="0.25"/><inertia ixx="0""#, r#"<mass value="0.25"/><inertia ixx="-1""#),
        "base",
        "tip",
        &["link `link2` <inertial>", "positive semidefinite"],
    );
    let massless = ARM.replace(r#"<inertial><origin xyz="0.2 0 0"/><mass value="0.25"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>"#, "");
    refused(&massless, "base", "tip", &["joint `elbow`", "link2", "massless"]);
    refused(&ARM.replace(r#"effort="1""#, r#"effort="0""#), "base", "tip", &["joint `elbow` <limit effort>"]);
    // A malformed number or a cut file: where, by line and column, and the
    // located error as the source.
    let kg = ARM.replace(r#"<mass value="1.0"/>"#, r#"<mass value="1.0kg"/>"#);
    refused(&kg, "base", "tip", &["does not parse", "line 5, column 51", "<mass value> = `1.0kg`"]);
    let e = load_chain(&kg, "bad.urdf", "base", "tip").unwrap_err();
    let source = std::error::Error::source(&e).expect("the parse error is the source");
    assert!(matches!(source.downcast_ref(), Some(ParseError::Schema { line: 5, column: 51, .. })), "{source:?}");
    refused(&ARM[..ARM.len() / 2], "base", "tip", &["does not parse", "never closed", "line "]);
    refused(
        &ARM.replace(r#"<link name="tip"/>"#, r#"<link name="link1"/>"#),
        "base",
        "tip",
        &["link `link1`", "defined twice"],
    );
    refused(
        &ARM.replace(r#"<axis xyz="0 -1 0"/>"#, r#"<axis xyz="0 -1"/>"#),
        "base",
        "tip",
        &["line 12", "<axis xyz> = `0 -1`"],
    );
    refused(
        &ARM.replace(r#"<child link="tip"/>"#, r#"<child link="nowhere"/>"#),
        "base",
        "tip",
        &["joint `tool`", "`nowhere`"],
    );
    // Found by the fuzz test: a finite but absurd number overflowed M to NaN.
    refused(
        &ARM.replace(r#"<origin xyz="0.2 0 0"/><axis"#, r#"<origin xyz="0 0 1e308"/><axis"#),
        "base",
        "tip",
        &["joint `elbow`", "<origin xyz>", "1e308"],
    );
    refused(
        &ARM.replace(r#"lower="-3.0" upper="2.5""#, r#"lower="2.5" upper="-3.0""#),
        "base",
        "tip",
        &["joint `shoulder` <limit>", "lower <= upper"],
    );
    assert!(matches!(load_chain("", "empty.urdf", "a", "b"), Err(UrdfError::Parse { .. })));
}
