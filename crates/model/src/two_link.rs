use nalgebra::{Matrix2, Vector2};

use crate::error::{non_negative, positive};
use crate::{Dynamics, Kinematics, ModelError};

/// Physical parameters of the planar two-link arm (paper section 4, ERRATA 3).
///
/// Two point masses at the link tips, joint angles measured from the +x axis
/// (the second relative to the first), gravity along -y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkParams {
    /// Mass at the tip of link 1, kg (paper: 1).
    pub m1: f64,
    /// Mass at the tip of link 2 (the end-effector), kg (paper: 0.25).
    pub m2: f64,
    /// Length of link 1, m (paper: 0.2).
    pub l1: f64,
    /// Length of link 2, m (paper: 0.2).
    pub l2: f64,
    /// Gravitational acceleration, m/s² (paper: 9.8).
    pub g: f64,
}

/// Branch of the inverse kinematics: the sign of the elbow angle `q2`
/// (`"positive"` or `"negative"` in a configuration file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename_all = "kebab-case"))]
pub enum Elbow {
    /// `0 < q2 < pi` (the default).
    #[default]
    Positive,
    /// `-pi < q2 < 0`.
    Negative,
}

/// The paper's planar two-link arm with point masses (section 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    p: TwoLinkParams,
}

impl TwoLinkArm {
    /// Builds the arm after validating its parameters.
    ///
    /// # Errors
    /// [`ModelError::InvalidParameter`] for a mass or length that is not
    /// finite and positive, or a gravity that is not finite and non-negative.
    pub fn new(p: TwoLinkParams) -> Result<Self, ModelError> {
        positive("m1", p.m1)?;
        positive("m2", p.m2)?;
        positive("l1", p.l1)?;
        positive("l2", p.l2)?;
        non_negative("g", p.g)?;
        Ok(Self { p })
    }

    /// The parameters this arm was built with.
    pub fn params(&self) -> &TwoLinkParams {
        &self.p
    }

    /// Analytic inverse kinematics of the end-effector position on the
    /// chosen elbow branch; `q1` is in `(-pi, pi]`.
    ///
    /// # Errors
    /// [`ModelError::Unreachable`] outside the annulus
    /// `|l1 - l2| <= |p| <= l1 + l2`.
    pub fn inverse_kinematics(&self, p: &Vector2<f64>, elbow: Elbow) -> Result<Vector2<f64>, ModelError> {
        let TwoLinkParams { l1, l2, .. } = self.p;
        let r2 = p.norm_squared();
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) {
            return Err(ModelError::Unreachable {
                x: p.x,
                y: p.y,
                distance: r2.sqrt(),
                min_reach: (l1 - l2).abs(),
                max_reach: l1 + l2,
            });
        }
        let s2_abs = (1.0 - c2 * c2).sqrt();
        let s2 = match elbow {
            Elbow::Positive => s2_abs,
            Elbow::Negative => -s2_abs,
        };
        let q2 = s2.atan2(c2);
        let q1 = p.y.atan2(p.x) - (l2 * s2).atan2(l1 + l2 * c2);
        Ok(Vector2::new(wrap_angle(q1), q2))
    }

    /// Distance to the kinematic singularity, `|sin q2|` (`det J = l1 l2 sin q2`).
    pub fn singularity_measure(&self, q: &Vector2<f64>) -> f64 {
        q.y.sin().abs()
    }
}

/// Wraps an angle to `(-pi, pi]`.
fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

impl Dynamics<2> for TwoLinkArm {
    fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let TwoLinkParams { m1, m2, l1, l2, .. } = self.p;
        let c2 = q.y.cos();
        let m22 = l2 * l2 * m2;
        let m12 = m22 + l1 * l2 * m2 * c2;
        let m11 = m22 + 2.0 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2);
        Matrix2::new(m11, m12, m12, m22)
    }

    fn coriolis_matrix(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let TwoLinkParams { m2, l1, l2, .. } = self.p;
        let h = l1 * l2 * m2 * q.y.sin();
        Matrix2::new(-h * qd.y, -h * (qd.x + qd.y), h * qd.x, 0.0)
    }

    fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let TwoLinkParams { m1, m2, l1, l2, g } = self.p;
        let c12 = (q.x + q.y).cos();
        let g2 = l2 * m2 * g * c12;
        Vector2::new(g2 + (m1 + m2) * l1 * g * q.x.cos(), g2)
    }

    fn potential_energy(&self, q: &Vector2<f64>) -> f64 {
        let TwoLinkParams { m1, m2, l1, l2, g } = self.p;
        (m1 + m2) * g * l1 * q.x.sin() + m2 * g * l2 * (q.x + q.y).sin()
    }
}

impl Kinematics<2, 2> for TwoLinkArm {
    fn position(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let TwoLinkParams { l1, l2, .. } = self.p;
        let q12 = q.x + q.y;
        Vector2::new(l1 * q.x.cos() + l2 * q12.cos(), l1 * q.x.sin() + l2 * q12.sin())
    }

    fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let TwoLinkParams { l1, l2, .. } = self.p;
        let (s1, c1) = q.x.sin_cos();
        let (s12, c12) = (q.x + q.y).sin_cos();
        Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    fn jacobian_dot_qd(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        let TwoLinkParams { l1, l2, .. } = self.p;
        let (s1, c1) = q.x.sin_cos();
        let (s12, c12) = (q.x + q.y).sin_cos();
        let w1 = qd.x * qd.x;
        let w12 = (qd.x + qd.y) * (qd.x + qd.y);
        Vector2::new(-l1 * c1 * w1 - l2 * c12 * w12, -l1 * s1 * w1 - l2 * s12 * w12)
    }
}
