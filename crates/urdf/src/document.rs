//! The part of a URDF file the chain needs, read from its XML (roxmltree):
//! every link's name, `<inertial>` and the primitive geometry (box,
//! cylinder, sphere) of its `<visual>` and `<collision>` elements, every
//! joint's name, type, `<origin>`, `<parent>`, `<child>`, `<axis>` and
//! `<limit>`. Other elements (meshes, `<material>`, `<transmission>`,
//! `<gazebo>`, ...) are skipped. Defaults as the URDF specification gives them: an
//! absent `<origin>` is the identity, an absent `<axis>` is `1 0 0`, an
//! absent `<inertial>` is a massless frame, absent limits are 0 (from
//! version 1.2 of the format, `lower` and `upper` are unbounded), an absent
//! `velocity` is not stated.
//!
//! Every error has the line and column (from 1) of what is wrong.

use cesmpc_model::Primitive;
use roxmltree::Node;
use thiserror::Error;

/// Why a URDF file does not parse, located.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ParseError {
    /// The text is not well-formed XML (the XML parser's error).
    #[error("line {row}, column {col}", row = .0.pos().row, col = .0.pos().col)]
    Xml(#[source] roxmltree::Error),
    /// An element or attribute of the URDF format is missing or malformed.
    #[error("line {line}, column {column}: {message}")]
    Schema {
        /// Line, from 1.
        line: u32,
        /// Column, from 1.
        column: u32,
        /// What is wrong.
        message: String,
    },
}

/// A `<robot>`: its links and joints in file order.
pub(crate) struct Robot {
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
}

pub(crate) struct Link {
    pub name: String,
    pub inertial: Inertial,
    /// The primitive solids of its `<visual>` elements, in file order.
    pub visuals: Vec<Solid>,
    /// The primitive solids of its `<collision>` elements, in file order.
    pub collisions: Vec<Solid>,
}

/// A `<visual>` or `<collision>` whose `<geometry>` is a box (`size`), a
/// cylinder (`radius`, `length`, along z) or a sphere (`radius`), its
/// dimensions positive (m).
pub(crate) struct Solid {
    pub origin: Pose,
    pub primitive: Primitive,
}

/// `<inertial>`: zero (a massless frame) when absent.
#[derive(Default)]
pub(crate) struct Inertial {
    pub origin: Pose,
    /// `<mass value>`, kg.
    pub mass: f64,
    /// `<inertia>` `ixx ixy ixz iyy iyz izz`, kg m².
    pub inertia: [f64; 6],
}

/// `<origin xyz rpy>` (m, rad), or `quat_xyzw` in place of `rpy`.
#[derive(Default)]
pub(crate) struct Pose {
    pub xyz: [f64; 3],
    pub rotation: Rotation,
}

pub(crate) enum Rotation {
    /// Roll, pitch, yaw about the fixed x, y, z axes, rad.
    Rpy([f64; 3]),
    /// A quaternion `x y z w` (format 1.1), normalised when used.
    Quaternion([f64; 4]),
}

impl Default for Rotation {
    fn default() -> Self {
        Rotation::Rpy([0.0; 3])
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointType {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
    Floating,
    Planar,
    Spherical,
}

pub(crate) struct Joint {
    pub name: String,
    pub joint_type: JointType,
    pub origin: Pose,
    pub parent: String,
    pub child: String,
    pub axis: [f64; 3],
    pub limit: Limit,
}

/// `<limit>`: rad or m, N m or N, rad/s or m/s.
pub(crate) struct Limit {
    pub lower: f64,
    pub upper: f64,
    pub effort: f64,
    /// 0 when not stated.
    pub velocity: f64,
}

/// Reads the URDF `text`.
pub(crate) fn parse(text: &str) -> Result<Robot, ParseError> {
    let doc = roxmltree::Document::parse(text).map_err(ParseError::Xml)?;
    let at = Locator(&doc);
    let root = doc.root_element();
    if !root.has_tag_name("robot") {
        return Err(
            at.error(root.range().start, format!("the root element is <{}>, not <robot>", root.tag_name().name()))
        );
    }
    // From format 1.2 on, absent lower and upper limits are unbounded.
    let unbounded_default = root
        .attribute("version")
        .and_then(|v| v.trim().split_once('.'))
        .and_then(|(major, minor)| Some((major.parse::<u32>().ok()?, minor.parse::<u32>().ok()?)))
        .is_some_and(|version| version >= (1, 2));
    let mut links = Vec::new();
    let mut joints = Vec::new();
    for node in root.children().filter(Node::is_element) {
        match node.tag_name().name() {
            "link" => links.push(at.link(node)?),
            "joint" => joints.push(at.joint(node, unbounded_default)?),
            _ => {}
        }
    }
    Ok(Robot { links, joints })
}

/// Errors at a position of the document.
struct Locator<'a, 'input>(&'a roxmltree::Document<'input>);

impl Locator<'_, '_> {
    fn error(&self, offset: usize, message: String) -> ParseError {
        let pos = self.0.text_pos_at(offset);
        ParseError::Schema { line: pos.row, column: pos.col, message }
    }

    /// The only child element `tag` of `node`, if any.
    fn child<'a, 'input>(&self, node: Node<'a, 'input>, tag: &str) -> Result<Option<Node<'a, 'input>>, ParseError> {
        let mut found = node.children().filter(|c| c.has_tag_name(tag));
        let first = found.next();
        match found.next() {
            Some(second) => {
                Err(self.error(second.range().start, format!("a second <{tag}> in <{}>", node.tag_name().name())))
            }
            None => Ok(first),
        }
    }

    fn required_child<'a, 'input>(&self, node: Node<'a, 'input>, tag: &str) -> Result<Node<'a, 'input>, ParseError> {
        self.child(node, tag)?
            .ok_or_else(|| self.error(node.range().start, format!("<{}> has no <{tag}>", node.tag_name().name())))
    }

    fn required_attribute<'a>(&self, node: Node<'a, '_>, name: &str) -> Result<&'a str, ParseError> {
        node.attribute(name).ok_or_else(|| {
            self.error(node.range().start, format!("<{}> has no attribute `{name}`", node.tag_name().name()))
        })
    }

    /// The numbers of attribute `name` of `node`, exactly `N` of them
    /// separated by white space; `None` when the attribute is absent.
    fn numbers<const N: usize>(&self, node: Node<'_, '_>, name: &str) -> Result<Option<[f64; N]>, ParseError> {
        let Some(attribute) = node.attribute_node(name) else { return Ok(None) };
        let text = attribute.value();
        let bad = |what: &str| {
            self.error(attribute.range_value().start, format!("<{} {name}> = `{text}` {what}", node.tag_name().name()))
        };
        let count = if N == 1 { "a number".to_owned() } else { format!("{N} numbers") };
        let mut values = [0.0; N];
        let mut tokens = text.split_whitespace();
        for value in &mut values {
            let token = tokens.next().ok_or_else(|| bad(&format!("must be {count}")))?;
            *value = token.parse().map_err(|_| bad(&format!("must be {count}: `{token}` is not a number")))?;
        }
        if tokens.next().is_some() {
            return Err(bad(&format!("must be {count}")));
        }
        Ok(Some(values))
    }

    fn number(&self, node: Node<'_, '_>, name: &str) -> Result<Option<f64>, ParseError> {
        Ok(self.numbers::<1>(node, name)?.map(|[v]| v))
    }

    fn required_number(&self, node: Node<'_, '_>, name: &str) -> Result<f64, ParseError> {
        self.required_attribute(node, name)?;
        Ok(self.number(node, name)?.expect("the attribute is present"))
    }

    /// `<origin>` of `node`: the identity when absent.
    fn origin(&self, node: Node<'_, '_>) -> Result<Pose, ParseError> {
        let Some(origin) = self.child(node, "origin")? else { return Ok(Pose::default()) };
        let xyz = self.numbers::<3>(origin, "xyz")?.unwrap_or_default();
        let rotation = match (self.numbers::<3>(origin, "rpy")?, self.numbers::<4>(origin, "quat_xyzw")?) {
            (Some(_), Some(_)) => {
                return Err(
                    self.error(origin.range().start, "<origin> has both `rpy` and `quat_xyzw`: give one".into())
                );
            }
            (Some(rpy), None) => Rotation::Rpy(rpy),
            (None, Some(quaternion)) => Rotation::Quaternion(quaternion),
            (None, None) => Rotation::default(),
        };
        Ok(Pose { xyz, rotation })
    }

    fn link(&self, node: Node<'_, '_>) -> Result<Link, ParseError> {
        let name = self.required_attribute(node, "name")?.to_owned();
        let inertial = match self.child(node, "inertial")? {
            None => Inertial::default(),
            Some(inertial) => {
                let origin = self.origin(inertial)?;
                let mass = self.required_number(self.required_child(inertial, "mass")?, "value")?;
                let tensor = self.required_child(inertial, "inertia")?;
                let mut inertia = [0.0; 6];
                for (value, name) in inertia.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
                    *value = self.required_number(tensor, name)?;
                }
                Inertial { origin, mass, inertia }
            }
        };
        let solids = |tag: &str| -> Result<Vec<Solid>, ParseError> {
            let mut solids = Vec::new();
            for element in node.children().filter(|c| c.has_tag_name(tag)) {
                if let Some(primitive) = self.geometry(self.required_child(element, "geometry")?)? {
                    solids.push(Solid { origin: self.origin(element)?, primitive });
                }
            }
            Ok(solids)
        };
        Ok(Link { name, inertial, visuals: solids("visual")?, collisions: solids("collision")? })
    }

    /// A `<geometry>`'s box, cylinder or sphere, its dimensions checked
    /// positive and finite; `None` for a mesh (or another shape), which a
    /// drawing of the chain leaves out.
    fn geometry(&self, node: Node<'_, '_>) -> Result<Option<Primitive>, ParseError> {
        let Some(shape) = node.children().find(Node::is_element) else {
            return Err(self.error(node.range().start, "<geometry> has no shape".into()));
        };
        let primitive = match shape.tag_name().name() {
            "box" => {
                self.required_attribute(shape, "size")?;
                let size = self.numbers::<3>(shape, "size")?.expect("the attribute is present");
                Primitive::Box { size: size.into() }
            }
            "cylinder" => Primitive::Cylinder {
                radius: self.required_number(shape, "radius")?,
                length: self.required_number(shape, "length")?,
            },
            "sphere" => Primitive::Sphere { radius: self.required_number(shape, "radius")? },
            _ => return Ok(None),
        };
        let dimensions = primitive.dimensions();
        if let Some(bad) = dimensions.iter().find(|d| !(d.is_finite() && **d > 0.0 && **d <= crate::MAX_MAGNITUDE)) {
            return Err(self.error(
                shape.range().start,
                format!(
                    "<{}> has a dimension of {bad}: each must be finite, > 0 and at most {:e} m",
                    shape.tag_name().name(),
                    crate::MAX_MAGNITUDE
                ),
            ));
        }
        Ok(Some(primitive))
    }

    fn joint(&self, node: Node<'_, '_>, unbounded_default: bool) -> Result<Joint, ParseError> {
        let name = self.required_attribute(node, "name")?.to_owned();
        let kind = self.required_attribute(node, "type")?;
        let joint_type = match kind {
            "revolute" => JointType::Revolute,
            "continuous" => JointType::Continuous,
            "prismatic" => JointType::Prismatic,
            "fixed" => JointType::Fixed,
            "floating" => JointType::Floating,
            "planar" => JointType::Planar,
            "spherical" => JointType::Spherical,
            other => {
                return Err(self.error(
                    node.attribute_node("type").map_or(node.range().start, |a| a.range_value().start),
                    format!(
                        "joint `{name}` has type `{other}`: URDF's are revolute, continuous, prismatic, fixed, floating, planar and spherical"
                    ),
                ));
            }
        };
        let link_of = |tag: &str| -> Result<String, ParseError> {
            Ok(self.required_attribute(self.required_child(node, tag)?, "link")?.to_owned())
        };
        let axis = match self.child(node, "axis")? {
            Some(axis) => {
                self.required_attribute(axis, "xyz")?;
                self.numbers::<3>(axis, "xyz")?.expect("the attribute is present")
            }
            None => [1.0, 0.0, 0.0],
        };
        let open = if unbounded_default { f64::INFINITY } else { 0.0 };
        let limit = match self.child(node, "limit")? {
            Some(limit) => Limit {
                lower: self.number(limit, "lower")?.unwrap_or(-open),
                upper: self.number(limit, "upper")?.unwrap_or(open),
                effort: self.number(limit, "effort")?.unwrap_or(0.0),
                velocity: self.number(limit, "velocity")?.unwrap_or(0.0),
            },
            None => Limit { lower: -open, upper: open, effort: 0.0, velocity: 0.0 },
        };
        Ok(Joint {
            name,
            joint_type,
            origin: self.origin(node)?,
            parent: link_of("parent")?,
            child: link_of("child")?,
            axis,
            limit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema_error(text: &str) -> (u32, u32, String) {
        match parse(text) {
            Err(ParseError::Schema { line, column, message }) => (line, column, message),
            Err(e) => panic!("not a schema error: {e}"),
            Ok(_) => panic!("accepted: {text}"),
        }
    }

    #[test]
    fn the_read_values_and_the_defaults_are_the_files() {
        let robot = parse(
            r#"<robot name="r" version="1.0">
  <link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
  <link name="b">
    <inertial><origin xyz="1 2 3" rpy="0.1 0.2 0.3"/><mass value=" 2.5 "/>
      <inertia ixx="1" ixy="2" ixz="3" iyy="4" iyz="5" izz="6"/></inertial>
  </link>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 1" quat_xyzw="0 0 0 1"/><axis xyz="0 1 0"/><limit lower="-1" upper="2" effort="3"/></joint>
  <joint name="k" type="fixed"><parent link="b"/><child link="c"/></joint>
</robot>"#,
        )
        .unwrap();
        assert_eq!(robot.links.len(), 2);
        assert_eq!(robot.links[0].name, "a");
        assert_eq!(robot.links[0].inertial.mass.to_bits(), 0.0f64.to_bits());
        let b = &robot.links[1].inertial;
        assert_eq!((b.mass, b.inertia, b.origin.xyz), (2.5, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [1.0, 2.0, 3.0]));
        assert!(matches!(b.origin.rotation, Rotation::Rpy([0.1, 0.2, 0.3])));
        let (j, k) = (&robot.joints[0], &robot.joints[1]);
        assert_eq!(
            (j.name.as_str(), j.joint_type, j.parent.as_str(), j.child.as_str()),
            ("j", JointType::Revolute, "a", "b")
        );
        assert!(matches!(j.origin.rotation, Rotation::Quaternion([0.0, 0.0, 0.0, 1.0])));
        assert_eq!(
            (j.axis, j.limit.lower, j.limit.upper, j.limit.effort, j.limit.velocity),
            ([0.0, 1.0, 0.0], -1.0, 2.0, 3.0, 0.0)
        );
        assert_eq!((k.joint_type, k.axis, k.origin.xyz), (JointType::Fixed, [1.0, 0.0, 0.0], [0.0; 3]));
        assert_eq!((k.limit.lower, k.limit.upper), (0.0, 0.0));
        // From format 1.2, absent position limits are unbounded.
        let v12 = parse(r#"<robot version="1.2"><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit effort="1"/></joint></robot>"#).unwrap();
        assert_eq!((v12.joints[0].limit.lower, v12.joints[0].limit.upper), (f64::NEG_INFINITY, f64::INFINITY));
    }

    #[test]
    fn a_malformed_file_is_refused_at_its_line_and_column() {
        let cases: [(&str, u32, u32, &str); 9] = [
            ("<robot>\n  <link/>\n</robot>", 2, 3, "<link> has no attribute `name`"),
            (
                "<robot>\n<link name=\"a\"><inertial><mass value=\"1kg\"/></inertial></link></robot>",
                2,
                39,
                "`1kg` is not a number",
            ),
            ("<robot><joint name=\"j\" type=\"hinge\"/></robot>", 1, 30, "type `hinge`"),
            ("<robot>\n <joint name=\"j\" type=\"fixed\"><parent link=\"a\"/></joint></robot>", 2, 2, "has no <child>"),
            (
                "<robot><link name=\"a\"><inertial><origin xyz=\"1 2\"/><mass value=\"1\"/></inertial></link></robot>",
                1,
                46,
                "must be 3 numbers",
            ),
            (
                "<robot><link name=\"a\"><inertial><origin xyz=\"1 2 3 4\"/></inertial></link></robot>",
                1,
                46,
                "must be 3",
            ),
            ("<robot><link name=\"a\"><inertial/><inertial/></link></robot>", 1, 34, "a second <inertial>"),
            (
                "<robot><link name=\"a\"><inertial><mass value=\"1\"/></inertial></link></robot>",
                1,
                23,
                "has no <inertia>",
            ),
            ("<urdf/>", 1, 1, "not <robot>"),
        ];
        for (text, line, column, needle) in cases {
            let (l, c, message) = schema_error(text);
            assert!(message.contains(needle), "{needle}: {message}");
            assert_eq!((l, c), (line, column), "{message}");
        }
        match parse("<robot>\n  <link name=\"a\">\n</robot>") {
            Err(e @ ParseError::Xml(_)) => assert!(e.to_string().starts_with("line 3, column "), "{e}"),
            other => panic!("{:?}", other.err()),
        }
    }
}
