//! Serial chains from URDF files.
//!
//! [`load_chain`] reads a URDF description (its XML with `roxmltree`) and extracts the
//! chain from a base link to a tip link as a
//! [`cesmpc_model::ChainDescription`], ready for
//! [`cesmpc_model::SerialChain::new`]:
//!
//! - the moving joints on the path (`revolute`, `continuous`, `prismatic`),
//!   in order from the base; `fixed` joints on the path are merged into the
//!   next joint's origin (or the tip frame);
//! - each moving joint's body: its child link and every link rigidly
//!   attached to it (through fixed joints, and through joints off the path,
//!   which are locked at 0: e.g. a gripper's fingers), their masses, centres
//!   of mass and inertias combined (parallel-axis theorem); links before the
//!   first moving joint do not move and do not count;
//! - the torque limits (`<limit effort>`), position limits (`lower`,
//!   `upper`; none for `continuous` joints) and speed limits (`velocity`;
//!   none where it is absent or 0), per moving joint;
//! - for drawings only, the primitive solids (box, cylinder, sphere) of
//!   each link's `<visual>` elements, or of its `<collision>` elements
//!   where it has no primitive visual (meshes are left out), each in the
//!   frame of the body the link is rigid with
//!   ([`cesmpc_model::ChainDescription::shapes`]).
//!
//! Position-only contouring is the scope: the tip is a point (the tip link's
//! origin), its orientation is free.
//!
//! Errors name the element: an unknown link, a tip not below the base, an
//! unsupported joint type on the path (floating, planar, spherical), a link
//! with a negative mass, an inertia that is not positive semidefinite or a
//! non-zero inertia without mass, a moving body with no mass at all (no
//! `<inertial>` on it or on anything rigidly attached to it), a
//! non-positive `<limit effort>`, a negative or non-finite `<limit
//! velocity>`, joint limits with `lower > upper`, any
//! number that is not finite or larger than [`MAX_MAGNITUDE`], a link
//! defined twice, a malformed file ([`ParseError`], with its line and
//! column).
//! A zero mass with a zero inertia is a massless frame link (`tool0`,
//! `panda_link8` in the shipped descriptions) and is accepted, as is a
//! point mass (a positive mass with a zero inertia).
//!
//! In math: each moving joint's body is the composite of the links rigidly
//! attached to it, `m = Σ m_i`, `c = Σ m_i c_i / m`,
//! `I_c = Σ (R_i I_i R_iᵀ + m_i (|d_i|² 𝟙 - d_i d_iᵀ))` with `d_i = c_i - c` (the
//! parallel-axis theorem), all in the joint's frame; fixed joints compose
//! their origins into the next joint's.
//!
//! # Example
//!
//! The paper's arm written as a URDF (`scenarios/robots/two_link.urdf`: point
//! masses at the link tips) gives the closed-form model's mass matrix.
//!
//! ```
//! use cesmpc_model::{Dynamics, SerialChain, TwoLinkArm, TwoLinkParams, Vector};
//!
//! let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots/two_link.urdf"));
//! let chain = cesmpc_urdf::load_chain(text, "two_link.urdf", "base", "tip")?;
//! assert_eq!(chain.joint_names, ["shoulder", "elbow"]);
//! let from_urdf = SerialChain::<2>::new(&chain.description)?;
//! let closed_form = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let q = Vector::<2>::new(0.3, 1.2);
//! assert!((from_urdf.mass_matrix(&q) - closed_form.mass_matrix(&q)).norm() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod document;

use std::collections::HashMap;

use cesmpc_model::{BodyShape, ChainDescription, ChainJoint, JointKind, RigidBody};
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

pub use document::ParseError;
use document::{Joint, JointType, Link, Pose, Robot, Rotation, Solid};

/// Errors of URDF loading, each naming the file and the element.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file cannot be read.
    #[error("cannot read URDF `{source_name}`")]
    Io {
        /// File.
        source_name: String,
        /// The system's error.
        #[source]
        cause: std::io::Error,
    },
    /// The XML or the URDF schema is malformed.
    #[error("URDF `{source_name}` does not parse")]
    Parse {
        /// File.
        source_name: String,
        /// Where and why, located.
        #[source]
        cause: ParseError,
    },
    /// An element is invalid.
    #[error("URDF `{source_name}`: {element}: {reason}")]
    Invalid {
        /// File.
        source_name: String,
        /// The element, e.g. ``link `wrist_3_link` <inertial>``.
        element: String,
        /// What is wrong.
        reason: String,
    },
}

/// A chain read from a URDF file.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfChain {
    /// The chain's joints, bodies and tip, with gravity `(0, 0, -9.81)` m/s².
    pub description: ChainDescription,
    /// Names of the moving joints, from the base.
    pub joint_names: Vec<String>,
    /// `<limit effort>` of each moving joint, N m (N for prismatic joints).
    pub torque_limits: Vec<f64>,
    /// `(lower, upper)` of each moving joint, rad or m; infinite for a
    /// continuous joint.
    pub position_limits: Vec<(f64, f64)>,
    /// `<limit velocity>` of each moving joint, rad/s (m/s for prismatic
    /// joints); infinite where the file gives none or 0 (URDF's default,
    /// read as "not stated").
    pub velocity_limits: Vec<f64>,
}

/// Standard gravity along -z of the base frame, m/s².
pub const GRAVITY: f64 = 9.81;

fn pose(p: &Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz;
    let rotation = match p.rotation {
        Rotation::Rpy([roll, pitch, yaw]) => UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        Rotation::Quaternion([x, y, z, w]) => UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    };
    Isometry3::from_parts(Translation3::new(x, y, z), rotation)
}

/// The parsed robot with its links and joints indexed by name.
struct Tree<'a> {
    source: &'a str,
    links: HashMap<&'a str, &'a Link>,
    /// The joint whose child is the link.
    parent_joint: HashMap<&'a str, &'a Joint>,
    /// Joints whose parent is the link.
    children: HashMap<&'a str, Vec<&'a Joint>>,
}

impl Tree<'_> {
    fn invalid(&self, element: String, reason: impl Into<String>) -> UrdfError {
        UrdfError::Invalid { source_name: self.source.to_owned(), element, reason: reason.into() }
    }

    /// The link's own inertia in its frame, checked; a link without
    /// `<inertial>` reads as zero mass and inertia: a massless frame.
    fn link_inertia(&self, name: &str) -> Result<RigidBody, UrdfError> {
        let i = &self.links[name].inertial;
        let element = format!("link `{name}` <inertial>");
        let mass = i.mass;
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(self.invalid(element, format!("<mass value> = {mass} must be finite and >= 0")));
        }
        let [ixx, ixy, ixz, iyy, iyz, izz] = i.inertia;
        let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let smallest = tensor.symmetric_eigenvalues().min();
        if !(tensor.iter().all(|v| v.is_finite()) && smallest >= -1e-12 * (1.0 + tensor.amax())) {
            return Err(self.invalid(
                element,
                format!("<inertia> must be positive semidefinite (smallest eigenvalue {smallest:e} kg m²)"),
            ));
        }
        if mass == 0.0 && tensor.amax() > 0.0 {
            return Err(self.invalid(element, "<mass value> = 0 with a non-zero <inertia>: give the mass"));
        }
        Ok(RigidBody { mass: i.mass, com: Vector3::zeros(), about_com: tensor }.moved(&pose(&i.origin)))
    }

    /// The inertia of `link` and everything hanging from it, except the
    /// subtree through `stop` (the next joint of the chain), in `link`'s
    /// frame; off-path joints are locked at 0.
    fn rigid_subtree(&self, link: &str, stop: Option<&str>) -> Result<RigidBody, UrdfError> {
        let mut total = self.link_inertia(link)?;
        for j in self.children.get(link).into_iter().flatten() {
            if Some(j.name.as_str()) == stop {
                continue;
            }
            total = total.plus(self.rigid_subtree(&j.child, None)?.moved(&pose(&j.origin)));
        }
        Ok(total)
    }
}

/// Largest magnitude accepted for any number of the file (m, rad, kg,
/// kg m², N m): beyond it a value is a typo, and its squares would overflow.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Every number of the joints and links: finite and within
/// [`MAX_MAGNITUDE`]; joint limits ordered.
fn check_numbers(tree: &Tree<'_>, robot: &Robot) -> Result<(), UrdfError> {
    let bounded = |element: String, what: &str, values: &[f64]| match values
        .iter()
        .find(|v| !(v.is_finite() && v.abs() <= MAX_MAGNITUDE))
    {
        Some(v) => Err(tree.invalid(element, format!("{what} = {v:e} must be finite and within ±{MAX_MAGNITUDE:e}"))),
        None => Ok(()),
    };
    let origin = |element: String, pose: &Pose| {
        bounded(element.clone(), "<origin xyz>", &pose.xyz)?;
        match &pose.rotation {
            Rotation::Rpy(rpy) => bounded(element, "<origin rpy>", rpy),
            Rotation::Quaternion(q) => {
                bounded(element.clone(), "<origin quat_xyzw>", q)?;
                match q.iter().map(|v| v * v).sum::<f64>() > 0.0 {
                    true => Ok(()),
                    false => Err(tree.invalid(element, "<origin quat_xyzw> = 0 0 0 0 is no rotation")),
                }
            }
        }
    };
    for j in &robot.joints {
        let element = || format!("joint `{}`", j.name);
        origin(element(), &j.origin)?;
        bounded(element(), "<axis xyz>", &j.axis)?;
        if matches!(j.joint_type, JointType::Revolute | JointType::Prismatic) {
            let (lo, hi) = (j.limit.lower, j.limit.upper);
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(tree.invalid(
                    format!("joint `{}` <limit>", j.name),
                    format!("lower = {lo}, upper = {hi}: need lower <= upper"),
                ));
            }
        }
    }
    for l in &robot.links {
        for (tag, solids) in [("visual", &l.visuals), ("collision", &l.collisions)] {
            for solid in solids {
                origin(format!("link `{}` <{tag}>", l.name), &solid.origin)?;
            }
        }
        let i = &l.inertial;
        let element = || format!("link `{}` <inertial>", l.name);
        origin(element(), &i.origin)?;
        bounded(element(), "<mass value>", &[i.mass])?;
        bounded(element(), "<inertia>", &i.inertia)?;
    }
    Ok(())
}

/// Reads a URDF file and extracts the chain from `base` to `tip` (link
/// names).
///
/// # Errors
/// [`UrdfError::Io`] when the file cannot be read; otherwise as
/// [`load_chain`].
pub fn read_chain(path: &std::path::Path, base: &str, tip: &str) -> Result<UrdfChain, UrdfError> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|cause| UrdfError::Io { source_name: source.clone(), cause })?;
    load_chain(&text, &source, base, tip)
}

/// Extracts the chain from link `base` to link `tip` of the URDF `text`;
/// `source` names it in errors.
///
/// # Errors
/// [`UrdfError`] naming the element, as listed in the crate documentation.
pub fn load_chain(text: &str, source: &str, base: &str, tip: &str) -> Result<UrdfChain, UrdfError> {
    let robot = document::parse(text).map_err(|cause| UrdfError::Parse { source_name: source.to_owned(), cause })?;
    let tree = Tree::index(source, &robot)?;
    check_numbers(&tree, &robot)?;
    let path = tree.path(&robot, base, tip)?;
    let mut chain = UrdfChain {
        description: ChainDescription {
            joints: Vec::new(),
            tip: Isometry3::identity(),
            gravity: Vector3::new(0.0, 0.0, -GRAVITY),
            shapes: Vec::new(),
        },
        joint_names: Vec::new(),
        torque_limits: Vec::new(),
        position_limits: Vec::new(),
        velocity_limits: Vec::new(),
    };
    // Fixed joints compose into the next moving joint's origin, or the tip.
    let mut fixed = Isometry3::identity();
    for (k, j) in path.iter().enumerate() {
        let kind = match j.joint_type {
            JointType::Fixed => {
                fixed *= pose(&j.origin);
                continue;
            }
            JointType::Revolute | JointType::Continuous => JointKind::Revolute,
            JointType::Prismatic => JointKind::Prismatic,
            other @ (JointType::Floating | JointType::Planar | JointType::Spherical) => {
                return Err(tree.invalid(
                    format!("joint `{}`", j.name),
                    format!("type {other:?} is not supported on the chain (revolute, continuous, prismatic or fixed)"),
                ));
            }
        };
        let axis = Vector3::from(j.axis);
        if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-12) {
            return Err(tree.invalid(format!("joint `{}`", j.name), "<axis xyz> must be a finite non-zero vector"));
        }
        let body = tree.moving_body(&path, k)?;
        let limits = tree.limits(j)?;
        chain.description.joints.push(ChainJoint {
            name: j.name.clone(),
            origin: fixed * pose(&j.origin),
            axis: axis.normalize(),
            kind,
            mass: body.mass,
            com: body.com,
            inertia: body.about_com,
        });
        fixed = Isometry3::identity();
        chain.joint_names.push(j.name.clone());
        chain.torque_limits.push(limits.effort);
        chain.position_limits.push(limits.position);
        chain.velocity_limits.push(limits.velocity);
    }
    if chain.description.joints.is_empty() {
        return Err(tree.invalid(format!("links `{base}` -> `{tip}`"), "no moving joint between them"));
    }
    chain.description.tip = fixed;
    chain.description.shapes = tree.shapes(&path, base);
    Ok(chain)
}

/// The first moving joint of `path` from index `from` on (`path.len()`
/// when only fixed joints follow).
fn next_moving(path: &[&Joint], from: usize) -> usize {
    (from..path.len()).find(|&m| path[m].joint_type != JointType::Fixed).unwrap_or(path.len())
}

/// Walks what is rigid with `link` through the fixed path joints
/// `path[from..end]`, down to the moving joint `path[end]`: calls
/// `visit(link, stop, frame)` for `link` and each fixed joint's child, with
/// the path joint that leaves it (`stop`, none past the tip) and its pose in
/// `link`'s frame.
fn rigid_segments<'p, E>(
    path: &[&'p Joint],
    mut link: &'p str,
    from: usize,
    end: usize,
    mut visit: impl FnMut(&'p str, Option<&'p str>, &Isometry3<f64>) -> Result<(), E>,
) -> Result<(), E> {
    let mut frame = Isometry3::identity();
    for seg in from..=end {
        visit(link, path.get(seg).map(|p| p.name.as_str()), &frame)?;
        if seg < end {
            frame *= pose(&path[seg].origin);
            link = &path[seg].child;
        }
    }
    Ok(())
}

/// A moving joint's limits, checked.
struct JointLimits {
    /// `<limit effort>`, N m or N.
    effort: f64,
    /// `(lower, upper)`, infinite for a continuous joint.
    position: (f64, f64),
    /// `<limit velocity>`; infinite where not stated (absent or 0).
    velocity: f64,
}

impl<'a> Tree<'a> {
    /// The links and joints of `robot` indexed by name, each joint's links
    /// checked to exist and each link the child of at most one joint.
    fn index(source: &'a str, robot: &'a Robot) -> Result<Self, UrdfError> {
        let mut tree = Tree { source, links: HashMap::new(), parent_joint: HashMap::new(), children: HashMap::new() };
        for l in &robot.links {
            if tree.links.insert(l.name.as_str(), l).is_some() {
                return Err(tree.invalid(format!("link `{}`", l.name), "is defined twice"));
            }
        }
        for j in &robot.joints {
            for link in [&j.parent, &j.child] {
                if !tree.links.contains_key(link.as_str()) {
                    return Err(tree.invalid(
                        format!("joint `{}`", j.name),
                        format!("names link `{link}`, which is not in the file"),
                    ));
                }
            }
            if tree.parent_joint.insert(j.child.as_str(), j).is_some() {
                return Err(tree.invalid(format!("link `{}`", j.child), "is the child of two joints"));
            }
            tree.children.entry(j.parent.as_str()).or_default().push(j);
        }
        Ok(tree)
    }

    /// The joints from link `base` down to link `tip`, in order.
    fn path(&self, robot: &Robot, base: &str, tip: &str) -> Result<Vec<&'a Joint>, UrdfError> {
        for name in [base, tip] {
            if !self.links.contains_key(name) {
                let known: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
                return Err(
                    self.invalid(format!("link `{name}`"), format!("is not in the file (links: {})", known.join(", ")))
                );
            }
        }
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let Some(&j) = self.parent_joint.get(link) else {
                return Err(self.invalid(format!("link `{tip}`"), format!("is not below link `{base}`")));
            };
            if path.len() > robot.joints.len() {
                return Err(self.invalid(format!("link `{tip}`"), "its parents form a cycle"));
            }
            path.push(j);
            link = &j.parent;
        }
        path.reverse();
        Ok(path)
    }

    /// The body that moving joint `path[k]` carries, in its frame: its
    /// child link and what is rigidly attached, through the fixed joints of
    /// the path up to the next moving joint; refused when massless.
    fn moving_body(&self, path: &[&Joint], k: usize) -> Result<RigidBody, UrdfError> {
        let j = path[k];
        let mut body = RigidBody::ZERO;
        rigid_segments(path, &j.child, k + 1, next_moving(path, k + 1), |link, stop, frame| {
            body = body.plus(self.rigid_subtree(link, stop)?.moved(frame));
            Ok(())
        })?;
        if body.mass <= 0.0 && body.about_com.amax() <= 0.0 {
            return Err(self.invalid(
                format!("joint `{}`", j.name),
                format!(
                    "moves link `{}`, which (with everything rigidly attached to it) has no <inertial> with mass: its body would be massless",
                    j.child
                ),
            ));
        }
        Ok(body)
    }

    /// The primitive solids of the chain's bodies, for drawings: each
    /// link's `<visual>` solids, or its `<collision>` solids where it has
    /// no primitive visual, in the frame of the body the link is rigid
    /// with (the base for the links before the first moving joint).
    fn shapes<'p>(&self, path: &[&'p Joint], base: &'p str) -> Vec<BodyShape> {
        let moving = (0..path.len()).filter(|&k| path[k].joint_type != JointType::Fixed);
        let mut shapes = Vec::new();
        let bodies = std::iter::once((base, 0, None))
            .chain(moving.enumerate().map(|(body, k)| (path[k].child.as_str(), k + 1, Some(body))));
        for (link, from, body) in bodies {
            let end = next_moving(path, from);
            rigid_segments::<std::convert::Infallible>(path, link, from, end, |link, stop, frame| {
                self.subtree_solids(link, stop, *frame, body, &mut shapes);
                Ok(())
            })
            .unwrap_or_else(|never| match never {});
        }
        shapes
    }

    /// The solids of `link` and its subtree except through joint `stop`,
    /// `frame` being `link`'s pose in the body's frame; off-path joints are
    /// locked at 0.
    fn subtree_solids(
        &self,
        link: &str,
        stop: Option<&str>,
        frame: Isometry3<f64>,
        body: Option<usize>,
        out: &mut Vec<BodyShape>,
    ) {
        let l = self.links[link];
        let (tag, solids) = if l.visuals.is_empty() { ("collision", &l.collisions) } else { ("visual", &l.visuals) };
        out.extend(solids.iter().map(|s: &Solid| BodyShape {
            body,
            pose: frame * pose(&s.origin),
            primitive: s.primitive,
            name: format!("link `{link}` <{tag}>"),
        }));
        for j in self.children.get(link).into_iter().flatten() {
            if Some(j.name.as_str()) != stop {
                self.subtree_solids(&j.child, None, frame * pose(&j.origin), body, out);
            }
        }
    }

    /// The limits of moving joint `j`, checked.
    fn limits(&self, j: &Joint) -> Result<JointLimits, UrdfError> {
        let position = match j.joint_type {
            JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
            _ => (j.limit.lower, j.limit.upper),
        };
        if !(j.limit.effort.is_finite() && j.limit.effort > 0.0) {
            return Err(self.invalid(
                format!("joint `{}` <limit effort>", j.name),
                format!("= {} must be finite and > 0", j.limit.effort),
            ));
        }
        let velocity = match j.limit.velocity {
            0.0 => f64::INFINITY,
            v if v.is_finite() && v > 0.0 => v,
            v => {
                return Err(self.invalid(
                    format!("joint `{}` <limit velocity>", j.name),
                    format!("= {v} must be finite and > 0 (or absent)"),
                ));
            }
        };
        Ok(JointLimits { effort: j.limit.effort, position, velocity })
    }
}
