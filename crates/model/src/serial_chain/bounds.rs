//! [`TorqueBounds`] of a [`SerialChain`]: the recursive Newton–Euler
//! inverse dynamics in each body's own frame, evaluated in affine
//! arithmetic over a region of states (see `affine`).
//!
//! In body frames the link offsets, centres of mass and inertias are exact
//! numbers and each joint's transform depends on that joint's position
//! alone, so most products are exact-times-form and add no error; the
//! base-frame recursion of [`SerialChain::rnea`] would multiply uncertain
//! poses with uncertain poses at every joint. With `R_i`, `p_i` the
//! rotation and offset of body `i`'s frame in its parent's, `a` the joint
//! axis, `c_i`, `I_i` the centre of mass and inertia in the body frame
//! (Craig's outward and inward recursions; base acceleration `-g`):
//!
//! - `ω_i = R_iᵀ ω_{i-1} + a q'_i`, `ω'_i = R_iᵀ ω'_{i-1} + (R_iᵀ ω_{i-1}) × a q'_i + a q''_i` (revolute);
//! - `v'_i = R_iᵀ (v'_{i-1} + ω'_{i-1} × p_i + ω_{i-1} × (ω_{i-1} × p_i))`, plus
//!   `2 ω_i × a q'_i + a q''_i` for a prismatic joint;
//! - `F_i = m_i (v'_i + ω'_i × c_i + ω_i × (ω_i × c_i))`, `N_i = I_i ω'_i + ω_i × I_i ω_i`;
//! - `f_i = R_{i+1} f_{i+1} + F_i`, `n_i = N_i + R_{i+1} n_{i+1} + c_i × F_i + p_{i+1} × R_{i+1} f_{i+1}`;
//! - `τ_i = aᵀ n_i` (revolute) or `aᵀ f_i` (prismatic).

use nalgebra::Vector3;

use super::{JointKind, SerialChain};
use crate::affine::{BallAffine, Mat3, Vec3};
use crate::{TorqueBound, TorqueBounds, Vector};

/// Every body's frame in its parent's over the region of joint positions.
struct Links<const N: usize> {
    /// Rotation `R_i` (body axes in the parent's).
    rotation: [Mat3<N>; N],
    /// Offset `p_i` of the body frame's origin, in the parent's axes.
    offset: [Offset<N>; N],
}

/// A link's offset `p_i`: an exact number for a revolute joint (for the
/// cheaper exact products), a form of `q_i` for a prismatic one.
#[derive(Clone, Copy)]
enum Offset<const N: usize> {
    Exact(Vector3<f64>),
    Moving(Vec3<N>),
}

impl<const N: usize> Links<N> {
    /// `v × p_i`.
    fn cross_offset(&self, v: &Vec3<N>, i: usize) -> Vec3<N> {
        match &self.offset[i] {
            Offset::Exact(p) => v.cross_exact(p),
            Offset::Moving(p) => v.cross(p),
        }
    }
}

impl<const N: usize> SerialChain<N> {
    /// `R_i = R_origin Rot(a, q_i)`, `p_i = t_origin` (revolute), or
    /// `R_i = R_origin`, `p_i = t_origin + R_origin a q_i` (prismatic).
    fn region_links(&self, q: &[BallAffine<N>; N]) -> Links<N> {
        let zero = Mat3::exact(&nalgebra::Matrix3::zeros());
        let mut links = Links { rotation: [zero; N], offset: [Offset::Exact(Vector3::zeros()); N] };
        for (i, j) in self.joints.iter().enumerate() {
            let origin = *j.origin.rotation.to_rotation_matrix().matrix();
            let t = j.origin.translation.vector;
            (links.rotation[i], links.offset[i]) = match j.kind {
                JointKind::Revolute => (Mat3::rotation(&j.axis, &q[i]).turned_by(&origin), Offset::Exact(t)),
                JointKind::Prismatic => (
                    Mat3::exact(&origin),
                    Offset::Moving(Vec3::exact(&t) + Vec3::exact(&(origin * j.axis)).times(&q[i])),
                ),
            };
        }
        links
    }

    /// The recursion of the module docs over the region, with base
    /// acceleration `-gravity`; `qd` `None` for the arm at rest (every
    /// velocity term skipped: they are zero).
    fn region_rnea(
        &self,
        links: &Links<N>,
        qd: Option<&[BallAffine<N>; N]>,
        qdd: &[BallAffine<N>; N],
        gravity: &Vector3<f64>,
    ) -> [BallAffine<N>; N] {
        let (mut omega, mut omega_dot, mut accel) = (Vec3::zero(), Vec3::zero(), Vec3::exact(&-gravity));
        let mut force = [Vec3::zero(); N];
        let mut moment = [Vec3::zero(); N];
        for (i, j) in self.joints.iter().enumerate() {
            let r = &links.rotation[i];
            let parent = accel + links.cross_offset(&omega_dot, i);
            let parent = if qd.is_some() { parent + omega.cross(&links.cross_offset(&omega, i)) } else { parent };
            accel = r.transpose_apply(&parent);
            omega_dot = r.transpose_apply(&omega_dot);
            let turned = qd.map(|_| r.transpose_apply(&omega));
            let axis = Vec3::exact(&j.axis);
            match j.kind {
                JointKind::Revolute => {
                    omega_dot = omega_dot + axis.times(&qdd[i]);
                    if let (Some(qd), Some(turned)) = (qd, turned) {
                        omega_dot = omega_dot + turned.cross_exact(&j.axis).times(&qd[i]);
                        omega = turned + axis.times(&qd[i]);
                    }
                }
                JointKind::Prismatic => {
                    accel = accel + axis.times(&qdd[i]);
                    if let (Some(qd), Some(turned)) = (qd, turned) {
                        accel = accel + turned.cross_exact(&j.axis).times(&qd[i].scale(2.0));
                        omega = turned;
                    }
                }
            }
            let c = &j.com;
            let mut a_com = accel + omega_dot.cross_exact(c);
            let mut moment_i = omega_dot.turned_by(&j.inertia);
            if qd.is_some() {
                a_com = a_com + omega.cross(&omega.cross_exact(c));
                moment_i = moment_i + omega.cross(&omega.turned_by(&j.inertia));
            }
            force[i] = a_com.scale(j.mass);
            moment[i] = moment_i - force[i].cross_exact(c);
        }
        let mut tau = [BallAffine::exact(0.0); N];
        let (mut f_out, mut n_out) = (Vec3::zero(), Vec3::zero());
        for i in (0..N).rev() {
            let f = force[i] + f_out;
            let n = moment[i] + n_out;
            let axis = &self.joints[i].axis;
            tau[i] = match self.joints[i].kind {
                JointKind::Revolute => n.dot_exact(axis),
                JointKind::Prismatic => f.dot_exact(axis),
            };
            // Into the parent's frame.
            let r = &links.rotation[i];
            f_out = r.apply(&f);
            n_out = r.apply(&n) - links.cross_offset(&f_out, i);
        }
        tau
    }
}

impl<const N: usize> TorqueBounds<N> for SerialChain<N> {
    /// The torque by the affine RNEA at `(q ± δ, q' ± ε, q'')`; the gain
    /// from the mass matrix's columns `M e_k`, each the affine RNEA at
    /// `(q ± δ, 0, e_k)` without gravity (no velocity terms).
    fn torque_bound(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
        position_margin: f64,
        velocity_margin: f64,
    ) -> TorqueBound<N> {
        let q_ball: [BallAffine<N>; N] = std::array::from_fn(|i| BallAffine::position_of(i, q[i], position_margin));
        let qd_ball: [BallAffine<N>; N] = std::array::from_fn(|i| BallAffine::velocity_of(i, qd[i], velocity_margin));
        let links = self.region_links(&q_ball);
        let tau = self.region_rnea(&links, Some(&qd_ball), &qdd.data.0[0].map(BallAffine::exact), &self.gravity);
        let mut gain = Vector::<N>::zeros();
        for k in 0..N {
            let unit: [BallAffine<N>; N] = std::array::from_fn(|i| BallAffine::exact(if i == k { 1.0 } else { 0.0 }));
            let column = self.region_rnea(&links, None, &unit, &Vector3::zeros());
            for j in 0..N {
                gain[j] = (gain[j] + column[j].magnitude()).next_up();
            }
        }
        TorqueBound {
            torque: Vector::<N>::from_fn(|j, _| tau[j].magnitude()),
            gain,
            allowance: Vector::<N>::from_fn(|j, _| tau[j].allowance()),
        }
    }
}
