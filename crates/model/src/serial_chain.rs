//! A general serial chain of revolute and prismatic joints in 3-D: the
//! dynamics of eq. (1) and the kinematics of a tip frame, for any number of
//! joints `N` fixed when the chain is built (e.g. from a URDF file by
//! `cesmpc-urdf`).
//!
//! Each joint `i` carries one rigid body (its child link and everything
//! rigidly attached to it). With, in the base frame, `z_i` the joint axis,
//! `o_i` the joint frame's origin, `c_b` body `b`'s centre of mass, `I_b`
//! its inertia about `c_b` and `ω_b` its angular velocity, the columns
//! `j <= b` of body `b`'s Jacobians are
//!
//! - revolute: `Jv_b[j] = z_j × (c_b - o_j)`, `Jω_b[j] = z_j`;
//! - prismatic: `Jv_b[j] = z_j`, `Jω_b[j] = 0`,
//!
//! and
//!
//! - `M = Σ_b m_b Jv_bᵀ Jv_b + Jω_bᵀ I_b Jω_b` (computed by composite rigid
//!   bodies, [`Dynamics::mass_matrix`] below);
//! - `C = Σ_b m_b Jv_bᵀ J̇v_b + Jω_bᵀ I_b J̇ω_b + Jω_bᵀ B_b Jω_b`, with
//!   `B_b = ½ ([ω_b]× I_b - I_b [ω_b]× - [I_b ω_b]×)`, so that `C q' ` is
//!   the Coriolis and centrifugal torque and `M' - 2C` is skew symmetric
//!   (the Christoffel form: checked against finite differences of `M`);
//! - `G = -Σ_b m_b Jv_bᵀ g`, `V = -Σ_b m_b gᵀ c_b`.
//!
//! [`SerialChain::rnea`] is the recursive Newton–Euler inverse dynamics, a
//! second formulation that the tests hold against `M q'' + C q' + G`.

mod bounds;

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};

use crate::{BodyShape, Dynamics, InvalidParameter, Kinematics, Matrix, Vector};

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, rad.
    Revolute,
    /// Translation along the axis, m.
    Prismatic,
}

/// One moving joint of a chain and the rigid body it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// Name (for messages).
    pub name: String,
    /// Pose of the joint frame in the parent body's frame at `q = 0`.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Mass of the body, kg (>= 0).
    pub mass: f64,
    /// Centre of mass in the joint frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass in the joint frame, kg m²
    /// (symmetric positive semidefinite).
    pub inertia: Matrix3<f64>,
}

/// A serial chain as built: its joints from the base, the tip frame and
/// gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainDescription {
    /// Moving joints from the base to the tip.
    pub joints: Vec<ChainJoint>,
    /// Pose of the tip frame in the last joint's frame.
    pub tip: Isometry3<f64>,
    /// Gravity acceleration in the base frame, m/s² (e.g. `(0, 0, -9.81)`).
    pub gravity: Vector3<f64>,
    /// Primitive solids on the bodies, for drawings of the arm only (the
    /// dynamics do not read them); may be empty.
    pub shapes: Vec<BodyShape>,
}

/// Mass, centre of mass and inertia about the centre of mass of a rigid
/// body, in some frame: what bodies combine by (the parallel-axis theorem).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, kg m².
    pub about_com: Matrix3<f64>,
}

impl RigidBody {
    /// No mass.
    pub const ZERO: Self = Self {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        about_com: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A point mass at `position`.
    pub fn point(mass: f64, position: Vector3<f64>) -> Self {
        Self { mass, com: position, about_com: Matrix3::zeros() }
    }

    /// `self` and `other` (in the same frame) as one rigid body: masses
    /// add, the centre of mass is the mass-weighted mean, and each inertia
    /// is shifted to it by `m (|d|² I - d dᵀ)`.
    pub fn plus(self, other: Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self { about_com: self.about_com + other.about_com, ..Self::ZERO };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |i: &Self| {
            let d = i.com - com;
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Self { mass, com, about_com: self.about_com + other.about_com + shift(&self) + shift(&other) }
    }

    /// The same body expressed in the frame in which the current frame has
    /// pose `t`.
    pub fn moved(self, t: &Isometry3<f64>) -> Self {
        let r = t.rotation.to_rotation_matrix();
        Self {
            mass: self.mass,
            com: (t * nalgebra::Point3::from(self.com)).coords,
            about_com: r.matrix() * self.about_com * r.matrix().transpose(),
        }
    }
}

impl ChainJoint {
    /// The body this joint carries, in its joint frame.
    pub fn body(&self) -> RigidBody {
        RigidBody { mass: self.mass, com: self.com, about_com: self.inertia }
    }

    /// Replaces the body this joint carries (in its joint frame).
    pub fn set_body(&mut self, body: RigidBody) {
        self.mass = body.mass;
        self.com = body.com;
        self.inertia = body.about_com;
    }

    /// The joint's motion at `q` (rad or m) in its frame: a turn about the
    /// axis, or a slide along it (the axis a unit vector, as a chain keeps it).
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(self.axis), q),
            ),
            JointKind::Prismatic => {
                Isometry3::from_parts(Translation3::from(self.axis * q), UnitQuaternion::identity())
            }
        }
    }
}

impl ChainDescription {
    /// The same chain with every body's mass and inertia multiplied by
    /// `factor` (a model error that keeps the mass distribution).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a factor that is not finite and > 0.
    pub fn with_mass_factor(mut self, factor: f64) -> Result<Self, InvalidParameter> {
        InvalidParameter::positive("mass factor", factor)?;
        for j in &mut self.joints {
            j.mass *= factor;
            j.inertia *= factor;
        }
        Ok(self)
    }

    /// The same chain carrying a point mass of `mass` kg rigidly at
    /// `offset` (m, in the tip frame): it joins the last joint's body.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a mass that is not finite and >= 0, a
    /// non-finite offset, or a chain without joints.
    pub fn with_payload(mut self, mass: f64, offset: Vector3<f64>) -> Result<Self, InvalidParameter> {
        InvalidParameter::non_negative("payload mass", mass)?;
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(InvalidParameter::new("payload offset", f64::NAN, "must be finite"));
        }
        let tip = self.tip;
        let last = self.joints.last_mut().ok_or(InvalidParameter::new("joints", 0.0, "a payload needs a joint"))?;
        let payload = RigidBody::point(mass, (tip * nalgebra::Point3::from(offset)).coords);
        last.set_body(last.body().plus(payload));
        Ok(self)
    }
}

/// A serial chain of `N` moving joints: [`Dynamics`] and [`Kinematics`] of
/// its tip frame's origin (position only). Every evaluation is
/// allocation-free.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain<const N: usize> {
    joints: [ChainJoint; N],
    tip: Isometry3<f64>,
    gravity: Vector3<f64>,
    shapes: Vec<BodyShape>,
}

/// The kinematic state of every body at `(q, q')`, in the base frame.
struct Frames<const N: usize> {
    /// Joint axes `z_i`.
    z: [Vector3<f64>; N],
    /// Joint frame origins `o_i` (after the joint's motion).
    o: [Vector3<f64>; N],
    /// Centres of mass `c_i`.
    c: [Vector3<f64>; N],
    /// Inertias about the centres of mass, base-frame axes.
    inertia: [Matrix3<f64>; N],
    /// Body angular velocities `ω_i`.
    omega: [Vector3<f64>; N],
    /// Velocity of the base-frame origin as a point of body `i` (so that a
    /// point `x` of body `i` moves at `v0_i + ω_i × x`).
    v0: [Vector3<f64>; N],
    /// Pose of the last joint frame.
    last: Isometry3<f64>,
}

impl<const N: usize> SerialChain<N> {
    /// Builds the chain.
    ///
    /// # Errors
    /// [`InvalidParameter`] when the description has another number of
    /// joints than `N`, an axis that is not a finite non-zero vector, a
    /// negative or non-finite mass, an inertia that is not symmetric
    /// positive semidefinite, a non-finite pose or gravity.
    pub fn new(description: &ChainDescription) -> Result<Self, InvalidParameter> {
        if description.joints.len() != N {
            return Err(InvalidParameter::new(
                "joints",
                description.joints.len() as f64,
                "must match the chain's joint count",
            ));
        }
        let finite_pose =
            |p: &Isometry3<f64>| p.translation.vector.iter().chain(p.rotation.coords.iter()).all(|v| v.is_finite());
        let mut joints = description.joints.clone();
        for j in &mut joints {
            let norm = j.axis.norm();
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(InvalidParameter::new(
                    format!("joint `{}` axis", j.name),
                    norm,
                    "must be a finite non-zero vector",
                ));
            }
            j.axis /= norm;
            InvalidParameter::non_negative(&format!("joint `{}` body mass", j.name), j.mass)?;
            if !finite_pose(&j.origin) || !j.com.iter().all(|v| v.is_finite()) {
                return Err(InvalidParameter::new(format!("joint `{}` origin", j.name), f64::NAN, "must be finite"));
            }
            let i = &j.inertia;
            let asymmetry = (i - i.transpose()).amax();
            let smallest = i.symmetric_eigenvalues().min();
            if !(i.iter().all(|v| v.is_finite())
                && asymmetry <= 1e-9 * (1.0 + i.amax())
                && smallest >= -1e-12 * (1.0 + i.amax()))
            {
                return Err(InvalidParameter::new(
                    format!("joint `{}` body inertia", j.name),
                    smallest,
                    "must be symmetric positive semidefinite (smallest eigenvalue shown)",
                ));
            }
        }
        if !finite_pose(&description.tip) || !description.gravity.iter().all(|v| v.is_finite()) {
            return Err(InvalidParameter::new("tip or gravity", f64::NAN, "must be finite"));
        }
        for shape in &description.shapes {
            if shape.body.is_some_and(|b| b >= N) {
                let body = shape.body.map_or(0.0, |b| b as f64);
                return Err(InvalidParameter::new(
                    format!("{} body", shape.name),
                    body,
                    "must be a joint of the chain",
                ));
            }
            if !finite_pose(&shape.pose) {
                return Err(InvalidParameter::new(format!("{} origin", shape.name), f64::NAN, "must be finite"));
            }
            for d in shape.primitive.dimensions() {
                InvalidParameter::positive(&format!("{} size", shape.name), d)?;
            }
        }
        let joints: [ChainJoint; N] = joints.try_into().map_err(|_| InvalidParameter::new("joints", 0.0, "count"))?;
        Ok(Self { joints, tip: description.tip, gravity: description.gravity, shapes: description.shapes.clone() })
    }

    /// The joints from the base.
    pub fn joints(&self) -> &[ChainJoint; N] {
        &self.joints
    }

    /// Gravity in the base frame, m/s².
    pub fn gravity_vector(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Poses, axes and velocities of every body.
    fn frames(&self, q: &Vector<N>, qd: &Vector<N>) -> Frames<N> {
        let zero = [Vector3::zeros(); N];
        let mut f = Frames {
            z: zero,
            o: zero,
            c: zero,
            inertia: [Matrix3::zeros(); N],
            omega: zero,
            v0: zero,
            last: Isometry3::identity(),
        };
        let mut pose = Isometry3::identity();
        let (mut omega, mut v0) = (Vector3::zeros(), Vector3::zeros());
        for (i, j) in self.joints.iter().enumerate() {
            let frame = pose * j.origin;
            let z = frame.rotation * j.axis;
            pose = frame * j.motion(q[i]);
            let o = pose.translation.vector;
            match j.kind {
                JointKind::Revolute => {
                    omega += z * qd[i];
                    v0 += o.cross(&z) * qd[i];
                }
                JointKind::Prismatic => v0 += z * qd[i],
            }
            let r = pose.rotation.to_rotation_matrix();
            f.z[i] = z;
            f.o[i] = o;
            f.c[i] = (pose * nalgebra::Point3::from(j.com)).coords;
            f.inertia[i] = r.matrix() * j.inertia * r.matrix().transpose();
            f.omega[i] = omega;
            f.v0[i] = v0;
        }
        f.last = pose;
        f
    }

    /// Linear and angular Jacobian columns of point `p` of body `b` for joint
    /// `j <= b`, and their time derivatives.
    fn columns(f: &Frames<N>, kind: JointKind, j: usize, b: usize, p: &Vector3<f64>) -> [Vector3<f64>; 4] {
        let parent_omega = if j == 0 { Vector3::zeros() } else { f.omega[j - 1] };
        let z_dot = parent_omega.cross(&f.z[j]);
        match kind {
            JointKind::Revolute => {
                let r = p - f.o[j];
                let p_dot = f.v0[b] + f.omega[b].cross(p);
                let o_dot = if j == 0 { Vector3::zeros() } else { f.v0[j - 1] + f.omega[j - 1].cross(&f.o[j]) };
                [f.z[j].cross(&r), f.z[j], z_dot.cross(&r) + f.z[j].cross(&(p_dot - o_dot)), z_dot]
            }
            JointKind::Prismatic => [f.z[j], Vector3::zeros(), z_dot, Vector3::zeros()],
        }
    }

    /// Recursive Newton–Euler inverse dynamics `τ(q, q', q'')`, N m (N for
    /// prismatic joints): velocities and accelerations outward from the
    /// base, forces and moments inward from the tip.
    pub fn rnea(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        let f = self.frames(q, qd);
        let (mut omega, mut omega_dot) = (Vector3::zeros(), Vector3::zeros());
        let (mut origin, mut accel) = (Vector3::zeros(), Vector3::zeros());
        let mut force = [Vector3::zeros(); N];
        let mut moment = [Vector3::zeros(); N];
        for (i, j) in self.joints.iter().enumerate() {
            let r = f.o[i] - origin;
            accel += omega_dot.cross(&r) + omega.cross(&omega.cross(&r));
            match j.kind {
                JointKind::Revolute => {
                    omega_dot += f.z[i] * qdd[i] + omega.cross(&f.z[i]) * qd[i];
                    omega += f.z[i] * qd[i];
                }
                JointKind::Prismatic => accel += omega.cross(&f.z[i]) * (2.0 * qd[i]) + f.z[i] * qdd[i],
            }
            origin = f.o[i];
            let rc = f.c[i] - f.o[i];
            let a_com = accel + omega_dot.cross(&rc) + omega.cross(&omega.cross(&rc));
            force[i] = (a_com - self.gravity) * j.mass;
            moment[i] = f.inertia[i] * omega_dot + omega.cross(&(f.inertia[i] * omega)) + rc.cross(&force[i]);
        }
        let mut tau = Vector::<N>::zeros();
        let (mut f_out, mut n_out, mut o_out) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        for i in (0..N).rev() {
            let fi = force[i] + f_out;
            let ni = moment[i] + n_out + (o_out - f.o[i]).cross(&f_out);
            tau[i] = match self.joints[i].kind {
                JointKind::Revolute => f.z[i].dot(&ni),
                JointKind::Prismatic => f.z[i].dot(&fi),
            };
            (f_out, n_out, o_out) = (fi, ni, f.o[i]);
        }
        tau
    }
}

/// `[v]×`, the cross-product matrix.
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl<const N: usize> Dynamics<N> for SerialChain<N> {
    /// Composite rigid bodies (CRBA in base-frame quantities): with `m`,
    /// `c`, `I` the mass, centre of mass and inertia of bodies `j..N`
    /// together, unit motion of joint `j` has linear momentum
    /// `p = m (z_j × (c - o_j))` (revolute) or `m z_j` (prismatic) and
    /// angular momentum about `c` `h = I z_j` (revolute) or 0; then
    /// `M_ij = z_i · (h + (c - o_i) × p)` (revolute `i`) or `z_i · p`
    /// (prismatic `i`), for `i <= j`. The tests hold it against the
    /// closed form, Pinocchio's CRBA, and (the Christoffel symbols of its
    /// finite differences against `C`, and `RNEA = M q'' + C q' + G`) the
    /// Jacobian formulation.
    fn mass_matrix(&self, q: &Vector<N>) -> Matrix<N> {
        let f = self.frames(q, &Vector::zeros());
        let mut m = Matrix::<N>::zeros();
        let (mut mass, mut com, mut inertia) = (0.0, Vector3::zeros(), Matrix3::zeros());
        for j in (0..N).rev() {
            // Add body j to the composite of j + 1..N (parallel-axis theorem).
            let (mb, cb) = (self.joints[j].mass, f.c[j]);
            let total = mass + mb;
            let new_com = if total > 0.0 { (com * mass + cb * mb) / total } else { cb };
            let shift = |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m;
            inertia += f.inertia[j] + shift(mass, com - new_com) + shift(mb, cb - new_com);
            (mass, com) = (total, new_com);
            let (p, h) = match self.joints[j].kind {
                JointKind::Revolute => (f.z[j].cross(&(com - f.o[j])) * mass, inertia * f.z[j]),
                JointKind::Prismatic => (f.z[j] * mass, Vector3::zeros()),
            };
            for i in 0..=j {
                let v = match self.joints[i].kind {
                    JointKind::Revolute => f.z[i].dot(&(h + (com - f.o[i]).cross(&p))),
                    JointKind::Prismatic => f.z[i].dot(&p),
                };
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    }

    fn coriolis_matrix(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        let f = self.frames(q, qd);
        let mut c = Matrix::<N>::zeros();
        for b in 0..N {
            let i_b = &f.inertia[b];
            let w = &f.omega[b];
            let half_b = (skew(w) * i_b - i_b * skew(w) - skew(&(i_b * w))) * 0.5;
            let cols: [[Vector3<f64>; 4]; N] = core::array::from_fn(|j| {
                if j <= b { Self::columns(&f, self.joints[j].kind, j, b, &f.c[b]) } else { [Vector3::zeros(); 4] }
            });
            for j in 0..=b {
                let [vj, wj, _, _] = cols[j];
                for k in 0..=b {
                    let [_, wk, vk_dot, wk_dot] = cols[k];
                    c[(j, k)] +=
                        self.joints[b].mass * vj.dot(&vk_dot) + wj.dot(&(i_b * wk_dot)) + wj.dot(&(half_b * wk));
                }
            }
        }
        c
    }

    fn gravity(&self, q: &Vector<N>) -> Vector<N> {
        let f = self.frames(q, &Vector::zeros());
        let mut g = Vector::<N>::zeros();
        for b in 0..N {
            for j in 0..=b {
                let [vj, _, _, _] = Self::columns(&f, self.joints[j].kind, j, b, &f.c[b]);
                g[j] -= self.joints[b].mass * vj.dot(&self.gravity);
            }
        }
        g
    }

    fn potential_energy(&self, q: &Vector<N>) -> f64 {
        let f = self.frames(q, &Vector::zeros());
        (0..N).map(|b| -self.joints[b].mass * self.gravity.dot(&f.c[b])).sum()
    }

    /// By the recursive Newton–Euler recursion (O(N)).
    fn inverse_dynamics(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.rnea(q, qd, qdd)
    }

    /// `C q' + G` by the recursive Newton–Euler recursion at `q'' = 0`.
    fn bias_torque(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        self.rnea(q, qd, &Vector::zeros())
    }
}

/// The base origin, each body frame's origin `o_i` and the tip.
impl<const N: usize> crate::Skeleton<N> for SerialChain<N> {
    fn skeleton(&self, q: &Vector<N>) -> Vec<Vector3<f64>> {
        let frames = crate::Skeleton::body_frames(self, q);
        let last = frames.last().copied().unwrap_or_else(Isometry3::identity);
        let tip = (last * self.tip).translation.vector;
        std::iter::once(Vector3::zeros())
            .chain(frames.iter().map(|f| f.translation.vector))
            .chain(std::iter::once(tip))
            .collect()
    }

    fn shapes(&self) -> &[BodyShape] {
        &self.shapes
    }

    fn body_frames(&self, q: &Vector<N>) -> Vec<Isometry3<f64>> {
        let mut pose = Isometry3::identity();
        self.joints
            .iter()
            .zip(q.iter())
            .map(|(j, &qj)| {
                pose = pose * j.origin * j.motion(qj);
                pose
            })
            .collect()
    }
}

impl<const N: usize> Kinematics<N, 3> for SerialChain<N> {
    fn position(&self, q: &Vector<N>) -> SVector<f64, 3> {
        let f = self.frames(q, &Vector::zeros());
        (f.last * self.tip).translation.vector
    }

    fn jacobian(&self, q: &Vector<N>) -> SMatrix<f64, 3, N> {
        let f = self.frames(q, &Vector::zeros());
        let p = (f.last * self.tip).translation.vector;
        let mut jacobian = SMatrix::<f64, 3, N>::zeros();
        for j in 0..N {
            jacobian.set_column(j, &Self::columns(&f, self.joints[j].kind, j, N - 1, &p)[0]);
        }
        jacobian
    }

    fn jacobian_dot_qd(&self, q: &Vector<N>, qd: &Vector<N>) -> SVector<f64, 3> {
        let f = self.frames(q, qd);
        let p = (f.last * self.tip).translation.vector;
        (0..N).fold(Vector3::zeros(), |acc, j| acc + Self::columns(&f, self.joints[j].kind, j, N - 1, &p)[2] * qd[j])
    }
}
